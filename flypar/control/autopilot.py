"""One drone's own flight controller: the attitude and body-rate loops of a PX4-like autopilot.

A real flying parallel robot is built from drones that run their own firmware; the
offboard computer (flypar's cascade, at :attr:`Offboard.outer_rate`) streams each of
them a :class:`Setpoint`. The firmware closes, on its own clock:

* the **attitude loop** (``attitude_rate``, Hz): P on the quaternion error with the tilt
  first and the yaw after it (PX4's ``AttitudeControl``: the reduced attitude that tilts
  the thrust axis onto the desired one, then a share ``K_yaw / K_roll`` of the rotation
  about that axis), giving a body-rate setpoint ``ω_sp = K ⊙ 2 vec(q_e)`` (+ the
  setpoint's rate feedforward);
* the **body-rate loop** (``rate_loop_rate``, Hz): PID on the gyro's rates, low-passed
  (2nd-order Butterworth at ``gyro_cutoff_hz``), with the D term on the measured rate's
  derivative, low-passed at ``d_cutoff_hz``: ``τ = I ⊙ (K_P e − K_D ω̇_f) + ∫ I ⊙ K_I e``
  (+ the setpoint's torque feedforward), the integral bounded by ``integrator_limit``
  (N·m) and the yaw torque by ``yaw_torque_limit`` (N·m);
* its **mixer**: thrust and torques to the four rotor forces, the yaw moment giving way
  first when they do not fit (:meth:`~flypar.robot.allocation.Mixer.yaw_gives_way`); the
  rotors clip what still does not.

The rotors then lag (``RobotParams.rotor_time_constant``, in the plant). Gains are in
physical units on ``inertia``, the inertia the firmware is tuned for (by default the
assembled robot's, each drone's share, from Pinocchio at the start pose:
:func:`tuned_inertia`). docs/autopilot.md maps them onto PX4's normalised gains and
gives the sources of the defaults.

This module is the readable reference; ``flypar/cpp/control/autopilot.hpp`` runs the same
loops in the compiled engine and ``tests/test_autopilot.py`` holds the two equal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..config import TomlSettings
from ..errors import ParameterError
from ..robot.allocation import Mixer
from ..robot.params import RobotParams
from .filters import FilteredDerivative, LowPass

#: Relative tolerance of the rate rule: 333.333 Hz is 1000/3 Hz, three ticks of 1 ms.
RATE_TOLERANCE = 1e-5
#: The command levels an autopilot accepts from the offboard computer (``Setpoint.level``).
SETPOINT_LEVELS = ("attitude", "rates", "torque")


def _triple(name: str, value, positive: bool = False) -> tuple[float, float, float]:
    """``value`` as three finite, non-negative (or positive) floats, else a ParameterError."""
    values: tuple = ()
    if isinstance(value, (list, tuple, np.ndarray)) and all(
        isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)
        for v in value
    ):
        values = tuple(float(v) for v in value)
    if len(values) != 3 or not all(np.isfinite(v) for v in values):
        raise ParameterError(name, value, "must be three finite numbers (roll, pitch, yaw)")
    if any(v < 0.0 or (positive and v == 0.0) for v in values):
        raise ParameterError(name, value, "must be positive" if positive else "must be ≥ 0")
    return values


def ticks_per_period(name: str, rate_hz: float, dt: float) -> int:
    """The ticks of ``dt`` (s) in one period of ``rate_hz``; a ParameterError unless that is
    a whole number ≥ 1 (the rule of every rate: it divides the plant's 1/dt exactly)."""
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float)):
        raise ParameterError(name, rate_hz, "must be a rate in Hz")
    if not (np.isfinite(rate_hz) and rate_hz > 0.0):
        raise ParameterError(name, rate_hz, "must be a positive rate (Hz)")
    ticks = round(1.0 / (rate_hz * dt))
    if ticks < 1 or abs(ticks * rate_hz * dt - 1.0) > RATE_TOLERANCE:
        base = 1.0 / dt
        below = max(1, int(base / rate_hz))
        near = sorted({below, below + 1})
        raise ParameterError(
            name,
            rate_hz,
            f"must divide the control rate {base:g} Hz a whole number of times "
            f"(1000, 500, 250, 200, 125, 100, 50, ... Hz); the nearest are "
            + " and ".join(_rate_name(base, n) for n in reversed(near)),
        )
    return int(ticks)


def _rate_name(base: float, ticks: int) -> str:
    """``base / ticks`` Hz as a user can type it: 500 Hz, or 333.333 Hz (1000/3)."""
    rate = base / ticks
    if abs(rate - round(rate)) < 1e-9:
        return f"{rate:g} Hz"
    return f"{rate:.6g} Hz ({base:g}/{ticks})"


@dataclass(frozen=True)
class AutopilotSettings(TomlSettings):
    """The firmware of each drone: its loops' rates and gains, its gyro's filters.

    Defaults are PX4's (v1.14, multicopter), mapped onto physical units on the tuned
    inertia (docs/autopilot.md). The rates must divide the 1 kHz control rate.
    """

    toml_title = "flypar autopilot: each drone's attitude and body-rate loops"

    attitude_rate: float = 250.0
    """Rate (Hz) of the attitude loop (PX4 runs it at the attitude estimate's rate)."""
    rate_loop_rate: float = 500.0
    """Rate (Hz) of the body-rate loop and the gyro (PX4: IMU_GYRO_RATEMAX = 400 Hz; 500 Hz
    is the nearest rate that divides 1 kHz)."""
    attitude_gain: tuple[float, float, float] = (6.5, 6.5, 2.8)
    """K (1/s) of the attitude loop, roll, pitch, yaw (MC_ROLL_P, MC_PITCH_P, MC_YAW_P)."""
    rate_p: tuple[float, float, float] = (40.0, 40.0, 40.0)
    """K_P (1/s) of the rate loop: angular acceleration per rate error, on ``inertia``. With
    rotors that lag 30 ms it cannot go much higher: at 120/s the loop oscillates through the
    rotors' lag and the run diverges (docs/autopilot.md)."""
    rate_i: tuple[float, float, float] = (600.0, 600.0, 20.0)
    """K_I (1/s²) of the rate loop. A free-flying drone needs little (PX4's K_I / K_P is
    1.3/s); here each drone carries the chain's load torque, which changes along the
    path, and only the integral holds it at the ``attitude`` level: K_I / K_P = 15/s."""
    rate_d: tuple[float, float, float] = (0.6, 0.6, 0.0)
    """K_D (–) of the rate loop, on the measured rate's derivative; none on yaw (PX4's
    MC_YAWRATE_D is 0: a yaw D on a noisy gyro drives the rotors to their limits)."""
    integrator_limit: tuple[float, float, float] = (2.0, 2.0, 0.12)
    """Bound (N·m) of each axis's integral. PX4's is 30 % of the torque range (MC_RR_INT_LIM
    0.3); a drone here carries up to 1.4 N·m of the chain's load on its roll axis, 47 % of
    its 3 N·m: the default is two thirds of it on roll and pitch, 30 % of the yaw range."""
    yaw_torque_limit: float = 0.3
    """Bound (N·m) of the yaw torque (PX4 limits the yaw's share of the mixer)."""
    max_rates: tuple[float, float, float] = (3.84, 3.84, 3.49)
    """Bound (rad/s) of the body-rate setpoint (MC_ROLLRATE_MAX 220°/s, MC_PITCHRATE_MAX,
    MC_YAWRATE_MAX 200°/s)."""
    gyro_cutoff_hz: float = 40.0
    """Cut-off (Hz) of the gyro's 2nd-order low-pass (IMU_GYRO_CUTOFF)."""
    d_cutoff_hz: float = 20.0
    """Cut-off (Hz) of the D term's 2nd-order low-pass (IMU_DGYRO_CUTOFF)."""
    gyro_noise: float = 0.005
    """Std (rad/s) of the gyro's white noise, per axis and sample."""
    gyro_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The gyro's constant bias (rad/s), body x, y, z (both drones)."""
    inertia: tuple[float, ...] | None = None
    """The inertia (kg·m²) the rate loop is tuned for, per drone and axis: six numbers
    (drone 1's roll, pitch, yaw, drone 2's), or ``None``: the assembled robot's, each
    drone's share, at the start pose (:func:`tuned_inertia`)."""

    def __post_init__(self) -> None:
        for name in ("attitude_rate", "rate_loop_rate", "gyro_cutoff_hz", "d_cutoff_hz"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(name, value, "must be a number (Hz)")
            if not (np.isfinite(value) and value > 0.0):
                raise ParameterError(name, value, "must be positive (Hz)")
            object.__setattr__(self, name, float(value))
        for name in ("attitude_gain", "rate_p", "max_rates"):
            object.__setattr__(self, name, _triple(name, getattr(self, name), positive=True))
        for name in ("rate_i", "rate_d", "integrator_limit"):
            object.__setattr__(self, name, _triple(name, getattr(self, name)))
        values = self.gyro_bias
        ok = isinstance(values, (list, tuple, np.ndarray)) and len(values) == 3
        if not ok or not all(
            isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) and np.isfinite(v)
            for v in values
        ):
            raise ParameterError("gyro_bias", values, "must be three finite numbers (rad/s)")
        object.__setattr__(self, "gyro_bias", tuple(float(v) for v in values))
        for name in ("gyro_noise", "yaw_torque_limit"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(name, value, "must be a number")
            if not (np.isfinite(value) and value >= 0.0):
                raise ParameterError(name, value, "must be a non-negative number")
            object.__setattr__(self, name, float(value))
        if self.rate_loop_rate < self.attitude_rate:
            raise ParameterError(
                "rate_loop_rate",
                self.rate_loop_rate,
                f"must be at least the attitude loop's rate ({self.attitude_rate:g} Hz)",
            )
        for name in ("gyro_cutoff_hz", "d_cutoff_hz"):
            if getattr(self, name) >= self.rate_loop_rate / 2.0:
                raise ParameterError(
                    name,
                    getattr(self, name),
                    "must be below the rate loop's Nyquist frequency "
                    f"({self.rate_loop_rate / 2:g} Hz)",
                )
        # a loop slower than the one it drives is not a cascade: it oscillates or diverges
        for axis, (k_att, k_p) in enumerate(zip(self.attitude_gain, self.rate_p, strict=True)):
            if k_att > 0.5 * k_p:
                raise ParameterError(
                    "attitude_gain",
                    self.attitude_gain,
                    f"the {('roll', 'pitch', 'yaw')[axis]} attitude gain {k_att:g}/s must be at "
                    f"most half its rate loop's K_P ({k_p:g}/s): the attitude loop would be as "
                    "fast as the rate loop it drives, and the autopilot unstable",
                )
            if k_p / self.rate_loop_rate > 0.5:
                raise ParameterError(
                    "rate_p",
                    self.rate_p,
                    f"K_P = {k_p:g}/s at {self.rate_loop_rate:g} Hz: more than half the "
                    "loop's rate per second, its sampled loop oscillates (unstable at twice)",
                )
        if self.inertia is not None:
            ok = isinstance(self.inertia, (list, tuple, np.ndarray)) and all(
                isinstance(v, (int, float, np.floating)) and not isinstance(v, bool)
                for v in self.inertia
            )
            if not ok:
                raise ParameterError(
                    "inertia", self.inertia, "must be six positive numbers (kg·m²), or left out"
                )
            values = np.asarray(self.inertia, dtype=float)
            if values.shape != (6,) or not np.all(np.isfinite(values)) or np.any(values <= 0):
                raise ParameterError(
                    "inertia", self.inertia, "must be six positive numbers (kg·m²) or None"
                )
            object.__setattr__(self, "inertia", tuple(float(v) for v in values))


@dataclass(frozen=True)
class Setpoint:
    """What the offboard computer sends one drone, in flypar's frames (docs/autopilot.md).

    ``level`` says which fields the autopilot uses (:data:`SETPOINT_LEVELS`):
    ``"attitude"``: ``attitude`` and ``thrust`` (MAVLink SET_ATTITUDE_TARGET with the body
    rates ignored); ``"rates"``: also ``body_rates``, the feedforward of the attitude loop;
    ``"torque"``: ``thrust`` and ``torque`` (PX4's VehicleThrustSetpoint and
    VehicleTorqueSetpoint), the autopilot's loops bypassed.
    """

    level: str
    attitude: np.ndarray
    """(4,) unit quaternion (w, x, y, z) of the desired orientation, body (x forward, z along
    the thrust) to world (z up)."""
    body_rates: np.ndarray
    """(3,) body rates (rad/s), body frame: the attitude loop's feedforward."""
    thrust: float
    """Collective thrust (N) along body z."""
    torque: np.ndarray
    """(3,) body torques (N·m) at the drone's CoM."""


def quaternion_wxyz(rotation: np.ndarray) -> np.ndarray:
    """The unit quaternion (4,) (w, x, y, z) of a rotation matrix (3, 3), w ≥ 0."""
    x, y, z, w = pin.Quaternion(rotation).coeffs()
    q = np.array([w, x, y, z])
    return -q if w < 0.0 else q


def body_rates(roll: float, pitch: float, yaw: float, rpy_rates: np.ndarray) -> np.ndarray:
    """Body angular velocity (3,) (rad/s) of an orientation Rz(yaw) Ry(pitch) Rx(roll)
    moving at ``rpy_rates`` (3,) = (roll, pitch, yaw rates), by Pinocchio's rpy Jacobian."""
    J = pin.rpy.computeRpyJacobian(np.array([roll, pitch, yaw]), pin.LOCAL)
    return J @ rpy_rates


class Gyro:
    """One drone's rate gyro: true body rates + a constant bias + white noise (seeded)."""

    def __init__(self, settings: AutopilotSettings, seed) -> None:
        self.bias = np.array(settings.gyro_bias)
        self.noise = settings.gyro_noise
        self._rng = np.random.default_rng(seed)

    def measure(self, rates: np.ndarray) -> np.ndarray:
        """The reading (3,) (rad/s) of the true body ``rates`` (3,)."""
        reading = rates + self.bias
        if self.noise > 0.0:
            reading = reading + self.noise * self._rng.standard_normal(3)
        return reading


class Autopilot:
    """One drone's firmware: attitude loop, body-rate loop and mixer, each on its own clock.

    Call :meth:`step` once per control period ``dt`` (the plant's 1 ms) with the drone's
    attitude, its gyro's reading and the setpoint it holds; it returns the four rotor
    forces (N) it commands, which it holds between its rate loop's updates.

    Parameters
    ----------
    settings : AutopilotSettings
    params : RobotParams
        The drone's mixer (arm, yaw coefficient, rotor limits).
    inertia : (3,) array
        The inertia (kg·m²) its rate loop is tuned for, roll, pitch, yaw.
    dt : float
        The control period (s); both loops' rates must divide ``1/dt``.
    """

    def __init__(
        self, settings: AutopilotSettings, params: RobotParams, inertia, dt: float
    ) -> None:
        self.settings = s = settings
        self.mixer = Mixer(params)
        self.inertia = np.asarray(inertia, dtype=float)
        self.attitude_ticks = ticks_per_period("attitude_rate", s.attitude_rate, dt)
        self.rate_ticks = ticks_per_period("rate_loop_rate", s.rate_loop_rate, dt)
        self.rate_dt = self.rate_ticks * dt
        self._yaw_weight = s.attitude_gain[2] / s.attitude_gain[0]
        # the yaw's gain on the reduced target, whose yaw is only the weight's share of the
        # error: K_yaw / w, so that a small yaw error still turns at K_yaw (as PX4 has it)
        self._k_att = np.array([*s.attitude_gain[:2], s.attitude_gain[2] / self._yaw_weight])
        self._k_p, self._k_i, self._k_d = np.array(s.rate_p), np.array(s.rate_i), np.array(s.rate_d)
        self._limit = np.array(s.integrator_limit)
        self._max_rates = np.array(s.max_rates)
        self._gyro_filter = LowPass(2, s.gyro_cutoff_hz, s.rate_loop_rate, 3)
        self._d_filter = FilteredDerivative(2, s.d_cutoff_hz, self.rate_dt, 3)
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first tick (filters unstarted, integrals zero)."""
        self.k = 0
        self.rate_setpoint = np.zeros(3)
        """(3,) body-rate setpoint (rad/s) the attitude loop last gave."""
        self.integral = np.zeros(3)
        """(3,) the rate loop's integral (N·m)."""
        self.rates = np.zeros(3)
        """(3,) the filtered gyro rates (rad/s) of the last rate-loop update."""
        self.torque = np.zeros(3)
        """(3,) the torque (N·m) the rate loop last gave (or the setpoint's, at ``torque``)."""
        self.rotor_forces = np.zeros(4)
        """(4,) the rotor forces (N) the mixer last gave, held."""
        self._started = False

    def step(self, attitude: np.ndarray, gyro: np.ndarray, setpoint: Setpoint) -> np.ndarray:
        """One control period: the loops whose period falls on it, then the rotor forces (4,).

        ``attitude``: the drone's orientation, body to world (3, 3), as its attitude
        estimate has it; ``gyro``: the gyro's reading (3,) (rad/s), used on the rate loop's
        ticks.
        """
        k = self.k
        self.k += 1
        if setpoint.level == "torque":
            if k % self.rate_ticks == 0:
                self._filter_gyro(gyro)  # the rate loop is bypassed, its gyro still filtered
                self.torque = np.asarray(setpoint.torque, dtype=float).copy()
                self.rotor_forces = self.mix(setpoint.thrust, self.torque)
            return self.rotor_forces
        if k % self.attitude_ticks == 0:
            feedforward = setpoint.body_rates if setpoint.level == "rates" else None
            self.rate_setpoint = self.attitude_loop(attitude, setpoint.attitude, feedforward)
        if k % self.rate_ticks == 0:
            self.torque = self.rate_loop(gyro, self.rate_setpoint)
            self.rotor_forces = self.mix(setpoint.thrust, self.torque)
        return self.rotor_forces

    def attitude_loop(self, attitude: np.ndarray, desired: np.ndarray, feedforward=None):
        """The body-rate setpoint (3,) (rad/s) that turns ``attitude`` (3, 3) towards the
        ``desired`` quaternion (4,) (w, x, y, z), the tilt first (module docstring)."""
        q = pin.Quaternion(attitude)
        w, x, y, z = desired
        q_d = pin.Quaternion(w, x, y, z)
        q_d.normalize()
        e_z, e_z_d = attitude[:, 2], q_d.toRotationMatrix()[:, 2]
        # the reduced attitude: the current one, its thrust axis turned onto the desired one
        q_red = pin.Quaternion.FromTwoVectors(e_z, e_z_d) * q
        # the rest is a rotation about that axis: take the yaw weight's share of it
        mix = q_red.conjugate() * q_d
        mw, mz = float(np.clip(mix.w, -1.0, 1.0)), float(np.clip(mix.z, -1.0, 1.0))
        if mw < 0.0:
            mw, mz = -mw, -mz
        half = self._yaw_weight * np.arctan2(mz, mw)
        q_target = q_red * pin.Quaternion(np.cos(half), 0.0, 0.0, np.sin(half))
        error = q.conjugate() * q_target
        sign = 1.0 if error.w >= 0.0 else -1.0
        rates = self._k_att * (2.0 * sign * np.array([error.x, error.y, error.z]))
        if feedforward is not None:
            rates = rates + feedforward
        return np.clip(rates, -self._max_rates, self._max_rates)

    def rate_loop(self, gyro: np.ndarray, rate_setpoint: np.ndarray) -> np.ndarray:
        """The torque (3,) (N·m) of the PID on the filtered gyro (module docstring)."""
        acceleration = self._filter_gyro(gyro)
        error = rate_setpoint - self.rates
        integral = self.integral + self.inertia * self._k_i * error * self.rate_dt
        self.integral = np.clip(integral, -self._limit, self._limit)
        torque = self.inertia * (self._k_p * error - self._k_d * acceleration) + self.integral
        limit = self.settings.yaw_torque_limit
        torque[2] = min(limit, max(-limit, torque[2]))
        return torque

    def _filter_gyro(self, gyro: np.ndarray) -> np.ndarray:
        """Filter a gyro reading into :attr:`rates`; return the D term's filtered ω̇ (3,)."""
        if not self._started:
            self._gyro_filter.reset(gyro)
            self._d_filter.reset(gyro)
            self._started = True
        self.rates = self._gyro_filter(gyro)
        return self._d_filter(self.rates)[0]

    def mix(self, thrust: float, torque: np.ndarray) -> np.ndarray:
        """The four rotor forces (4,) (N) of the collective ``thrust`` and the body ``torque``,
        the yaw giving way first when they do not fit the rotor limits; the rotors (the
        plant) clip what still does not, and the run's summary counts it."""
        forces = self.mixer.inverse @ np.array([thrust, torque[0], torque[1], torque[2]])
        both = np.concatenate([forces, forces])  # the mixer's methods take both drones
        return self.mixer.yaw_gives_way(both)[:4]


def tuned_inertia(terms) -> np.ndarray:
    """The inertia (6,) (kg·m²) each drone's rate loop is tuned for, from a tick's ``terms``
    (:func:`flypar.robot.dynamics.tick_terms`) at the start pose: drone i's roll carries
    ``1 / (∂φ̈_i/∂τ_ix)``, its own roll's apparent inertia; pitch and yaw, shared through
    the chain, are driven by both drones, so each carries ``1 / (∂θ̈/∂τ_1y + ∂θ̈/∂τ_2y)``
    (and so for ψ with τ_z): the assembled robot's, halved."""
    A = terms.A_tau  # q̈_a = [ψ̈, θ̈, φ̈1, φ̈2] per unit of τ (6,), eq. (17)
    roll = (1.0 / A[2, 0], 1.0 / A[3, 3])
    pitch = 1.0 / (A[1, 1] + A[1, 4])
    yaw = 1.0 / (A[0, 2] + A[0, 5])
    return np.array([roll[0], pitch, yaw, roll[1], pitch, yaw])
