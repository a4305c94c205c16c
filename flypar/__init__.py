"""flypar: model, simulate and control the flying parallel robot of Six et al. (IFAC 2017).

Two quadrotors carry a passive two-link chain with the tool at its middle joint.
The robot is a URDF loaded into Pinocchio, its tree cut at joint ② and closed by
a 6D loop constraint; the paper's nine coordinates map onto Pinocchio's state.

>>> import flypar
>>> robot = flypar.load_robot()
>>> robot.model.nv
15
"""

from .equilibrium import HoverEquilibrium, hover_equilibrium
from .errors import (
    DivergenceError,
    FlyparError,
    InputError,
    ParameterError,
    ResourceError,
    SimulationError,
    SingularityError,
    TrajectoryError,
)
from .model import COORDINATES, Robot, default_configuration, load_robot
from .params import RobotParams
from .plant import Plant
from .sim import Result, simulate

__version__ = "0.1.0"

__all__ = [
    "COORDINATES",
    "DivergenceError",
    "FlyparError",
    "HoverEquilibrium",
    "InputError",
    "ParameterError",
    "Plant",
    "Result",
    "ResourceError",
    "Robot",
    "RobotParams",
    "SimulationError",
    "SingularityError",
    "TrajectoryError",
    "default_configuration",
    "hover_equilibrium",
    "load_robot",
    "simulate",
]
