"""VehicleSpec validation, presets, TOML round trip, Eq. 9 and Eq. 13."""

from __future__ import annotations

import ast
import dataclasses
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import multirotor_gym.vehicles
from multirotor_gym import COEFFICIENT_NAMES, RotorCoefficients, VehicleSpec, get_vehicle, list_vehicles
from multirotor_gym.physics import MODELS, make_state, rotor_torque, rotor_wrench, state_derivative, steady_voltage
from multirotor_gym.vehicles import RotorRig, regular_layout


def test_presets_listed_and_loadable():
    names = list_vehicles()
    for required in ("quad_x", "quad_x_px4", "quad_plus", "hex", "quad_x_10in"):
        assert required in names
    for name in names:
        assert get_vehicle(name).name == name
    assert get_vehicle().name == "quad_x"
    assert get_vehicle("hex").num_rotors == 6


def test_unknown_preset_lists_valid_names():
    with pytest.raises(ValueError, match=r"unknown vehicle 'octo'") as info:
        get_vehicle("octo")
    listed = re.search(r"valid presets: (\[.*?\])", str(info.value)).group(1)
    assert sorted(ast.literal_eval(listed)) == sorted(list_vehicles())
    with pytest.raises(ValueError, match=r"unknown vehicle 'quad-x' \(did you mean 'quad_x'\?\)"):
        get_vehicle("quad-x")
    with pytest.raises(TypeError, match="vehicle must be a preset name, a VehicleSpec or a TOML path, got int"):
        get_vehicle(4)


# T/W at full battery and zero airspeed. quad_x family: the notes put T/W 3.8 at
# 711 rad/s, which needs about 16.4 V; the 4S battery's 16.8 V gives a little more.
# hex: same rotor and motor, less weight per rotor (3.6 kg / 6 against 2.79 kg / 4).
# quad_x_10in: all estimates [L]; 6.5 is high for an Iris-class vehicle (about 2
# in practice) but its numbers are the preset's, so only a sane band is checked.
PRESET_THRUST_TO_WEIGHT = {
    "quad_x": (3.8, 4.1),
    "quad_x_px4": (3.8, 4.1),
    "quad_plus": (3.8, 4.1),
    "hex": (4.2, 5.0),
    "quad_x_10in": (1.5, 8.0),
}


def test_preset_hover_margins_are_sensible():
    assert set(PRESET_THRUST_TO_WEIGHT) == set(list_vehicles())
    for name, (low, high) in PRESET_THRUST_TO_WEIGHT.items():
        spec = get_vehicle(name)
        assert low < spec.thrust_to_weight < high, f"{name}: T/W {spec.thrust_to_weight:.3f}"
    quad = get_vehicle("quad_x")
    assert 711.0 < quad.max_rotor_speed < 740.0  # 16.8 V > the 16.4 V that 711 rad/s needs
    hex_ = get_vehicle("hex")
    assert hex_.thrust_to_weight > quad.thrust_to_weight  # less weight per rotor


def _with_hover_torque_terms():
    """quad_x with the hover-inflow torque terms that its preset sets to zero."""
    spec = get_vehicle("quad_x")
    return spec.replace(coefficients=spec.coefficients.replace(CQmu0=4e-3, CQmu02=-6e-3))


@pytest.mark.parametrize("name", list_vehicles() + ["quad_x+CQmu0,CQmu02"])
@pytest.mark.parametrize("model", MODELS)
def test_hover_margin_matches_the_simulator(name, model):
    """The spec's own closed-form hover check equals the simulator's kernels: at
    max_rotor_speed the motors at voltage_max are in equilibrium (zero rotor
    acceleration, Eq. 17 with Eq. 15f), and the rotors' thrust is max_thrust."""
    spec = _with_hover_torque_terms() if name.startswith("quad_x+") else get_vehicle(name)
    n = spec.num_rotors
    om = np.full(n, spec.max_rotor_speed)
    torque = rotor_torque(spec, np.zeros(3), np.zeros(3), om, model)
    np.testing.assert_allclose(steady_voltage(spec, om, torque), spec.voltage_max, rtol=1e-12)
    dx = state_derivative(spec, make_state(n, rotor_speed=om), np.full(n, spec.voltage_max), model=model)
    assert np.max(np.abs(dx[13:])) < 1e-9 * spec.max_rotor_speed
    force, _ = rotor_wrench(spec, np.zeros(3), np.zeros(3), om, np.zeros(n), model)
    assert -force[2] == pytest.approx(spec.max_thrust, rel=1e-12)
    np.testing.assert_allclose(force[:2], 0.0, atol=1e-12)
    # Below voltage_max the rotors settle slower: max_rotor_speed is the maximum.
    dx_low = state_derivative(spec, make_state(n, rotor_speed=om), np.full(n, 0.9 * spec.voltage_max), model=model)
    assert np.all(dx_low[13:] < 0)


def test_hover_inflow_is_eq_9_and_the_one_the_parameter_rows_use():
    """nu0 of Eq. 9: momentum theory's hover thrust 2 rho A nu0^2 equals the weight,
    batched over arrays; `VehicleSpec.nu0` and the packed parameter row (and the
    randomized rows' recomputation) give the same number to the bit."""
    from multirotor_gym.physics.params import PARAMETERS, params_of
    from multirotor_gym.physics.params import hover_inflow as row_hover_inflow
    from multirotor_gym.vehicles.validation import hover_inflow

    rng = np.random.default_rng(5)
    weight, rho, area = rng.uniform(1.0, 100.0, 40), rng.uniform(0.9, 1.3, 40), rng.uniform(0.05, 2.0, 40)
    nu0 = hover_inflow(weight, rho, area)
    np.testing.assert_allclose(2.0 * rho * area * nu0**2, weight, rtol=1e-14)
    np.testing.assert_array_equal(row_hover_inflow(weight, rho, area), nu0)
    for name in list_vehicles():
        spec = get_vehicle(name)
        assert spec.nu0 == hover_inflow(spec.weight, spec.air_density, spec.disk_area)
        assert params_of(spec)[PARAMETERS.start("nu0")] == spec.nu0


def test_quad_x_numbers_from_the_notes():
    spec = get_vehicle("quad_x")
    assert spec.rotor_radius == pytest.approx(7 * 0.0254)
    assert spec.nu0 == pytest.approx(5.30, abs=0.01)  # Table 2: w_max = 8.7 ft/s = nu0 / 2
    c = spec.coefficients
    assert c.CT0 == 1.48e-2 and c.CTmux2 == 4.57e-2 and c.CTmuz == -7.05e-2 and c.CQmu0 == 0.0
    # Paper's spin pattern: front-right and rear-left clockwise (sigma = +1) seen from above.
    pos, sigma = spec.rotor_positions, spec.spin_directions
    fr = np.argmax(pos[:, 0] + pos[:, 1])
    rl = np.argmin(pos[:, 0] + pos[:, 1])
    assert sigma[fr] == 1 and sigma[rl] == 1
    px4 = get_vehicle("quad_x_px4")
    assert px4.spin_directions[np.argmax(px4.rotor_positions[:, 0] + px4.rotor_positions[:, 1])] == -1
    # Errata note: static thrust T = 5.69e-5 W^2 - 3.77e-3 W per rotor.
    rho_pi = spec.air_density * math.pi
    assert rho_pi * spec.rotor_radius**4 * c.CT0 == pytest.approx(5.69e-5, rel=2e-3)
    assert rho_pi * spec.rotor_radius**3 * spec.nu0 * c.CTmu0 == pytest.approx(3.77e-3, rel=2e-3)


@pytest.mark.parametrize("name", list_vehicles())
def test_preset_disks_do_not_overlap(name):
    """Every pair of hubs (not only neighbours in numbering order) clears 2 R."""
    spec = get_vehicle(name)
    pos = spec.rotor_positions[:, :2]
    d = np.linalg.norm(pos[:, None] - pos[None, :], axis=-1)[np.triu_indices(spec.num_rotors, 1)]
    assert d.min() > 2 * spec.rotor_radius


def test_toml_round_trip(tmp_path):
    for name in ("quad_x", "hex", "quad_x_10in"):
        spec = get_vehicle(name)
        path = spec.to_toml(tmp_path / f"{name}.toml")
        again = VehicleSpec.from_toml(path)
        assert again == spec
        assert get_vehicle(str(path)) == spec
        np.testing.assert_array_equal(again.inertia, spec.inertia)


def test_toml_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("mass = [")
    with pytest.raises(ValueError, match=r"bad\.toml is not valid TOML"):
        VehicleSpec.from_toml(bad)
    with pytest.raises(FileNotFoundError, match="vehicle file not found"):
        VehicleSpec.from_toml(tmp_path / "missing.toml")
    data = get_vehicle().to_dict()
    data["rotor"]["radius_in"] = 7
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['radius_in'\] at \[rotor\]"):
        VehicleSpec.from_dict(data)
    data = get_vehicle().to_dict()
    del data["motor"]["R_m"]
    with pytest.raises(ValueError, match=r"missing required key 'R_m' at \[motor\]"):
        VehicleSpec.from_dict(data)
    data = get_vehicle().to_dict()
    data["rotor"]["coefficients"]["CT9"] = 1.0
    with pytest.raises(ValueError, match="unknown rotor coefficient"):
        VehicleSpec.from_dict(data)
    with pytest.raises(TypeError, match="vehicle data must be a table"):
        VehicleSpec.from_dict([("mass", 2.0)])


def test_toml_file_errors_name_the_file(tmp_path):
    """Encoding, missing coefficients and bad values in a file: one line, with the path."""
    spec = get_vehicle("quad_x")
    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes(
        spec.to_toml(tmp_path / "ok.toml").read_bytes().replace(b'description = "', b'description = "\xe9')
    )
    with pytest.raises(ValueError, match=r"latin1\.toml is not UTF-8 text \(byte 0xe9 at offset \d+\)"):
        VehicleSpec.from_toml(latin1)
    utf16 = tmp_path / "utf16.toml"
    utf16.write_bytes((tmp_path / "ok.toml").read_text(encoding="utf-8").encode("utf-16"))
    with pytest.raises(ValueError, match=r"utf16\.toml is not UTF-8 text"):
        VehicleSpec.from_toml(utf16)
    # A UTF-8 byte-order mark (Windows editors) is accepted.
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + (tmp_path / "ok.toml").read_bytes())
    assert VehicleSpec.from_toml(bom) == spec

    def write(name, edit):
        data = spec.to_dict()
        edit(data)
        import tomli_w

        path = tmp_path / name
        path.write_text(tomli_w.dumps(data), encoding="utf-8")
        return path

    path = write("no_cq0.toml", lambda d: d["rotor"]["coefficients"].pop("CQ0"))
    with pytest.raises(
        ValueError, match=r"no_cq0\.toml: \[rotor\.coefficients\]: missing rotor coefficient\(s\) \['CQ0'\]"
    ):
        VehicleSpec.from_toml(path)
    path = write("string_mass.toml", lambda d: d.update(mass="2.79"))
    with pytest.raises(
        TypeError, match=r"string_mass\.toml: mass must be a real number > 0 \[kg\], got '2\.79' \(str\)"
    ):
        get_vehicle(str(path))
    path = write(
        "tri.toml",
        lambda d: (
            d["rotor"].update(positions=d["rotor"]["positions"][:3]),
            d["rotor"].update(spin_directions=[1, -1, 1]),
        ),
    )
    with pytest.raises(
        ValueError, match=r"tri\.toml: rotor_positions must hold an even number of rotors N >= 4.*N = 3"
    ):
        get_vehicle(path)  # a pathlib.Path is accepted as well as a str


QUAD = get_vehicle("quad_x")
_POS = QUAD.rotor_positions
# A full inertia tensor whose diagonal obeys the triangle inequality but whose
# principal moments (0.04, 0.08, 0.03) do not: 0.04 + 0.03 < 0.08.
_FULL_TENSOR_BAD = [[0.06, 0.02, 0.0], [0.02, 0.06, 0.0], [0.0, 0.0, 0.03]]

BAD_FIELDS = [
    # types: a string or a bool is not a number
    (dict(mass="heavy"), TypeError, r"mass must be a real number > 0 \[kg\], got 'heavy' \(str\)"),
    (dict(mass="2.79"), TypeError, r"mass must be a real number > 0 \[kg\], got '2.79' \(str\)"),
    (dict(mass=True), TypeError, r"mass must be a real number > 0 \[kg\], got True \(bool\)"),
    (dict(mass=None), TypeError, "mass must be a real number"),
    (dict(k_v=np.True_), TypeError, "k_v must be a real number > 0"),
    (dict(voltage_max="16.8"), TypeError, r"voltage_max must be a real number > 0 \[V\]"),
    (
        dict(inertia=[[0.06, 0, "0"], [0, 0.06, 0], [0, 0, 0.11]]),
        TypeError,
        r"inertia must be an array \(3, 3\) of real numbers \[kg m\^2\], got element '0' \(str\)",
    ),
    (dict(drag_area=[True, 0.0, 0.0]), TypeError, "drag_area must be an array .* got element True"),
    (dict(spin_directions=[True, -1, 1, -1]), TypeError, "spin_directions must be an array"),
    (dict(rotor_positions=np.array([["0.3", "0", "0"]] * 4)), TypeError, "rotor_positions must be an array"),
    (dict(blade_count=True), TypeError, "blade_count must be an integer >= 1"),
    (dict(blade_count="2"), TypeError, "blade_count must be an integer >= 1"),
    (dict(blade_count=2.5), ValueError, "blade_count must be an integer >= 1, got 2.5"),
    (dict(blade_count=0), ValueError, "blade_count must be an integer >= 1"),
    (dict(name=3), TypeError, "name must be a string"),
    (dict(coefficients={"CT0": 0.01}), TypeError, "coefficients must be a RotorCoefficients"),
    # ranges
    (dict(mass=0.0), ValueError, r"mass must be > 0 \[kg\]"),
    (dict(mass=float("nan")), ValueError, "mass must be finite"),
    (dict(rotor_radius=-0.1), ValueError, r"rotor_radius must be > 0 \[m\]"),
    (dict(voltage_min=12.0, voltage_max=10.0), ValueError, "voltage limits inverted"),
    (dict(voltage_min=-1.0), ValueError, "voltage_min must be >= 0"),
    (dict(k_v=0.0), ValueError, r"k_v must be > 0 \[V s/rad\]"),
    (dict(k_t=-0.0177), ValueError, r"k_t must be > 0 \[N m/A\]"),
    (dict(R_m=-0.1), ValueError, r"R_m must be > 0 \[ohm\]"),
    (dict(spin_inertia=0.0), ValueError, "spin_inertia must be > 0"),
    (dict(air_density=0.0), ValueError, "air_density must be > 0"),
    (dict(gravity=-9.81), ValueError, "gravity must be > 0"),
    (dict(drag_area=[0.1, -0.1, 0.1]), ValueError, "drag_area must be >= 0"),
    (dict(rate_damping=[0.0, 0.0, -1e-3]), ValueError, "rate_damping must be >= 0"),
    # inertia
    (dict(inertia=np.diag([0.06, -0.06, 0.11])), ValueError, "inertia diagonal must be > 0"),
    (dict(inertia=[[0.06, 0.01, 0], [0.0, 0.06, 0], [0, 0, 0.11]]), ValueError, "inertia must be symmetric"),
    (dict(inertia=[[0.06, 0.1, 0], [0.1, 0.06, 0], [0, 0, 0.11]]), ValueError, "positive definite"),
    (dict(inertia=np.eye(2)), ValueError, r"inertia must have shape \(3, 3\)"),
    (
        dict(inertia=np.diag([0.06, 0.06, 0.13])),
        ValueError,
        r"inertia violates the triangle inequality \(diagonal\): Ixx \+ Iyy = 0\.12 < Izz = 0\.13 kg m\^2",
    ),
    (dict(inertia=np.diag([0.2, 0.06, 0.11])), ValueError, r"Iyy \+ Izz = 0\.17 < Ixx = 0\.2"),
    (
        dict(inertia=_FULL_TENSOR_BAD),
        ValueError,
        r"triangle inequality \(principal moments\): I1 \+ I2 = 0\.07 < I3 = 0\.08",
    ),
    # rotor count, layout, spins
    (dict(spin_directions=[1, -1, 1, 0]), ValueError, "spin_directions must each be -1 or \\+1"),
    (dict(spin_directions=[1, -1, 1]), ValueError, "spin_directions has 3 entries but rotor_positions has 4"),
    (dict(rotor_positions=np.zeros((4, 2))), ValueError, r"rotor_positions must have shape \(N, 3\)"),
    (dict(rotor_positions=np.zeros((0, 3)), spin_directions=[]), ValueError, "at least one rotor"),
    (
        dict(rotor_positions=_POS[:3], spin_directions=[1, -1, 1]),
        ValueError,
        r"rotor_positions must hold an even number of rotors N >= 4 .* got N = 3",
    ),
    (dict(rotor_positions=[[0.0, 0.0, -0.05]], spin_directions=[1]), ValueError, "got N = 1"),
    (
        dict(rotor_positions=np.concatenate([_POS, _POS[:1] * [1, -1, 1]]), spin_directions=[1, -1, 1, -1, 1]),
        ValueError,
        "got N = 5",
    ),
    (
        dict(spin_directions=[1, 1, 1, 1]),
        ValueError,
        r"spin_directions must be balanced, N/2 = 2 rotors \+1 .* got 4 x \+1 and 0 x -1",
    ),
    (dict(spin_directions=[1, 1, 1, -1]), ValueError, r"got 3 x \+1 and 1 x -1"),
    (
        dict(rotor_positions=[_POS[0], _POS[0], _POS[2], _POS[3]]),
        ValueError,
        r"rotor_positions must be distinct: rotors 0 and 1 share the hub position",
    ),
    (
        dict(rotor_positions=[[0, 0, -0.05], [0, 0, -0.10], [0, 0, -0.15], [0, 0, -0.2]]),
        ValueError,
        r"every hub lies on the b3 axis through the CG \(arm length 0 m\)",
    ),
    (
        dict(rotor_positions=[[0.4, 0.0, -0.05], [0.4, 0.4, -0.05], [0.0, 0.4, -0.05], [0.4, -0.4, -0.05]]),
        ValueError,
        r"rotor_positions must surround the CG .* leave a 225\.0 deg sector",
    ),
    (
        dict(rotor_positions=[[0.4, 0, -0.05], [-0.4, 0, -0.05], [0.8, 0, -0.05], [-0.8, 0, -0.05]]),
        ValueError,
        r"must surround the CG .* 180\.0 deg sector",
    ),  # all on one line: no roll authority
    # hover feasibility
    (
        dict(voltage_max=3.0),
        ValueError,
        r"cannot hover: thrust at V_max 3\.3\d* N < weight 27\.36 N \(T/W 0\.12\d*, must be > 1\): voltage_max = 3 V",
    ),
    (dict(mass=1000.0), ValueError, r"cannot hover: thrust at V_max -?\d.* N < weight 9807 N \(T/W -?0\.0"),
    (dict(k_v=0.177, k_t=0.177), ValueError, "cannot hover"),  # 54 rpm/V: a k_v off by ten
    (dict(R_m=15.0), ValueError, "cannot hover"),
]


@pytest.mark.parametrize("change, error, message", BAD_FIELDS)
def test_validation_messages(change, error, message):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # overlapping disks in some layouts above
        with pytest.raises(error, match=message) as info:
            QUAD.replace(**change)
    assert "\n" not in str(info.value), "one line per error"


def test_hover_check_threshold():
    """The check is T/W > 1 exactly: bracket the voltage where it crosses."""
    lo, hi = 1.0, 16.8
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        try:
            QUAD.replace(voltage_max=mid)
            hi = mid
        except ValueError:
            lo = mid
    assert QUAD.replace(voltage_max=hi).thrust_to_weight == pytest.approx(1.0, abs=1e-9)
    assert 7.5 < hi < 8.5  # the hover voltage of the notes' check line


def test_rotor_rig_is_not_a_vehicle():
    """RotorRig: per-field checks only; the physics accepts it, get_vehicle (and so
    every env) refuses it."""
    rig = RotorRig.from_spec(QUAD)
    one = rig.replace(rotor_positions=[[0.0, 0.0, 0.0]], spin_directions=[-1])
    assert type(one) is RotorRig and one.num_rotors == 1
    all_cw = rig.replace(spin_directions=np.ones(4), voltage_max=3.0)
    force, _ = rotor_wrench(all_cw, np.zeros(3), np.zeros(3), np.full(4, 400.0), np.zeros(4))
    assert force[2] < 0
    assert rig != QUAD and rig.to_dict() == QUAD.to_dict()
    with pytest.raises(TypeError, match="mass must be a real number"):
        rig.replace(mass="2.79")
    with pytest.raises(ValueError, match="triangle inequality"):
        rig.replace(inertia=np.diag([0.06, 0.06, 0.2]))
    with pytest.raises(TypeError, match="vehicle must be a flyable VehicleSpec, got a RotorRig"):
        get_vehicle(one)


def test_overlapping_disks_warn():
    spec = get_vehicle("quad_x")
    with pytest.warns(UserWarning, match="rotor disks .* overlap"):
        spec.replace(rotor_radius=0.3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        spec.replace(rotor_radius=0.2)  # 0.34 m arm at 90 deg: hubs 0.48 m apart > 0.4


def test_coefficient_validation():
    full = get_vehicle().coefficients.to_dict()
    with pytest.raises(ValueError, match="CT0 must be > 0"):
        RotorCoefficients(**{**full, "CT0": 0.0})
    with pytest.raises(ValueError, match=r"CQ0 must be >= 0 \(profile torque brakes the rotor\)"):
        RotorCoefficients(**{**full, "CQ0": -1e-4})
    with pytest.raises(ValueError, match="rotor coefficient CQ0 must be finite"):
        RotorCoefficients(**{**full, "CQ0": float("inf")})
    with pytest.raises(TypeError, match=r"rotor coefficient CTmuz must be a real number, got '-0.07' \(str\)"):
        RotorCoefficients(**{**full, "CTmuz": "-0.07"})
    with pytest.raises(TypeError, match="rotor coefficient CHmux must be a real number, got True"):
        RotorCoefficients(**{**full, "CHmux": True})
    with pytest.raises(ValueError, match="coefficient array must have shape"):
        RotorCoefficients.from_array(np.ones(5))
    with pytest.raises(ValueError, match="C_sigma must be finite and > 0"):
        RotorCoefficients.from_blade_geometry(
            C_sigma=0, theta_0=0.2, theta_tw=0, C_nux=0.1, C_nuz=0.1, cbar_d=0.01, a=5.7
        )
    with pytest.raises(ValueError, match="cbar_d must be finite and >= 0"):
        RotorCoefficients.from_blade_geometry(
            C_sigma=0.07, theta_0=0.2, theta_tw=0, C_nux=0.1, C_nuz=0.1, cbar_d=-0.01, a=5.7
        )
    c = get_vehicle().coefficients
    assert RotorCoefficients.from_array(c.to_array()) == c
    # The packed order is the declared one, so from_array/to_array and keyword
    # construction agree name by name.
    assert [f.name for f in dataclasses.fields(RotorCoefficients)] == list(COEFFICIENT_NAMES)


def test_missing_coefficients_are_errors_not_zero():
    full = get_vehicle().coefficients.to_dict()
    partial = {k: v for k, v in full.items() if k not in ("CQ0", "CTmuz")}
    message = r"missing rotor coefficient\(s\) \['CTmuz', 'CQ0'\]: all 23 of Eq\. 13 are required"
    with pytest.raises(ValueError, match=message):
        RotorCoefficients(**partial)
    with pytest.raises(ValueError, match=message):
        RotorCoefficients.from_dict(partial)
    with pytest.raises(ValueError, match=r"missing rotor coefficient\(s\) \[.*\]"):
        RotorCoefficients(CT0=0.0148)


def test_every_coefficient_reaches_the_simulator():
    """No coefficient is silently unused: on one isolated rotor (a RotorRig, where no
    spin pattern cancels anything), changing any one of the 23 changes the rotor's
    wrench or torque at a generic forward-flight, climbing, rolling state."""
    base = get_vehicle().coefficients
    rig = RotorRig.from_spec(QUAD).replace(
        rotor_positions=[[0.2, 0.1, -0.05]], spin_directions=[1], drag_area=np.zeros(3)
    )
    state = (np.array([6.0, -3.0, 1.5]), np.array([0.4, -0.3, 0.2]), np.array([420.0]), np.array([0.0]))

    def loads(spec):
        f, m = rotor_wrench(spec, *state)
        return np.concatenate([f, m, rotor_torque(spec, *state[:3])])

    reference = loads(rig)
    for name in COEFFICIENT_NAMES:
        changed = rig.replace(coefficients=base.replace(**{name: getattr(base, name) + 1e-3}))
        assert np.max(np.abs(loads(changed) - reference)) > 1e-9, f"{name} has no effect on the simulator"


def test_vehicles_do_not_import_physics_or_envs():
    """physics imports vehicles; the reverse would be an import cycle."""
    folder = Path(multirotor_gym.vehicles.__file__).parent
    for path in sorted(folder.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            for mod in names:
                if mod.startswith("multirotor_gym"):
                    assert mod.startswith("multirotor_gym.vehicles"), f"{path.name} imports {mod}"


def test_eq13_against_eq8_and_eq12():
    """The lumped coefficients reproduce Eq. 8 with lambda from Eq. 12 (Eq. 13)."""
    base = dict(C_sigma=0.07, theta_0=0.3, theta_tw=-0.1, C_nux=0.15, C_nuz=0.14, cbar_d=0.012, a=5.8)
    c = RotorCoefficients.from_blade_geometry(**base)
    rng = np.random.default_rng(0)
    mu0, mux, muz = rng.uniform(0.0, 0.15, 50), rng.uniform(0, 0.4, 50), rng.uniform(-0.1, 0.1, 50)
    Cs, t0, tw, cd, a = base["C_sigma"], base["theta_0"], base["theta_tw"], base["cbar_d"], base["a"]
    lam = mu0 - base["C_nux"] * mux - (base["C_nuz"] - 1) * muz  # Eq. 12
    CH8 = -Cs * (cd * mux / (2 * a) + (t0 / 2 + tw / 4) * lam * mux)
    CT8 = Cs * (t0 / 3 * (1 + 1.5 * mux**2) + tw / 4 * (1 + mux**2) - lam / 2)
    CR8 = -Cs * (t0 / 3 + tw / 4 - lam / 4) * mux
    CQ8 = -Cs * (cd / (4 * a) * (1 + mux**2) + (t0 / 3 + tw / 4 - lam / 2) * lam)
    CH13 = -c.CHmux * mux - c.CHmu0mux * mux * mu0 + c.CHmux2 * mux**2 + c.CHmuxmuz * mux * muz
    CT13 = c.CT0 - c.CTmu0 * mu0 + c.CTmux * mux + c.CTmux2 * mux**2 + c.CTmuz * muz
    CR13 = -c.CRmux * mux + c.CRmu0mux * mux * mu0 - c.CRmux2 * mux**2 - c.CRmuxmuz * mux * muz
    CQ13 = (
        -c.CQ0
        - c.CQmu0 * mu0
        + c.CQmux * mux
        + c.CQmuz * muz
        + c.CQmu02 * mu0**2
        - c.CQmux2 * mux**2
        + c.CQmuz2 * muz**2
        - c.CQmu0mux * mu0 * mux
        - c.CQmu0muz * mu0 * muz
        + c.CQmuxmuz * mux * muz
    )
    for a13, a8 in ((CH13, CH8), (CT13, CT8), (CR13, CR8), (CQ13, CQ8)):
        np.testing.assert_allclose(a13, a8, rtol=1e-12, atol=1e-15)


def test_regular_layout_checks():
    pos, sigma = regular_layout(6, 0.4, 0.05, 30.0)
    assert pos.shape == (6, 3) and np.allclose(np.hypot(pos[:, 0], pos[:, 1]), 0.4)
    assert np.all(sigma[:-1] == -sigma[1:])
    with pytest.raises(ValueError, match="even number >= 4"):
        regular_layout(5, 0.4, 0.05, 0.0)
    with pytest.raises(TypeError, match="num_rotors must be an even integer >= 4"):
        regular_layout(4.0, 0.4, 0.05, 0.0)
    with pytest.raises(ValueError, match=r"arm_length must be > 0 \[m\]"):
        regular_layout(4, -0.4, 0.05, 0.0)
    with pytest.raises(TypeError, match="height must be a real number"):
        regular_layout(4, 0.4, "0.05", 0.0)
    with pytest.raises(ValueError, match="first_spin must be -1 or \\+1"):
        regular_layout(4, 0.4, 0.05, 0.0, first_spin=True)
    # Every layout it makes passes VehicleSpec's layout checks.
    for n in (4, 6, 8, 12):
        pos, sigma = regular_layout(n, 0.8, 0.05, 10.0, -1)
        assert QUAD.replace(rotor_positions=pos, spin_directions=sigma, mass=0.5 * n).num_rotors == n
