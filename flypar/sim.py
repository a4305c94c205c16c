"""The closed loop of paper §5: plant, sensors and the cascade at 1 kHz, and its scenarios.

``simulate("stabilise")`` (§5.2) starts from the default unstable pose (docs/model.md) with level
drones and holds q_p^d at the start values; ``simulate("square")`` (§5.3) does
the same for ``SQUARE_START`` = 3 s, then runs the square, ``t_e`` seconds per
edge. Each control period the sensors measure the plant, the controller computes
the rotor forces from the measurement only, and the plant advances ``dt`` with
those forces held (zero-order hold).

The plant may be another robot than the controller's model (``plant_params``) and
may be disturbed (:class:`~flypar.disturbances.Disturbances`: rotor lag, a force
at the tool, wind on the drones, a measurement delay); the state estimator's
disturbance estimation (on by default) lets the controller cancel what its model
does not explain.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .checks import (
    check_clearance,
    check_flyable,
    check_push,
    check_start_clear,
    check_trajectory,
    planned_poses,
    summary_window,
)
from .contact import Wall, check_walls
from .control import (
    CascadeController,
    ContactReference,
    ControllerSettings,
    Gains,
)
from .disturbances import Disturbances, Wind, external_forces
from .engine import (
    CompiledController,
    CompiledEstimator,
    CompiledPlant,
    check_engine,
    kernel,
    kernel_walls,
)
from .errors import (
    DivergenceError,
    InputError,
    ParameterError,
    SimulationError,
)
from .estimator import EstimatorSettings, StateEstimator
from .interaction import CONTACT_FORCE_THRESHOLD, PushPlan, PushTask, push_wall
from .kinematics import SINGULARITY_THRESHOLD
from .model import PHI1, PHI2, Q_P, Robot, default_configuration, load_robot
from .output import FIGURE_FORMATS, prepare_folder
from .params import RobotParams
from .plant import Plant
from .sensors import ENCODER_COUNTS, Sensors, SensorSettings
from .trajectory import SQUARE_START, Trajectory, hold, square

SCENARIOS = ("stabilise", "square", "push")
#: The plants a run can fly on: flypar's (Pinocchio's constrained dynamics) or MuJoCo's.
PLANTS = ("pinocchio", "mujoco")
_ALIASES = {"stabilize": "stabilise"}
#: Default length of the stabilisation (s).
STABILISE_DURATION = 6.0
#: Time kept after the square's last edge by default (s).
SQUARE_TAIL = 1.0
#: Default bound on the effector's tracking error (m) beyond which a run counts as diverged.
DIVERGENCE_BOUND = 0.5
#: Largest measurement noise half-width accepted (m or rad).
NOISE_MAX = 0.1

#: Columns of the log, in the order of ``Result.arrays()``: name → (shape per tick, unit, meaning).
LOG_COLUMNS = {
    "t": ((), "s", "time of the tick"),
    "q": ((9,), "m, rad", "true q9 = [x, y, z, ψ, θ, φ, q21, φ1, φ2] of the plant"),
    "v": ((9,), "m/s, rad/s", "true dq9/dt"),
    "q_measured": ((9,), "m, rad", "q9 as measured (noise, quantisation)"),
    "q_estimated": ((9,), "m, rad", "q9 as estimated from the measurements"),
    "v_estimated": ((9,), "m/s, rad/s", "dq9/dt as estimated from the measurements"),
    "q_p_desired": ((4,), "m, rad", "desired [y, z, φ, q21]"),
    "roll_desired": ((2,), "rad", "desired drone rolls u_φ1, u_φ2 (eq. 25)"),
    "attitude_desired": ((4,), "rad", "q_a^d = [ψ^d, u_θ, u_φ1, u_φ2]"),
    "thrusts": ((2,), "N", "f1z, f2z (eq. 22/29)"),
    "torques": ((6,), "N·m", "τ (eq. 28)"),
    "rotor_forces_commanded": ((8,), "N", "rotor forces from the controller"),
    "rotor_forces": ((8,), "N", "rotor forces commanded, clipped to the rotor limits"),
    "rotor_forces_applied": (
        (8,),
        "N",
        "rotor forces the plant applied: clipped, then lagged (mean over the tick)",
    ),
    "saturated": ((8,), "bool", "which rotors were clipped at this tick"),
    "external_forces": (
        (3, 3),
        "N",
        "world-frame forces applied on the tool, drone 1's CoM and drone 2's CoM (rows)",
    ),
    "disturbance_estimated": (
        (9,),
        "m/s², rad/s²",
        "the estimator's unexplained acceleration b of q9 (zeros when off)",
    ),
    "contact_force": (
        (3,),
        "N",
        "world-frame force the environment (the walls) applies to the tool, plant truth",
    ),
    "in_contact": ((), "bool", "whether the tool penetrates a wall (plant truth)"),
    "force_desired": (
        (),
        "N",
        "desired normal force, pushing into the wall (0 out of force/position control)",
    ),
    "force_measured": (
        (),
        "N",
        "normal force pushing into the wall as the controller saw it (sensor or estimate)",
    ),
    "effector_error": ((), "m", "distance of the tool from its desired position (x^d = 0)"),
    "q_p_error": ((4,), "m, rad", "q_p − q_p^d"),
    "drone_rates": ((2,), "rad/s", "true drone roll rates φ̇1, φ̇2"),
    "loop_residual": ((), "m, rad", "loop-closure residual of the plant"),
}


@dataclass(frozen=True)
class SimulationOptions:
    """The options of :func:`simulate` (the CLI's flags), as the run used them."""

    scenario: str = "square"
    t_e: float = 3.0
    noise: float = 1e-3
    seed: int = 0
    duration: float | None = None
    perturbation_compensation: bool = True
    encoder_counts: int | None = ENCODER_COUNTS
    dt: float = 1e-3
    divergence_bound: float = DIVERGENCE_BOUND
    requested_window: tuple[float, float] | None = None
    """The summary's window (s) asked for by the caller; ``None``: the trajectory's own
    (see :meth:`Result.window`)."""
    disturbance_observer: bool = True
    """Whether the estimator estimated, and the controller cancelled, the unexplained
    acceleration."""
    disturbances: Disturbances = field(default_factory=Disturbances)
    """The disturbances applied to the plant."""
    environment: tuple[Wall, ...] = ()
    """The walls the tool touches."""
    push: PushPlan | None = None
    """The push scenario's plan (``None`` for the other scenarios)."""
    interaction_mode: str = "force"
    """Force/position control mode in contact (:class:`~flypar.control.InteractionSettings`)."""
    force_sensor: bool = True
    """Whether the controller read a force sensor at the tool (runs with walls)."""
    plant: str = "pinocchio"
    """The simulator of the robot: flypar's Pinocchio plant, or MuJoCo (:data:`PLANTS`)."""
    engine: str = "compiled"
    """Who computed the loop: the compiled engine or the Python reference (:mod:`flypar.engine`)."""


@dataclass
class Result:
    """A closed-loop run: time series (time first) and a summary.

    Every array has one row per control tick, at the tick's time ``t``; the
    commands in a row are those computed from that tick's measurement (and held
    until the next tick). See :data:`LOG_COLUMNS` for the columns and units.
    """

    options: SimulationOptions
    params: RobotParams
    """The controller's (and estimator's) model."""
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_measured: np.ndarray
    q_estimated: np.ndarray
    v_estimated: np.ndarray
    q_p_desired: np.ndarray
    roll_desired: np.ndarray
    attitude_desired: np.ndarray
    thrusts: np.ndarray
    torques: np.ndarray
    rotor_forces_commanded: np.ndarray
    rotor_forces: np.ndarray
    rotor_forces_applied: np.ndarray
    saturated: np.ndarray
    external_forces: np.ndarray
    disturbance_estimated: np.ndarray
    contact_force: np.ndarray
    in_contact: np.ndarray
    force_desired: np.ndarray
    force_measured: np.ndarray
    effector_error: np.ndarray
    q_p_error: np.ndarray
    drone_rates: np.ndarray
    loop_residual: np.ndarray
    summary: dict = field(default_factory=dict)
    trajectory: Trajectory | None = None
    plant_params: RobotParams | None = None
    """The plant's robot, when it is not the controller's model (``None``: the same)."""
    phases: dict | None = None
    """The push scenario's phases: name → start time (s), as the run found them."""

    def window(self) -> tuple[tuple[float, float], str]:
        """The interval (s) the summary's errors are computed over, and why.

        That of :func:`flypar.checks.summary_window` for the planned run. A run
        that stopped early (diverged) keeps the part of it that ran, or, with
        fewer than two ticks in it, the whole run; the reason says so.
        """
        stopped = float(self.t[-1])
        if self.options.requested_window is None and self.phases is not None:
            if "hold" not in self.phases:
                return (0.0, stopped), "the whole run: it stopped before the contact"
            (start, end), reason = (self.phases["slide"], self.phases["hold"]), "the slide"
            reason += " along the wall"
        elif self.trajectory is None:
            return (0.0, stopped), "the whole run"
        else:
            planned = self.options.duration if self.options.duration is not None else stopped
            (start, end), reason = summary_window(
                self.trajectory, planned, self.options.requested_window
            )
        inside = np.count_nonzero((self.t >= start - 1e-9) & (self.t <= end + 1e-9))
        if inside < 2:
            reason = (
                f"the whole run: it stopped at {stopped:g} s, before the window {start:g}–{end:g} s"
                f" ({reason})"
            )
            return (0.0, stopped), reason
        if stopped < end - 1e-9:
            return (start, stopped), f"{reason}; the run stopped at {stopped:g} s"
        return (start, end), reason

    def arrays(self) -> dict[str, np.ndarray]:
        """The time series by name, as in :data:`LOG_COLUMNS`."""
        return {name: getattr(self, name) for name in LOG_COLUMNS}

    def save(
        self,
        out: str | Path,
        figures: bool = True,
        formats: tuple[str, ...] = ("png",),
        dpi: int = 120,
        replay: bool = True,
        overwrite: bool = False,
    ) -> dict[str, Path]:
        """Write ``summary.json``, ``log.npz``, the figures and ``replay.html`` to ``out``.

        ``formats`` are the figures' file types (``"png"``, ``"pdf"``, ``"svg"``) and
        ``dpi`` their resolution; ``replay`` writes the self-contained Meshcat page
        that plays the run (:mod:`flypar.replay`). A folder that already holds
        another run is refused, as the CLI refuses it, unless ``overwrite``: then
        that run's figures are removed first, so the folder holds one run.

        Raises
        ------
        OutputError
            ``out`` is a file, cannot be written, or holds another run and not ``overwrite``
            (:func:`flypar.output.prepare_folder`).
        """
        out = prepare_folder(out, overwrite=overwrite)
        out.mkdir(parents=True, exist_ok=True)
        for pattern in ("fig[0-9]_*.*", "push[0-9]_*.*"):
            for old in out.glob(pattern):
                if old.suffix.lstrip(".") in FIGURE_FORMATS:
                    old.unlink()
        paths = {"summary": out / "summary.json", "log": out / "log.npz"}
        paths["summary"].write_text(json.dumps(self.summary, indent=2) + "\n")
        columns = json.dumps({k: {"unit": u, "meaning": m} for k, (_, u, m) in LOG_COLUMNS.items()})
        np.savez_compressed(paths["log"], columns=np.array(columns), **self.arrays())
        if figures:
            from .plots import result_figures

            paths.update(result_figures(self, out, formats=formats, dpi=dpi))
        if replay:
            from .replay import write_replay

            paths["replay"] = write_replay(self, out / "replay.html")
        return paths


def _resolve_params(params: RobotParams | str | Path | None, name: str = "params") -> RobotParams:
    if params is None:
        return RobotParams()
    if isinstance(params, RobotParams):
        return params
    if isinstance(params, (str, Path)):
        return RobotParams.load(params)
    raise ParameterError(name, params, "must be a RobotParams, a TOML file path or None")


def parameter_differences(model: RobotParams, plant: RobotParams) -> dict:
    """The plant's parameters that differ from the model's: name → [model, plant]."""
    return {
        f.name: _json_value([getattr(model, f.name), getattr(plant, f.name)])
        for f in dataclasses.fields(RobotParams)
        if getattr(model, f.name) != getattr(plant, f.name)
    }


def _json_value(value):
    if isinstance(value, tuple | list):
        return [_json_value(v) for v in value]
    return value


def _check_options(o: SimulationOptions) -> None:
    if o.scenario not in SCENARIOS:
        raise InputError(f"unknown scenario {o.scenario!r}; choose one of {SCENARIOS}")
    for name in ("t_e", "dt"):
        value = getattr(o, name)
        if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a positive number of seconds, got {value!r}")
    if o.duration is not None and not (np.isfinite(o.duration) and o.duration > 0):
        raise InputError(f"duration must be a positive number of seconds, got {o.duration!r}")
    if not (np.isfinite(o.divergence_bound) and o.divergence_bound > 0):
        raise InputError(
            f"divergence_bound must be a positive length (m), got {o.divergence_bound!r}"
        )
    check_noise(o.noise)
    if isinstance(o.seed, bool) or not isinstance(o.seed, (int, np.integer)):
        raise InputError(f"seed must be an integer, got {o.seed!r}")


def check_noise(noise: float) -> float:
    """``noise`` if it is a measurement noise half-width in [0, :data:`NOISE_MAX`] (m or rad)."""
    if not (isinstance(noise, (int, float)) and np.isfinite(noise) and noise >= 0):
        raise InputError(f"noise must be a non-negative number (m or rad), got {noise!r}")
    if noise > NOISE_MAX:
        raise InputError(
            f"noise = {noise:g} (m or rad) is not a measurement noise: the half-width must be "
            f"at most {NOISE_MAX:g} (the paper studies up to 1e-2)"
        )
    return float(noise)


def _resolve_run(
    options: SimulationOptions, trajectory: Trajectory, window: tuple[float, float] | None
) -> SimulationOptions:
    """``options`` with the run's duration fixed and the requested window checked."""
    duration = options.duration
    if duration is None:
        duration = trajectory.end + SQUARE_TAIL if trajectory.moves else STABILISE_DURATION
    summary_window(trajectory, duration, window)  # refuses a malformed window before the run
    return replace(options, duration=float(duration), requested_window=window)


def make_trajectory(options: SimulationOptions, start_q9: np.ndarray) -> Trajectory:
    """The desired q_p of a scenario starting at ``start_q9``."""
    q_p = start_q9[list(Q_P)]
    if options.scenario == "square":
        return square(q_p, options.t_e, SQUARE_START)
    return hold(q_p)


def simulate(
    scenario: str = "square",
    *,
    params: RobotParams | str | Path | None = None,
    t_e: float = 3.0,
    noise: float = 1e-3,
    seed: int = 0,
    duration: float | None = None,
    perturbation_compensation: bool = True,
    encoder_counts: int | None = ENCODER_COUNTS,
    gains: Gains | None = None,
    controller: ControllerSettings | None = None,
    sensors: SensorSettings | None = None,
    estimator: EstimatorSettings | None = None,
    robot: Robot | None = None,
    trajectory: Trajectory | None = None,
    divergence_bound: float = DIVERGENCE_BOUND,
    window: tuple[float, float] | None = None,
    plant_params: RobotParams | str | Path | None = None,
    disturbances: Disturbances | None = None,
    disturbance_observer: bool | None = None,
    environment: Wall | list[Wall] | tuple[Wall, ...] | None = None,
    force: float | None = None,
    mode: str | None = None,
    push: PushPlan | None = None,
    plant: str = "pinocchio",
    engine: str = "compiled",
    progress: bool = False,
) -> Result:
    """Run one of the paper's closed-loop experiments, or the push on a wall.

    Parameters
    ----------
    scenario : {"square", "stabilise", "push"} (alias "stabilize")
    params : RobotParams, TOML path or None
        The robot (the project's defaults, docs/model.md, when ``None``).
    t_e : float
        Time per edge of the square (s).
    noise : float
        Half-width of the uniform measurement noise (m or rad). ``0`` gives an
        ideal sensor: no noise and no encoder quantisation.
    seed : int
        Seed of the measurement noise.
    duration : float, optional
        Length of the run (s); default: the trajectory's end + 1 s (the square:
        3 + 4 t_e + 1 s), or 6 s for a hold (the stabilisation).
    perturbation_compensation : bool
        Eq. (29) on or off.
    encoder_counts : int or None
        Encoder resolution (counts per turn) of the three joints; ``None`` for none.
    gains, controller, sensors, estimator :
        Override the controller's gains, the whole controller settings, the
        sensor settings (``sensors`` wins over ``noise``, ``seed``, ``encoder_counts``)
        or the state estimator's tuning.
    robot : Robot, optional
        An already loaded robot (its parameters win over ``params``).
    trajectory : Trajectory, optional
        A desired q_p of your own instead of the scenario's (m, rad); its first
        waypoint must be the start pose (:func:`flypar.default_configuration`).
    divergence_bound : float
        Effector tracking error (m) beyond which the run is stopped as diverged.
    window : (float, float), optional
        The interval (s) of the summary's errors; default: the trajectory's
        motion, or the last second of a hold (:func:`flypar.checks.summary_window`).
    plant_params : RobotParams, TOML path or None
        The robot the plant simulates, when it is not the controller's model
        (``None``: the controller's). The summary records where they differ.
    disturbances : Disturbances, optional
        Rotor lag, tool force, wind and measurement delay (default: none).
    environment : Wall or sequence of Wall, optional
        Walls the tool touches (:class:`flypar.Wall`); the push scenario's default is
        its block (:func:`flypar.interaction.push_wall`), the others have none.
    force : float, optional
        The push scenario's desired normal force (N); default 2 N (``push.force``).
    mode : {"force", "impedance"}, optional
        Force/position control in contact (default: the controller's,
        ``"force"``, see docs/control.md).
    push : PushPlan, optional
        The push scenario's whole plan (phases, pose in contact).
    plant : {"pinocchio", "mujoco"}
        The simulator the controller flies: flypar's plant (Pinocchio's constrained
        dynamics, the default) or MuJoCo's (:mod:`flypar.mujoco_plant`, the optional
        ``mujoco`` package).
    disturbance_observer : bool, optional
        Estimate and cancel the acceleration the model does not explain; default:
        that of ``estimator`` (on unless it says otherwise).
    engine : {"compiled", "python"}
        Who computes the loop: the compiled engine (:mod:`flypar.engine`, C++ on
        Pinocchio's C++ API, the default) or the readable Python reference
        (:mod:`flypar.control`, :mod:`flypar.plant`). The tests hold them equal.
    progress : bool
        Show a progress bar.

    Returns
    -------
    Result

    Raises
    ------
    EngineError
        ``engine="compiled"`` when the compiled engine is not built (the message says how).
    InputError
        Before the run: a bad option (a noise above :data:`NOISE_MAX`, a malformed ``window``).
    ParameterError
        Before the run: rotors that cannot hold the robot up
        (:func:`flypar.checks.check_flyable`); a bad wall, or a desired force
        that is not positive or beyond the robot's capability at the contact pose
        (:func:`flypar.interaction.check_push`).
    TrajectoryError
        Before the run: a desired trajectory that is unsafe or mistaken
        (:func:`flypar.checks.check_trajectory`), or that would bring a link, a
        drone or a rotor disc into a wall's solid (:func:`flypar.checks.check_clearance`).
    DivergenceError
        If the run diverges (NaN, loop opened, tracking error above ``divergence_bound``,
        chain in the singular band); its ``result`` holds the log up to then.
    """
    loop = build_loop(
        scenario,
        params=params,
        t_e=t_e,
        noise=noise,
        seed=seed,
        duration=duration,
        perturbation_compensation=perturbation_compensation,
        encoder_counts=encoder_counts,
        gains=gains,
        controller=controller,
        sensors=sensors,
        estimator=estimator,
        robot=robot,
        trajectory=trajectory,
        divergence_bound=divergence_bound,
        window=window,
        plant_params=plant_params,
        disturbances=disturbances,
        disturbance_observer=disturbance_observer,
        environment=environment,
        force=force,
        mode=mode,
        push=push,
        plant=plant,
        engine=engine,
    )
    loop.run(progress=progress)
    return loop.result()


def build_loop(
    scenario: str = "square",
    *,
    params: RobotParams | str | Path | None = None,
    t_e: float = 3.0,
    noise: float = 1e-3,
    seed: int = 0,
    duration: float | None = None,
    perturbation_compensation: bool = True,
    encoder_counts: int | None = ENCODER_COUNTS,
    gains: Gains | None = None,
    controller: ControllerSettings | None = None,
    sensors: SensorSettings | None = None,
    estimator: EstimatorSettings | None = None,
    robot: Robot | None = None,
    trajectory: Trajectory | None = None,
    divergence_bound: float = DIVERGENCE_BOUND,
    window: tuple[float, float] | None = None,
    plant_params: RobotParams | str | Path | None = None,
    disturbances: Disturbances | None = None,
    disturbance_observer: bool | None = None,
    environment: Wall | list[Wall] | tuple[Wall, ...] | None = None,
    force: float | None = None,
    mode: str | None = None,
    push: PushPlan | None = None,
    plant: str = "pinocchio",
    engine: str = "compiled",
    stepwise: bool = False,
) -> SimulationLoop:
    """Check the options and build the loop of a run, ready to step: :func:`simulate`'s first half.

    Takes every keyword of :func:`simulate` (but ``progress``, an option of
    :meth:`SimulationLoop.run`) and refuses the same bad options before any time
    is spent. ``loop.step()`` runs one control period (1 ms), ``loop.run(n)`` runs
    ``n`` of them (``loop.run()``: to the end), and ``loop.result()`` gives the
    :class:`Result` (or raises the :class:`~flypar.errors.DivergenceError` that
    :func:`simulate` raises); ``loop.k`` is the next tick, ``loop.log`` the log
    filled so far, ``loop.done`` whether the run has ended. ``simulate(...)`` is
    ``loop = build_loop(...); loop.run(); loop.result()``.

    Parameters
    ----------
    stepwise : bool
        ``False`` (default): with the compiled engine on flypar's plant, every
        step runs inside the kernel (:class:`CompiledLoop`). ``True``: the Python
        loop around the engine's parts (:class:`SimulationLoop`), whose
        :meth:`~SimulationLoop.tick` and :meth:`~SimulationLoop.advance` can be
        called apart, so that the rotor forces can be changed between them (as
        :mod:`flypar.envs` does). Both give the same log.

    Examples
    --------
    >>> import flypar
    >>> loop = flypar.build_loop("stabilise", duration=0.01)
    >>> while not loop.done:
    ...     failure = loop.step()
    >>> loop.k, loop.result().summary["duration_s"]
    (11, 0.01)
    """
    scenario = _ALIASES.get(scenario, scenario)
    if plant not in PLANTS:
        raise InputError(f"unknown plant {plant!r}; choose one of {PLANTS}")
    check_engine(engine)
    if disturbances is None:
        disturbances = Disturbances()
    elif not isinstance(disturbances, Disturbances):
        raise InputError(
            f"disturbances must be a flypar.Disturbances, got {type(disturbances).__name__}"
        )
    estimator_settings = estimator or EstimatorSettings()
    if disturbance_observer is not None:
        if not isinstance(disturbance_observer, bool):
            raise InputError(
                f"disturbance_observer must be True or False, got {disturbance_observer!r}"
            )
        estimator_settings = replace(
            estimator_settings, disturbance_estimation=disturbance_observer
        )
    if noise == 0:
        encoder_counts = None
    settings = controller or ControllerSettings(
        gains=gains or Gains(),
        perturbation_compensation=perturbation_compensation,
        dt=SimulationOptions.dt,
    )
    if mode is not None:
        settings = replace(settings, interaction=replace(settings.interaction, mode=mode))
    if scenario == "push" and controller is None:  # at the robot's limits: keep the attitude
        settings = replace(settings, keep_torques=True)
    if environment is None and scenario == "push":
        environment = push_wall()
    walls = check_walls(environment)
    if scenario == "push":
        push = push or PushPlan()
        if force is not None:
            push = replace(push, force=force)
        if not walls:
            raise InputError("the push scenario needs a wall: give environment=[flypar.Wall(...)]")
    elif push is not None or force is not None:
        raise InputError(f"force and push are options of the push scenario, not of {scenario!r}")
    sensor_settings = sensors or SensorSettings(
        noise=noise, encoder_counts=encoder_counts, seed=seed
    )
    options = SimulationOptions(
        scenario,
        t_e,
        noise,
        seed,
        duration,
        perturbation_compensation,
        encoder_counts,
        divergence_bound=divergence_bound,
        disturbance_observer=estimator_settings.disturbance_estimation,
        disturbances=disturbances,
        environment=walls,
        push=push,
        interaction_mode=settings.interaction.mode,
        force_sensor=sensor_settings.force_sensor,
        plant=plant,
        engine=engine,
    )
    _check_options(options)
    if robot is None:
        robot = load_robot(_resolve_params(params))
    plant_robot = robot
    if plant_params is not None:
        plant_params = _resolve_params(plant_params, "plant_params")
        if plant_params != robot.params:
            plant_robot = load_robot(plant_params)
    different_plant = None if plant_robot is robot else plant_robot.params
    start_q9 = default_configuration()
    task = None
    if push is not None:
        if trajectory is not None:
            raise InputError("the push scenario plans its own motion: give push=, not trajectory=")
        task = PushTask(push, walls[0], start_q9[list(Q_P)], sensor_settings.force_sensor)
        trajectory = task.reconfigure
        if duration is None:  # the longest the run may take; it ends after the tail
            duration = push.nominal_duration() + push.approach_limit / push.approach_speed
        options = replace(options, duration=float(duration), requested_window=window)
        if window is not None:
            summary_window(trajectory, options.duration, window)
    elif trajectory is None:
        trajectory = make_trajectory(options, start_q9)
    elif not isinstance(trajectory, Trajectory):
        raise InputError(f"trajectory must be a flypar.Trajectory, got {type(trajectory).__name__}")
    if task is None:
        options = _resolve_run(options, trajectory, window)
        check_trajectory(robot, trajectory, options.duration, start_q9[list(Q_P)])
        poses = np.vstack([start_q9[list(Q_P)], trajectory.waypoints])
    else:
        check_trajectory(robot, trajectory, trajectory.end, start_q9[list(Q_P)])
        poses = np.vstack([start_q9[list(Q_P)], trajectory.waypoints])
    check_flyable(robot, poses)
    if different_plant is not None:
        check_flyable(plant_robot, poses)
    if walls:
        check_start_clear(robot, start_q9, walls)
        if task is not None:
            check_push(robot, task)
        else:
            check_clearance(robot, planned_poses(trajectory, options.duration), walls)
    compiled = engine == "compiled"
    if options.plant == "mujoco":
        from .mujoco_plant import MujocoPlant

        plant_class = MujocoPlant
    else:
        plant_class = CompiledPlant if compiled else Plant
    plant = plant_class(
        plant_robot,
        dt=options.dt,
        rotor_time_constant=disturbances.rotor_time_constant,
        environment=walls,
    )
    plant.reset(start_q9)
    parts = _Loop(
        Sensors(sensor_settings),
        (CompiledEstimator if compiled else StateEstimator)(
            sensor_settings, options.dt, estimator_settings
        ),
        (CompiledController if compiled else CascadeController)(robot, settings),
        disturbances,
        Wind(
            disturbances.wind_std,
            disturbances.wind_correlation_time,
            options.dt,
            sensor_settings.seed,
            disturbances.wind_axes,
        )
        if disturbances.wind_std > 0
        else None,
        walls,
        task,
    )

    n = int(round(options.duration / options.dt))
    log = {name: np.zeros((n + 1, *shape)) for name, (shape, _, _) in LOG_COLUMNS.items()}
    log["saturated"] = np.zeros((n + 1, 8), dtype=bool)
    log["in_contact"] = np.zeros(n + 1, dtype=bool)
    # the whole loop in the kernel, unless a policy acts inside it or MuJoCo is the plant
    in_kernel = compiled and not stepwise and options.plant == "pinocchio"
    kind = CompiledLoop if in_kernel else SimulationLoop
    return kind(options, robot, different_plant, plant, parts, trajectory, task, log, n)


_prepare = build_loop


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
    measurements: deque = field(init=False)
    """The last ``measurement_delay + 1`` measurements, oldest first."""

    def __post_init__(self) -> None:
        self.measurements = deque(maxlen=self.disturbances.measurement_delay + 1)
        self.tool_force_estimate = np.zeros(3)
        """Λ b_tool (3,) of the last tick: the contact as the disturbance estimate sees it."""
        self.reference: tuple | None = None
        """This tick's (q_p^d, q̇_p^d, q̈_p^d), each (4,)."""
        self.tool_force: np.ndarray | None = None
        """The force sensor's reading (3,) of this tick (None without walls or sensor)."""

    def measure(self, q9: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measurement of this tick, and the one the controller sees (after the delay;
        the first measurement until there is one that old)."""
        q_m = self.sensor.measure(q9)
        self.measurements.append(q_m)
        return q_m, self.measurements[0]


#: Ticks the compiled loop runs per call into the kernel (the progress bar's step).
KERNEL_CHUNK = 500


@dataclass
class SimulationLoop:
    """One closed-loop run, tick by tick: what :func:`simulate` and :mod:`flypar.envs` drive.

    Each :meth:`step` is one control period: the sensors measure the plant, the
    estimator fuses the measurement, the cascade computes the rotor forces, the
    log gets its row, and the plant advances ``dt`` with those forces held. This
    is the Python reference of the loop; :class:`CompiledLoop` runs the same
    steps in the kernel (``flypar/cpp/loop.cpp``). Build one with :func:`build_loop`,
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
                self._run(min(self.k + (KERNEL_CHUNK if bar is not None else end), end))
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
            failure = _out_of_bounds(k, q9, desired, options)
            if failure is not None:
                return failure
        observer = loop.observer
        q_m, q_seen = loop.measure(q9)
        q_e, v_e = observer.update(q_seen, observer.predicted)
        b = observer.b if observer.disturbance_gain is not None else None
        contact = None
        if loop.walls:
            contact, failure = self._contact_tick(t, q9, q_e)
            if failure is not None:
                return failure
            if loop.task is not None:
                desired, rate, acceleration = loop.reference
                failure = _out_of_bounds(k, q9, desired, options)
                if failure is not None:
                    return failure
        out = loop.cascade.step(q_e, v_e, desired, rate, acceleration, b, contact, loop.tool_force)
        observer.predicted = out.predicted_acceleration
        if loop.task is not None:
            if contact is not None:
                log["force_measured"][k] = float(out.contact_force @ loop.task.wall.n)
            elif not loop.sensor.settings.force_sensor and b is not None:
                # the contact as the disturbance estimate sees it, for the next tick's search
                loop.tool_force_estimate = loop.cascade.unexplained_tool_force(b)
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
            "rotor_forces_commanded": out.rotor_forces,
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
            return None, (
                k,
                f"no contact found {task.plan.approach_limit:g} m beyond the wall's face",
                "no_contact",
            )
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
        external = external_forces(loop.disturbances, k * self.options.dt, loop.wind)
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
            **{name: column[:rows] for name, column in self.log.items()},
        )
        result.summary = summarize(result, wall_time=wall)
        return result


@dataclass
class CompiledLoop(SimulationLoop):
    """:class:`SimulationLoop` with every step in the kernel (``flypar/cpp/loop.cpp``).

    The references (the push: its reconfiguration), the measurement noise (NumPy's
    seeded generators, as the reference draws them) and the external forces are
    computed in Python before the run; the kernel then measures, estimates, controls
    (the push: with its task, ``flypar/cpp/interaction.cpp``), logs and integrates in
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

    def _run(self, end: int) -> None:
        """Run the ticks before ``end`` in the kernel (fewer if the run ends first)."""
        self.k = self._kernel.run(self.k, end)
        self.n = self._kernel.last_tick
        if self._task is not None:  # the phases reached, as the Python task keeps them
            self.task.phases.update(self._task.phases)
            self.task.touch = self._task.touch
        rows, reason, message, value = self._kernel.failure
        if rows >= 0:
            self.failure = _failure(rows, reason, message, value, self.options)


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
    if reason == "no_contact":
        limit = options.push.approach_limit
        message = f"no contact found {limit:g} m beyond the wall's face"
    elif reason == "tracking_error":
        message = f"effector error {value:.3f} m exceeds the bound {options.divergence_bound:g} m"
    elif reason == "singularity":  # value: q21
        message = (
            f"q21 = {value:.4f} rad entered the singular band "
            f"(|sin q21| = {abs(np.sin(value)):.4f} < {SINGULARITY_THRESHOLD:g})"
        )
    return (rows, message, reason)


def _out_of_bounds(k, q9, desired, options):
    """A failure if the state at tick ``k`` is beyond the divergence bounds, else None."""
    error = _effector_error(q9, desired)
    if error > options.divergence_bound:
        return _failure(k, "tracking_error", "", error, options)
    if abs(np.sin(q9[6])) < SINGULARITY_THRESHOLD:
        return _failure(k, "singularity", "", q9[6], options)
    return None


def _progress(n: int, options: SimulationOptions, enabled: bool):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=n + 1, desc=f"{options.scenario}", unit="tick", unit_scale=True, leave=False)


def _stats(values: np.ndarray, scale: float) -> dict[str, float | None]:
    """Final, RMS and max of ``|values| · scale``; ``None`` each for no values at all."""
    if values.size == 0:
        return {"final": None, "rms": None, "max": None}
    values = np.abs(values) * scale
    return {
        "final": float(values[-1]),
        "rms": float(np.sqrt(np.mean(values**2))),
        "max": float(values.max()),
    }


def rotor_name(index: int) -> str:
    """``"drone i rotor k"`` of the rotor ``index`` (0–7) of the eight rotor forces."""
    return f"drone {index // 4 + 1} rotor {index % 4 + 1}"


def _worst_clipping(result: Result, rows: np.ndarray | None = None) -> dict | None:
    """The command furthest beyond the rotor limits (over ``rows``, default all), or None.

    Which rotor (:func:`rotor_name` and its index 0–7), when (s), what the cascade
    commanded and the limit it was clipped to (N).
    """
    commanded, clipped = result.rotor_forces_commanded, result.rotor_forces
    if rows is not None:
        commanded, clipped = commanded[rows], clipped[rows]
    excess = np.abs(commanded - clipped)
    if excess.size == 0 or not excess.max() > 0.0:
        return None
    k, j = np.unravel_index(int(excess.argmax()), excess.shape)
    time_s = result.t[k] if rows is None else result.t[rows][k]
    return {
        "rotor": rotor_name(int(j)),
        "index": int(j),
        "time_s": float(time_s),
        "commanded_N": float(commanded[k, j]),
        "limit_N": float(clipped[k, j]),
    }


#: Time (s) without a clipped rotor that separates two episodes of clipping.
CLIPPING_GAP = 0.5


def failure_cause(result: Result, reason: str) -> dict:
    """What gave out in a run that failed with ``reason``, from its log up to the failure.

    ``"rotor_limits"`` when the rotors were clipped in the last :data:`CLIPPING_GAP`
    seconds before the failure (with that episode's start, its clipped ticks and its
    worst command, :func:`_worst_clipping`); else ``"singular_band"`` when the chain
    entered it, or ``"tracking"``. Each has the smallest singularity margin
    |sin q21| of the run (``margin``, at ``margin_time_s``) and a ``message`` that
    says it in a sentence.
    """
    t, stopped = result.t, float(result.t[-1])
    clipped = np.flatnonzero(result.saturated.any(axis=1))
    margin = np.abs(np.sin(result.q[:, 6]))
    k = int(margin.argmin())
    smallest = {"margin": float(margin[k]), "margin_time_s": float(t[k])}
    if clipped.size and t[clipped[-1]] >= stopped - CLIPPING_GAP:
        gaps = np.flatnonzero(np.diff(t[clipped]) > CLIPPING_GAP)
        episode = clipped[gaps[-1] + 1 :] if gaps.size else clipped
        worst = _worst_clipping(result, episode)
        limits = f"[{result.params.rotor_force_min:g}, {result.params.rotor_force_max:g}] N"
        return {
            "cause": "rotor_limits",
            "start_s": float(t[episode[0]]),
            "ticks": int(episode.size),
            "worst": worst,
            **smallest,
            "message": (
                f"the rotor limits gave out: from {t[episode[0]]:.3f} s the cascade asked "
                f"for forces beyond {limits} on {episode.size} ticks, worst {worst['rotor']} "
                f"commanded {worst['commanded_N']:.1f} N at {worst['time_s']:.3f} s"
            ),
        }
    quiet = f"no rotor was clipped in the last {CLIPPING_GAP:g} s"
    if reason == "singularity":
        return {
            "cause": "singular_band",
            **smallest,
            "message": f"the chain was driven into the singular band with the rotors in range "
            f"({quiet})",
        }
    return {
        "cause": "tracking",
        **smallest,
        "message": f"the tracking itself: {quiet}, and the singularity margin |sin q21| "
        f"stayed above {margin[k]:.3f}",
    }


def summarize(result: Result, wall_time: float | None = None) -> dict:
    """The run's summary: errors over the scenario's window, forces, rates, saturation."""
    o = result.options
    (start, end), reason = result.window()
    window = (result.t >= start - 1e-9) & (result.t <= end + 1e-9)
    sat_rows = np.flatnonzero(result.saturated.any(axis=1))
    excess = result.rotor_forces_commanded - result.rotor_forces
    forces = result.rotor_forces_commanded
    summary = {
        "scenario": o.scenario,
        "plant": o.plant,
        "engine": o.engine,
        "duration_s": float(result.t[-1]),
        "t_e_s": o.t_e if o.scenario == "square" else None,
        "noise": o.noise,
        "seed": int(o.seed),
        "encoder_counts": o.encoder_counts,
        "perturbation_compensation": o.perturbation_compensation,
        "disturbance_observer": o.disturbance_observer,
        "disturbances": o.disturbances.differences(),
        "plant_differs": (
            {}
            if result.plant_params is None
            else parameter_differences(result.params, result.plant_params)
        ),
        "params": {
            f.name: _json_value(getattr(result.params, f.name))
            for f in dataclasses.fields(RobotParams)
        },
        "environment": [
            {
                "point": list(w.point),
                "normal": list(w.normal),
                "stiffness": w.stiffness,
                "damping": w.damping,
                "friction": w.friction,
                "top": w.top,
            }
            for w in o.environment
        ],
        "window_s": [start, end],
        "window_reason": reason,
        "effector_error_mm": _stats(result.effector_error[window], 1e3),
        "phi_error_mrad": _stats(result.q_p_error[window, 2], 1e3),
        "q21_error_mrad": _stats(result.q_p_error[window, 3], 1e3),
        "lateral_x_mm": _stats(result.q[window, 0], 1e3),
        "rotor_force_range_N": [float(forces[window].min()), float(forces[window].max())],
        "rotor_force_range_whole_run_N": [float(forces.min()), float(forces.max())],
        "max_roll_rate_rad_s": float(np.abs(result.drone_rates[window]).max()),
        "saturation": {
            "ticks": int(len(sat_rows)),
            "first_time_s": float(result.t[sat_rows[0]]) if len(sat_rows) else None,
            "last_time_s": float(result.t[sat_rows[-1]]) if len(sat_rows) else None,
            "worst_excess_N": float(np.abs(excess).max()),
            "ticks_in_window": int(np.count_nonzero(result.saturated[window].any(axis=1))),
            "worst": _worst_clipping(result),
        },
        "max_loop_residual": float(result.loop_residual.max()),
        "min_singularity_margin": float(np.abs(np.sin(result.q[:, 6])).min()),
        "singularity_threshold": SINGULARITY_THRESHOLD,
    }
    if result.phases is not None:
        summary.update(push_summary(result, window))
    if wall_time is not None:
        summary["wall_time_s"] = wall_time
        summary["real_time_factor"] = float(result.t[-1] / wall_time) if wall_time > 0 else None
    return summary


def push_summary(result: Result, window: np.ndarray) -> dict:
    """The push scenario's part of the summary (see docs/log.md)."""
    o = result.options
    wall = o.environment[0]
    phases = result.phases
    normal = result.contact_force @ wall.n  # the normal force pushing into the wall (N)
    force_error = normal - result.force_desired
    tangent = np.array([0.0, -wall.n[2], wall.n[1]])  # along the face, in the plane x = 0
    desired = np.column_stack([np.zeros(len(result.t)), result.q_p_desired[:, :2]])
    along = (result.q[:, :3] - desired) @ tangent
    summary = {
        "force_desired_N": o.push.force,
        "interaction_mode": o.interaction_mode,
        "force_sensor": o.force_sensor,
        "wall": {
            "stiffness_N_m": wall.stiffness,
            "damping_N_s_m": wall.damping,
            "friction": wall.friction,
        },
        "phases_s": {k: float(v) for k, v in phases.items()},
        "normal_force_error_N": _stats(force_error[window], 1.0),
        "tangential_error_mm": _stats(along[window], 1e3),
        "force_overshoot_N": None,
        "contact_losses": {"count": 0, "times_s": []},
        "rotor_force_range_after_20ms_N": None,
    }
    after = result.t > 0.02
    if after.any():
        forces = result.rotor_forces_commanded[after]
        summary["rotor_force_range_after_20ms_N"] = [float(forces.min()), float(forces.max())]
    if "press" in phases:
        pressing = (result.t >= phases["press"] - 1e-9) & (result.t < phases["slide"] - 1e-9)
        if pressing.any():
            summary["force_overshoot_N"] = max(0.0, float(force_error[pressing].max()))
        # a touch: the applied force above the threshold no force sensor can tell from noise
        touched = np.flatnonzero(normal > CONTACT_FORCE_THRESHOLD)
        if touched.size:
            first = touched[0]
            last = int(np.searchsorted(result.t, phases["back_off"] - 1e-9))
            held = result.in_contact[first:last]
            lost = np.flatnonzero(held[:-1] & ~held[1:]) + first + 1
            summary["contact_losses"] = {
                "count": int(lost.size),
                "times_s": [float(result.t[k]) for k in lost],
            }
            summary["first_touch_s"] = float(result.t[first])
    return summary


def _stats_row(label: str, stats: dict) -> str:
    """One line of the summary's table: final, RMS and max (``—`` where there is none)."""
    cells = ("—" if stats[k] is None else f"{stats[k]:.4g}" for k in ("final", "rms", "max"))
    return f"{label:24s}" + "".join(f"{cell:>10s}" for cell in cells)


def summary_table(summary: dict) -> str:
    """The summary as a plain-text table for the terminal."""
    lines = [
        f"{summary['scenario']} (window {summary['window_s'][0]:g}–{summary['window_s'][1]:g} s: "
        f"{summary.get('window_reason') or 'the scenario window'})"
    ]
    differs = summary.get("plant_differs") or {}
    if differs:
        changes = ", ".join(f"{name} {model} → {plant}" for name, (model, plant) in differs.items())
        lines.append(f"plant differs from the model: {changes}")
    if summary.get("disturbances"):
        changes = ", ".join(f"{name} = {value}" for name, value in summary["disturbances"].items())
        lines.append(f"disturbances: {changes}")
    if summary.get("disturbance_observer") is False:
        lines.append("disturbance estimation off (the paper's controller)")
    lines.append(f"{'':24s}{'final':>10s}{'RMS':>10s}{'max':>10s}")
    for key, label in (
        ("effector_error_mm", "effector position (mm)"),
        ("phi_error_mrad", "φ error (mrad)"),
        ("q21_error_mrad", "q21 error (mrad)"),
        ("lateral_x_mm", "lateral x (mm)"),
    ):
        lines.append(_stats_row(label, summary[key]))
    if "normal_force_error_N" in summary:
        for key, label in (
            ("normal_force_error_N", "normal force (N)"),
            ("tangential_error_mm", "along the wall (mm)"),
        ):
            lines.append(_stats_row(label, summary[key]))
        overshoot = summary["force_overshoot_N"]
        lines.append(
            f"{'touch overshoot':24s}"
            + ("not touched" if overshoot is None else f"{overshoot:10.3f} N")
        )
        losses = summary["contact_losses"]
        times = ", ".join(f"{t:.3f}" for t in losses["times_s"][:5])
        lines.append(
            f"{'contact losses':24s}{losses['count']:10d}" + (f" (at {times} s)" if times else "")
        )
        lines.append(
            f"{'force sensing':24s}"
            + ("   sensor" if summary["force_sensor"] else "   estimated from b")
            + f", {summary['interaction_mode']} control"
        )
    lo, hi = summary["rotor_force_range_N"]
    lines.append(f"{'commanded rotor forces':24s}{lo:10.3f} to {hi:.3f} N")
    lines.append(f"{'max drone roll rate':24s}{summary['max_roll_rate_rad_s']:10.3f} rad/s")
    sat = summary["saturation"]
    if sat["ticks"]:
        worst = sat["worst"]
        lines.append(
            f"{'rotor clipping':24s}{sat['ticks']:10d} ticks, {sat['first_time_s']:.3f}–"
            f"{sat['last_time_s']:.3f} s, worst {sat['worst_excess_N']:.3f} N"
            + (f" ({worst['rotor']} at {worst['time_s']:.3f} s)" if worst else "")
        )
    else:
        lines.append(f"{'rotor clipping':24s}{'none':>10s}")
    if "real_time_factor" in summary:
        lines.append(
            f"{'wall time':24s}{summary['wall_time_s']:10.2f} s "
            f"({summary['real_time_factor']:.2f}× real time)"
        )
    return "\n".join(lines)


__all__ = [
    "LOG_COLUMNS",
    "Result",
    "SCENARIOS",
    "SimulationError",
    "SimulationOptions",
    "push_summary",
    "simulate",
    "summarize",
    "summary_table",
    "build_loop",
    "SimulationLoop",
    "CompiledLoop",
]
