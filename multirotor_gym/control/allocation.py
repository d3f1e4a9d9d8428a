"""Control allocation: (collective thrust, body moments) -> rotor speeds -> motor voltages.

Two stages, both batched over a leading axis B and built from the `VehicleSpec` alone:

1. `ControlAllocator` maps a desired collective thrust T [N] (along -b3) and body
   moments (Mx, My, Mz) [N m] (body FRD axes, about the CG) to rotor speeds Omega_i
   [rad/s]. It works in per-rotor thrust f_i [N]:

   * roll and pitch moments come from the thrust of each rotor at its hub:
     Mx = -sum y_i f_i, My = +sum x_i f_i (Eqs. 19-23, the p_i x F_i lever arm);
   * the yaw moment comes from rotor drag torque, the body feeling sigma_i Q_i =
     -sigma_i N_i. Around hover, N_i ~ N_h + kappa (f_i - f_h) with
     kappa = dN/dT = (dN/dOmega)/(dT/dOmega) at the hover speed, so
     Mz = -kappa sum sigma_i f_i (the N_h parts cancel because sum sigma_i = 0);
   * the effectiveness matrix A = [1; -y_i; x_i; -kappa sigma_i] (4 x N) is
     inverted with the Moore-Penrose pseudo-inverse (the exact inverse for N = 4,
     the minimum-norm thrust spread for N > 4, e.g. the hexarotor);
   * each f_i is turned into a speed by inverting the rotor thrust curve of
     Eq. 15c, T_i(Omega) = a Omega^2 - b' Omega + c0 with a = rho pi R^4 C_T0 and
     b' = rho pi R^3 (C_Tmu0 nu0 - C_Tmux v_x + C_Tmuz w) (the C_Tmu0 linear
     term; with the air-relative velocity given, also the forward-flight and
     climb terms, c0 = rho pi R^2 C_Tmux2 v_x^2), so the thrust map is exact in
     collective and only the torque/thrust ratio is linearised;
   * yaw has a second, faster path: spinning rotors up or down reacts on the body with
     -J_z d(sum sigma_i Omega_i)/dt (Eq. 25), which dominates the drag torque above a few
     rad/s; given the measured speeds, the yaw demand is turned into the drag moment that,
     with the reaction of getting there, gives the asked moment
     (`ControlAllocator.yaw_drag_moment_target`).

   Saturation (speeds within [idle, Omega_max]) is handled in priority order
   roll/pitch > collective thrust > yaw: yaw is the weakest axis on a multirotor
   and the one whose error costs least, and a vehicle that keeps its attitude can
   recover its altitude, while one that keeps its thrust but loses attitude control
   points that thrust the wrong way (the priority of the common autopilot mixers).
   The roll/pitch demand is scaled down only when no collective can hold it, the
   collective is then moved (clipped) into the range that keeps it feasible, and the
   yaw demand is scaled last to whatever room is left.

2. `RotorSpeedController` turns commanded speeds into voltages v_i [V]:
   v = v_ss(Omega*) + K_p (Omega* - Omega_measured), where v_ss = k_v Omega* -
   R_m Q(Omega*)/k_t is `multirotor_gym.physics.steady_voltage`, the voltage that
   holds Omega* against the aerodynamic torque at the current airspeed, and the
   proportional term speeds the motor's ~70 ms open-loop lag up to a chosen closed
   loop time constant (see the class docstring for the gain).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from multirotor_gym.physics.models import DEFAULT_MODEL, coefficient_mask
from multirotor_gym.physics.motor import steady_voltage
from multirotor_gym.physics.rotor import rotor_torque
from multirotor_gym.physics.trim import hover_speed_estimate
from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES
from multirotor_gym.vehicles.spec import VehicleSpec

__all__ = ["AllocationResult", "ControlAllocator", "RotorSpeedController", "model_coefficients"]


def model_coefficients(spec: VehicleSpec, model: str = DEFAULT_MODEL) -> dict[str, float]:
    """The spec's rotor coefficients with the ones ``model`` switches off set to zero."""
    values = spec.coefficients.to_array() * coefficient_mask(model)
    return dict(zip(COEFFICIENT_NAMES, (float(v) for v in values)))


def _max_steady_speed(spec: VehicleSpec, c_q: float) -> float:
    """Largest speed the motor holds at ``voltage_max`` in hover inflow: the positive root of
    k_v Omega + (R_m / k_t) c_q Omega^2 = v_max (c_q Omega^2 the hub torque, Eq. 15f at rest)."""
    qa = spec.R_m * c_q / spec.k_t
    return (-spec.k_v + math.sqrt(spec.k_v**2 + 4.0 * qa * spec.voltage_max)) / (2.0 * qa)


@dataclass(frozen=True)
class AllocationResult:
    """Output of `ControlAllocator`.

    Attributes:
        rotor_speed: (B, N) commanded rotor speeds [rad/s], within [idle, max].
        rotor_thrust: (B, N) per-rotor thrust the speeds give by the allocator's model [N].
        thrust: (B,) collective thrust delivered after saturation handling [N].
        moment: (B, 3) moments the commanded thrusts give by the hover model [N m]: roll
            and pitch as delivered after saturation handling; the yaw entry is the rotor
            drag-torque part only (the yaw target after the spin-up and H-force terms).
        thrust_saturated: (B,) the collective had to be moved to keep roll/pitch feasible
            (or was outside the total range).
        roll_pitch_scale: (B,) factor (<= 1) applied to the roll/pitch demand.
        yaw_scale: (B,) factor (<= 1) applied to the yaw demand.
    """

    rotor_speed: np.ndarray
    rotor_thrust: np.ndarray
    thrust: np.ndarray
    moment: np.ndarray
    thrust_saturated: np.ndarray
    roll_pitch_scale: np.ndarray
    yaw_scale: np.ndarray


class ControlAllocator:
    """Collective thrust and body moments -> rotor speeds for any rotor layout in ``spec``.

    Args:
        spec: the vehicle.
        idle_fraction: lowest commanded speed as a fraction of the hover speed. An
            idle floor keeps every rotor spinning (the rotor model is valid for
            Omega_i > 0 only, and a stopped rotor needs the full motor time constant
            to come back), at the price of some yaw/roll authority at low thrust.
        model: physics model whose coefficients the thrust curve uses.

    Attributes (all built from the spec, SI units):
        effectiveness: (4, N) matrix A mapping per-rotor thrust to [T, Mx, My, Mz].
        allocation: (N, 4) pseudo-inverse of A.
        kappa: dN/dT of one rotor at hover [N m / N] (torque/thrust slope).
        hover_speed, min_speed, max_speed: [rad/s].
        max_thrust: collective thrust at max_speed in still air [N] (read-only).
    """

    def __init__(self, spec: VehicleSpec, idle_fraction: float = 0.3, model: str = DEFAULT_MODEL) -> None:
        self.spec = spec
        self.model = model
        c = model_coefficients(spec, model)
        self._c = c
        rho, R = spec.air_density, spec.rotor_radius
        self._k2 = rho * math.pi * R**2  # rho pi R^2, the dimensional factor of Eq. 15a-c
        self._a = self._k2 * R**2 * c["CT0"]  # thrust ~ a Omega^2 ...
        self._b_hover = self._k2 * R * c["CTmu0"] * spec.nu0  # ... - b Omega (C_Tmu0 term)
        c_q = self._k2 * R**3 * c["CQ0"]  # hub torque ~ c_q Omega^2 (+ c_q1 Omega)
        c_q1 = self._k2 * R**2 * c["CQmu0"] * spec.nu0
        self.hover_speed = hover_speed_estimate(spec)
        om = self.hover_speed
        # Torque/thrust slope at hover: the yaw row of A is linearised here.
        self.kappa = (2.0 * c_q * om + c_q1) / (2.0 * self._a * om - self._b_hover)
        pos, sigma = spec.rotor_positions, spec.spin_directions
        self.effectiveness = np.stack([np.ones(spec.num_rotors), -pos[:, 1], pos[:, 0], -self.kappa * sigma])
        self.allocation = np.linalg.pinv(self.effectiveness)
        self._c_q, self._c_q1 = c_q, c_q1
        # Yaw moment per unit of h = sum sigma_i Omega_i through rotor drag, beta = dN/dOmega.
        self.yaw_drag_slope = 2.0 * c_q * om + c_q1
        self.min_speed = float(idle_fraction) * om
        self.max_speed = _max_steady_speed(spec, c_q)
        if not self.max_speed > om:
            raise ValueError(f"{spec.name}: the motor cannot hold hover speed at voltage_max")

    @property
    def max_thrust(self) -> float:
        """Largest collective thrust [N] on the allocator's hover thrust curve (Eq. 15c at
        rest, still air): N (a Omega_max^2 - b Omega_max) at `max_speed`, a and b the
        C_T0 and C_Tmu0 terms of the module doc. Read-only."""
        om = self.max_speed
        return self.spec.num_rotors * (self._a * om * om - self._b_hover * om)

    # -- yaw through rotor momentum exchange ---------------------------------------
    def drag_yaw_moment(self, rotor_speed: np.ndarray) -> np.ndarray:
        """Yaw moment (B,) [N m] of the rotor drag torques at ``rotor_speed`` (B, N) in hover
        inflow: sum_i sigma_i Q_i = -sum_i sigma_i (c_q Omega_i^2 + c_q1 Omega_i)."""
        n_i = self._c_q * rotor_speed**2 + self._c_q1 * rotor_speed
        return -(n_i @ self.spec.spin_directions)

    def yaw_drag_moment_target(self, mz_des: np.ndarray, rotor_speed: np.ndarray, response_time: float) -> np.ndarray:
        """Drag yaw moment to ask of the allocator so that the body feels ``mz_des`` (B,).

        About b3 the body feels the rotor drag torques -beta h (h = sum sigma_i Omega_i)
        *and* the reaction to spinning the rotors up, -J_z dh/dt (Eq. 25). For these
        vehicles J_z / beta is 0.15-0.3 s, so above a few rad/s the reaction dominates:
        a controller that ignores it over-drives yaw (its one-step loop gain is
        k_W J_z / beta ~ 2.6 on quad_x, a 50 Hz limit cycle). Moving h to h' within the
        rotor response time T_r gives the moment -beta h' - J_z (h' - h) / T_r; setting that
        to mz_des gives the drag moment -beta h' = (mz_des + alpha M_now) / (1 + alpha),
        alpha = J_z / (beta T_r), with M_now = -beta h the present drag moment."""
        alpha = self.spec.spin_inertia / (self.yaw_drag_slope * response_time)
        return (mz_des + alpha * self.drag_yaw_moment(rotor_speed)) / (1.0 + alpha)

    # -- thrust curve -----------------------------------------------------------
    def thrust_curve(self, v_air: np.ndarray | None, batch: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-vehicle coefficients (a, b', c0), each (B, 1), of T_i = a Omega^2 - b' Omega + c0.

        ``v_air`` (B, 3) is the body-axis air-relative velocity [m/s] (None: still air,
        the hover curve). The axial term matters: in fast forward flight the nose-down
        disk moves along its own thrust axis, w ~ -V sin(tilt) (-4.5 m/s at 15 m/s, -7 m/s
        at 18 m/s for quad_x), and the C_Tmuz term then takes 30 % / 44 % of the thrust the
        trim speeds would give at w = 0. w is clipped to [-3 nu0, nu0] only to keep the
        inverse sane far outside the model's domain (descent faster than ~nu0/2 heads for
        the vortex ring state, errata notes)."""
        c, R = self._c, self.spec.rotor_radius
        if v_air is None:
            b = np.full((batch, 1), self._b_hover)
            return np.full((batch, 1), self._a), b, np.zeros((batch, 1))
        vx = np.hypot(v_air[:, 0], v_air[:, 1])[:, None]
        w = np.clip(v_air[:, 2:3], -3.0 * self.spec.nu0, self.spec.nu0)
        b = self._b_hover + self._k2 * R * (-c["CTmux"] * vx + c["CTmuz"] * w)
        c0 = self._k2 * c["CTmux2"] * vx**2
        return np.full_like(b, self._a), b, c0

    @staticmethod
    def _speed_of_thrust(f, a, b, c0):
        """Inverse of the thrust curve on its rising branch (Omega >= b' / 2a)."""
        disc = np.maximum(b * b + 4.0 * a * (f - c0), 0.0)
        return (b + np.sqrt(disc)) / (2.0 * a)

    @staticmethod
    def _thrust_of_speed(om, a, b, c0):
        return a * om * om - b * om + c0

    # -- allocation -------------------------------------------------------------
    def __call__(
        self,
        thrust,
        moment,
        v_air: np.ndarray | None = None,
        rotor_speed: np.ndarray | None = None,
        response_time: float | None = None,
    ) -> AllocationResult:
        """Allocate ``thrust`` (B,) [N] and ``moment`` (B, 3) [N m] (body FRD) to rotor speeds.

        Args:
            v_air: optional (B, 3) body-axis air-relative velocity [m/s] for the thrust
                curve (forward-flight and axial terms).
            rotor_speed, response_time: measured speeds (B, N) [rad/s] and the time [s] the
                rotor loop takes to realise a speed change. When given, the yaw demand is
                treated as the sum of rotor drag and spin-up reaction
                (`yaw_drag_moment_target`); without them it is taken as pure drag moment."""
        thrust = np.atleast_1d(np.asarray(thrust, dtype=np.float64))
        moment = np.atleast_2d(np.asarray(moment, dtype=np.float64))
        bsz = moment.shape[0]
        thrust = np.broadcast_to(thrust, (bsz,))
        if v_air is not None:
            v_air = np.broadcast_to(np.asarray(v_air, dtype=np.float64), (bsz, 3))
        if rotor_speed is not None:
            rotor_speed = np.broadcast_to(np.asarray(rotor_speed, dtype=np.float64), (bsz, self.spec.num_rotors))
        a, b, c0 = self.thrust_curve(v_air, bsz)
        om_lo = np.maximum(self.min_speed, b / (2.0 * a))  # stay on the rising branch
        f_min = self._thrust_of_speed(om_lo, a, b, c0)  # (B, 1)
        f_max = self._thrust_of_speed(self.max_speed, a, b, c0)

        P = self.allocation  # (N, 4)
        u_t = P[:, 0]  # per-rotor thrust per newton of collective (1/N for symmetric layouts)
        d_rp = moment[:, :2] @ P[:, 1:3].T  # (B, N) roll/pitch part
        eps = 1e-9

        # 1. Largest roll/pitch scale k <= 1 for which some collective keeps every rotor in
        #    [f_min, f_max]: for every pair (i, j), (f_min - k d_i)/u_i <= (f_max - k d_j)/u_j.
        r = d_rp / u_t
        D = r[:, None, :] - r[:, :, None]  # D[b, i, j] = r_j - r_i
        C = f_max[:, :, None] / u_t[None, None, :] - f_min[:, :, None] / u_t[None, :, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(eps < D, C / np.where(eps < D, D, 1.0), np.inf)
        k = np.clip(ratio.min(axis=(1, 2)), 0.0, 1.0)
        d_rp = d_rp * k[:, None]

        # 2. Collective clipped into the range that the (scaled) roll/pitch demand leaves.
        t_lo = ((f_min - d_rp) / u_t).max(axis=1)
        t_hi = ((f_max - d_rp) / u_t).min(axis=1)
        t_cmd = np.clip(thrust, t_lo, np.maximum(t_lo, t_hi))
        f0 = t_cmd[:, None] * u_t + d_rp

        # 3. Yaw target: the rotor drag moment that, with the spin-up reaction of getting
        #    there, gives the body the asked yaw moment.
        mz = moment[:, 2]
        if rotor_speed is not None and response_time is not None:
            mz = self.yaw_drag_moment_target(mz, rotor_speed, response_time)
        d_y = mz[:, None] * P[:, 3]

        # 4. Yaw gets what room is left: largest s in [0, 1] with f0 + s d_y inside the box.
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(d_y > eps, (f_max - f0) / d_y, np.where(d_y < -eps, (f_min - f0) / d_y, np.inf))
        s = np.clip(room.min(axis=1), 0.0, 1.0)
        f = np.clip(f0 + s[:, None] * d_y, f_min, f_max)

        om = np.clip(self._speed_of_thrust(f, a, b, c0), om_lo, self.max_speed)
        wrench = f @ self.effectiveness.T  # what the commanded thrusts give by the (hover) model
        return AllocationResult(
            rotor_speed=om,
            rotor_thrust=f,
            thrust=wrench[:, 0],
            moment=wrench[:, 1:],
            thrust_saturated=np.abs(t_cmd - thrust) > 1e-6 * (1.0 + np.abs(thrust)),
            roll_pitch_scale=k,
            yaw_scale=s,
        )


class RotorSpeedController:
    """Commanded rotor speeds -> motor voltages: steady-state feed-forward + P loop on speed.

    v_i = v_ss,i(Omega*_i) + K_p (Omega*_i - Omega_i), clipped to [voltage_min, voltage_max].

    Gain choice. The motor with its rotor (Eq. 17) is a first-order lag
    J_z dOmega/dt = -D (Omega - Omega_ss(v)) with D = k_t k_v / R_m - dQ/dOmega
    (open-loop time constant J_z / D, ~72 ms for quad_x, ~23 ms for quad_x_10in).
    The voltage is held for one control period T (zero-order hold), so per period the
    speed error decays by phi = exp(-D T / J_z); with the P term it decays by
    z = phi - (1 - phi) L, where L = K_p k_t / (R_m D) is the dimensionless loop gain.
    We choose the closed-loop decay z = exp(-T / tau) for a target time constant
    ``time_constant`` (default 12 ms, about 6x faster than quad_x's motor and well inside
    the stability limit L < (1 + phi) / (1 - phi)), which gives
    K_p = (phi - z) / (1 - phi) * R_m D / k_t [V s/rad]; a vehicle whose motor is
    already faster than the target gets K_p = 0. ~12 ms keeps the actuator lag well
    below the attitude loop (~50 ms), which is what matters for the cascade.

    Args:
        spec: the vehicle. control_hz: rate at which voltages are recomputed [Hz].
        time_constant: target closed-loop speed time constant [s].
        model: physics model used for the aerodynamic torque Q in the feed-forward.
    """

    def __init__(
        self, spec: VehicleSpec, control_hz: float = 100.0, time_constant: float = 0.012, model: str = DEFAULT_MODEL
    ) -> None:
        self.spec = spec
        self.model = model
        dt = 1.0 / float(control_hz)
        om_h = hover_speed_estimate(spec)
        n = spec.num_rotors
        # dQ/dOmega at hover by a central difference of the simulator's own torque model.
        h = 1e-3 * om_h
        q_plus, q_minus = (
            rotor_torque(spec, np.zeros(3), np.zeros(3), np.full(n, om_h + s), model)[0] for s in (h, -h)
        )
        dq = (q_plus - q_minus) / (2.0 * h)
        self.damping = spec.k_t * spec.k_v / spec.R_m - dq  # D [N m s / rad]
        self.open_loop_time_constant = spec.spin_inertia / self.damping
        phi = math.exp(-dt / self.open_loop_time_constant)
        z = math.exp(-dt / float(time_constant))
        loop_gain = max(0.0, (phi - z) / (1.0 - phi))
        self.loop_gain = loop_gain
        self.kp = loop_gain * spec.R_m * self.damping / spec.k_t  # [V s / rad]

    def __call__(self, speed_cmd: np.ndarray, speed: np.ndarray, v_air: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Voltages (B, N) [V] for commanded speeds ``speed_cmd`` (B, N) given the measured
        speeds ``speed`` (B, N), body air-relative velocity ``v_air`` (B, 3) [m/s] and body
        rates ``omega`` (B, 3) [rad/s] (the last two set the aerodynamic load torque)."""
        torque = rotor_torque(self.spec, v_air, omega, speed_cmd, self.model)
        v = steady_voltage(self.spec, speed_cmd, torque) + self.kp * (speed_cmd - speed)
        return np.clip(v, self.spec.voltage_min, self.spec.voltage_max)
