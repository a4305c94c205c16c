"""flypar: model, simulate and control the flying parallel robot of Six et al. (IFAC 2017).

Two quadrotors carry a passive two-link chain with the tool at its middle joint.
The robot is a URDF loaded into Pinocchio, its tree cut at joint ② and closed by
a 6D loop constraint; the paper's nine coordinates map onto Pinocchio's state.

>>> import flypar
>>> robot = flypar.load_robot()
>>> robot.model.nv
15
"""

from .control.autopilot import Autopilot, AutopilotSettings, Setpoint
from .control.cascade import (
    CascadeController,
    ContactReference,
    ControllerSettings,
    Gains,
    InteractionSettings,
)
from .control.estimator import EstimatorSettings
from .control.interaction import PushPlan, ceiling_wall, push_wall
from .control.offboard import Offboard, OffboardController
from .control.presets import out_of_plane_settings
from .control.trajectory import Trajectory, hold, square
from .engine import CompiledController, CompiledEstimator, CompiledPlant
from .errors import (
    DivergenceError,
    EngineError,
    FlyparError,
    InputError,
    ModelMismatchError,
    OutputError,
    ParameterError,
    ResourceError,
    SchedulerError,
    SimulationError,
    SingularityError,
    TrajectoryError,
)
from .planning import Plan, PlanLimits, ShapedTrajectory, load_plan, plan, save_plan
from .robot.capability import force_capability
from .robot.equilibrium import HoverEquilibrium, hover_equilibrium
from .robot.model import COORDINATES, Q_P, default_configuration
from .robot.params import RobotParams
from .robot.robot import Robot, load_robot
from .sim import (
    Flip,
    Follow,
    Push,
    Result,
    Run,
    SimulationLoop,
    SimulationOptions,
    Square,
    Stabilise,
    Task,
    Vehicle,
    World,
    build_loop,
    offboard_controller,
    simulate,
)
from .world.contact import Wall
from .world.disturbances import Disturbances
from .world.plant import Plant
from .world.sensors import SensorSettings

__version__ = "0.3.0"

__all__ = [
    "Flip",
    "Follow",
    "Push",
    "Run",
    "Square",
    "Stabilise",
    "Task",
    "Vehicle",
    "World",
    "COORDINATES",
    "Autopilot",
    "AutopilotSettings",
    "Offboard",
    "OffboardController",
    "Setpoint",
    "CascadeController",
    "CompiledController",
    "CompiledEstimator",
    "CompiledPlant",
    "ContactReference",
    "ControllerSettings",
    "Disturbances",
    "DivergenceError",
    "EngineError",
    "EstimatorSettings",
    "FlyparError",
    "Gains",
    "HoverEquilibrium",
    "InputError",
    "InteractionSettings",
    "ModelMismatchError",
    "OutputError",
    "ParameterError",
    "Plan",
    "PlanLimits",
    "Plant",
    "PushPlan",
    "Q_P",
    "Result",
    "ResourceError",
    "Robot",
    "RobotParams",
    "SchedulerError",
    "SensorSettings",
    "ShapedTrajectory",
    "SimulationError",
    "SimulationLoop",
    "SimulationOptions",
    "SingularityError",
    "Trajectory",
    "TrajectoryError",
    "Wall",
    "build_loop",
    "offboard_controller",
    "default_configuration",
    "force_capability",
    "hold",
    "hover_equilibrium",
    "load_plan",
    "save_plan",
    "load_robot",
    "out_of_plane_settings",
    "plan",
    "push_wall",
    "ceiling_wall",
    "simulate",
    "square",
]


def _register_environments() -> None:
    """Register flypar's Gymnasium environments (:mod:`flypar.envs`) if Gymnasium is there.

    Gymnasium 1.x reads no entry points: ``import flypar`` is what registers
    ``flypar/Square-v0``, ``flypar/Stabilise-v0`` and ``flypar/Push-v0``.
    """
    import importlib.util

    if importlib.util.find_spec("gymnasium") is not None:
        from . import envs  # noqa: F401  (registers them on import)


_register_environments()
del _register_environments
