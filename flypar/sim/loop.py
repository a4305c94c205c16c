"""The loop of one run at 1 kHz: measure, estimate, control, log, advance the plant."""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from ..control.autopilot import SETPOINT_LEVELS
from ..control.cascade import (
    CascadeController,
    ContactReference,
)
from ..control.estimator import StateEstimator
from ..control.interaction import PushTask, missed_message
from ..control.offboard import Drones, OffboardController
from ..control.trajectory import Trajectory
from ..engine import (
    kernel,
    kernel_walls,
)
from ..errors import (
    DivergenceError,
    InputError,
    SimulationError,
)
from ..robot.kinematics import SINGULARITY_THRESHOLD
from ..robot.model import PHI1, PHI2, Q21, Q_P
from ..robot.params import RobotParams
from ..robot.robot import Robot
from ..world.contact import Wall
from ..world.disturbances import Disturbances, Wind, external_forces
from ..world.sensors import MOCAP_COORDINATES, Sensors
from .log import AUTOPILOT_COLUMNS, LOG_COLUMNS
from .options import SimulationOptions
from .result import Result
from .summary import failure_cause, summarize


def _effector_error(q9: np.ndarray, q_p_desired: np.ndarray) -> float:
    """Distance (m) of the tool p3 = (x, y, z) from its desired (0, y^d, z^d)."""
    dy, dz = q9[1] - q_p_desired[0], q9[2] - q_p_desired[1]
    return math.sqrt(q9[0] * q9[0] + dy * dy + dz * dz)  # products, as the kernel computes it


@dataclass
class _Loop:
    """What runs on the robot's computer (sensors, estimator, controller) and the wind."""

    sensor: Sensors
    observer: StateEstimator
    cascade: CascadeController
    disturbances: Disturbances
    wind: Wind | None
    walls: tuple[Wall, ...] = ()
    task: PushTask | None = None
    forces: object | None = None
    """A disturbance of one's own: ``forces(t, q9, v9) → (3, 3)`` (N), or None."""
    drones: Drones | None = None
    """The autopilot mode: the drones' firmware (the cascade runs at its outer rate), or
    None: the direct mode, the cascade's rotor forces every tick."""
    offboard: OffboardController | None = None
    """The autopilot mode: the offboard computer (its estimator and cascade are
    :attr:`observer` and :attr:`cascade`), or None."""
    measurements: deque = field(init=False)
    """The last ``measurement_delay + 1`` measurements, oldest first."""

    def __post_init__(self) -> None:
        self.measurements = deque(maxlen=self.disturbances.measurement_delay + 1)
        self.tool_force_estimate = np.zeros(3)
        """Λ b_tool (3,) of the last tick: the contact as the disturbance estimate sees it."""
        self.reference: tuple | None = None
        """This tick's (q_p^d, q̇_p^d, q̈_p^d), each (4,)."""
        self.rolls: np.ndarray | None = None
        """The reference's exact rolls (n + 1, 6) (:func:`flypar.control.rolls.roll_table`)
        for the cascade's exact feedforward, or None."""
        self.crossing: np.ndarray | None = None
        """``[λ², f_p^d]`` at every tick (n + 1, 5) of a plan through the Type-2 singularity
        (:func:`flypar.control.crossing.crossing_table`), or None."""
        self.tool_force: np.ndarray | None = None
        """The force sensor's reading (3,) of this tick (None without walls or sensor)."""
        self.mocap: tuple[np.ndarray, np.ndarray] | None = None
        """The motion capture's schedule (:func:`flypar.world.sensors.mocap_schedule`), or
        None: every coordinate measured every tick."""
        self.mocap_value = np.zeros(9)
        self.dt = 1e-3

    def measure(self, q9: np.ndarray, k: int = 0, log: dict | None = None):
        """The measurement of tick ``k``, and the one the controller sees (after the delay;
        the first measurement until there is one that old), and which coordinates are new
        and how old they are (``None, None``: all, taken now).

        With a motion capture (:attr:`mocap`: its schedule) its coordinates hold its last
        sample received, taken at the tick the schedule says (the log's true q9 then), and
        only the encoders' q21 is new at every tick.
        """
        q_m = self.sensor.measure(q9)
        if self.mocap is None:
            self.measurements.append(q_m)
            return q_m, self.measurements[0], None, None
        taken, fresh = self.mocap
        m = fresh[k]
        new = np.zeros(9, dtype=bool)
        new[Q21] = True
        age = np.zeros(9)
        if m >= 0:
            pose = q9 if taken[m] == k else log["q"][taken[m]]
            self.mocap_value = self.sensor.mocap_sample(pose)
            new[list(MOCAP_COORDINATES)] = True
            age[list(MOCAP_COORDINATES)] = (k - taken[m]) * self.dt
        q_m[list(MOCAP_COORDINATES)] = self.mocap_value[list(MOCAP_COORDINATES)]
        return q_m, q_m, new, age


#: Ticks the compiled loop runs per call into the kernel (the progress bar's step).
KERNEL_CHUNK = 500


@dataclass
class SimulationLoop:
    """One closed-loop run, tick by tick: what :func:`simulate` and :mod:`flypar.envs` drive.

    Each :meth:`step` is one control period: the sensors measure the plant, the
    estimator fuses the measurement, the cascade computes the rotor forces, the
    log gets its row, and the plant advances ``dt`` with those forces held. This
    is the Python reference of the loop; :class:`CompiledLoop` runs the same
    steps in the kernel (``flypar/cpp/sim/loop.cpp``). Build one with :func:`build_loop`,
    which takes the options of :func:`simulate`.
    """

    options: SimulationOptions
    robot: Robot
    different_plant: RobotParams | None
    plant: object
    parts: _Loop
    trajectory: Trajectory
    task: PushTask | None
    log: dict
    n: int
    """The run's last tick (at most; the push ends it earlier)."""
    k: int = 0
    """The next tick."""
    failure: tuple | None = None
    """``(rows kept, message, reason)`` once the run has failed."""
    wall_time: float = 0.0
    """Wall time (s) spent in :meth:`step` and :meth:`run` so far."""

    @property
    def done(self) -> bool:
        """Whether the run has ended (its last tick logged, or a failure)."""
        return self.failure is not None or self.k > self.n

    def step(self) -> tuple | None:
        """Run tick :attr:`k` and the plant up to the next one; return a failure or None.

        A failure is ``(rows kept, message, reason)`` (:attr:`failure`).

        Raises
        ------
        SimulationError
            When the run has ended (:attr:`done`): its last tick is logged, or it failed.
        """
        return self.run(1)

    def run(self, n: int | None = None, progress: bool = False) -> tuple | None:
        """Run ``n`` control periods (``None``: all that are left), fewer if the run ends.

        Returns the failure, or None; :meth:`result` then gives the :class:`Result`.
        ``progress`` shows a progress bar.

        Raises
        ------
        SimulationError
            When the run has ended already (:attr:`done`).
        InputError
            ``n`` is not a positive number of periods.
        """
        self._check_not_done()
        if n is not None and (isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1):
            raise InputError(f"n must be a positive number of control periods, got {n!r}")
        end = self.n + 1 if n is None else self.k + int(n)
        bar = _progress(min(end, self.n + 1) - self.k, self.options, progress)
        started = time.perf_counter()
        try:
            while not self.done and self.k < end:
                before = self.k
                self._run(end if bar is None else min(self.k + KERNEL_CHUNK, end))
                if bar is not None:
                    bar.update(self.k - before)
        finally:
            self.wall_time += time.perf_counter() - started
            if bar is not None:
                bar.close()
        return self.failure

    def _run(self, end: int) -> None:
        """Run the ticks before ``end`` (fewer if the run ends first)."""
        while not self.done and self.k < end:
            k = self.k
            failure = self.tick()
            if failure is None and self.task is not None:
                if self.task.finished(k * self.options.dt):
                    self.n = k
            if failure is None:
                if k < self.n:
                    failure = self.advance(self.log["rotor_forces_commanded"][k])
                else:
                    self.last_row()
            self.k = k + 1
            self.failure = failure

    def _check_not_done(self) -> None:
        if self.done:
            how = "failed" if self.failure is not None else "ended"
            raise SimulationError(
                f"the run has {how} (its last tick was {min(self.k, self.n + 1) - 1}): "
                "there is no step after it; read loop.result(), or build a new loop",
                self.k * self.options.dt,
            )

    # -- the parts of one step (flypar.envs calls them itself) -----------------
    def tick(self) -> tuple | None:
        """Measure, estimate, control and log tick :attr:`k`; return a failure or None.

        A failure is ``(rows kept, message, reason)``: the tick's state is out of
        bounds, and the log keeps the ``k`` complete rows before it.
        """
        k, options, plant, loop, log = self.k, self.options, self.plant, self.parts, self.log
        t = k * options.dt
        q9, v9 = plant.paper_state()
        if loop.task is None:
            desired, rate, acceleration = loop.reference = self.trajectory(t)
            failure = _out_of_bounds(k, q9, desired, options, self._planned_band(k))
            if failure is not None:
                return failure
        drones = loop.drones
        if drones is not None and not drones.due(k):  # the offboard computer's outputs, held
            q_m, q_e, v_e, out, b = self._held
            if loop.task is not None:
                desired, rate, acceleration = loop.reference
            if loop.walls:
                self._held_contact(q9)
        else:
            observer, offboard = loop.observer, loop.offboard
            q_m, q_e, v_e = self._estimate(t, q9)
            b = observer.b if observer.disturbance_gain is not None else None
            contact = None
            if loop.walls:
                contact, failure = self._contact_tick(t, q9, q_e)
                if failure is not None:
                    return failure
                if loop.task is not None:
                    desired, rate, acceleration = loop.reference
                    failure = _out_of_bounds(k, q9, desired, options, self._planned_band(k))
                    if failure is not None:
                        return failure
            rolls = {}  # a push's exact rolls: its reconfiguration's (the flip), until the approach
            if loop.rolls is not None and (loop.task is None or t < loop.task.approach_start):
                rolls["rolls"] = loop.rolls[k]
            if loop.crossing is not None:
                rolls["crossing"] = loop.crossing[k]
            if offboard is None:
                out = loop.cascade.step(
                    q_e, v_e, desired, rate, acceleration, b, contact, loop.tool_force, **rolls
                )
                observer.predicted = out.predicted_acceleration
            else:
                reference = (desired, rate, acceleration)
                drones.send(offboard.control(reference, contact, loop.tool_force, **rolls))
                out = offboard.output
                self._held = (q_m, q_e, v_e, out, b)
            if loop.task is not None:
                if contact is not None:
                    log["force_measured"][k] = float(out.contact_force @ loop.task.wall.n)
                elif not loop.sensor.settings.force_sensor and b is not None:
                    # the contact as the disturbance estimate sees it, for the next tick's search
                    loop.tool_force_estimate = loop.cascade.unexplained_tool_force(b)
        commanded = out.rotor_forces
        if drones is not None:
            commanded = drones.step(q9, v9)
            drones.record(log, k)
        row = {
            "t": t,
            "q": q9,
            "v": v9,
            "q_measured": q_m,
            "q_estimated": q_e,
            "v_estimated": v_e,
            "q_p_desired": desired,
            "roll_desired": out.attitude_desired[2:],
            "attitude_desired": out.attitude_desired,
            "thrusts": out.thrusts,
            "torques": out.torques,
            "rotor_forces_commanded": commanded,
            "q_p_error": q9[list(Q_P)] - desired,
            "drone_rates": v9[[PHI1, PHI2]],
            "loop_residual": plant.constraint_residual,
        }
        if b is not None:
            row["disturbance_estimated"] = b
        row["effector_error"] = _effector_error(q9, desired)
        for name, value in row.items():
            log[name][k] = value
        return None

    def _planned_band(self, k: int) -> bool:
        """Whether tick ``k`` lies where the plan crosses the Type-2 singularity (its λ² > 0):
        there the singular band is no stop."""
        crossing = self.parts.crossing
        return crossing is not None and bool(crossing[k, 0] > 0.0)

    def _estimate(self, t: float, q9: np.ndarray):
        """Measure tick :attr:`k` and fuse it: ``(q_m, q_e, v_e)``, the measurement logged
        and the estimate (in the autopilot mode, the offboard computer's, with what the
        autopilots report: the rotor forces they applied, their gyros)."""
        loop, drones, observer = self.parts, self.parts.drones, self.parts.observer
        q_m, q_seen, new, age = loop.measure(q9, self.k, self.log)
        if loop.offboard is None:
            q_e, v_e = observer.update(q_seen, observer.predicted, new, age)
        else:
            gyro = drones.readings if drones.read else None
            gyro_age = t - drones.read_at * self.options.dt  # as update(gyro_at=) has it
            reported = drones.reported_forces()
            q_e, v_e = loop.offboard.estimate(q_seen, reported, new, age, gyro, gyro_age)
        return q_m, q_e, v_e

    def _held_contact(self, q9: np.ndarray) -> None:
        """The contact's columns of tick :attr:`k` between two outer periods: the plant's,
        and the forces as the offboard computer last saw them."""
        k, log, walls = self.k, self.log, self.parts.walls
        log["contact_force"][k] = self.plant.contact_force()
        log["in_contact"][k] = any(w.penetration(q9[:3]) > 0.0 for w in walls)
        for name in ("force_desired", "force_measured"):
            log[name][k] = log[name][k - 1]

    def _contact_tick(self, t: float, q9: np.ndarray, q_e: np.ndarray):
        """The contact part of tick :attr:`k`: the plant's contact, the force sensor, the task.

        Returns ``(ContactReference or None, failure or None)``; with a task, leaves
        the tick's reference (q_p^d, q̇_p^d, q̈_p^d) in ``loop.reference``.
        """
        k, loop, log = self.k, self.parts, self.log
        F_true = self.plant.contact_force()
        log["contact_force"][k] = F_true
        log["in_contact"][k] = any(wall.penetration(q9[:3]) > 0.0 for wall in loop.walls)
        sensed = loop.sensor.settings.force_sensor
        F_seen = loop.tool_force = loop.sensor.measure_force(F_true) if sensed else None
        task = loop.task
        if task is None:
            return None, None
        if task.contact_missed(t):
            return None, (k, task.missed_message(), "no_contact")
        seen = loop.tool_force_estimate if F_seen is None else F_seen
        normal_force = float(seen @ task.wall.n)
        desired, rate, acceleration, force, touch, speed, steady = task.reference(
            t, q_e, normal_force
        )
        loop.reference = (desired, rate, acceleration)
        log["force_measured"][k] = normal_force
        if force is None:
            return None, None
        log["force_desired"][k] = force
        return ContactReference(task.n_in, force, touch, speed, steady), None

    def advance(self, rotor_forces: np.ndarray) -> tuple | None:
        """Step the plant from tick :attr:`k` to the next with ``rotor_forces`` (8,) held,
        and log what it applied; return a failure or None."""
        k, plant, loop, log = self.k, self.plant, self.parts, self.log
        failure = None
        clipped_before = len(plant.saturations)
        t = k * self.options.dt
        external = external_forces(loop.disturbances, t, loop.wind)
        if loop.forces is not None:  # a disturbance of one's own, at the plant's state
            own = _forces_of(loop.forces, t, *plant.paper_state())
            external = own if external is None else external + own
        try:
            plant.step(rotor_forces, external_forces=external)
        except SimulationError as exc:  # NaN state, loop opened
            reason = "nan" if "NaN" in str(exc) else "loop_residual"
            failure = (k + 1, str(exc).split(": ", 1)[-1], reason)
        new = plant.saturations[clipped_before:]
        saturation = new[0] if new else None
        # the plant clips before it integrates: what it applied, even if it failed
        log["rotor_forces"][k] = plant.clipped_rotor_forces
        log["rotor_forces_applied"][k] = plant.applied_rotor_forces
        if external is not None:
            log["external_forces"][k] = external
        if saturation is not None:
            log["saturated"][k, list(saturation.rotors)] = True
        return failure

    def last_row(self) -> None:
        """The last row of the log (tick :attr:`k`): what the plant would apply."""
        k, log, plant = self.k, self.log, self.plant
        clipped = self.parts.cascade.mixer.clip(log["rotor_forces_commanded"][k])[0]
        log["rotor_forces"][k] = clipped
        lag = plant.rotor_lag
        log["rotor_forces_applied"][k] = clipped if lag is None else lag.forces
        log["external_forces"][k] = log["external_forces"][k - 1] if k else 0.0

    def result(self, wall: float | None = None) -> Result:
        """The run's Result so far; a DivergenceError (carrying it) after a failure.

        ``wall`` is the wall time (s) the run took, for the summary's real-time factor
        (default: the time spent in :meth:`step` and :meth:`run`, :attr:`wall_time`).
        """
        wall = self.wall_time if wall is None else wall
        options, task = self.options, self.task
        phases = None if task is None else dict(task.phases)
        if self.failure is not None:
            rows, message, reason = self.failure
            when = rows * options.dt
            partial, cause = None, ""
            if rows > 0:
                partial = self._result(options, rows, phases, wall)
                what = failure_cause(partial, reason)
                cause = f"; {what['message']}"
                partial.summary["diverged"] = {
                    "time_s": when,
                    "reason": reason,
                    "message": message,
                    "cause": what,
                }
            raise DivergenceError(
                f"the run diverged: {message}{cause}; the log up to t = "
                f"{max(rows - 1, 0) * options.dt:.3f} s is kept",
                when,
                reason,
                partial,
            )
        rows = min(self.k, self.n + 1)
        if task is not None:
            options = replace(options, duration=float((rows - 1) * options.dt))
        return self._result(options, rows, phases, wall)

    def _result(self, options, rows: int, phases, wall: float) -> Result:
        """The Result of the log's first ``rows`` rows, with its summary."""
        result = Result(
            options=options,
            params=self.robot.params,
            plant_params=self.different_plant,
            trajectory=self.trajectory,
            phases=phases,
            autopilot=(
                None
                if self.parts.drones is None
                else {name: self.log[name][:rows] for name in AUTOPILOT_COLUMNS}
            ),
            **{name: self.log[name][:rows] for name in LOG_COLUMNS},
        )
        result.summary = summarize(result, wall_time=wall)
        return result


@dataclass
class CompiledLoop(SimulationLoop):
    """:class:`SimulationLoop` with every step in the kernel (``flypar/cpp/sim/loop.cpp``).

    The references (the push: its reconfiguration), the measurement noise (NumPy's
    seeded generators, as the reference draws them) and the external forces are
    computed in Python before the run; the kernel then measures, estimates, controls
    (the push: with its task, ``flypar/cpp/control/interaction.cpp``), logs and integrates in
    place, :data:`KERNEL_CHUNK` ticks per call.
    """

    def __post_init__(self) -> None:
        options, parts, n, dt = self.options, self.parts, self.n, self.options.dt
        times = np.arange(n + 1) * dt
        reference = np.hstack(self.trajectory.evaluate(times))
        self._task = None if self.task is None else _kernel_task(self.task)
        settings = parts.sensor.settings
        noise = None
        if settings.noise > 0.0:  # Sensors.measure's stream, drawn at once
            noise = np.random.default_rng(settings.seed).uniform(
                -settings.noise, settings.noise, (n + 1, 9)
            )
        step = 0.0 if settings.encoder_counts is None else 2.0 * np.pi / settings.encoder_counts
        external = None
        if parts.disturbances.external:  # external_forces, period by period
            external = np.array(
                [external_forces(parts.disturbances, k * dt, parts.wind) for k in range(n)]
            ).reshape(n, 9)
        force_noise = None
        if parts.walls and settings.force_sensor and settings.force_noise > 0.0:
            force_noise = np.random.default_rng([settings.seed, 0x464F5243]).uniform(
                -settings.force_noise, settings.force_noise, (n + 1, 3)
            )
        self._kernel = kernel().Loop(
            parts.cascade.kernel,
            parts.observer.kernel,
            self.plant.kernel,
            self.log,
            n,
            reference,
            noise,
            step,
            external,
            force_noise,
            settings.force_sensor,
            parts.disturbances.measurement_delay,
            dt,
            options.divergence_bound,
            SINGULARITY_THRESHOLD,
            self._task,
        )
        if parts.drones is not None:
            self._set_drones(parts.drones, n)
        if parts.rolls is not None:
            self._kernel.set_rolls(np.ascontiguousarray(parts.rolls))
        if parts.crossing is not None:
            self._kernel.set_crossing(np.ascontiguousarray(parts.crossing))
        if parts.mocap is not None:  # Sensors.mocap_sample's stream, one row per sample used
            taken, fresh = parts.mocap
            mocap_noise = None
            if settings.noise > 0.0:
                mocap_noise = np.random.default_rng([settings.seed, 0x4D4F4341]).uniform(
                    -settings.noise, settings.noise, (int(np.count_nonzero(fresh >= 0)), 9)
                )
            self._kernel.set_mocap(taken, fresh, mocap_noise)

    def _set_drones(self, drones, n: int) -> None:
        """The autopilot mode in the kernel: the autopilots (compiled), their gyros' draws."""
        first, second = (a.kernel for a in drones.autopilots)
        rate_ticks = drones.autopilots[0].rate_ticks
        draws = [  # Gyro.measure's stream: one normal triple per rate-loop period
            gyro._rng.standard_normal((n // rate_ticks + 2, 3)) for gyro in drones.gyros
        ]
        settings = drones.offboard.autopilot
        lead = np.array(settings.attitude_gain) if drones.offboard.lead else None
        self._kernel.set_drones(
            first,
            second,
            SETPOINT_LEVELS.index(drones.level),
            drones.ticks,
            lead,
            np.array(settings.gyro_bias),
            settings.gyro_noise,
            draws[0],
            draws[1],
            self.log,
            self.parts.offboard.rate_gain,
            self.parts.offboard.bias_gain,
        )

    def _run(self, end: int) -> None:
        """Run the ticks before ``end`` in the kernel (fewer if the run ends first)."""
        self.k = self._kernel.run(self.k, end)
        self.sync()

    def sync(self) -> None:
        """Read what the kernel's loop changed: the last tick, the push's phases, a failure."""
        self.n = self._kernel.last_tick
        if self._task is not None:  # the phases reached, as the Python task keeps them
            self.task.phases.update(self._task.phases)
            self.task.touch = self._task.touch
        rows, reason, message, value = self._kernel.failure
        if rows >= 0:
            self.failure = _failure(rows, reason, message, value, self.options)


def _forces_of(forces, t: float, q9: np.ndarray, v9: np.ndarray) -> np.ndarray:
    """The (3, 3) forces (N) a disturbance of one's own gives at ``t``, checked."""
    value = np.asarray(forces(t, q9.copy(), v9.copy()), dtype=float)
    if value.shape != (3, 3) or not np.all(np.isfinite(value)):
        raise InputError(
            f"at t = {t:.3f} s the disturbance gave {value.shape} forces"
            + ("" if value.shape != (3, 3) else " with NaN or inf")
            + ": it must give finite (3, 3) forces (N) on the tool and the drones' CoMs"
        )
    return value


def _kernel_task(task: PushTask):
    """The kernel's push task of ``task`` (its plan, wall and fixed points)."""
    k = kernel()
    plan = k.PushPlan()
    for name in (
        "force", "phi", "q21", "standoff", "approach_speed", "approach_limit", "ramp_time",
        "slide", "slide_time", "hold_time", "release_time", "back_off", "back_off_time", "tail",
    ):  # fmt: skip
        setattr(plan, name, float(getattr(task.plan, name)))
    wall = kernel_walls([task.wall])[0]
    return k.PushTask(
        plan,
        wall,
        task.n_in,
        task.tangent,
        task.pre_contact,
        float(task.approach_start),
        bool(task.force_sensor),
    )


def _failure(rows: int, reason: str, message: str, value: float, options) -> tuple:
    """The failure tuple of a kernel's stop, its message as the reference writes it."""
    if reason == "no_contact":  # value: when the wall was found (NaN: not found)
        found = None if np.isnan(value) else value
        message = missed_message(options.push.approach_limit, found)
    elif reason == "tracking_error":
        message = f"effector error {value:.3f} m exceeds the bound {options.divergence_bound:g} m"
    elif reason == "singularity":  # value: q21
        message = (
            f"q21 = {value:.4f} rad entered the singular band "
            f"(|sin q21| = {abs(np.sin(value)):.4f} < {SINGULARITY_THRESHOLD:g})"
        )
    return (rows, message, reason)


def _out_of_bounds(k, q9, desired, options, planned: bool = False):
    """A failure if the state at tick ``k`` is beyond the divergence bounds, else None; the
    singular band is one of them unless the plan crosses it there (``planned``)."""
    error = _effector_error(q9, desired)
    if error > options.divergence_bound:
        return _failure(k, "tracking_error", "", error, options)
    if not planned and abs(np.sin(q9[6])) < SINGULARITY_THRESHOLD:
        return _failure(k, "singularity", "", q9[6], options)
    return None


def _progress(n: int, options: SimulationOptions, enabled: bool):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=n + 1, desc=f"{options.scenario}", unit="tick", unit_scale=True, leave=False)
