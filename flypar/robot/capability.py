"""How hard the robot can push: the statics of a tool force within the rotor limits.

At a static pose of the chain q_p = [y, z, φ, q21], a force ``F u`` that the tool
applies to the environment (the environment pushes back with ``−F u``) changes
what the drones must do to hold the pose: the chain's joint forces become
``c_t − J_p⁻ᵀ [−F u, 0, 0]`` (eq. 7, 11 at rest), which fixes each drone's roll and
thrust, and the torques balance the rest of the generalized gravity and the
force's ``[−F u; 0]`` on q9 (:func:`flypar.hover_equilibrium` with ``tool_force``).
All of it comes from the Pinocchio model. The capability along ``u`` is the
largest F for which every rotor force of that hover stays within its limits.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterError
from ..validation import as_vector
from .equilibrium import hover_equilibrium
from .kinematics import SINGULARITY_THRESHOLD
from .robot import Robot

#: Step (N) of the search for the first force beyond the limits.
SCAN_STEP = 1.0
#: Largest force searched (N); beyond it the capability is reported as this bound.
SCAN_LIMIT = 200.0
#: Width (N) of the final bracket of the capability.
TOLERANCE = 1e-9
#: The range (deg) of a pose's angles φ and q21 given in degrees (the command, the figure).
ANGLE_RANGE_DEG = (-180.0, 180.0)
#: The span (deg) of each angle of :func:`capability_figure`'s map, widened to hold its pose.
MAP_RANGE_DEG = (10.0, 170.0)


def check_angle_deg(name: str, value: float, *, singular_band: bool = False) -> float:
    """``value`` (deg) if it is an angle in :data:`ANGLE_RANGE_DEG`; with ``singular_band``
    (for q21) also outside the Type-2 singular band ``|sin q21| <``
    :data:`~flypar.robot.kinematics.SINGULARITY_THRESHOLD` (the links aligned).

    Raises
    ------
    ParameterError
        On ``name``, with the value and the range or the band.
    """
    lo, hi = ANGLE_RANGE_DEG
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ParameterError(name, value, "must be a number (deg)")
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ParameterError(
            name, value, f"must be in [{lo:g}, {hi:g}] (the angles are in degrees)"
        )
    margin = abs(math.sin(math.radians(value)))
    if singular_band and margin < SINGULARITY_THRESHOLD:
        raise ParameterError(
            name,
            value,
            f"must be out of the singular band |sin q21| < {SINGULARITY_THRESHOLD:g} (the links "
            f"aligned; here |sin q21| = {margin:.4f})",
        )
    return float(value)


def rotor_margin(robot: Robot, q_p: np.ndarray, direction: np.ndarray, force: float) -> float:
    """Smallest distance (N) of the 8 rotor forces to their limits when the tool pushes with
    ``force`` along ``direction`` (3,) at ``q_p``: negative when a rotor is beyond a limit."""
    p = robot.params
    rotors = hover_equilibrium(robot, q_p, tool_force=-force * direction).rotor_forces
    return float(min(rotors.min() - p.rotor_force_min, p.rotor_force_max - rotors.max()))


def force_capability(robot: Robot, q_p: ArrayLike, direction: ArrayLike) -> float:
    """The largest force (N) the tool can apply along ``direction`` at the static pose ``q_p``.

    Parameters
    ----------
    robot : Robot
    q_p : (4,) the chain's pose [y, z, φ, q21] (m, rad); the drones at the rolls the
        statics require.
    direction : (2,) in the (y, z) plane, or (3,) with x = 0: where the tool pushes
        (normalised here).

    Returns
    -------
    float
        The capability F_max ≥ 0 (N): for every F in [0, F_max] each rotor's force
        of the static hover lies within [rotor_force_min, rotor_force_max]
        (found to :data:`TOLERANCE`; :data:`SCAN_LIMIT` if it is larger).

    Raises
    ------
    ParameterError
        If the direction is zero or leaves the robot's plane, or the pose cannot be
        held at rest within the rotor limits even without a force.
    SingularityError
        At a Type-2 singularity (links aligned).
    """
    q_p = as_vector(q_p, 4, "q_p")
    u = np.asarray(direction, dtype=float)
    if u.shape == (2,):
        u = np.array([0.0, u[0], u[1]])
    if u.shape != (3,) or not np.all(np.isfinite(u)):
        raise ParameterError("direction", direction, "must be 2 (y, z) or 3 finite numbers")
    length = float(np.linalg.norm(u))
    if length < 1e-12 or abs(u[0]) > 1e-9 * length:
        raise ParameterError(
            "direction", direction, "must be a non-zero vector in the robot's plane (x = 0)"
        )
    u = u / length
    low = rotor_margin(robot, q_p, u, 0.0)
    if low < 0.0:
        raise ParameterError(
            "q_p",
            tuple(float(x) for x in q_p),
            f"the pose cannot be held at rest within the rotor limits (a rotor is "
            f"{-low:.3g} N beyond them)",
        )
    a, fa = 0.0, low
    b = None
    force = SCAN_STEP
    while force <= SCAN_LIMIT:
        margin = rotor_margin(robot, q_p, u, force)
        if margin < 0.0:
            b, fb = force, margin
            break
        a, fa = force, margin
        force += SCAN_STEP
    if b is None:
        return SCAN_LIMIT
    side = 0  # Illinois' regula falsi, keeping the bracket [a (feasible), b (not)]
    while b - a > TOLERANCE:
        x = (a * fb - b * fa) / (fb - fa)
        if not a < x < b:
            x = 0.5 * (a + b)
        fx = rotor_margin(robot, q_p, u, x)
        if fx >= 0.0:
            a, fa = x, fx
            if side == -1:
                fb *= 0.5
            side = -1
        else:
            b, fb = x, fx
            if side == 1:
                fa *= 0.5
            side = 1
        if fa == 0.0:
            break
    return a


__all__ = [
    "ANGLE_RANGE_DEG",
    "MAP_RANGE_DEG",
    "check_angle_deg",
    "force_capability",
    "rotor_margin",
]
