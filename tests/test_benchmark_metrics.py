"""Benchmark metrics on signals with known answers (multirotor_gym.benchmark.metrics)."""

import math

import numpy as np
import pytest

from multirotor_gym.benchmark.metrics import (
    METRICS,
    EpisodeArrays,
    action_smoothness,
    aggregate,
    episode_metrics,
    overshoot,
    rise_time,
    saturation_fraction,
    settling_time,
    steady_state_error,
    tilt_angle,
    wrap_angle,
)

TIME = np.linspace(0.0, 20.0, 200_001)


def second_order(t, zeta, wn):
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    return 1 - np.exp(-zeta * wn * t) / math.sqrt(1 - zeta**2) * np.sin(wd * t + phi)


@pytest.mark.parametrize("tau", [0.1, 0.5, 2.0])
def test_first_order_step(tau):
    y = 1 - np.exp(-TIME / tau)
    assert settling_time(TIME, y, 0.0, 1.0) == pytest.approx(tau * math.log(1 / 0.02), rel=1e-4)
    assert settling_time(TIME, y, 0.0, 1.0, band=0.05) == pytest.approx(tau * math.log(1 / 0.05), rel=1e-4)
    assert rise_time(TIME, y, 0.0, 1.0) == pytest.approx(tau * math.log(9.0), rel=1e-4)
    assert overshoot(TIME, y, 0.0, 1.0) == 0.0


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.7])
def test_second_order_overshoot(zeta):
    y = second_order(TIME, zeta, 3.0)
    expected = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert overshoot(TIME, y, 0.0, 1.0) == pytest.approx(expected, rel=1e-5)


def test_step_sign_offset_and_delay_do_not_matter():
    tau = 0.4
    y = 1 - np.exp(-TIME / tau)
    # a step from 3 down to -2, starting at t = 1.5 s (held at 3 before)
    t_step = 1.5
    yy = np.where(t_step > TIME, 3.0, 3.0 - 5.0 * (1 - np.exp(-(TIME - t_step) / tau)))
    assert settling_time(TIME, yy, 3.0, -2.0, t_step=t_step) == pytest.approx(tau * math.log(50), rel=1e-4)
    assert rise_time(TIME, yy, 3.0, -2.0, t_step=t_step) == pytest.approx(tau * math.log(9), rel=1e-4)
    z = second_order(TIME, 0.3, 2.0)
    assert overshoot(TIME, 5 - 2 * z, 5.0, 3.0) == pytest.approx(overshoot(TIME, z, 0.0, 1.0), rel=1e-9)
    assert settling_time(TIME, y, 0.0, 1.0) == pytest.approx(settling_time(TIME, 7 + 2 * y, 7.0, 9.0), rel=1e-9)


def test_unsettled_and_never_leaving():
    t = np.linspace(0, 1, 11)
    assert math.isnan(settling_time(t, 0.5 * t, 0.0, 1.0))  # ends at 50 %
    assert settling_time(t, np.ones_like(t), 0.0, 1.0) == 0.0
    assert math.isnan(rise_time(t, 0.5 * t, 0.0, 1.0))
    with pytest.raises(ValueError, match="non-zero"):
        settling_time(t, t, 1.0, 1.0)


def test_steady_state_error_and_simple_metrics():
    t = np.arange(1, 501) * 0.01
    e = np.where(t > 3.0, 0.05, 1.0)
    assert steady_state_error(t, e, 2.0) == pytest.approx(0.05)
    a = np.zeros((10, 4))
    a[:5, 0] = 1.0
    a[:, 1] = -1.0
    assert saturation_fraction(a) == pytest.approx((5 + 10) / 40)
    ramp = np.outer(np.arange(10) * 0.1, np.ones(4))
    assert action_smoothness(ramp) == pytest.approx(0.1)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    rot = np.array([[1, 0, 0], [0, math.cos(0.3), -math.sin(0.3)], [0, math.sin(0.3), math.cos(0.3)]])
    assert tilt_angle(rot) == pytest.approx(0.3)


def _episode(steps=300, crashed=False, step=None, signal=None):
    dt = 0.01
    t = dt * np.arange(1, steps + 1)
    pos = np.zeros((steps, 3))
    pos[:, 0] = 0.1
    ref = np.zeros((steps, 3))
    ref[:, 1] = np.nan
    return EpisodeArrays(
        t=t,
        position=pos,
        reference_position=ref,
        velocity_error=np.zeros((steps, 3)),
        rotation=np.tile(np.eye(3), (steps, 1, 1)),
        rates=np.full((steps, 3), 0.1),
        yaw_error=np.zeros(steps),
        actions=np.zeros((steps, 4)),
        current=np.full((steps, 4), 2.0) + np.arange(4),
        power=np.full(steps, 100.0),
        dt=dt,
        crashed=crashed,
        success=True,
        step_signal=signal,
        step=step,
    )


def test_episode_metrics():
    m = episode_metrics(_episode())
    assert set(m) == set(METRICS)
    assert m["position_rmse"] == pytest.approx(0.1)  # the NaN (untracked) axis is left out
    assert m["position_max"] == pytest.approx(0.1)
    assert m["energy"] == pytest.approx(300 * 0.01 * 100.0)
    assert m["peak_current"] == pytest.approx(5.0)
    assert m["rate_rms"] == pytest.approx(0.1 * math.sqrt(3))
    assert m["tilt_rms"] == pytest.approx(0.0)
    assert m["success"] == 1.0 and m["crash"] == 0.0
    assert math.isnan(m["settling_time"])
    crashed = episode_metrics(_episode(crashed=True))
    assert crashed["success"] == 0.0 and crashed["crash"] == 1.0


def test_episode_step_metrics_prepend_the_start():
    tau = 0.3
    ep = _episode(steps=600)
    y = 1 - np.exp(-ep.t / tau)
    ep.step, ep.step_signal = (0.0, 0.0, 1.0), y
    m = episode_metrics(ep)
    assert m["settling_time"] == pytest.approx(tau * math.log(50), abs=0.01)
    assert m["rise_time"] == pytest.approx(tau * math.log(9), abs=0.01)
    assert m["overshoot"] == 0.0


def test_aggregate():
    eps = [{"success": 1.0, "crash": 0.0, "energy": 10.0}, {"success": 0.0, "crash": 1.0, "energy": math.nan}]
    a = aggregate(eps)
    assert a["success"]["mean"] == 0.5
    assert a["energy"] == {"mean": 10.0, "std": 0.0, "min": 10.0, "max": 10.0, "n": 1}
    assert a["overshoot"]["n"] == 0
    with pytest.raises(ValueError):
        aggregate([])
