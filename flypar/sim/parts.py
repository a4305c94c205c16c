"""A run assembled from parts: what flies, what the world does, what is measured, what it does.

>>> import flypar
>>> run = flypar.Run(
...     flypar.Square(t_e=3.0),                               # what the run does, how long
...     vehicle=flypar.Vehicle(controller=flypar.ControllerSettings()),  # what flies, how
...     world=flypar.World(disturbances=flypar.Disturbances(measurement_delay=2)),
...     sensors=flypar.SensorSettings(noise=1e-3, seed=0),     # what is measured
... )
>>> loop = run.loop()           # checked before any time is spent; loop.step(), loop.run(n)
>>> loop.n                      # the run's last tick: 3 + 4 t_e + 1 s at 1 kHz
16000

Each part is a frozen dataclass that checks its own values; :class:`Run` checks that they
fit together (the rotors can hold the planned poses, the walls leave the robot room) and
builds the loop (:meth:`Run.loop`) or runs it (:meth:`Run.simulate`). A part of one's own
plugs in where flypar's stands: a controller (``Vehicle(controller=...)``,
:mod:`flypar.control.controller_template`), a trajectory (``Follow(trajectory)``,
:mod:`flypar.control.trajectory_template`), a disturbance of the state
(``World(forces=...)``, :mod:`flypar.world.disturbance_template`).
:func:`flypar.simulate`'s keywords are shortcuts that build these parts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from functools import partial
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..control.autopilot import Autopilot, tuned_inertia
from ..control.cascade import CascadeController, ControllerSettings, Gains
from ..control.crossing import crossing_table
from ..control.custom import CustomController, is_custom
from ..control.estimator import EstimatorSettings, StateEstimator
from ..control.interaction import TOUCH_TIME_LIMIT, PushPlan, PushTask, push_wall
from ..control.offboard import OFFBOARD_STD_FLOOR, Drones, Offboard, OffboardController
from ..control.presets import reconfiguration_estimator
from ..control.rolls import roll_table
from ..control.trajectory import SQUARE_START, Trajectory, hold, square
from ..control.trajectory_template import moves
from ..engine import (
    CompiledAutopilot,
    CompiledController,
    CompiledEstimator,
    CompiledPlant,
    check_engine,
    default_chain_forces,
)
from ..errors import InputError
from ..planning.crossing import (
    TILTED_FLIP,
    FlipManoeuvre,
    SwingParams,
    TiltedParams,
    build_flip,
    crossing_times,
    flip_then,
)
from ..robot.dynamics import tick_terms
from ..robot.model import Q_P, default_configuration
from ..robot.params import RobotParams, resolve_params
from ..robot.robot import Robot, load_robot
from ..world.contact import Wall, check_walls
from ..world.disturbances import Disturbances, drone_wind
from ..world.plant import Plant
from ..world.sensors import Sensors, SensorSettings, mocap_schedule
from .checks import (
    check_clearance,
    check_flyable,
    check_push,
    check_rolls,
    check_start_clear,
    check_trajectory,
    key_poses,
    planned_poses,
    summary_window,
)
from .log import new_log
from .loop import CompiledLoop, SimulationLoop, _Loop
from .options import (
    DIVERGENCE_BOUND,
    PLANTS,
    SQUARE_TAIL,
    STABILISE_DURATION,
    SimulationOptions,
    check_bound,
    check_duration,
    check_edge_time,
    check_motion_end,
    check_noise,
    check_seconds,
    check_seed,
)
from .result import Result


# -- what flies, and how it is controlled ------------------------------------------------
@dataclass(frozen=True)
class Vehicle:
    """The robot as its controller knows it, and how it is controlled.

    Parameters
    ----------
    params : RobotParams, TOML path or None
        The controller's (and estimator's) model of the robot (default: docs/model.md).
    controller : ControllerSettings, or an object with ``step(t, q9, v9, reference)``
        flypar's cascade with these settings (default: the paper's, with the
        disturbance cancellation), or a controller of one's own
        (:mod:`flypar.control.controller_template`).
    estimator : EstimatorSettings, optional
        The state estimator's tuning (default: :class:`EstimatorSettings`).
    robot : Robot, optional
        An already loaded model (it wins over ``params``).
    offboard : Offboard, optional
        The autopilot mode (:mod:`flypar.control.offboard`): the estimator and the cascade
        at its outer rate, sending each drone's autopilot setpoints. ``None`` (default):
        the direct mode, the cascade's rotor forces every control period.
    """

    params: RobotParams | str | Path | None = None
    controller: ControllerSettings | object | None = None
    estimator: EstimatorSettings | None = None
    robot: Robot | None = None
    offboard: Offboard | None = None

    def __post_init__(self) -> None:
        c = self.controller
        if c is not None and not isinstance(c, ControllerSettings) and not is_custom(c):
            raise InputError(
                "controller must be a flypar.ControllerSettings or an object with a "
                f"step(t, q9, v9, reference) method (flypar.control.controller_template), got {c!r}"
            )
        if self.estimator is not None and not isinstance(self.estimator, EstimatorSettings):
            raise InputError(
                f"estimator must be a flypar.EstimatorSettings, got {type(self.estimator).__name__}"
            )
        if self.robot is not None and not isinstance(self.robot, Robot):
            raise InputError(f"robot must be a flypar.Robot, got {type(self.robot).__name__}")
        if self.offboard is not None:
            if not isinstance(self.offboard, Offboard):
                raise InputError(
                    f"offboard must be a flypar.Offboard, got {type(self.offboard).__name__}"
                )
            if self.custom:
                raise InputError(
                    "the autopilot mode splits flypar's cascade at the drones: a controller "
                    "of one's own commands the rotors itself (offboard=None)"
                )

    @property
    def custom(self) -> bool:
        """Whether the controller is one of one's own (not flypar's cascade)."""
        return is_custom(self.controller)

    def load(self) -> Robot:
        """The controller's model, loaded into Pinocchio."""
        return self.robot if self.robot is not None else load_robot(resolve_params(self.params))


# -- what the world does to it -----------------------------------------------------------
@dataclass(frozen=True)
class World:
    """The robot as it is, and what it meets: the simulator, disturbances, walls.

    Parameters
    ----------
    plant : {"pinocchio", "mujoco"}
        The simulator (:data:`~flypar.sim.options.PLANTS`): flypar's plant (Pinocchio's
        constrained dynamics) or MuJoCo's.
    params : RobotParams, TOML path or None
        The robot the plant simulates, when it is not the controller's model.
    disturbances : Disturbances
        Rotor lag, a force at the tool, wind on the drones, a measurement delay.
    walls : Wall or sequence of Wall
        What the tool touches (the push presses on the first).
    forces : object with ``forces(t, q9, v9)``, or a function ``f(t, q9, v9)``, optional
        A disturbance of one's own (:mod:`flypar.world.disturbance_template`): world
        forces (3, 3) (N) on the tool and the drones' CoMs at the plant's true state.
    """

    plant: str = "pinocchio"
    params: RobotParams | str | Path | None = None
    disturbances: Disturbances = field(default_factory=Disturbances)
    walls: tuple[Wall, ...] = ()
    forces: object | None = None

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise InputError(f"unknown plant {self.plant!r}; choose one of {PLANTS}")
        if not isinstance(self.disturbances, Disturbances):
            raise InputError(
                f"disturbances must be a flypar.Disturbances, got "
                f"{type(self.disturbances).__name__}"
            )
        object.__setattr__(self, "walls", check_walls(self.walls))
        f = self.forces
        if f is not None and not (callable(f) or callable(getattr(f, "forces", None))):
            raise InputError(
                "forces must be a function f(t, q9, v9) or an object with a forces(t, q9, v9) "
                f"method (flypar.world.disturbance_template), got {f!r}"
            )

    def load(self, model: Robot) -> Robot:
        """The plant's robot: ``model`` itself unless :attr:`params` differ from its."""
        if self.params is None:
            return model
        params = resolve_params(self.params, "plant_params")
        return model if params == model.params else load_robot(params)

    def force_function(self):
        """The disturbance of one's own as a function ``(t, q9, v9) → (3, 3)``, or None."""
        f = self.forces
        return None if f is None else getattr(f, "forces", f)


# -- what the run does, and for how long -------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class Task:
    """What a run does and for how long; :class:`Stabilise`, :class:`Square`,
    :class:`Follow` and :class:`Push` are the tasks.

    ``duration`` (s) is the run's length (``None``: the task's own); ``window`` (s, s)
    the interval of the summary's errors (``None``: the task's motion).
    """

    duration: float | None = None
    window: tuple[float, float] | None = None

    #: The scenario's name, as the summary records it.
    scenario: ClassVar[str] = "task"

    def __post_init__(self) -> None:
        if self.duration is not None:
            check_duration(self.duration)

    def desired(self, start_q_p: np.ndarray, robot: Robot | None = None):
        """The desired q_p of the task from the start pose ``start_q_p`` (4,), planned for
        the controller's model ``robot`` where the task plans (the flip)."""
        raise NotImplementedError

    def default_controller(self) -> ControllerSettings:
        """flypar's cascade settings when the vehicle gives none: the paper's."""
        return ControllerSettings()

    def default_estimator(self) -> EstimatorSettings:
        """The state estimator's tuning when the vehicle gives none: the defaults."""
        return EstimatorSettings()

    def planned_duration(self, trajectory) -> float:
        """The run's length (s): :attr:`duration`, or the trajectory's end and 1 s more
        (a hold: :data:`~flypar.sim.options.STABILISE_DURATION`)."""
        if self.duration is not None:
            return float(self.duration)
        return trajectory.end + SQUARE_TAIL if moves(trajectory) else STABILISE_DURATION


@dataclass(frozen=True)
class Stabilise(Task):
    """Paper §5.2: from the start pose with level drones, hold it (6 s by default)."""

    scenario: ClassVar[str] = "stabilise"

    def desired(self, start_q_p: np.ndarray, robot: Robot | None = None) -> Trajectory:
        return hold(start_q_p)


@dataclass(frozen=True)
class Square(Task):
    """Paper §5.3: stabilise for 3 s, then the square, ``t_e`` seconds per edge (s)."""

    t_e: float = 3.0

    scenario: ClassVar[str] = "square"

    def __post_init__(self) -> None:
        super().__post_init__()
        check_edge_time(self.t_e)

    def desired(self, start_q_p: np.ndarray, robot: Robot | None = None) -> Trajectory:
        return square(start_q_p, self.t_e, SQUARE_START)


@dataclass(frozen=True)
class Flip(Task):
    """Reconfiguration (docs/reconfiguration.md): stabilise for 3 s, swing the chain
    through the Type-2 singularity to the other assembly mode (the tool above the drones),
    hold it for ``hold_time`` (s), swing back along the same flip reversed, and hold the
    start pose for :data:`FLIP_TAIL` s. ``shape``: the flip's
    (:class:`~flypar.planning.crossing.TiltedParams`, the default: the bar tilted at the
    crossing; or :class:`~flypar.planning.crossing.SwingParams`), its lift solved from the
    crossing condition for the controller's model."""

    hold_time: float = 2.0
    shape: TiltedParams | SwingParams = TILTED_FLIP

    scenario: ClassVar[str] = "flip"

    def __post_init__(self) -> None:
        super().__post_init__()
        check_seconds("hold_time", self.hold_time)
        if not isinstance(self.shape, TiltedParams | SwingParams):
            raise InputError(
                "shape must be a flypar.planning.TiltedParams or SwingParams, got "
                f"{type(self.shape).__name__}"
            )

    def default_controller(self) -> ControllerSettings:
        """The paper's cascade, with a drone short of rotor force giving up its yaw moment
        first (``yaw_gives_way``): the flip needs the drones' thrust and roll, not yaw."""
        return ControllerSettings(yaw_gives_way=True)

    def default_estimator(self) -> EstimatorSettings:
        """The estimator with the chain's disturbance rates lowered for the flip's rotor
        margin (:func:`~flypar.control.presets.reconfiguration_estimator`)."""
        return reconfiguration_estimator()

    def desired(self, start_q_p: np.ndarray, robot: Robot | None = None) -> FlipManoeuvre:
        return FlipManoeuvre(build_flip(robot, self.shape, start_q_p, SQUARE_START), self.hold_time)

    def planned_duration(self, trajectory) -> float:
        """:attr:`duration`, or the return's end and :data:`FLIP_TAIL` s more."""
        if self.duration is not None:
            return float(self.duration)
        return trajectory.end + FLIP_TAIL


#: ωn (rad/s) of the lateral loop of a push with the tool above the drones (a ceiling).
CEILING_LATERAL = 1.0
#: How long (s) the flip scenario holds the start pose after the return.
FLIP_TAIL = 2.0


@dataclass(frozen=True)
class Follow(Task):
    """A desired q_p of one's own, from the start pose: a :class:`~flypar.Trajectory`, or any
    object of :mod:`flypar.control.trajectory_template`'s shape."""

    trajectory: object
    name: str = "follow"
    """The scenario's name in the summary."""

    def __post_init__(self) -> None:
        super().__post_init__()
        t = self.trajectory
        shaped = callable(getattr(t, "evaluate", None)) and hasattr(t, "start")
        if not (shaped and hasattr(t, "end")):
            raise InputError(
                "trajectory must be a flypar.Trajectory or have its shape: start, end (s) and "
                f"evaluate(times) (flypar.control.trajectory_template), got {type(t).__name__}"
            )

    @property
    def scenario(self) -> str:  # type: ignore[override]
        return self.name

    @property
    def t_e(self) -> float | None:
        """The trajectory's edge time (s) where all its edges take the same (a planned square),
        else None: what the summary records as ``t_e_s``."""
        edges = np.asarray(getattr(self.trajectory, "durations", ()), dtype=float)
        if edges.size and np.allclose(edges, edges[0]):
            return float(edges[0])
        return None

    def desired(self, start_q_p: np.ndarray, robot: Robot | None = None):
        return self.trajectory


@dataclass(frozen=True)
class Push(Task):
    """Press on the world's first wall, slide along it and back off (docs/interaction.md).

    ``plan`` is the whole plan (phases, pose in contact, ``force`` in N). The world's
    first wall is pushed on (default: :func:`flypar.push_wall`'s block).
    """

    plan: PushPlan = field(default_factory=PushPlan)

    scenario: ClassVar[str] = "push"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.plan, PushPlan):
            raise InputError(f"plan must be a flypar.PushPlan, got {type(self.plan).__name__}")

    def default_controller(self) -> ControllerSettings:
        """At the robot's limits: a drone beyond them keeps its attitude (``keep_torques``).
        A push that flips the chain first (a ceiling) clips its rotors instead, and its
        lateral loop runs at :data:`CEILING_LATERAL` (docs/reconfiguration.md, measured):
        a drone that gives up thrust for its torques through the flip loses the chain, and
        with the tool above the CoM the paper's 2 rad/s rings with the pitch against the
        ceiling's friction. As in the flip, a drone short of rotor force gives up its yaw
        moment first (``yaw_gives_way``)."""
        if math.sin(self.plan.q21) > 0.0:
            return ControllerSettings(keep_torques=True)
        return ControllerSettings(gains=Gains(lateral=CEILING_LATERAL), yaw_gives_way=True)

    def default_estimator(self) -> EstimatorSettings:
        """The defaults; a push that flips first lowers the chain's disturbance rates as the
        flip does (:func:`~flypar.control.presets.reconfiguration_estimator`)."""
        if math.sin(self.plan.q21) > 0.0:
            return EstimatorSettings()
        return reconfiguration_estimator()

    def planned_duration(self, trajectory=None) -> float:
        """The longest the run may take (s): the plan's, with the contact found ``approach_limit``
        beyond the face and touched :data:`~flypar.control.interaction.TOUCH_TIME_LIMIT` later
        (it ends after the plan's tail)."""
        if self.duration is not None:
            return float(self.duration)
        spare = self.plan.approach_limit / self.plan.approach_speed + TOUCH_TIME_LIMIT
        return self.plan.nominal_duration() + spare


# -- the run -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Run:
    """One closed-loop run from its parts (the module's docstring has an example).

    Parameters
    ----------
    task : Task
        What the run does and for how long (default: the square of §5.3).
    vehicle : Vehicle
        What flies and how it is controlled.
    world : World
        What the world does to it.
    sensors : SensorSettings
        What is measured, with what noise (seeded).
    engine : {"compiled", "python"}
        Who computes flypar's parts: the compiled engine or the Python reference.
    divergence_bound : float
        Effector tracking error (m) beyond which the run is stopped as diverged.
    """

    task: Task = field(default_factory=Square)
    vehicle: Vehicle = field(default_factory=Vehicle)
    world: World = field(default_factory=World)
    sensors: SensorSettings = field(default_factory=SensorSettings)
    engine: str = "compiled"
    divergence_bound: float = DIVERGENCE_BOUND

    def __post_init__(self) -> None:
        for name, kind in (("task", Task), ("vehicle", Vehicle), ("world", World)):
            if not isinstance(getattr(self, name), kind):
                raise InputError(
                    f"{name} must be a flypar.{kind.__name__}, "
                    f"got {type(getattr(self, name)).__name__}"
                )
        if not isinstance(self.sensors, SensorSettings):
            raise InputError(
                f"sensors must be a flypar.SensorSettings, got {type(self.sensors).__name__}"
            )
        check_engine(self.engine)
        check_noise(self.sensors.noise)
        check_seed(self.sensors.seed)
        check_bound(self.divergence_bound)
        if self.sensors.mocap_rate is not None and self.world.disturbances.measurement_delay:
            raise InputError(
                "a motion capture has its own latency (SensorSettings.mocap_latency): give it "
                "or a measurement_delay, not both"
            )
        if isinstance(self.task, Push) and self.vehicle.custom:
            raise InputError(
                "the push needs flypar's force/position control: a controller of one's own "
                "flies the other tasks"
            )

    def simulate(self, progress: bool = False) -> Result:
        """Run it to the end and return the :class:`Result` (see :func:`flypar.simulate`)."""
        loop = self.loop()
        loop.run(progress=progress)
        return loop.result()

    def loop(self, stepwise: bool = False) -> SimulationLoop:
        """Check the parts and build the run's loop, before its first tick.

        ``stepwise``: the Python loop around the engine's parts, whose tick and advance
        can be called apart (:func:`flypar.build_loop`); otherwise, with every part
        compiled, the whole loop runs in the kernel.
        """
        robot = self.vehicle.load()
        plant_robot = self.world.load(robot)
        walls = self._walls()
        start_q9 = default_configuration()
        trajectory, push_task, options = self._plan(walls, start_q9[list(Q_P)], robot)
        self._check(robot, plant_robot, trajectory, push_task, options, start_q9)
        parts = (robot, plant_robot, trajectory, push_task, options, start_q9)
        return self._assemble(*parts, stepwise)

    # -- the steps of loop() -------------------------------------------------------------
    def _walls(self) -> tuple[Wall, ...]:
        walls = self.world.walls
        if isinstance(self.task, Push) and not walls:
            walls = (push_wall(),)
        return walls

    def controller_settings(self) -> ControllerSettings | None:
        """flypar's cascade settings of this run (``None`` for a controller of one's own)."""
        c = self.vehicle.controller
        if self.vehicle.custom:
            return None
        return self.task.default_controller() if c is None else c

    def estimator_settings(self) -> EstimatorSettings:
        """The state estimator's tuning of this run: the vehicle's, or the task's default."""
        e = self.vehicle.estimator
        return self.task.default_estimator() if e is None else e

    def _plan(self, walls, start_q_p: np.ndarray, robot: Robot):
        """The trajectory (and the push's task), and the options as the run uses them."""
        task, push_task = self.task, None
        if isinstance(task, Push):
            flips = math.sin(task.plan.q21) < 0.0 < math.sin(start_q_p[3])  # to the other mode
            builder = partial(flip_then, robot) if flips else None
            push_task = PushTask(task.plan, walls[0], start_q_p, self.sensors.force_sensor, builder)
            trajectory = push_task.reconfigure
        else:
            trajectory = task.desired(start_q_p, robot)
        if moves(trajectory):
            check_motion_end(trajectory.end)
        duration = task.planned_duration(trajectory)
        options = self._options(walls, duration)
        if push_task is None or task.window is not None:  # refuses a malformed window
            summary_window(trajectory, duration, task.window)
        return trajectory, push_task, options

    def _options(self, walls, duration: float) -> SimulationOptions:
        settings = self.controller_settings()
        estimator = self.estimator_settings()
        s = self.sensors
        return SimulationOptions(
            self.task.scenario,
            getattr(self.task, "t_e", SimulationOptions.t_e),
            s.noise,
            s.seed,
            float(duration),
            settings.perturbation_compensation if settings is not None else False,
            s.encoder_counts,
            divergence_bound=self.divergence_bound,
            requested_window=self.task.window,
            disturbance_observer=estimator.disturbance_estimation,
            disturbances=self.world.disturbances,
            environment=walls,
            push=self.task.plan if isinstance(self.task, Push) else None,
            interaction_mode=(
                settings.interaction.mode if settings else SimulationOptions.interaction_mode
            ),
            force_sensor=s.force_sensor,
            plant=self.world.plant,
            engine=self.engine,
            offboard=self.vehicle.offboard,
            controller_differs=settings_differences(settings, estimator),
        )

    def _check(self, robot, plant_robot, trajectory, push_task, options, start_q9) -> None:
        """The checks before the run (:mod:`flypar.sim.checks`)."""
        start_q_p = start_q9[list(Q_P)]
        horizon = trajectory.end if push_task is not None else options.duration
        check_trajectory(robot, trajectory, horizon, start_q_p)
        if push_task is None:
            check_rolls(robot, trajectory, default_chain_forces(robot))
        poses = np.vstack([start_q_p, key_poses(trajectory, horizon)])
        check_flyable(robot, poses)
        if plant_robot is not robot:
            check_flyable(plant_robot, poses)
        walls = options.environment
        if walls:
            check_start_clear(robot, start_q9, walls)
            if push_task is not None:
                check_push(robot, push_task)
            else:
                check_clearance(robot, planned_poses(trajectory, options.duration), walls)

    def _rolls(self, robot, controller, trajectory, n: int, dt: float):
        """The reference's exact rolls at every tick (n + 1, 6) for a cascade whose attitude
        feedforward is ``"exact"``, else None."""
        settings = getattr(controller, "settings", None)
        if getattr(settings, "attitude_feedforward", None) != "exact":
            return None
        return roll_table(robot, trajectory, n, dt, default_chain_forces(robot))

    def _tables(self, robot, controller, trajectory, n: int, dt: float):
        """The exact rolls (:meth:`_rolls`) and the crossing table (:meth:`_crossing`)."""
        rolls = self._rolls(robot, controller, trajectory, n, dt)
        return rolls, self._crossing(robot, controller, trajectory, n, dt)

    def _crossing(self, robot, controller, trajectory, n: int, dt: float):
        """``[λ², f_p^d]`` at every tick (n + 1, 5) of a plan through the Type-2 singularity
        (:func:`flypar.control.crossing.crossing_table`) for the cascade, or None where the
        plan stays out of its crossing band. Only the cascade flies through it."""
        settings = getattr(controller, "settings", None)
        band = getattr(settings, "crossing_band", None)
        if band is None or not moves(trajectory):
            return None
        table = crossing_table(robot, trajectory, n, dt, band, settings.crossing_damping)
        if table is not None and (self.vehicle.offboard or self.vehicle.custom):
            raise InputError(
                "this plan crosses the Type-2 singularity: only the cascade in the direct mode "
                "flies through it (docs/reconfiguration.md)"
            )
        return table

    def _assemble(self, robot, plant_robot, trajectory, push_task, options, start_q9, stepwise):
        """The plant, the robot's computer (sensors, estimator, controller), the log, the loop."""
        compiled = self.engine == "compiled"
        disturbances, walls = self.world.disturbances, options.environment
        if options.plant == "mujoco":
            from ..world.mujoco_plant import MujocoPlant

            plant_class = MujocoPlant
        else:
            plant_class = CompiledPlant if compiled else Plant
        plant = plant_class(
            plant_robot,
            dt=options.dt,
            environment=walls,
        )
        plant.reset(start_q9)
        estimator = self.estimator_settings()
        settings = self.controller_settings()
        offboard, computer, drones = self.vehicle.offboard, None, None
        if offboard is not None:  # the offboard computer's estimator and cascade, at its rate
            computer = offboard_controller(
                robot, offboard, settings, estimator, self.sensors, trajectory, self.engine,
                options.dt,
            )  # fmt: skip
            controller, observer = computer.cascade, computer.estimator
            inertia = offboard.autopilot.inertia
            if inertia is None:
                inertia = tuned_inertia(tick_terms(robot, start_q9, np.zeros(9)))
            drones = Drones(
                offboard,
                robot.params,
                np.asarray(inertia),
                options.dt,
                self.sensors.seed,
                CompiledAutopilot if compiled else Autopilot,
            )
        else:
            observer = (CompiledEstimator if compiled else StateEstimator)(
                self.sensors, options.dt, estimator
            )
            if settings is None:
                controller = CustomController(robot, self.vehicle.controller, options.dt)
            else:
                controller = (CompiledController if compiled else CascadeController)(
                    robot, settings
                )
        # the coloured-noise force and the Dryden turbulence's drag: one object, or None
        wind = drone_wind(disturbances, options.dt, self.sensors.seed)
        parts = _Loop(
            Sensors(self.sensors),
            observer,
            controller,
            disturbances,
            wind,
            walls,
            push_task,
            self.world.force_function(),
            drones,
        )
        parts.offboard = computer
        n = int(round(options.duration / options.dt))
        if push_task is None or crossing_times(push_task.reconfigure):  # read by both engines
            parts.rolls, parts.crossing = self._tables(robot, controller, trajectory, n, options.dt)
        sensing = self.sensors
        if sensing.mocap_rate is not None:  # the motion capture's samples, taken and received
            period = 1 if drones is None else drones.ticks
            parts.mocap = mocap_schedule(
                sensing.mocap_rate, sensing.mocap_latency, options.dt, n, period
            )
            parts.dt = options.dt
        different = None if plant_robot is robot else plant_robot.params
        # the whole loop in the kernel when every part is compiled and no policy acts in it
        in_kernel = (
            compiled
            and not stepwise
            and options.plant == "pinocchio"
            and settings is not None
            and parts.forces is None
        )
        kind = CompiledLoop if in_kernel else SimulationLoop
        log = new_log(n, autopilot=drones is not None)
        return kind(options, robot, different, plant, parts, trajectory, push_task, log, n)


def offboard_controller(
    robot: Robot | None = None,
    offboard: Offboard | None = None,
    controller: ControllerSettings | None = None,
    estimator: EstimatorSettings | None = None,
    sensors: SensorSettings | None = None,
    trajectory=None,
    engine: str = "compiled",
    dt: float = SimulationOptions.dt,
) -> OffboardController:
    """The offboard computer's controller, to drive from one's own loop (a ROS 2 node, a
    MAVLink script): :class:`~flypar.control.offboard.OffboardController` of ``robot``
    (default: docs/model.md's) at ``offboard``'s outer rate, with the cascade of
    ``controller`` (default the paper's) and the estimator of ``estimator``, tuned for
    ``sensors``, in the compiled engine or the Python reference; ``dt`` (s) is the period
    the outer rate divides. The simulated autopilot mode builds its controller here.

    >>> import flypar
    >>> controller = flypar.offboard_controller(trajectory=flypar.hold([0.0, 1.5, 1.0472, 1.0472]))
    >>> first, second = controller.update(0.0, flypar.default_configuration())
    >>> round(first.thrust, 2), first.level
    (6.51, 'torque')
    """
    robot = load_robot() if robot is None else robot
    offboard = Offboard() if offboard is None else offboard
    compiled = check_engine(engine) == "compiled"
    period = offboard.ticks(dt) * dt
    settings = replace(controller or ControllerSettings(), dt=period)
    if offboard.attitude_feedforward is not None:
        settings = replace(settings, attitude_feedforward=offboard.attitude_feedforward)
    cascade = (CompiledController if compiled else CascadeController)(robot, settings)
    observer = (CompiledEstimator if compiled else StateEstimator)(
        sensors or SensorSettings(), period, estimator or EstimatorSettings(), OFFBOARD_STD_FLOOR
    )
    return OffboardController(observer, cascade, offboard, trajectory)


def settings_differences(settings: ControllerSettings | None, estimator: EstimatorSettings) -> dict:
    """The controller's and the estimator's settings that differ from the defaults, by name
    (``perturbation_compensation``, the disturbance estimation's switch and the interaction's
    mode are the summary's own keys)."""
    differs = {}
    if settings is not None:
        default = ControllerSettings()
        for f in fields(ControllerSettings):
            value, base = getattr(settings, f.name), getattr(default, f.name)
            if f.name in ("gains", "interaction"):
                differs |= {
                    f"{f.name}.{g.name}": getattr(value, g.name)
                    for g in fields(value)
                    if g.name != "mode" and getattr(value, g.name) != getattr(base, g.name)
                }
            elif f.name != "perturbation_compensation" and value != base:
                differs[f.name] = value
    default = EstimatorSettings()
    for f in fields(EstimatorSettings):
        value = getattr(estimator, f.name)
        if f.name != "disturbance_estimation" and value != getattr(default, f.name):
            differs[f"estimator.{f.name}"] = list(value) if isinstance(value, tuple) else value
    return differs


__all__ = [
    "Follow",
    "Push",
    "Run",
    "Square",
    "Stabilise",
    "Task",
    "Vehicle",
    "World",
    "offboard_controller",
]
