"""The scenarios of paper §5 and the push, by name: the keyword shortcuts of a run.

``simulate("stabilise")`` (§5.2) starts from the default unstable pose (docs/model.md)
with level drones and holds q_p^d at the start values; ``simulate("square")`` (§5.3)
does the same for ``SQUARE_START`` = 3 s, then runs the square, ``t_e`` seconds per
edge; ``simulate("push")`` presses on a wall (docs/interaction.md). Each keyword of
:func:`simulate` is a shortcut for a part of a :class:`~flypar.sim.parts.Run`
(:func:`run_from` builds it); :func:`build_loop` builds the run's loop to step it.
"""

from __future__ import annotations

import inspect
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

from ..control.cascade import ControllerSettings, Gains
from ..control.custom import is_custom
from ..control.estimator import EstimatorSettings
from ..control.interaction import PushPlan, ceiling_plan, ceiling_wall, faces_down, push_wall
from ..control.offboard import Offboard
from ..control.trajectory import Trajectory
from ..errors import InputError
from ..robot.params import RobotParams
from ..robot.robot import Robot
from ..world.contact import Wall, check_walls
from ..world.disturbances import Disturbances
from ..world.sensors import ENCODER_COUNTS, SensorSettings
from .loop import SimulationLoop
from .options import _ALIASES, DIVERGENCE_BOUND, SCENARIOS, SimulationOptions
from .parts import Flip, Follow, Push, Run, Square, Stabilise, Task, Vehicle, World
from .result import Result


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
    controller: ControllerSettings | object | None = None,
    sensors: SensorSettings | None = None,
    estimator: EstimatorSettings | None = None,
    robot: Robot | None = None,
    trajectory: Trajectory | object | None = None,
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
    forces: object | None = None,
    offboard: Offboard | bool | None = None,
    progress: bool = False,
) -> Result:
    """Run one of the paper's closed-loop experiments, or the push on a wall.

    The keywords are shortcuts for the parts of a :class:`~flypar.sim.parts.Run`
    (``simulate(...)`` is ``run_from(...).simulate()``): a :class:`Task` (``scenario``,
    ``t_e``, ``duration``, ``window``, ``trajectory``, ``push``, ``force``), a
    :class:`Vehicle` (``params``, ``robot``, ``gains``, ``controller``, ``mode``,
    ``perturbation_compensation``, ``estimator``, ``disturbance_observer``), a
    :class:`World` (``plant``, ``plant_params``, ``disturbances``, ``environment``,
    ``forces``) and the :class:`SensorSettings` (``noise``, ``seed``,
    ``encoder_counts``, ``sensors``).

    Parameters
    ----------
    scenario : {"square", "stabilise", "push", "flip", "ceiling"} (alias "stabilize")
        ``"flip"``: through the Type-2 singularity to the other assembly mode and back
        (:class:`~flypar.sim.parts.Flip`, docs/reconfiguration.md). ``"ceiling"``: the push
        on a ceiling (:func:`~flypar.control.interaction.ceiling_wall`) that only the tool
        above the drones reaches: the push flips there first; so does any push on a wall
        that faces down (:func:`~flypar.control.interaction.ceiling_plan`).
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
        Override the controller's gains, the whole controller settings (or give a
        controller of one's own: an object with ``step(t, q9, v9, reference)``,
        :mod:`flypar.control.controller_template`), the sensor settings (``sensors``
        wins over ``noise``, ``seed``, ``encoder_counts``) or the state estimator's tuning.
    robot : Robot, optional
        An already loaded robot (its parameters win over ``params``).
    trajectory : Trajectory, optional
        A desired q_p of your own instead of the scenario's (m, rad): a
        :class:`~flypar.Trajectory` or any object of its shape
        (:mod:`flypar.control.trajectory_template`); it must start at the start pose
        (:func:`flypar.default_configuration`).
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
    forces : object with ``forces(t, q9, v9)``, or a function ``f(t, q9, v9)``, optional
        A disturbance of one's own: world forces (3, 3) (N) on the tool and the drones'
        CoMs at the plant's state (:mod:`flypar.world.disturbance_template`).
    offboard : Offboard or bool, optional
        The autopilot mode (:class:`flypar.Offboard`, ``True`` for its defaults): the
        estimator and the cascade at its outer rate, each drone flying their setpoints with
        its own autopilot (docs/autopilot.md). ``None``/``False``: the direct mode.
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
        Before the run: a bad option (a noise above :data:`~flypar.sim.options.NOISE_MAX`,
        a malformed ``window``).
    ParameterError
        Before the run: rotors that cannot hold the robot up
        (:func:`flypar.sim.checks.check_flyable`); a bad wall, or a desired force
        that is not positive or beyond the robot's capability at the contact pose
        (:func:`flypar.sim.checks.check_push`).
    TrajectoryError
        Before the run: a desired trajectory that is unsafe or mistaken
        (:func:`flypar.sim.checks.check_trajectory`), or that would bring a link, a
        drone or a rotor disc into a wall's solid (:func:`flypar.sim.checks.check_clearance`).
    DivergenceError
        If the run diverges (NaN, loop opened, tracking error above ``divergence_bound``,
        chain in the singular band); its ``result`` holds the log up to then.
    """
    options = dict(locals())  # the keywords above, as given
    progress = options.pop("progress")
    return run_from(**options).simulate(progress)


def run_from(scenario: str = "square", **options) -> Run:
    """The :class:`~flypar.sim.parts.Run` that :func:`simulate`'s keywords describe.

    Takes every keyword of :func:`simulate` (but ``progress``); refuses an unknown one
    by name, with the valid ones.
    """
    options.pop("progress", None)
    o = _keywords(scenario, options)
    task = _task(o)
    return Run(
        task=task,
        vehicle=_vehicle(o, task),
        world=_world(o),
        sensors=o.sensors
        or SensorSettings(
            noise=o.noise, encoder_counts=None if o.noise == 0 else o.encoder_counts, seed=o.seed
        ),
        engine=o.engine,
        divergence_bound=o.divergence_bound,
    )


def build_loop(scenario: str = "square", *, stepwise: bool = False, **options) -> SimulationLoop:
    """Check the options and build the loop of a run, ready to step: :func:`simulate`'s first half.

    Takes every keyword of :func:`simulate` (but ``progress``, an option of
    :meth:`SimulationLoop.run`) and refuses the same bad options before any time
    is spent. ``loop.step()`` runs one control period (1 ms), ``loop.run(n)`` runs
    ``n`` of them (``loop.run()``: to the end), and ``loop.result()`` gives the
    :class:`Result` (or raises the :class:`~flypar.errors.DivergenceError` that
    :func:`simulate` raises); ``loop.k`` is the next tick, ``loop.log`` the log
    filled so far, ``loop.done`` whether the run has ended. ``simulate(...)`` is
    ``loop = build_loop(...); loop.run(); loop.result()``; the same from parts:
    ``Run(...).loop()``.

    Parameters
    ----------
    stepwise : bool
        ``False`` (default): with the compiled engine on flypar's plant, every
        step runs inside the kernel (:class:`CompiledLoop`). ``True``: the Python
        loop around the engine's parts (:class:`SimulationLoop`), whose
        :meth:`~SimulationLoop.tick` (log tick ``loop.k``) and
        :meth:`~SimulationLoop.advance` (the plant from it, with the rotor forces
        given) can be called apart, so that the rotor forces can be changed between
        them, as :mod:`flypar.envs.episode` does; the caller then moves ``loop.k`` on
        by one (``step()`` does all three). Both give the same log.

    Examples
    --------
    >>> import flypar
    >>> loop = flypar.build_loop("stabilise", duration=0.01)
    >>> while not loop.done:
    ...     failure = loop.step()
    >>> loop.k, loop.result().summary["duration_s"]
    (11, 0.01)
    """
    return run_from(scenario, **options).loop(stepwise)


#: The keywords of :func:`simulate` a run takes (all but ``progress``).
KEYWORDS = tuple(name for name in inspect.signature(simulate).parameters if name != "progress")


def _keywords(scenario: str, options: dict) -> SimpleNamespace:
    """Every keyword of :func:`simulate`, its default where not given; an unknown one refused."""
    unknown = [name for name in options if name not in KEYWORDS]
    if unknown:
        raise InputError(
            f"unknown option {unknown[0]!r}; the options are {', '.join(KEYWORDS[1:])}"
        )
    bound = inspect.signature(simulate).bind(scenario, **options)
    bound.apply_defaults()
    o = SimpleNamespace(**bound.arguments)
    o.scenario = _ALIASES.get(o.scenario, o.scenario)
    if o.scenario not in SCENARIOS:
        raise InputError(f"unknown scenario {o.scenario!r}; choose one of {SCENARIOS}")
    if o.scenario == "ceiling":  # the push, on a ceiling by default
        o.scenario = "push"
        o.environment = ceiling_wall() if o.environment is None else o.environment
    return o


def _task(o: SimpleNamespace) -> Task:
    """What the run does: the scenario, or a trajectory of one's own, or the push."""
    if o.scenario == "push":
        if o.trajectory is not None:
            raise InputError("the push scenario plans its own motion: give push=, not trajectory=")
        walls = check_walls(o.environment)
        ceiling = bool(walls) and faces_down(walls[0].n)  # the tool must be above the drones
        plan = o.push or (ceiling_plan() if ceiling else PushPlan())
        if o.force is not None:
            plan = replace(plan, force=o.force)
        return Push(plan=plan, duration=o.duration, window=o.window)
    if o.push is not None or o.force is not None:
        raise InputError(f"force and push are options of the push scenario, not of {o.scenario!r}")
    if o.trajectory is not None:
        return Follow(o.trajectory, o.scenario, duration=o.duration, window=o.window)
    if o.scenario == "square":
        return Square(o.t_e, duration=o.duration, window=o.window)
    if o.scenario == "flip":
        return Flip(duration=o.duration, window=o.window)
    return Stabilise(duration=o.duration, window=o.window)


def _vehicle(o: SimpleNamespace, task: Task) -> Vehicle:
    """What flies: the controller's model, its controller (settings) and estimator."""
    estimator = o.estimator or task.default_estimator()
    if o.disturbance_observer is not None:
        if not isinstance(o.disturbance_observer, bool):
            raise InputError(
                f"disturbance_observer must be True or False, got {o.disturbance_observer!r}"
            )
        estimator = replace(estimator, disturbance_estimation=o.disturbance_observer)
    offboard = o.offboard
    if isinstance(offboard, bool):
        offboard = Offboard() if offboard else None
    if is_custom(o.controller):
        return Vehicle(o.params, o.controller, estimator, o.robot, offboard)
    default = task.default_controller()
    settings = o.controller or replace(
        default,
        gains=o.gains or default.gains,
        perturbation_compensation=o.perturbation_compensation,
        dt=SimulationOptions.dt,
    )
    if o.mode is not None:
        settings = replace(settings, interaction=replace(settings.interaction, mode=o.mode))
    return Vehicle(o.params, settings, estimator, o.robot, offboard)


def _world(o: SimpleNamespace) -> World:
    """What the world does: the plant, its robot, disturbances, walls, forces of one's own."""
    environment = o.environment
    if environment is None and o.scenario == "push":
        environment = push_wall()
    walls = check_walls(environment)
    if o.scenario == "push" and not walls:
        raise InputError("the push scenario needs a wall: give environment=[flypar.Wall(...)]")
    return World(
        plant=o.plant,
        params=o.plant_params,
        disturbances=Disturbances() if o.disturbances is None else o.disturbances,
        walls=walls,
        forces=o.forces,
    )


__all__ = ["KEYWORDS", "build_loop", "run_from", "simulate"]
