"""The cascade split at the drones: flypar's controller offboard, each drone's autopilot on board.

In the autopilot mode the state estimator and the cascade (:mod:`flypar.control.cascade`)
run on the offboard computer at :attr:`Offboard.outer_rate`; each period they send every
drone a :class:`~flypar.control.autopilot.Setpoint` from the same tick's output:

* the attitude ``Rz(ψ^d) Ry(u_θ) Rx(u_φi)`` (eq. 20, 25) as a quaternion;
* the body rates of that attitude's reference, ``J_rpy (u̇_φi, u̇_θ, ψ̇^d)`` (the attitude
  loop's feedforward, eq. 27's q̇_a^d);
* the collective thrust and the body torques of the rotor forces the cascade commands
  (eq. 22/29 and 28, led when the rotors lag): at the ``torque`` level they are the
  command, at the others the thrust alone is.

Each drone's :class:`~flypar.control.autopilot.Autopilot` then flies them at its own
rates (docs/autopilot.md). The direct mode (no autopilot: the cascade's rotor forces at
1 kHz, eq. 27-28) is the default.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import ParameterError
from ..robot.model import PHI1, PHI2, PSI, THETA
from .autopilot import (
    SETPOINT_LEVELS,
    Autopilot,
    AutopilotSettings,
    Gyro,
    Setpoint,
    body_rates,
    quaternion_wxyz,
    ticks_per_period,
)
from .cascade import ATTITUDE_FEEDFORWARDS
from .estimator import rate_gain

#: Smallest measurement std (m or rad) the offboard estimator's gains are computed with:
#: noise-free sensors are taken as 1 µm (µrad) ones. Below it the steady-state filter is
#: deadbeat, its rate the last outer period's difference, which carries the sampled dynamics
#: into the loops: at 100 or 50 Hz the rolls then oscillate and the square diverges
#: (docs/autopilot.md, "The outer rate").
OFFBOARD_STD_FLOOR = 1e-6
#: Lowest outer rate (Hz): the cascade's reference feedforward is filtered at 10 Hz, which
#: the outer rate must sample (25 Hz is the lowest that divides 1 kHz above 20 Hz).
OUTER_RATE_MIN = 25.0
#: Oldest measurement (s) an update takes: an older one is not a measurement of now.
MEASUREMENT_AGE_MAX = 1.0
#: Time constant (s) of the estimate of the gyros' bias: the crossover of a complementary
#: filter, below about 1/(2π · 0.1 s) = 1.6 Hz the rates follow the positions' updates, above
#: it the gyros. With a 0.01 rad/s bias, 1 s let it through (3.5 mm at 100 Hz against 1.3
#: without a bias), 0.1 s does not (1.4 mm) (docs/autopilot.md, "The drones' gyros").
GYRO_BIAS_TIME = 0.1
#: Largest body rate (rad/s) a gyro reads (2000 °/s, a MEMS gyro's range).
GYRO_RANGE = 35.0


@dataclass(frozen=True)
class Offboard:
    """The autopilot mode: the cascade offboard at ``outer_rate``, the drones' firmware on board.

    Parameters
    ----------
    outer_rate : float
        Rate (Hz) of the offboard estimator and cascade, and of the setpoint stream; it must
        divide the 1 kHz control rate (250, 200, 125, 100, 50, ... Hz).
    setpoints : {"torque", "rates", "attitude"}
        The command level (:data:`~flypar.control.autopilot.SETPOINT_LEVELS`).
    autopilot : AutopilotSettings
        Each drone's firmware.
    lead : bool
        At the ``attitude`` level, lead the attitude by the reference's body rates over the
        attitude loop's time constant (:func:`drone_setpoints`).
    attitude_feedforward : {"reference", "measured"} or None
        The cascade's attitude feedforward in this mode (:class:`ControllerSettings`'s):
        ``"reference"`` by default, since at 50–250 Hz the paper's filtered derivatives of
        the measured rolls carry the outer loop's sampling into the feedforward
        (docs/autopilot.md); ``None``: the controller settings' own.
    fuse_gyros : bool
        The estimator corrects the drones' roll rates and the robot's pitch and yaw rates
        with the drones' gyros (their telemetry) each outer period (:func:`gyro_rates`).
    """

    outer_rate: float = 250.0
    setpoints: str = "torque"
    autopilot: AutopilotSettings = field(default_factory=AutopilotSettings)
    lead: bool = True
    attitude_feedforward: str | None = "reference"
    fuse_gyros: bool = True

    def __post_init__(self) -> None:
        for name in ("lead", "fuse_gyros"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(name, getattr(self, name), "must be True or False")
        if self.setpoints not in SETPOINT_LEVELS:
            raise ParameterError("setpoints", self.setpoints, f"must be one of {SETPOINT_LEVELS}")
        if not isinstance(self.autopilot, AutopilotSettings):
            raise ParameterError("autopilot", self.autopilot, "must be a flypar.AutopilotSettings")
        if self.attitude_feedforward not in (None, *ATTITUDE_FEEDFORWARDS):
            raise ParameterError(
                "attitude_feedforward",
                self.attitude_feedforward,
                f"must be one of {ATTITUDE_FEEDFORWARDS} or None",
            )
        ticks_per_period("outer_rate", self.outer_rate, 1e-3)
        if self.outer_rate < OUTER_RATE_MIN:
            raise ParameterError(
                "outer_rate",
                self.outer_rate,
                f"must be at least {OUTER_RATE_MIN:g} Hz: the cascade's 10 Hz reference "
                "feedforward filter must be sampled above its Nyquist rate",
            )
        if self.outer_rate > self.autopilot.rate_loop_rate:
            raise ParameterError(
                "outer_rate",
                self.outer_rate,
                f"must be at most the autopilot's rate loop ({self.autopilot.rate_loop_rate:g} Hz)",
            )
        object.__setattr__(self, "outer_rate", float(self.outer_rate))

    def ticks(self, dt: float) -> int:
        """Control periods ``dt`` (s) per outer period."""
        return ticks_per_period("outer_rate", self.outer_rate, dt)


def drone_setpoints(out, mixer, level: str, attitude_gain=None) -> tuple[Setpoint, Setpoint]:
    """Both drones' setpoints of one cascade tick's :class:`~flypar.control.ControlOutput`
    ``out``, with the robot's ``mixer`` (the thrusts and torques of its rotor forces).

    At the ``attitude`` level, with the autopilots' ``attitude_gain`` (3,) (1/s), the
    attitude is led by the reference's body rates over the attitude loop's time constant:
    ``R_sp = R^d exp(ω^d ⊘ K)``, so that the attitude loop's P term asks for ω^d when the
    drone is on its reference (the feedforward the ``rates`` level sends explicitly)."""
    psi, theta = out.attitude_desired[0], out.attitude_desired[1]
    rate = out.attitude_rate_desired  # [ψ̇, θ̇, φ̇1, φ̇2]
    wrenches = out.rotor_forces.reshape(2, 4) @ mixer.matrix.T  # [f_z, τx, τy, τz] each
    setpoints = []
    for i in range(2):
        roll = out.attitude_desired[2 + i]
        rotation = pin.rpy.rpyToMatrix(roll, theta, psi)  # Rz(ψ) Ry(θ) Rx(φi)
        omega = body_rates(roll, theta, psi, np.array([rate[2 + i], rate[1], rate[0]]))
        if level == "attitude" and attitude_gain is not None:
            rotation = rotation @ pin.exp3(omega / np.asarray(attitude_gain))
        setpoints.append(
            Setpoint(
                level,
                quaternion_wxyz(rotation),
                omega,
                float(wrenches[i, 0]),
                wrenches[i, 1:].copy(),
            )
        )
    return setpoints[0], setpoints[1]


def gyro_rates(q9: np.ndarray, readings: np.ndarray) -> np.ndarray:
    """The rates of q9 (9,) (rad/s) that both drones' gyro ``readings`` (2, 3) (body rates,
    rad/s) measure at the attitudes of ``q9``: φ̇1 and φ̇2, and θ̇ and ψ̇ as the mean of the
    two drones'; NaN for the coordinates the gyros do not measure. Drone i's body rates are
    ``J_rpy(φi, θ, ψ) (φ̇i, θ̇, ψ̇)``, solved for the three."""
    rates = np.full(9, np.nan)
    pitch_yaw = np.zeros(2)
    for i, roll in enumerate((PHI1, PHI2)):
        J = pin.rpy.computeRpyJacobian(np.array([q9[roll], q9[THETA], q9[PSI]]), pin.LOCAL)
        solved = np.linalg.solve(J, readings[i])
        rates[roll] = solved[0]
        pitch_yaw += 0.5 * solved[1:]
    rates[THETA], rates[PSI] = pitch_yaw
    return rates


def drone_attitude(q9: np.ndarray, i: int) -> np.ndarray:
    """Drone ``i``'s orientation (3, 3), body to world: Rz(ψ) Ry(θ) Rx(φi) (docs/model.md)."""
    return pin.rpy.rpyToMatrix(q9[(PHI1, PHI2)[i]], q9[THETA], q9[PSI])


def drone_body_rates(q9: np.ndarray, v9: np.ndarray, i: int) -> np.ndarray:
    """Drone ``i``'s body angular velocity (3,) (rad/s) at the state (q9, v9)."""
    roll = (PHI1, PHI2)[i]
    return body_rates(q9[roll], q9[THETA], q9[PSI], v9[[roll, THETA, PSI]])


class Drones:
    """Both drones' autopilots and gyros, fed each control period in the simulated loop."""

    def __init__(
        self,
        offboard: Offboard,
        params,
        inertia: np.ndarray,
        dt: float,
        seed: int,
        autopilot: type = Autopilot,
    ) -> None:
        s = offboard.autopilot
        self.offboard = offboard
        self.level = offboard.setpoints
        self.ticks = offboard.ticks(dt)
        # each drone's firmware: the reference, or the kernel's (flypar.engine.CompiledAutopilot)
        self.autopilots = [autopilot(s, params, inertia[3 * i : 3 * i + 3], dt) for i in range(2)]
        # each gyro's stream: its own, and not the pose sensor's (seed, "GYRO", drone)
        self.gyros = [Gyro(s, [seed, 0x4759524F, i]) for i in range(2)]
        self.setpoints: tuple[Setpoint, Setpoint] | None = None
        self.readings = np.zeros((2, 3))
        """(2, 3) the gyros' last readings (rad/s)."""
        self.read = False
        """Whether the gyros have been read yet."""
        self.read_at = 0
        """The tick the gyros were last read at."""
        self._tick = 0
        self._sum, self._count = np.zeros(8), 0

    def due(self, k: int) -> bool:
        """Whether tick ``k`` starts an outer period (the offboard computer runs)."""
        return k % self.ticks == 0

    def send(self, setpoints: tuple[Setpoint, Setpoint]) -> None:
        """The offboard computer's setpoints, held until the next."""
        self.setpoints = setpoints
        self._sum[:], self._count = 0.0, 0

    def reported_forces(self) -> np.ndarray | None:
        """The mean rotor forces (8,) (N) the autopilots commanded since the last setpoints
        (their actuator telemetry), or None before the first period ends. At the attitude
        and rates levels the estimator predicts with these: the cascade's own torques are
        not what the autopilots applied."""
        if self.level == "torque" or self._count == 0:
            return None
        return self._sum / self._count

    def step(self, q9: np.ndarray, v9: np.ndarray) -> np.ndarray:
        """One control period of both autopilots at the true state: the rotor forces (8,)."""
        forces = np.empty(8)
        for i, (autopilot, gyro) in enumerate(zip(self.autopilots, self.gyros, strict=True)):
            if autopilot.k % autopilot.rate_ticks == 0:  # the gyro is read by the rate loop
                self.readings[i] = gyro.measure(drone_body_rates(q9, v9, i))
                self.read, self.read_at = True, self._tick
            forces[4 * i : 4 * i + 4] = autopilot.step(
                drone_attitude(q9, i), self.readings[i], self.setpoints[i]
            )
        self._sum += forces
        self._count += 1
        self._tick += 1
        return forces

    def record(self, log: dict, k: int) -> None:
        """The setpoints and the autopilots' state into row ``k`` of the log's autopilot
        columns (:data:`flypar.sim.log.AUTOPILOT_COLUMNS`)."""
        for i, (sp, autopilot) in enumerate(zip(self.setpoints, self.autopilots, strict=True)):
            log["setpoint_attitude"][k, i] = sp.attitude
            log["setpoint_rates"][k, i] = sp.body_rates
            log["setpoint_thrust"][k, i] = sp.thrust
            log["setpoint_torque"][k, i] = sp.torque
            log["autopilot_rates"][k, i] = autopilot.rates
            log["autopilot_rate_setpoint"][k, i] = autopilot.rate_setpoint
            log["autopilot_integral"][k, i] = autopilot.integral
            log["autopilot_torque"][k, i] = autopilot.torque
            log["gyro_readings"][k, i] = self.readings[i]


class OffboardController:
    """flypar's controller as the offboard computer runs it: measurements in, setpoints out.

    No simulation inside: drive it from your own loop (a ROS 2 node, a MAVLink script) once
    per outer period (:attr:`period`, s), with the measured q9 and, where the autopilots
    report them, the rotor forces they applied; it returns each drone's
    :class:`~flypar.control.autopilot.Setpoint` (docs/mavlink.md maps them onto MAVLink's
    SET_ATTITUDE_TARGET). The simulated autopilot mode (``simulate(..., offboard=...)``)
    drives exactly this object.

    Parameters
    ----------
    estimator, cascade :
        The state estimator (:class:`~flypar.control.estimator.StateEstimator` or its
        compiled twin) built for :attr:`period`, and the cascade
        (:class:`~flypar.control.cascade.CascadeController` or
        :class:`~flypar.engine.CompiledController`) whose settings' ``dt`` is :attr:`period`.
    offboard : Offboard
        The command level and the autopilots' settings (the attitude level's lead).
    trajectory : Trajectory, optional
        The desired q_p; without it, give each :meth:`update` its ``reference``.

    :func:`flypar.offboard_controller` makes one from a robot and settings.
    """

    def __init__(self, estimator, cascade, offboard: Offboard, trajectory=None) -> None:
        self.estimator, self.cascade, self.offboard = estimator, cascade, offboard
        self.trajectory = trajectory
        self.period = float(cascade.settings.dt)
        """The outer period (s): the estimator's and the cascade's."""
        self._lead = offboard.autopilot.attitude_gain if offboard.lead else None
        self.rate_gain = None
        """(9,) the gains of the gyros' rates (:func:`gyro_rates`) in the estimate, or None."""
        if offboard.fuse_gyros:
            noise = offboard.autopilot.gyro_noise
            process = np.asarray(estimator.settings.process_noise)
            # one gyro per drone roll; pitch and yaw: both drones', averaged
            stds = np.full(9, noise)
            stds[[THETA, PSI]] = noise / np.sqrt(2.0)
            self.rate_gain = np.array(
                [rate_gain(self.period, stds[k], process[k]) for k in range(9)]
            )
        self.bias_gain = self.period / GYRO_BIAS_TIME
        """The gain per period of the estimate of the gyros' bias (:data:`GYRO_BIAS_TIME`)."""
        self.output = None
        """The last cascade tick's :class:`~flypar.control.ControlOutput`."""
        self.setpoints: tuple[Setpoint, Setpoint] | None = None
        """The last setpoints sent."""
        self._last_t: float | None = None

    @property
    def disturbance(self) -> np.ndarray | None:
        """The estimator's unexplained acceleration b (9,), or None when it does not estimate it."""
        e = self.estimator
        return e.b if e.disturbance_gain is not None else None

    def estimate(
        self,
        q9_measured: np.ndarray,
        reported_forces=None,
        fresh=None,
        age=None,
        gyro=None,
        gyro_age: float = 0.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Fuse one measurement of q9 (9,); ``reported_forces`` (8,) (N) are the rotor forces
        the autopilots applied over the last period (their telemetry), the estimator's
        prediction instead of the cascade's own command; ``fresh`` (9,) bool and ``age``
        (9,) (s): which coordinates are new and how old (:meth:`StateEstimator.update
        <flypar.control.estimator.StateEstimator.update>`); ``gyro`` (2, 3) (rad/s) the
        drones' latest gyro readings, fused into the rates (``Offboard.fuse_gyros``),
        ``gyro_age`` (s) old. Returns (q9, v9) estimated."""
        e = self.estimator
        if reported_forces is not None:
            e.predicted = self.cascade.predict(reported_forces)
        q, v = e.update(q9_measured, e.predicted, fresh, age)
        if gyro is not None and self.rate_gain is not None:
            rates = gyro_rates(q, np.asarray(gyro, dtype=float))
            v = e.fuse_rates(rates, self.rate_gain, gyro_age, self.bias_gain)
        return q, v

    def control(
        self, reference, contact=None, tool_force=None, rolls=None
    ) -> tuple[Setpoint, Setpoint]:
        """The cascade's tick at the last estimate, towards ``reference`` (q_p^d, q̇_p^d, q̈_p^d)
        (each (4,)), and both drones' setpoints of it (contact, tool force and the
        reference's exact rolls: see :meth:`CascadeController.step
        <flypar.control.CascadeController.step>`)."""
        e = self.estimator
        q_e, v_e = e.q, e.v
        out = self.cascade.step(
            q_e, v_e, *reference, self.disturbance, contact, tool_force, rolls=rolls
        )
        e.predicted = out.predicted_acceleration
        self.output = out
        level = self.offboard.setpoints
        self.setpoints = drone_setpoints(out, self.cascade.mixer, level, self._lead)
        return self.setpoints

    def update(
        self,
        t: float,
        q9_measured,
        reference=None,
        reported_forces=None,
        measured_at=None,
        gyro=None,
        gyro_at=None,
    ) -> tuple[Setpoint, Setpoint]:
        """One outer period at time ``t`` (s): :meth:`estimate`, then :meth:`control` towards
        ``reference`` (default: the trajectory at ``t``). Returns both drones' setpoints.

        ``measured_at`` (9,) (s) timestamps each coordinate of ``q9_measured``: when it was
        taken (a motion capture's sample: its capture time), NaN for a coordinate with
        nothing new since the last update; ``None``: every coordinate taken at ``t``.
        ``gyro`` (2, 3) (rad/s): the drones' latest gyro readings, or None: each drone's body
        rates in flypar's body frame (x forward, y left, z along the thrust: PX4's FRD rates
        are (p, −q, −r) of these); ``gyro_at`` (s) when they were read (default ``t``).
        ``reported_forces`` (8,) (N): drone 1's rotors 1–4, then drone 2's (docs/model.md's
        "+" layout). ``t`` must not go back; a timestamp after ``t``, or more than
        :data:`MEASUREMENT_AGE_MAX` before it, is refused (a ``ParameterError``).
        """
        from ..validation import as_vector

        if isinstance(t, bool) or not isinstance(t, (int, float)) or not np.isfinite(t):
            raise ParameterError("t", t, "must be a finite time (s)")
        if self._last_t is not None and t < self._last_t:
            raise ParameterError("t", t, f"goes back before the last update's {self._last_t:g} s")
        fresh = age = None
        if measured_at is not None:
            stamps = np.asarray(measured_at, dtype=float)
            fresh = ~np.isnan(stamps) if stamps.shape == (9,) else None
            if fresh is None or not np.all(np.isfinite(stamps[fresh])):
                raise ParameterError(
                    "measured_at", measured_at, "must be 9 finite times (s), NaN: nothing new"
                )
            age = np.where(fresh, t - np.where(fresh, stamps, t), 0.0)
            if np.any(age < -1e-12) or np.any(age > MEASUREMENT_AGE_MAX):
                raise ParameterError(
                    "measured_at",
                    measured_at,
                    f"each must lie at or before t = {t:g} s and at most "
                    f"{MEASUREMENT_AGE_MAX:g} s before it",
                )
            # what is not new is not read: a NaN there stands for "no measurement"
            q9_measured = np.where(fresh, np.asarray(q9_measured, dtype=float), 0.0)
        q9_measured = as_vector(q9_measured, 9, "q9_measured")
        if reported_forces is not None:
            reported_forces = as_vector(reported_forces, 8, "reported_forces")
        if reference is None:
            if self.trajectory is None:
                raise ParameterError(
                    "reference", None, "give the reference (q_p^d, q̇_p^d, q̈_p^d), or a trajectory"
                )
            reference = self.trajectory(t)
        if gyro is not None:
            gyro = np.asarray(gyro, dtype=float)
            if gyro.shape != (2, 3) or not np.all(np.isfinite(gyro)):
                raise ParameterError("gyro", gyro, "must be 2 × 3 finite body rates (rad/s)")
            if np.abs(gyro).max() > GYRO_RANGE:
                raise ParameterError("gyro", gyro, f"beyond a gyro's range (±{GYRO_RANGE:g} rad/s)")
        gyro_age = 0.0
        if gyro_at is not None:
            gyro_age = t - float(gyro_at)
            if not (np.isfinite(gyro_age) and 0.0 <= gyro_age + 1e-12 <= MEASUREMENT_AGE_MAX):
                raise ParameterError(
                    "gyro_at",
                    gyro_at,
                    f"must lie at or before t = {t:g} s, at most {MEASUREMENT_AGE_MAX:g} s before",
                )
        self.estimate(q9_measured, reported_forces, fresh, age, gyro, gyro_age)
        self._last_t = float(t)
        return self.control(reference)
