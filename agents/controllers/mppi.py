"""`MPPIController`: model-predictive path-integral control whose rollouts are the
batched simulator itself (`multirotor_gym.physics.step_inplace`, the compiled RK4
of the full model, on the design model's parameter row).

Every ``plan_dt`` (40 ms) and for every env of the batch, ``samples`` voltage
sequences over ``horizon`` planning steps are drawn around the current plan
(Gaussian, std ``sigma`` times the voltage range, low-pass correlated along the
horizon; sample 0 is the plan itself), flown from the current state, and scored
by the cost below; the plan moves to the cost-weighted mean of the samples
(weights exp(-(S - min S) / lambda), lambda = ``temperature`` times the mean of
S - min S, so the weighting does not depend on the cost's scale), its first step
is applied and it is shifted by one step (warm start).

Ancillary feedback (``feedback="lqr"``, the default): the sampled sequences are
voltage *residuals* added to the hover/forward-flight LQR law of
`multirotor_gym.agents.controllers.lqr` (trim and gain scheduled at the reference's airspeed,
no integrator), both in the rollouts and on the vehicle. An open-loop voltage
sequence on an unstable airframe with 70 ms motors diverges within the horizon
unless thousands of samples are drawn; with the feedback each rollout stays near
the reference and a few dozen samples optimise the residual (feedback MPPI /
tube MPPI). ``feedback=None`` samples the voltages themselves around the trim
(pure MPPI; expect to need many more samples).

Cost per planning step (world NED; the reference extrapolated over the horizon
from its position, velocity and acceleration now; axes with a NaN position
reference untracked): |p - p_ref|^2 / 0.15^2 + |v - v_ref|^2 / 0.5^2 +
tilt^2 / 0.5^2 + (heading error)^2 / 0.3^2 + |omega|^2 / 1^2 + |residual|^2 /
(0.15 range)^2, the position and velocity terms 10 times at the horizon's end,
and 1e6 for a rollout that diverges.

Call ``controller(state, reference) -> voltages`` (batched, like the other
controllers). The generator is ``numpy.random.default_rng(seed)``, re-seeded by `reset`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from multirotor_gym.agents.controllers.lqr import LQRController, LQRWeights
from multirotor_gym.physics.dynamics import step_inplace
from multirotor_gym.physics.models import DEFAULT_MODEL
from multirotor_gym.physics.params import params_of
from multirotor_gym.physics.state import N_BODY, quat_to_rotation
from multirotor_gym.vehicles import get_vehicle

__all__ = ["MPPIController"]


class MPPIController:
    """Sampling MPC on the batched simulator (see the module doc).

    Args:
        spec: vehicle; model: the design model of the rollouts (and of the feedback law).
        control_hz: the rate of the calls [Hz]; plan_dt: planning step [s] (a multiple of
            the control period: the plan is recomputed every plan_dt).
        horizon: planning steps; samples: rollouts per env and plan.
        sigma: std of the sampled voltages as a fraction of the voltage range.
        correlation: correlation of successive sampled steps (0: white).
        temperature: lambda relative to the mean cost spread.
        substeps: RK4 steps per planning step in the rollouts.
        feedback: "lqr" (residuals on the LQR law) or None (voltages around the trim).
        seed: seed of the sampling generator.
    """

    def __init__(
        self,
        spec,
        model: str = DEFAULT_MODEL,
        control_hz: float = 100.0,
        plan_dt: float = 0.04,
        horizon: int = 15,
        samples: int = 64,
        sigma: float = 0.05,
        correlation: float = 0.6,
        temperature: float = 0.3,
        substeps: int = 2,
        feedback: str | None = "lqr",
        seed: int | None = 0,
    ) -> None:
        self.spec = get_vehicle(spec)
        self.model = model
        self.control_dt = 1.0 / float(control_hz)
        ratio = plan_dt / self.control_dt
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"plan_dt ({plan_dt:g} s) must be a multiple of the control period ({self.control_dt:g} s)"
            )
        if feedback not in ("lqr", None):
            raise ValueError(f"feedback must be 'lqr' or None, got {feedback!r}")
        self.every = int(round(ratio))
        self.plan_dt = float(plan_dt)
        self.horizon = int(horizon)
        self.samples = int(samples)
        self.sigma = float(sigma) * (self.spec.voltage_max - self.spec.voltage_min)
        self.correlation = float(correlation)
        self.temperature = float(temperature)
        self.substeps = int(substeps)
        self.feedback = feedback
        self.seed = seed
        # The feedback law: the LQR of multirotor_gym.agents.controllers.lqr without integrators, designed
        # at the planning step (the rollouts hold each voltage over plan_dt).
        self.law = LQRController(
            self.spec, model=model, control_hz=1.0 / self.plan_dt, integral=False, weights=LQRWeights()
        )
        self.params = params_of(self.spec, model)
        self.range = self.spec.voltage_max - self.spec.voltage_min
        self.reset()

    def reset(self) -> None:
        """Forget the plan and restart the generator from its seed."""
        self.rng = np.random.default_rng(self.seed)
        self._plan: np.ndarray | None = None
        self._calls = 0
        self.law.reset()

    # -- pieces ---------------------------------------------------------------------
    def _base(self, x: np.ndarray, ref: Mapping) -> np.ndarray:
        """The voltages the plan is added to on the vehicle: the feedback law, or the trim."""
        if self.feedback == "lqr":
            b = x.shape[0]
            pos = np.broadcast_to(np.asarray(ref.get("position", np.nan), dtype=np.float64), (b, 3))
            vel = np.nan_to_num(np.broadcast_to(np.asarray(ref.get("velocity", 0.0), dtype=np.float64), (b, 3)))
            return self.law.frozen(ref, b)(x, np.where(np.isfinite(pos), pos, x[:, 0:3]), vel, 1)
        return np.broadcast_to(self.law._volt[0], (x.shape[0], self.spec.num_rotors))

    def _cost(self, x, p_ref, v_ref, yaw_ref, tracked, residual, terminal):
        R = quat_to_rotation(x[:, 6:10])
        v = np.einsum("bij,bj->bi", R, x[:, 3:6])
        dp = np.where(tracked, x[:, 0:3] - p_ref, 0.0)
        dv = v - v_ref
        tilt2 = 2.0 * (1.0 - np.clip(R[:, 2, 2], -1.0, 1.0))
        yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
        head2 = 2.0 * (1.0 - np.cos(yaw - yaw_ref))
        k = 10.0 if terminal else 1.0
        c = (
            k * np.sum(dp * dp, 1) / 0.15**2
            + k * np.sum(dv * dv, 1) / 0.5**2
            + tilt2 / 0.5**2
            + head2 / 0.3**2
            + np.sum(x[:, 10:13] ** 2, 1)
            + np.sum(residual * residual, 1) / (0.15 * self.range) ** 2
        )
        bad = ~np.isfinite(c) | (np.abs(x[:, 10:13]).max(1) > 50.0)
        return np.where(bad, 1e6, c)

    def _optimise(self, x0: np.ndarray, reference: Mapping) -> None:
        b, n = x0.shape[0], self.spec.num_rotors
        K, H = self.samples, self.horizon
        if self._plan is None or self._plan.shape[0] != b:
            self._plan = np.zeros((b, H, n))
        # correlated noise along the horizon; sample 0 keeps the plan
        white = self.rng.standard_normal((b, K, H, n))
        eps = np.empty_like(white)
        eps[:, :, 0] = white[:, :, 0]
        a = self.correlation
        for h in range(1, H):
            eps[:, :, h] = a * eps[:, :, h - 1] + np.sqrt(1 - a * a) * white[:, :, h]
        eps *= self.sigma
        eps[:, 0] = 0.0
        seq = self._plan[:, None] + eps  # (b, K, H, n)

        def rows(key, width, default):
            v = np.asarray(reference.get(key, default), dtype=np.float64)
            v = np.broadcast_to(v, (b, width) if width else (b,))
            return np.repeat(v, K, axis=0)

        p0 = rows("position", 3, np.nan)
        tracked = np.isfinite(p0)
        p0 = np.nan_to_num(p0)
        v0 = np.nan_to_num(rows("velocity", 3, 0.0))
        a0 = np.nan_to_num(rows("acceleration", 3, 0.0))
        yaw = rows("yaw", None, 0.0)
        X = np.ascontiguousarray(np.repeat(x0, K, axis=0))
        prm = np.ascontiguousarray(np.broadcast_to(self.params, (b * K, self.params.size)))
        wind = np.zeros((b * K, 3))
        work = np.empty((b * K, 5, X.shape[1]))
        S = np.zeros(b * K)
        flat = seq.reshape(b * K, H, n)
        lo, hi = self.spec.voltage_min, self.spec.voltage_max
        dt = self.plan_dt / self.substeps
        law = self.law.frozen(reference, b) if self.feedback == "lqr" else None
        trim_volt = self.law._volt[0]
        for h in range(H):
            start, tau = h * self.plan_dt, (h + 1) * self.plan_dt
            if law is None:
                base = trim_volt
            else:
                p_ref = np.where(tracked, p0 + v0 * start + 0.5 * a0 * start * start, np.nan)
                base = law(X, p_ref, v0 + a0 * start, K)
            U = np.ascontiguousarray(np.clip(base + flat[:, h], lo, hi))
            step_inplace(X, U, wind, prm, dt, self.substeps, work)
            p_ref = np.where(tracked, p0 + v0 * tau + 0.5 * a0 * tau * tau, np.nan)
            S += self.plan_dt * self._cost(X, p_ref, v0 + a0 * tau, yaw, tracked, flat[:, h], h == H - 1)
        S = S.reshape(b, K)
        spread = np.maximum(np.mean(S - S.min(1, keepdims=True), axis=1, keepdims=True), 1e-9)
        w = np.exp(-(S - S.min(1, keepdims=True)) / (self.temperature * spread))
        w /= w.sum(1, keepdims=True)
        self._plan = np.einsum("bk,bkhn->bhn", w, seq)
        self.last_cost = S.min(1)

    def __call__(self, state, reference: Mapping) -> np.ndarray:
        x = np.asarray(state, dtype=np.float64)
        single = x.ndim == 1
        x = x.reshape(-1, N_BODY + self.spec.num_rotors)
        if self._calls % self.every == 0:
            if self._plan is not None and self._calls > 0:  # warm start: shift by one planning step
                self._plan = np.concatenate([self._plan[:, 1:], self._plan[:, -1:]], axis=1)
            self._optimise(x, reference)
        self._calls += 1
        volt = np.clip(self._base(x, reference) + self._plan[:, 0], self.spec.voltage_min, self.spec.voltage_max)
        return volt[0] if single else volt
