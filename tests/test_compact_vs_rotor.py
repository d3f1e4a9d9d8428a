"""The compact virtual-actuator form (Eqs. 28-31, 37 with the errata) equals the
rotor-by-rotor sum (Eqs. 15, 19-27) for every configuration class.

Two independent implementations: `compact_wrench` (numpy, closed forms in the
virtual actuators) and `rotor_wrench` (compiled, one rotor at a time). Random
independent coefficients make a swapped or mis-signed coefficient visible;
random states span the paper's Table 2 test ranges.
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from multirotor_gym import COEFFICIENT_NAMES, RotorCoefficients, get_vehicle
from multirotor_gym.physics import compact_regressors, compact_wrench, rotor_wrench
from multirotor_gym.physics.compact import check_assumption4
from multirotor_gym.physics.models import MODELS
from multirotor_gym.vehicles import regular_layout

FT = 0.3048


def vehicles():
    quad_x = get_vehicle("quad_x")
    octo_pos, octo_sigma = regular_layout(8, 0.5, 0.06, 22.5, -1)
    hex_plus_pos, hex_plus_sigma = regular_layout(6, 0.42, 0.04, 0.0, -1)
    return {
        "quad_plus": get_vehicle("quad_plus"),
        "quad_x_paper": quad_x,
        "quad_x_px4": get_vehicle("quad_x_px4"),
        "hex_x": get_vehicle("hex"),
        "hex_plus": get_vehicle("hex").replace(rotor_positions=hex_plus_pos, spin_directions=hex_plus_sigma),
        "octo": quad_x.replace(rotor_positions=octo_pos, spin_directions=octo_sigma, mass=5.0),
    }


def random_case(spec, rng, batch=400):
    """States over Table 2: u, v in +-60 ft/s, w in [-60, 8.7] ft/s, rates +-360 deg/s,
    rotor speeds 193..711 rad/s (drawn independently per rotor)."""
    n = spec.num_rotors
    v_air = np.stack(
        [rng.uniform(-60, 60, batch) * FT, rng.uniform(-60, 60, batch) * FT, rng.uniform(-60, 8.7, batch) * FT],
        axis=-1,
    )
    omega = np.deg2rad(rng.uniform(-360, 360, (batch, 3)))
    rotor_speed = rng.uniform(193, 711, (batch, n))
    rotor_accel = rng.uniform(-5000, 5000, (batch, n))
    return v_air, omega, rotor_speed, rotor_accel


# Coefficients that set the hover margin (thrust and torque at rest, zero airspeed)
# are drawn around physical values, so that every random vehicle still passes
# VehicleSpec's hover check (worst corner: T/W 1.59 on quad_x, tested below);
# all others span +-0.1 with either sign. Every coefficient is still drawn
# independently, so a swapped or mis-signed one shows.
HOVER_RANGES = {
    "CT0": (0.01, 0.05),
    "CTmu0": (-0.05, 0.05),
    "CQ0": (5e-4, 2.5e-3),
    "CQmu0": (-5e-3, 5e-3),
    "CQmu02": (-5e-3, 5e-3),
}


def random_coefficients(rng):
    values = dict(zip(COEFFICIENT_NAMES, rng.uniform(-0.1, 0.1, len(COEFFICIENT_NAMES))))
    for name, (low, high) in HOVER_RANGES.items():
        values[name] = rng.uniform(low, high)
    return RotorCoefficients(**values)


def case_seed(*key) -> int:
    """A seed that is the same in every process (unlike hash(), salted by PYTHONHASHSEED)."""
    return zlib.crc32("/".join(map(str, key)).encode())


def test_case_seeds_are_stable_and_distinct():
    # Pinned values: the same in every process and on every run, so a failure
    # message's seed replays the failing case.
    assert case_seed("quad_plus", "model1") == 1614301335
    assert case_seed("octo", "model3") == 750966240
    seeds = {case_seed(name, model) for name in vehicles() for model in MODELS}
    assert len(seeds) == len(vehicles()) * len(MODELS)


def test_random_coefficients_always_make_valid_vehicles():
    """The worst corner of HOVER_RANGES (least thrust, most torque) still hovers on
    every vehicle here, so no seed can draw a vehicle that VehicleSpec refuses."""
    worst_corner = dict(CT0=0.01, CTmu0=0.05, CQ0=2.5e-3, CQmu0=5e-3, CQmu02=-5e-3)
    assert set(worst_corner) == set(HOVER_RANGES)
    for name, spec in vehicles().items():
        weak = spec.replace(coefficients=spec.coefficients.replace(**worst_corner))
        assert weak.thrust_to_weight > 1.5, name


def worst(err):
    k = int(np.argmax(err))
    return f"max relative error {err[k]:.3g} at row {k}"


def relative_error(a, b):
    return np.linalg.norm(a - b, axis=-1) / np.linalg.norm(b, axis=-1)


@pytest.mark.parametrize("name", list(vehicles()))
@pytest.mark.parametrize("model", MODELS)
def test_compact_equals_rotor_sum(name, model):
    seed = case_seed(name, model)
    rng = np.random.default_rng(seed)
    base = vehicles()[name]
    for draw in range(3):
        spec = base.replace(
            coefficients=random_coefficients(rng),
            drag_area=rng.uniform(0, 0.05, 3),
            rate_damping=rng.uniform(0, 0.02, 3),
            spin_inertia=rng.uniform(1e-5, 5e-4),
        )
        case = random_case(spec, rng)
        f_rotor, m_rotor = rotor_wrench(spec, *case, model=model)
        f_compact, m_compact = compact_wrench(spec, *case, model=model)
        replay = f"{name}, {model}: seed {seed} (np.random.default_rng({seed})), draw {draw}"
        err_f, err_m = relative_error(f_compact, f_rotor), relative_error(m_compact, m_rotor)
        assert err_f.max() < 1e-10, f"force, {replay}: {worst(err_f)}"
        assert err_m.max() < 1e-10, f"moment, {replay}: {worst(err_m)}"


def test_models_differ_where_documented():
    """Model 2 drops the inflow-slope terms and Model 3 also the airframe; so in
    forward flight each model gives a different wrench."""
    spec = get_vehicle("quad_x")
    rng = np.random.default_rng(1)
    case = random_case(spec, rng, batch=50)
    wrenches = [np.concatenate(rotor_wrench(spec, *case, model=m), axis=-1) for m in MODELS]
    assert np.all(np.abs(wrenches[0] - wrenches[1]).max(axis=-1) > 1e-6)
    assert np.all(np.abs(wrenches[1] - wrenches[2]).max(axis=-1) > 1e-6)
    # Model 3 minus Model 2 is exactly the airframe drag of Model 2.
    v_air = case[0]
    drag = -0.5 * spec.air_density * np.linalg.norm(v_air, axis=-1, keepdims=True) * spec.drag_area * v_air
    np.testing.assert_allclose(wrenches[1][:, :3] - wrenches[2][:, :3], drag, rtol=1e-10, atol=1e-12)


def test_regressors_reproduce_rotor_sum():
    """H @ theta (Eq. 44) is the rotor-derived wrench for any coefficient set theta:
    rotor sum minus the gyroscopic terms J_z [q delta_r, -p delta_r, 0] of Eq. 31d-e."""
    spec = get_vehicle("hex").replace(drag_area=np.zeros(3))
    seed = 3
    rng = np.random.default_rng(seed)
    v_air, omega, rotor_speed, _ = random_case(spec, rng, batch=20)
    H = compact_regressors(spec, v_air, omega, rotor_speed)
    assert H.shape == (20, 6, 23)
    delta_r = -(rotor_speed * spec.spin_directions).sum(-1)
    gyro = spec.spin_inertia * np.stack([omega[:, 1] * delta_r, -omega[:, 0] * delta_r, 0 * delta_r], -1)
    for draw in range(3):
        coeffs = random_coefficients(rng)
        force, moment = rotor_wrench(
            spec.replace(coefficients=coeffs), v_air, omega, rotor_speed, np.zeros_like(rotor_speed)
        )
        expected = np.concatenate([force, moment - gyro], axis=-1)
        err = relative_error(H @ coeffs.to_array(), expected)
        assert err.max() < 1e-10, f"seed {seed}, draw {draw}: {worst(err)}"


def test_batch_axes_broadcast():
    spec = get_vehicle("quad_x")
    rng = np.random.default_rng(5)
    v_air, omega, rotor_speed, rotor_accel = random_case(spec, rng, batch=12)
    shaped = [a.reshape(3, 4, -1) for a in (v_air, omega, rotor_speed, rotor_accel)]
    f, m = rotor_wrench(spec, *shaped)
    assert f.shape == (3, 4, 3) and m.shape == (3, 4, 3)
    f_flat, _ = rotor_wrench(spec, v_air, omega, rotor_speed, rotor_accel)
    np.testing.assert_array_equal(f.reshape(12, 3), f_flat)
    f1, _ = rotor_wrench(spec, v_air[0], omega[0], rotor_speed[0], rotor_accel[0])
    assert f1.shape == (3,)
    np.testing.assert_array_equal(f1, f_flat[0])
    # One velocity against many rotor-speed rows broadcasts.
    fb, _ = rotor_wrench(spec, v_air[0], omega[0], rotor_speed, rotor_accel)
    assert fb.shape == (12, 3)


def test_compact_rejects_layouts_outside_assumption4():
    spec = get_vehicle("quad_x")
    pos = spec.rotor_positions.copy()
    pos[0, 0] *= 1.2
    with pytest.raises(ValueError, match="equal arm"):
        check_assumption4(spec.replace(rotor_positions=pos))
    with pytest.raises(ValueError, match="alternating"):
        check_assumption4(spec.replace(spin_directions=[1, 1, -1, -1]))
    pos = spec.rotor_positions.copy()
    pos[1, 2] = -0.08
    with pytest.raises(ValueError, match="one height"):
        check_assumption4(spec.replace(rotor_positions=pos))
