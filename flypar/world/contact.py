"""Contact between the tool and the environment: walls, their compliant contact law, clearance.

A :class:`Wall` is a plane the tool (joint ③) cannot cross freely: its solid side
is behind the plane (against ``normal``), below ``top`` when a top is given (the
vertical face of a block). Only the tool touches it; the rest of the robot must
stay clear of the solid (:func:`robot_clearance`, checked before a run).

Contact law (at the tool, world frame), with the penetration ``δ = (p0 − p)·n``:

* normal force ``F_n = max(0, k δ + c δ̇)`` along ``n`` when δ > 0 (a spring-damper
  pad that can push but never pull);
* friction opposing the tangential velocity ``v_t``, regularised Coulomb:
  ``F_t = −μ F_n v_t / max(|v_t|, v_s)`` with :data:`FRICTION_VELOCITY` ``v_s``:
  Coulomb's ``μ F_n`` when sliding faster than ``v_s``, a viscous force growing
  linearly from zero below it (so a tool at rest feels no friction and the law
  is continuous). ``|F_t| ≤ μ F_n`` always.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterError
from ..validation import check_non_negative

#: Tangential speed (m/s) below which the friction is viscous instead of Coulomb's.
FRICTION_VELOCITY = 5e-3
#: Points per link at which the clearance of a link is sampled.
LINK_SAMPLES = 25
#: Points on each rotor disc's rim at which its clearance is sampled (and its centre).
DISC_SAMPLES = 24
#: Length (m) of each link next to the tool that may touch the wall (the tool's pad).
TOOL_PAD = 0.03


@dataclass(frozen=True)
class Wall:
    """A plane the tool cannot cross freely (SI units).

    Parameters
    ----------
    point : (3,) a point of the plane (m).
    normal : (3,) its normal, pointing out of the solid towards free space
        (normalised on construction).
    stiffness : the pad's stiffness k (N/m); 1000 N/m is a tool with a compliant pad.
    damping : its damping c (N·s/m).
    friction : Coulomb's coefficient μ between the tool and the wall.
    top : height (m) where the solid ends: the wall is then the vertical face of a
        block whose top is the plane z = ``top`` (the normal must be horizontal).
        ``None``: the solid is the whole half-space behind the plane.

    Examples
    --------
    >>> import flypar
    >>> wall = flypar.Wall(point=(0.0, 0.5, 0.0), normal=(0.0, -1.0, 0.0), top=1.9)
    >>> wall.force([0.0, 0.502, 1.5], [0.0, 0.0, 0.0])
    array([ 0., -2.,  0.])
    """

    point: tuple[float, float, float] = (0.0, 0.5, 0.0)
    normal: tuple[float, float, float] = (0.0, -1.0, 0.0)
    stiffness: float = 1000.0
    damping: float = 10.0
    friction: float = 0.3
    top: float | None = None

    def __post_init__(self) -> None:
        point = _vector3("point", self.point)
        normal = _vector3("normal", self.normal)
        length = float(np.linalg.norm(normal))
        if not length > 1e-9:
            raise ParameterError("normal", self.normal, "must be a non-zero vector")
        normal = normal / length
        for name in ("stiffness", "damping", "friction"):
            object.__setattr__(self, name, check_non_negative(name, getattr(self, name)))
        if self.stiffness <= 0.0:
            raise ParameterError("stiffness", self.stiffness, "must be positive (N/m)")
        if self.top is not None:
            if isinstance(self.top, bool) or not isinstance(self.top, (int, float)):
                raise ParameterError("top", self.top, "must be a height in m, or None")
            if not math.isfinite(self.top):
                raise ParameterError("top", self.top, "must be finite, or None")
            if abs(normal[2]) > 1e-9:
                raise ParameterError(
                    "normal", self.normal, "must be horizontal for a wall with a top (a block)"
                )
            object.__setattr__(self, "top", float(self.top))
        object.__setattr__(self, "point", tuple(map(float, point)))
        object.__setattr__(self, "normal", tuple(map(float, normal)))
        object.__setattr__(self, "_p0", point)
        object.__setattr__(self, "_n", normal)

    @property
    def n(self) -> np.ndarray:
        """The unit normal (3,), out of the solid."""
        return self._n.copy()

    def penetration(self, p: ArrayLike) -> float:
        """δ (m): how deep the point ``p`` (3,) is behind the face (≤ 0 when in front
        of it, and −inf above the top: there the tool flies free)."""
        p = np.asarray(p, dtype=float)
        if self.top is not None and p[2] >= self.top:
            return -math.inf
        return float((self._p0 - p) @ self._n)

    def force(self, p: ArrayLike, v: ArrayLike) -> np.ndarray:
        """The force (3,) (N, world) the wall applies to a tool at ``p`` (3,) moving at ``v``."""
        p = np.asarray(p, dtype=float)
        v = np.asarray(v, dtype=float)
        delta = self.penetration(p)
        if not delta > 0.0:
            return np.zeros(3)
        n = self._n
        normal_speed = float(v @ n)
        f_n = self.stiffness * delta - self.damping * normal_speed  # k δ + c δ̇
        if f_n <= 0.0:
            return np.zeros(3)
        v_t = v - normal_speed * n
        speed = math.sqrt(float(v_t @ v_t))
        return f_n * n - (self.friction * f_n / max(speed, FRICTION_VELOCITY)) * v_t

    def distance(self, p: ArrayLike) -> float:
        """Signed distance (m) of the point ``p`` (3,) to the solid: > 0 outside, < 0 inside."""
        p = np.asarray(p, dtype=float)
        s = float((p - self._p0) @ self._n)  # > 0 in front of the face
        if self.top is None:
            return s
        above = float(p[2] - self.top)
        if s >= 0.0 and above >= 0.0:  # beyond the top edge
            return math.hypot(s, above)
        return max(s, above)  # in front of the face, above the top, or inside


def contact_force(walls: tuple[Wall, ...] | list[Wall], p: ArrayLike, v: ArrayLike) -> np.ndarray:
    """The sum (3,) of the forces (N) the ``walls`` apply to a tool at ``p`` moving at ``v``."""
    total = np.zeros(3)
    for wall in walls:
        total += wall.force(p, v)
    return total


def check_walls(walls) -> tuple[Wall, ...]:
    """``walls`` as a tuple of :class:`Wall`, or :class:`ParameterError`."""
    if walls is None:
        return ()
    if isinstance(walls, Wall):
        return (walls,)
    walls = tuple(walls)
    for k, wall in enumerate(walls):
        if not isinstance(wall, Wall):
            raise ParameterError(
                f"environment[{k}]", wall, f"must be a flypar.Wall, not {type(wall).__name__}"
            )
    return walls


def body_points(robot, q9: ArrayLike) -> dict[str, np.ndarray]:
    """Points (n, 3) of the robot that must stay clear of the solid, by body.

    ``link1``, ``link2``: points along each link from :data:`TOOL_PAD` off the tool
    to its far joint; ``drone1``, ``drone2``: the centre and rim of each rotor disc
    (radius ``arm_length`` around the drone's CoM, in its body x–y plane).
    """
    positions = robot.joint_positions(q9)  # leaves the drones' frame placements in robot.data
    tool = positions["r3"]
    points = {}
    s = np.linspace(0.0, 1.0, LINK_SAMPLES)[:, None]
    for name, joint in (("link1", "r1"), ("link2", "r2")):
        axis = positions[joint] - tool
        start = TOOL_PAD / np.linalg.norm(axis)
        points[name] = tool + (start + (1.0 - start) * s) * axis
    angles = np.linspace(0.0, 2.0 * np.pi, DISC_SAMPLES, endpoint=False)
    radius = robot.params.arm_length
    for name, com in (("drone1", "G1"), ("drone2", "G2")):
        R = robot.data.oMf[robot.frame_ids[f"{name}_com"]].rotation
        rim = radius * (np.cos(angles)[:, None] * R[:, 0] + np.sin(angles)[:, None] * R[:, 1])
        points[name] = np.vstack([positions[com], positions[com] + rim])
    return points


def robot_clearance(robot, q9: ArrayLike, walls) -> dict[str, float]:
    """Smallest distance (m) of each body (links, drones' rotor discs) to the walls' solids.

    Negative: that body is inside a solid.
    """
    walls = check_walls(walls)
    clearance = {}
    for name, pts in body_points(robot, q9).items():
        clearance[name] = min(
            (min(wall.distance(p) for p in pts) for wall in walls), default=math.inf
        )
    return clearance


def _vector3(name: str, value) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(name, value, "must be 3 numbers") from exc
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ParameterError(name, value, "must be 3 finite numbers")
    return array


__all__ = [
    "FRICTION_VELOCITY",
    "Wall",
    "body_points",
    "check_walls",
    "contact_force",
    "robot_clearance",
]
