"""The closed loop of paper §5: plant, sensors and the cascade at 1 kHz, and its scenarios.

``simulate("stabilise")`` (§5.2) starts from the default unstable pose (docs/model.md) with level
drones and holds q_p^d at the start values; ``simulate("square")`` (§5.3) does
the same for ``SQUARE_START`` = 3 s, then runs the square, ``t_e`` seconds per
edge. Each control period the sensors measure the plant, the controller computes
the rotor forces from the measurement only, and the plant advances ``dt`` with
those forces held (zero-order hold).

The plant may be another robot than the controller's model (``plant_params``) and
may be disturbed (:class:`~flypar.world.disturbances.Disturbances`: rotor lag, a force
at the tool, wind on the drones, a measurement delay); the state estimator's
disturbance estimation (on by default) lets the controller cancel what its model
does not explain.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ..control.cascade import (
    CascadeController,
    ControllerSettings,
    Gains,
)
from ..control.estimator import EstimatorSettings, StateEstimator
from ..control.interaction import PushPlan, PushTask, push_wall
from ..control.trajectory import SQUARE_START, Trajectory, hold, square
from ..engine import (
    CompiledController,
    CompiledEstimator,
    CompiledPlant,
    check_engine,
)
from ..errors import (
    InputError,
)
from ..robot.model import Q_P, default_configuration
from ..robot.params import RobotParams
from ..robot.robot import Robot, load_robot
from ..world.contact import Wall, check_walls
from ..world.disturbances import Disturbances, Wind
from ..world.plant import Plant
from ..world.sensors import ENCODER_COUNTS, Sensors, SensorSettings
from .checks import (
    check_clearance,
    check_flyable,
    check_push,
    check_start_clear,
    check_trajectory,
    planned_poses,
    summary_window,
)
from .log import LOG_COLUMNS
from .loop import CompiledLoop, SimulationLoop, _Loop
from .options import (
    _ALIASES,
    DIVERGENCE_BOUND,
    PLANTS,
    SQUARE_TAIL,
    STABILISE_DURATION,
    SimulationOptions,
    _check_options,
)
from .result import Result, _resolve_params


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
        motion, or the last second of a hold (:func:`flypar.sim.checks.summary_window`).
    plant_params : RobotParams, TOML path or None
        The robot the plant simulates, when it is not the controller's model
        (``None``: the controller's). The summary records where they differ.
    disturbances : Disturbances, optional
        Rotor lag, tool force, wind and measurement delay (default: none).
    environment : Wall or sequence of Wall, optional
        Walls the tool touches (:class:`flypar.Wall`); the push scenario's default is
        its block (:func:`flypar.control.interaction.push_wall`), the others have none.
    force : float, optional
        The push scenario's desired normal force (N); default 2 N (``push.force``).
    mode : {"force", "impedance"}, optional
        Force/position control in contact (default: the controller's,
        ``"force"``, see docs/control.md).
    push : PushPlan, optional
        The push scenario's whole plan (phases, pose in contact).
    plant : {"pinocchio", "mujoco"}
        The simulator the controller flies: flypar's plant (Pinocchio's constrained
        dynamics, the default) or MuJoCo's (:mod:`flypar.world.mujoco_plant`, the optional
        ``mujoco`` package).
    disturbance_observer : bool, optional
        Estimate and cancel the acceleration the model does not explain; default:
        that of ``estimator`` (on unless it says otherwise).
    engine : {"compiled", "python"}
        Who computes the loop: the compiled engine (:mod:`flypar.engine`, C++ on
        Pinocchio's C++ API, the default) or the readable Python reference
        (:mod:`flypar.control`, :mod:`flypar.world.plant`). The tests hold them equal.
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
        (:func:`flypar.sim.checks.check_flyable`); a bad wall, or a desired force
        that is not positive or beyond the robot's capability at the contact pose
        (:func:`flypar.control.interaction.check_push`).
    TrajectoryError
        Before the run: a desired trajectory that is unsafe or mistaken
        (:func:`flypar.sim.checks.check_trajectory`), or that would bring a link, a
        drone or a rotor disc into a wall's solid (:func:`flypar.sim.checks.check_clearance`).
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
        from ..world.mujoco_plant import MujocoPlant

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
