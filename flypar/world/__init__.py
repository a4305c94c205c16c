"""What happens to the robot: the plant that simulates it, and what it meets and feels.

``plant`` (Pinocchio's constrained dynamics, Munthe-Kaas RK4) or ``mujoco_plant``
(MuJoCo) integrates the robot under its rotor forces; ``contact`` (walls at the tool),
``disturbances`` (rotor lag, forces, wind, delay) and ``turbulence`` (a mean wind with
Dryden gusts) act on it; ``sensors`` measure it.
"""

from .turbulence import DrydenTurbulence

__all__ = ["DrydenTurbulence"]
