"""VehicleSpec validation, presets, TOML round trip, Eq. 9 and Eq. 13."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from multirotor_gym import COEFFICIENT_NAMES, RotorCoefficients, VehicleSpec, get_vehicle, list_vehicles
from multirotor_gym.vehicles import regular_layout


def test_presets_listed_and_loadable():
    names = list_vehicles()
    for required in ("quad_x", "quad_plus", "hex", "quad_x_10in"):
        assert required in names
    for name in names:
        spec = get_vehicle(name)
        assert isinstance(spec, VehicleSpec)
        assert spec.num_rotors % 2 == 0 and spec.spin_directions.sum() == 0
    assert get_vehicle().name == "quad_x"
    assert get_vehicle("hex").num_rotors == 6


def test_unknown_preset_lists_valid_names():
    with pytest.raises(ValueError, match=r"unknown vehicle 'octo'.*quad_x.*hex"):
        get_vehicle("octo")


def test_quad_x_numbers_from_the_notes():
    spec = get_vehicle("quad_x")
    assert spec.rotor_radius == pytest.approx(7 * 0.0254)
    assert spec.nu0 == pytest.approx(5.30, abs=0.01)  # Table 2: w_max = 8.7 ft/s = nu0 / 2
    assert spec.nu0 == pytest.approx(math.sqrt(spec.mass * spec.gravity / (2 * spec.air_density * 4 * math.pi * spec.rotor_radius**2)))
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


def test_hex_arms_clear_the_disks():
    spec = get_vehicle("hex")
    d = np.linalg.norm(np.diff(spec.rotor_positions[:, :2], axis=0), axis=1)
    assert np.all(d > 2 * spec.rotor_radius)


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
    with pytest.raises(ValueError, match="not valid TOML"):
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


BAD_FIELDS = [
    (dict(mass=0.0), ValueError, "mass must be > 0"),
    (dict(mass=float("nan")), ValueError, "mass must be finite"),
    (dict(mass="heavy"), TypeError, "mass must be a real number"),
    (dict(inertia=np.diag([0.06, -0.06, 0.11])), ValueError, "inertia diagonal must be > 0"),
    (dict(inertia=[[0.06, 0.01, 0], [0.0, 0.06, 0], [0, 0, 0.11]]), ValueError, "inertia must be symmetric"),
    (dict(inertia=[[0.06, 0.1, 0], [0.1, 0.06, 0], [0, 0, 0.11]]), ValueError, "positive definite"),
    (dict(inertia=np.eye(2)), ValueError, r"inertia must have shape \(3, 3\)"),
    (dict(rotor_radius=-0.1), ValueError, "rotor_radius must be > 0"),
    (dict(spin_directions=[1, -1, 1, 0]), ValueError, "spin_directions must each be -1 or \\+1"),
    (dict(spin_directions=[1, -1, 1]), ValueError, "spin_directions has 3 entries but rotor_positions has 4"),
    (dict(rotor_positions=np.zeros((4, 2))), ValueError, r"rotor_positions must have shape \(N, 3\)"),
    (dict(voltage_min=12.0, voltage_max=10.0), ValueError, "voltage limits inverted"),
    (dict(voltage_min=-1.0), ValueError, "voltage_min must be >= 0"),
    (dict(k_v=0.0), ValueError, "k_v must be > 0"),
    (dict(R_m=-0.1), ValueError, "R_m must be > 0"),
    (dict(spin_inertia=0.0), ValueError, "spin_inertia must be > 0"),
    (dict(air_density=0.0), ValueError, "air_density must be > 0"),
    (dict(drag_area=[0.1, -0.1, 0.1]), ValueError, "drag_area must be >= 0"),
    (dict(blade_count=0), ValueError, "blade_count must be an integer >= 1"),
    (dict(coefficients={"CT0": 0.01}), TypeError, "coefficients must be a RotorCoefficients"),
]


@pytest.mark.parametrize("change, error, message", BAD_FIELDS)
def test_validation_messages(change, error, message):
    with pytest.raises(error, match=message):
        get_vehicle("quad_x").replace(**change)


def test_overlapping_disks_warn():
    spec = get_vehicle("quad_x")
    with pytest.warns(UserWarning, match="rotor disks .* overlap"):
        spec.replace(rotor_radius=0.3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        spec.replace(rotor_radius=0.2)  # 0.34 m arm at 90 deg: hubs 0.48 m apart > 0.4


def test_coefficient_validation():
    with pytest.raises(ValueError, match="CT0 must be > 0"):
        RotorCoefficients(CT0=0.0)
    with pytest.raises(ValueError, match="rotor coefficient CQ0 must be finite"):
        RotorCoefficients(CT0=0.01, CQ0=float("inf"))
    with pytest.raises(ValueError, match="coefficient array must have shape"):
        RotorCoefficients.from_array(np.ones(5))
    with pytest.raises(ValueError, match="C_sigma must be finite and > 0"):
        RotorCoefficients.from_blade_geometry(C_sigma=0, theta_0=0.2, theta_tw=0, C_nux=0.1, C_nuz=0.1,
                                              cbar_d=0.01, a=5.7)
    c = get_vehicle().coefficients
    assert RotorCoefficients.from_array(c.to_array()) == c
    assert list(c.to_dict()) == list(COEFFICIENT_NAMES)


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
    CQ13 = (-c.CQ0 - c.CQmu0 * mu0 + c.CQmux * mux + c.CQmuz * muz + c.CQmu02 * mu0**2 - c.CQmux2 * mux**2
            + c.CQmuz2 * muz**2 - c.CQmu0mux * mu0 * mux - c.CQmu0muz * mu0 * muz + c.CQmuxmuz * mux * muz)
    for a13, a8 in ((CH13, CH8), (CT13, CT8), (CR13, CR8), (CQ13, CQ8)):
        np.testing.assert_allclose(a13, a8, rtol=1e-12, atol=1e-15)


def test_regular_layout_checks():
    pos, sigma = regular_layout(6, 0.4, 0.05, 30.0)
    assert pos.shape == (6, 3) and np.allclose(np.hypot(pos[:, 0], pos[:, 1]), 0.4)
    assert np.all(sigma[:-1] == -sigma[1:])
    with pytest.raises(ValueError, match="even number >= 4"):
        regular_layout(5, 0.4, 0.05, 0.0)
