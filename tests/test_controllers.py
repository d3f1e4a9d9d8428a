"""Closed-loop tests of the classical baselines in `multirotor_gym.agents.controllers`.

Every flight test integrates the real simulator (`multirotor_gym.physics.step`, RK4 at
dt = 2 ms, 5 substeps per control step) with the controller at 100 Hz, driving the raw
per-rotor voltages. Several initial conditions fly in one batch. The tolerances are
the closed-loop requirements of the baseline, not numbers read off the code; what the
controller achieves (quad_x / quad_plus / hex / quad_x_10in, at the time of writing) is
noted next to each.
"""

from __future__ import annotations

import numpy as np
import pytest

from multirotor_gym import get_vehicle
from multirotor_gym.agents.controllers import (
    CascadedController,
    ControlAllocator,
    RotorSpeedController,
    circle_reference,
    forward_flight_reference,
)
from multirotor_gym.physics import euler_to_quat, make_state, quat_to_euler, quat_to_rotation, rotor_wrench, step, trim

DT = 0.002
SUBSTEPS = 5
CONTROL_HZ = 100.0
T_CTRL = DT * SUBSTEPS  # 0.01 s

VEHICLES = ["quad_x", "quad_plus", "hex", "quad_x_10in"]


# -- helpers ------------------------------------------------------------------------
def simulate(spec, controller, x0, reference, duration, wind=None, controller_wind=None):
    """Fly ``duration`` seconds; ``reference(t, x)`` gives the reference dict at time t.

    Returns (states (T, B, S) after each control step, times (T,)). Checks on every step
    that the voltages are finite and inside the spec's limits."""
    x = np.array(x0, dtype=np.float64)
    steps = int(round(duration / T_CTRL))
    hist = np.empty((steps,) + x.shape)
    for k in range(steps):
        v = controller(x, reference(k * T_CTRL, x), wind=controller_wind)
        assert v.shape == x.shape[:-1] + (spec.num_rotors,)
        assert np.all(np.isfinite(v)), "non-finite voltage"
        assert np.all(v >= spec.voltage_min) and np.all(v <= spec.voltage_max), "voltage outside limits"
        x = step(spec, x, v, DT, SUBSTEPS, wind=wind)
        hist[k] = x
    assert np.all(np.isfinite(hist)), "state diverged"
    return hist, (np.arange(steps) + 1) * T_CTRL


def perturbed_hover(spec, batch, offset, tilt_deg, rate, seed):
    """Hover-trim states with a position offset of ``offset`` m, a tilt of ``tilt_deg``
    about a random horizontal axis, random yaw and body rates of magnitude ``rate``."""
    rng = np.random.default_rng(seed)
    t = trim(spec)
    az = np.linspace(0.0, 2.0 * np.pi, batch, endpoint=False) + rng.uniform(0, 0.5)
    tilt = np.radians(tilt_deg)
    q = euler_to_quat(tilt * np.cos(az), tilt * np.sin(az), rng.uniform(-1.0, 1.0, batch))
    d = rng.normal(size=(batch, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    w = rng.normal(size=(batch, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    return make_state(
        spec.num_rotors,
        position=offset * d,
        quaternion=q,
        rates=rate * w,
        rotor_speed=np.tile(t.rotor_speed, (batch, 1)),
    )


def hold(position, yaw=0.0):
    position = np.asarray(position, dtype=np.float64)
    ref = {"position": position, "yaw": np.broadcast_to(yaw, position.shape[:-1])}
    return lambda t, x: ref


def world_velocity(hist):
    return np.einsum("tbij,tbj->tbi", quat_to_rotation(hist[..., 6:10]), hist[..., 3:6])


@pytest.fixture(scope="module", params=VEHICLES)
def spec(request):
    return get_vehicle(request.param)


# -- allocation and rotor-speed loop ----------------------------------------------------
@pytest.mark.parametrize("name", VEHICLES + ["quad_x_px4"])
def test_allocation_matches_simulator_wrench(name):
    """Rotor speeds from the allocator give the asked thrust and moments in the simulator's
    own rotor model (at rest): thrust and roll/pitch exactly, yaw to its linearisation.
    A yaw sign error (spin directions) would show here as a factor -1."""
    spec = get_vehicle(name)
    alloc = ControlAllocator(spec)
    rng = np.random.default_rng(0)
    b = 64
    thrust = spec.weight * rng.uniform(0.7, 1.5, b)
    moment = rng.uniform(-1.0, 1.0, (b, 3)) * np.array([0.4, 0.4, 0.05])
    res = alloc(thrust, moment)
    assert np.all(res.roll_pitch_scale == 1.0) and np.all(res.yaw_scale == 1.0) and not res.thrust_saturated.any()
    force, mom = rotor_wrench(spec, np.zeros((b, 3)), np.zeros((b, 3)), res.rotor_speed, np.zeros_like(res.rotor_speed))
    np.testing.assert_allclose(-force[:, 2], thrust, rtol=1e-9)
    np.testing.assert_allclose(mom[:, :2], moment[:, :2], atol=1e-9 * spec.weight)
    np.testing.assert_allclose(mom[:, 2], moment[:, 2], atol=0.002 + 0.05 * np.abs(moment[:, 2]).max())
    assert np.all(np.sign(mom[:, 2]) == np.sign(moment[:, 2]))


@pytest.mark.parametrize("name", VEHICLES)
def test_allocator_max_thrust_is_the_simulated_thrust_at_max_speed(name):
    """`ControlAllocator.max_thrust` (read-only) is what the simulator's rotor model
    gives with every rotor at `max_speed` in still air (Eq. 15c at rest), and full
    collective asks for no more: its allocation puts every rotor at max_speed."""
    spec = get_vehicle(name)
    alloc = ControlAllocator(spec)
    speed = np.full(spec.num_rotors, alloc.max_speed)
    force, _ = rotor_wrench(spec, np.zeros(3), np.zeros(3), speed, np.zeros_like(speed))
    np.testing.assert_allclose(alloc.max_thrust, -force[2], rtol=1e-9)
    assert spec.weight < alloc.max_thrust
    np.testing.assert_allclose(alloc(alloc.max_thrust, np.zeros(3)).rotor_speed, speed[None], rtol=1e-9)
    with pytest.raises(AttributeError):
        alloc.max_thrust = 1.0


@pytest.mark.parametrize("name", VEHICLES)
def test_allocation_saturation_priority(name):
    """Under saturation: roll/pitch kept, then thrust, yaw given up first; speeds in range."""
    spec = get_vehicle(name)
    alloc = ControlAllocator(spec)
    w = spec.weight
    arm = np.max(np.abs(spec.rotor_positions[:, :2]))
    thrust = np.array([w, w, 3.0 * w, 0.3 * w])
    moment = np.array(
        [
            [0.0, 0.0, 5.0],  # yaw far beyond authority
            [0.3 * arm * w, 0.0, 5.0],  # roll + impossible yaw
            [0.0, 0.8 * arm * w, 0.0],  # near-max thrust + large pitch
            [10.0 * arm * w, 0.0, 0.0],  # roll beyond authority at low thrust
        ]
    )
    res = alloc(thrust, moment)
    om = res.rotor_speed
    assert np.all(om >= alloc.min_speed - 1e-9) and np.all(om <= alloc.max_speed + 1e-9)
    # Yaw is scaled, thrust and roll are delivered (rows 0, 1).
    assert np.all(res.yaw_scale[:2] < 1.0)
    np.testing.assert_allclose(res.thrust[:2], thrust[:2], rtol=1e-9)
    np.testing.assert_allclose(res.moment[:2, :2], moment[:2, :2], atol=1e-9 * w)
    assert np.all(res.moment[:2, 2] > 0)  # what yaw is left still points the right way
    # Roll/pitch beyond authority: scaled, never reversed, with the collective moved.
    assert res.roll_pitch_scale[3] < 1.0 and res.moment[3, 0] > 0
    assert res.roll_pitch_scale[2] == 1.0 or res.thrust_saturated[2]
    np.testing.assert_allclose(res.moment[2, 1], moment[2, 1] * res.roll_pitch_scale[2], rtol=1e-9)


@pytest.mark.parametrize("name", VEHICLES)
def test_rotor_speed_loop_is_faster_than_motor(name):
    """A 10 % speed step settles (within 2 %) in < 6 control steps: the P loop gives its
    ~12 ms time constant, against 23-72 ms for the bare motors."""
    spec = get_vehicle(name)
    loop = RotorSpeedController(spec, CONTROL_HZ)
    x = trim(spec).state[None].copy()
    target = 1.1 * x[:, 13:]
    settled = None
    for k in range(30):
        v = loop(target, x[:, 13:], x[:, 3:6], x[:, 10:13])
        x = step(spec, x, v, DT, SUBSTEPS)
        x[:, :13] = trim(spec).state[:13]  # hold the airframe still: test the motor loop only
        if settled is None and np.all(np.abs(x[:, 13:] / target - 1.0) < 0.02):
            settled = k + 1
    assert settled is not None and settled <= 6
    assert np.all(np.abs(x[:, 13:] / target - 1.0) < 1e-3)  # no steady error (exact feed-forward)


def test_unbatched_row_matches_batch():
    spec = get_vehicle("quad_x")
    x = perturbed_hover(spec, 3, 1.0, 20.0, 0.5, seed=3)
    ref = {"position": np.zeros(3), "yaw": 0.0}
    batched = CascadedController(spec)(x, ref)
    single = np.stack([CascadedController(spec)(row, ref) for row in x])
    assert single.shape == (3, 4) and CascadedController(spec)(x[0], ref).shape == (4,)
    np.testing.assert_allclose(single, batched, rtol=1e-12, atol=1e-12)


def test_reset_clears_integrators():
    spec = get_vehicle("quad_x")
    ctl = CascadedController(spec)
    x = perturbed_hover(spec, 2, 0.3, 5.0, 0.1, seed=4)
    first = ctl(x, {"position": np.zeros(3)})
    for _ in range(20):
        ctl(x, {"position": np.zeros(3)})
    assert np.any(ctl.position.integral != 0)
    ctl.reset()
    np.testing.assert_allclose(ctl(x, {"position": np.zeros(3)}), first)


# -- closed-loop flight -----------------------------------------------------------------
@pytest.mark.slow
def test_hover_hold(spec):
    """1 m offset, 20 deg tilt, 0.5 rad/s rates -> position error < 0.1 m and rates
    < 0.1 rad/s over the last 2 s of 8 s. Achieved: ~0.01 m and < 0.001 rad/s."""
    x0 = perturbed_hover(spec, 6, 1.0, 20.0, 0.5, seed=0)
    hist, _ = simulate(spec, CascadedController(spec, control_hz=CONTROL_HZ), x0, hold(np.zeros((6, 3))), 8.0)
    last = hist[-200:]
    pos_err = np.linalg.norm(last[..., 0:3], axis=-1).max()
    rate = np.abs(last[..., 10:13]).max()
    yaw_err = np.abs(quat_to_euler(last[..., 6:10])[..., 2]).max()
    print(f"{spec.name} hover: pos {pos_err:.4f} m, rates {rate:.5f} rad/s, yaw {np.degrees(yaw_err):.3f} deg")
    assert pos_err < 0.1
    assert rate < 0.1
    assert yaw_err < np.radians(1.0)


@pytest.mark.slow
def test_hover_hold_px4_spin_pattern():
    """The other quad-x spin pattern (front-right counter-clockwise) flies the same: a
    yaw allocation built on the wrong signs would diverge in yaw here."""
    spec = get_vehicle("quad_x_px4")
    x0 = perturbed_hover(spec, 4, 1.0, 20.0, 0.5, seed=1)
    hist, _ = simulate(spec, CascadedController(spec), x0, hold(np.zeros((4, 3))), 6.0)
    assert np.linalg.norm(hist[-100:, :, 0:3], axis=-1).max() < 0.1
    assert np.abs(quat_to_euler(hist[-100:, :, 6:10])[..., 2]).max() < np.radians(1.0)


@pytest.mark.slow
def test_large_tilt_recovery(spec):
    """60 deg tilt with 2 rad/s rates, half of the cases rolling further into the tilt:
    altitude loss < 3 m, ends within 0.2 m. Achieved: loss 0.09-0.15 m, end < 0.02 m."""
    b = 8
    t = trim(spec)
    az = np.linspace(0.0, 2.0 * np.pi, b, endpoint=False)
    half = np.radians(60.0) / 2
    axis = np.stack([np.cos(az), np.sin(az), np.zeros(b)], axis=1)
    q = np.concatenate([np.full((b, 1), np.cos(half)), np.sin(half) * axis], axis=1)
    sign = np.where(np.arange(b) % 2 == 0, 1.0, -1.0)[:, None]  # into / out of the tilt
    rates = 2.0 * (sign * axis + 0.3 * np.array([0.0, 0.0, 1.0]))
    rates *= 2.0 / np.linalg.norm(rates, axis=1, keepdims=True)
    x0 = make_state(spec.num_rotors, quaternion=q, rates=rates, rotor_speed=np.tile(t.rotor_speed, (b, 1)))
    hist, _ = simulate(spec, CascadedController(spec), x0, hold(np.zeros((b, 3))), 6.0)
    loss = hist[..., 2].max()  # NED: down is positive
    end = np.linalg.norm(hist[-1, :, 0:3], axis=-1).max()
    print(f"{spec.name} tilt recovery: altitude loss {loss:.3f} m, final error {end:.4f} m")
    assert loss < 3.0
    assert end < 0.2


@pytest.mark.slow
def test_waypoint_sequence(spec):
    """Three waypoints 3-5 m apart (with altitude changes), two sequences in one batch:
    each is reached (within 0.2 m and below 0.5 m/s) in under 4 s; the last is held
    within 0.2 m. Achieved: each reached in ~2.0 s, final error ~0.01 m."""
    wps = np.array(
        [
            [[4.0, 0.0, -1.0], [4.0, 3.5, 0.0], [0.5, 3.0, -2.0]],
            [[-3.0, -3.0, 0.0], [0.0, -3.0, -3.0], [0.0, 1.5, -1.0]],
        ]
    )
    b = wps.shape[0]
    for i in range(2):  # the spacing the requirement asks for
        assert np.all(
            (np.linalg.norm(wps[:, i + 1] - wps[:, i], axis=1) >= 3.0)
            & (np.linalg.norm(wps[:, i + 1] - wps[:, i], axis=1) <= 5.0)
        )
    x0 = np.tile(trim(spec).state, (b, 1))
    index = np.zeros(b, dtype=int)
    reached_at = np.full((b, 3), np.nan)

    def reference(t, x):
        pos = x[:, 0:3]
        vel = np.einsum("bij,bj->bi", quat_to_rotation(x[:, 6:10]), x[:, 3:6])
        target = wps[np.arange(b), np.minimum(index, 2)]
        arrived = (np.linalg.norm(pos - target, axis=1) < 0.2) & (np.linalg.norm(vel, axis=1) < 0.5) & (index < 3)
        reached_at[np.arange(b)[arrived], index[arrived]] = t
        index[arrived] += 1  # sequence: go on to the next waypoint
        return {"position": wps[np.arange(b), np.minimum(index, 2)], "yaw": np.zeros(b)}

    hist, _ = simulate(spec, CascadedController(spec), x0, reference, 11.0)
    seg_times = np.diff(np.concatenate([np.zeros((b, 1)), reached_at], axis=1), axis=1)
    final = np.linalg.norm(hist[-1, :, 0:3] - wps[:, 2], axis=1).max()
    print(f"{spec.name} waypoints: time per leg {np.round(seg_times, 2).tolist()} s, final error {final:.4f} m")
    assert np.all(np.isfinite(reached_at)), "a waypoint was not reached"
    assert np.all(seg_times < 4.0)
    assert final < 0.2


@pytest.mark.slow
def test_circle_tracking(spec):
    """Circle of radius 2 m at 0.5 rad/s with velocity and acceleration feed-forward: RMS
    error over the last lap < 0.15 m (requirement). Achieved: 0.0024-0.0031 m RMS and max."""
    radius, rate = 2.0, 0.5
    centers = np.array([[0.0, 0.0, 0.0], [5.0, -5.0, -3.0]])
    x0 = np.stack([trim(spec, position=c + [radius, 0.0, 0.0]).state for c in centers])
    lap = 2.0 * np.pi / rate
    settle = 6.0
    hist, times = simulate(
        spec, CascadedController(spec), x0, lambda t, x: circle_reference(t, centers, radius, rate), settle + lap
    )
    # the reference at the state's time (the controller saw the reference of t - T_CTRL)
    ref = circle_reference(times[:, None], centers[None], radius, rate)["position"]
    err = np.linalg.norm(hist[..., 0:3] - ref, axis=-1)
    n = int(round(lap / T_CTRL))
    rms = np.sqrt(np.mean(err[-n:] ** 2))
    print(f"{spec.name} circle: last-lap RMS {rms:.4f} m, max {err[-n:].max():.4f} m")
    assert rms < 0.15


@pytest.mark.slow
def test_forward_flight(spec):
    """Velocity mode (north/east NaN, altitude held) at 10 and 15 m/s north, 15 m/s east
    with heading 90 deg, 10 m/s north flown sideways (heading 90 deg), and 18 m/s:
    airspeed error < 0.5 m/s and altitude error < 0.3 m after settling (last 4 s of 14 s).
    Achieved: < 0.005 m/s and < 0.001 m settled; < 0.07 m altitude during the acceleration."""
    speed = np.array([10.0, 15.0, 15.0, 10.0, 18.0])
    course = np.radians([0.0, 0.0, 90.0, 0.0, 0.0])
    heading = np.radians([0.0, 0.0, 90.0, 90.0, 0.0])
    altitude = -10.0
    ref = forward_flight_reference(speed, course, altitude, yaw=heading)
    x0 = np.tile(trim(spec, position=(0.0, 0.0, altitude)).state, (len(speed), 1))
    x0[:, 6:10] = euler_to_quat(0.0, 0.0, heading)
    hist, _ = simulate(spec, CascadedController(spec), x0, lambda t, x: ref, 14.0)
    settled = hist[-400:]
    airspeed_err = np.abs(np.linalg.norm(world_velocity(settled) - ref["velocity"], axis=-1)).max(axis=0)
    alt_err = np.abs(settled[..., 2] - altitude).max(axis=0)
    yaw_err = np.abs(np.angle(np.exp(1j * (quat_to_euler(settled[..., 6:10])[..., 2] - heading)))).max(axis=0)
    print(
        f"{spec.name} forward flight: speed err {np.round(airspeed_err, 4).tolist()} m/s, "
        f"alt err {np.round(alt_err, 4).tolist()} m, whole-run alt err "
        f"{np.round(np.abs(hist[..., 2] - altitude).max(axis=0), 3).tolist()} m"
    )
    assert np.all(airspeed_err < 0.5)
    assert np.all(alt_err < 0.3)
    assert np.all(yaw_err < np.radians(2.0))


@pytest.mark.slow
def test_hover_in_constant_wind(spec):
    """Constant 5 m/s wind (horizontal in three directions, and with a vertical part):
    hover within 0.2 m after 7 s, both when the controller is not told the wind (its
    integrators absorb it) and when it is (drag feed-forward). Achieved: < 0.01 m."""
    wind = np.array([[5.0, 0.0, 0.0], [0.0, -5.0, 0.0], [3.5, 3.5, 0.0], [4.0, 0.0, 3.0]])
    b = wind.shape[0]
    x0 = perturbed_hover(spec, b, 0.5, 10.0, 0.3, seed=2)
    blind = CascadedController(spec)
    informed = CascadedController(spec)
    x = np.concatenate([x0, x0])
    winds = np.concatenate([wind, wind])
    ref = {"position": np.zeros((b, 3)), "yaw": np.zeros(b)}
    errs = []
    for k in range(1000):
        v = np.concatenate([blind(x[:b], ref), informed(x[b:], ref, wind=wind)])
        assert np.all(np.isfinite(v)) and v.min() >= spec.voltage_min and v.max() <= spec.voltage_max
        x = step(spec, x, v, DT, SUBSTEPS, wind=winds)
        if k >= 700:
            errs.append(np.linalg.norm(x[:, 0:3], axis=1))
    errs = np.max(errs, axis=0)
    print(f"{spec.name} wind: blind {errs[:b].max():.4f} m, informed {errs[b:].max():.4f} m")
    assert errs.max() < 0.2


@pytest.mark.slow
def test_reference_options_yaw_rate_heading_hold_velocity_only():
    """One batch, three reference styles: (a) a yaw ramp at 0.5 rad/s with yaw-rate
    feed-forward, (b) yaw NaN (heading latched and held) while flying to a point 3 m away,
    (c) no position at all (velocity mode on every axis, zero velocity) from a 1 m/s drift."""
    spec = get_vehicle("quad_x")
    x0 = np.tile(trim(spec).state, (3, 1))
    x0[1, 6:10] = euler_to_quat(0.0, 0.0, 0.7)
    x0[2, 3:6] = [1.0, -0.5, 0.3]
    rate = 0.5

    def reference(t, x):
        return {
            "position": np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [np.nan, np.nan, np.nan]]),
            "yaw": np.array([rate * t, np.nan, 0.0]),
            "yaw_rate": np.array([rate, 0.0, 0.0]),
        }

    hist, times = simulate(spec, CascadedController(spec), x0, reference, 5.0)
    yaw = quat_to_euler(hist[..., 6:10])[..., 2]
    ramp_err = np.abs(np.angle(np.exp(1j * (yaw[-200:, 0] - rate * (times[-200:] - T_CTRL)))))
    assert ramp_err.max() < np.radians(2.0)
    # Held heading: the dash to 3 m starts at the tilt limit, where roll/pitch take the whole
    # rotor range and the spin-up reaction of that first step kicks yaw (~4.5 deg, measured);
    # the latched heading is then recovered.
    assert np.abs(yaw[:, 1] - 0.7).max() < np.radians(6.0)
    assert np.abs(yaw[-100:, 1] - 0.7).max() < np.radians(0.5)
    assert np.linalg.norm(hist[-1, 1, 0:3] - [3.0, 0.0, 0.0]) < 0.1
    assert np.linalg.norm(world_velocity(hist[-100:, 2:3]), axis=-1).max() < 0.05
