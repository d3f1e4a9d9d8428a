"""Linearisation of the full model (multirotor_gym.control.linearize) and the LQR baseline
(multirotor_gym.agents.controllers.lqr): against the physics it linearises, and in closed loop on every preset."""

import numpy as np
import pytest
import scipy.linalg

import multirotor_gym
from multirotor_gym import get_vehicle, trim
from multirotor_gym.agents.controllers.lqr import LQRController
from multirotor_gym.control.linearize import (
    attitude_error,
    discretize,
    exp_quaternion,
    from_error,
    linearize,
    rotation_vector,
    to_error,
)
from multirotor_gym.physics import step


def test_error_state_round_trip():
    rng = np.random.default_rng(0)
    spec = get_vehicle("hex")
    x0 = trim(spec, 6.0).state
    dx = 0.3 * rng.standard_normal((5, 12 + spec.num_rotors))
    assert np.allclose(to_error(x0, from_error(x0, dx)), dx, atol=1e-12)
    r = rng.uniform(-1, 1, (7, 3))
    assert np.allclose(rotation_vector(exp_quaternion(r)), r, atol=1e-12)
    q = exp_quaternion(r)
    assert np.allclose(attitude_error(q, q), 0.0, atol=1e-12)


def test_hover_linearisation_has_the_rigid_body_structure():
    spec = get_vehicle("quad_x")
    t = trim(spec)
    A, B = linearize(spec, t.state, t.voltage)
    g = spec.gravity
    # kinematics: position rate = velocity (body = world at a level, north-facing hover),
    # attitude-error rate = body rates
    assert np.allclose(A[0:3, 3:6], np.eye(3), atol=1e-8)
    assert np.allclose(A[6:9, 9:12], np.eye(3), atol=1e-8)
    # gravity through the tilt (FRD body, NED world): du/dt = -g theta, dv/dt = +g phi
    assert A[3, 7] == pytest.approx(-g, rel=1e-7)
    assert A[4, 6] == pytest.approx(g, rel=1e-7)
    assert np.allclose(A[:, 0:3], 0.0, atol=1e-8)  # position enters nothing (uniform air, flat gravity)
    # voltages act on the rotor speeds only, each on its own rotor, and on yaw (motor reaction)
    n = spec.num_rotors
    rotor_b = B[12:, :]
    assert np.allclose(rotor_b, np.diag(np.diag(rotor_b)), atol=1e-9) and np.all(np.diag(rotor_b) > 0)
    assert np.allclose(B[:11], 0.0, atol=1e-9)
    assert B.shape == (12 + n, n)


@pytest.mark.parametrize(("vehicle", "airspeed"), [("quad_x", 0.0), ("quad_x", 10.0), ("hex", 15.0)])
def test_linear_prediction_matches_the_nonlinear_physics_to_second_order(vehicle, airspeed):
    """The linear model's prediction over 20 ms from a perturbed trim differs from
    the nonlinear RK4 flight by O(perturbation^2): halving the perturbation quarters it.

    At hover the model has a kink: the in-plane advance ratio is a norm of the
    horizontal air velocity, so the rotor torque is not differentiable in it there
    (the central difference gives the mean of the one-sided slopes). The hover case
    therefore perturbs only the directions that create no horizontal velocity."""
    spec = get_vehicle(vehicle)
    t = trim(spec, airspeed)
    A, B = linearize(spec, t.state, t.voltage)
    m, n = B.shape
    dt = 0.02
    Ad, Bd = discretize(A, B, dt)
    rng = np.random.default_rng(1)
    direction = rng.standard_normal(m) * np.concatenate([np.full(12, 0.1), np.full(n, 5.0)])
    if airspeed == 0.0:
        direction[[3, 4, 6, 7, 9, 10]] = 0.0  # horizontal velocity, tilt and tilt rates
    du_dir = rng.standard_normal(n) * 0.1
    gaps, moves = [], []
    for scale in (1.0, 0.5, 0.25):
        dx, du = scale * direction, scale * du_dir
        # the error state is relative to the trim flight, which moves in forward flight
        x1 = step(spec, from_error(t.state, dx), t.voltage + du, dt / 40, substeps=40)
        x1_trim = step(spec, t.state, t.voltage, dt / 40, substeps=40)
        nonlinear = to_error(x1_trim, x1)
        linear = Ad @ dx + Bd @ du
        gaps.append(np.linalg.norm(nonlinear - linear))
        moves.append(np.linalg.norm(nonlinear))
    assert gaps[0] < 0.05 * moves[0]
    assert gaps[1] / gaps[0] == pytest.approx(0.25, abs=0.06)
    assert gaps[2] / gaps[1] == pytest.approx(0.25, abs=0.06)


@pytest.mark.parametrize("vehicle", ["quad_x", "hex"])
def test_the_linear_model_is_stabilisable(vehicle):
    """PBH test: rank [A - lambda I, B] is full at every eigenvalue that is not stable."""
    spec = get_vehicle(vehicle)
    t = trim(spec)
    A, B = linearize(spec, t.state, t.voltage)
    m = A.shape[0]
    for lam in np.linalg.eigvals(A):
        if lam.real < -1e-6:
            continue
        s = scipy.linalg.svdvals(np.hstack([A - lam * np.eye(m), B]))
        assert s[-1] > 1e-6 * s[0], f"mode {lam} is not controllable"


@pytest.mark.parametrize("vehicle", multirotor_gym.list_vehicles())
def test_lqr_designs_are_stable(vehicle):
    c = LQRController(vehicle)
    assert np.all(c.spectral_radius < 1.0)
    assert c.gains.shape[0] == c.airspeeds.size


@pytest.mark.slow
@pytest.mark.parametrize("vehicle", multirotor_gym.list_vehicles())
def test_lqr_stabilises_hover_on_every_preset(vehicle):
    """From 0.5 m off, 20 deg of tilt, 1 rad/s and 0.5 m/s: within 2 cm of the target after 5 s
    on the nonlinear model (plant = design model, still air)."""
    spec = get_vehicle(vehicle)
    c = LQRController(spec)
    t = trim(spec)
    rng = np.random.default_rng(2)
    k = 4
    dx = np.zeros((k, 12 + spec.num_rotors))
    dx[:, 0:3] = 0.5 * rng.uniform(-1, 1, (k, 3))
    dx[:, 3:6] = 0.5 * rng.uniform(-1, 1, (k, 3))
    dx[:, 6:8] = np.radians(20) * rng.uniform(-1, 1, (k, 2))
    dx[:, 9:12] = rng.uniform(-1, 1, (k, 3))
    target = np.array([0.0, 0.0, -10.0])
    x = from_error(t.state + np.concatenate([target, np.zeros(t.state.size - 3)]), dx)
    reference = {"position": np.tile(target, (k, 1)), "velocity": np.zeros((k, 3)), "yaw": np.zeros(k)}
    for _ in range(500):
        x = step(spec, x, c(x, reference), 0.002, substeps=5)
    assert np.isfinite(x).all()
    assert np.linalg.norm(x[:, 0:3] - target, axis=1).max() < 0.02
    assert np.abs(x[:, 10:13]).max() < 0.05
