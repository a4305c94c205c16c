"""Crossing the Type-2 singularity along a trajectory: where it crosses, what the crossing
condition asks there, and a flip to the other assembly mode that satisfies it.

The two assembly modes are the two signs of ``det J_p = −l² sin q21``: the tool below the
drones (0 < q21 < π, the paper's) and above them (π < q21 < 2π). Angles are unwrapped along
a trajectory, so going from one to the other crosses q21 = π, where the links are aligned.
There the condition of :mod:`flypar.robot.singularity`, ``uᵀ (M_p q̈_p + c_p) = 0``, must
hold exactly, or the joint forces of eq. (7) grow like ``1 / |t − t_c|``.

For a flip with the bar horizontal at the crossing the condition asks the tool to fall
freely there (``z̈ = −g`` when φ̈ = q̈21 = 0, docs/reconfiguration.md). :func:`flip_trajectory`
moves the chain's shape along the degree-9 profile, so that the links align mid-edge with
the bar horizontal, and lifts the tool with a bump centred on that instant whose height
Pinocchio's M_p, c_p and J_p there fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..control.trajectory import SQUARE_START, Trajectory
from ..control.trajectory_template import evaluate_checked
from ..errors import InputError
from ..robot.model import default_configuration
from ..robot.robot import Robot, load_robot
from ..robot.singularity import CrossingCondition, crossing_condition
from ..validation import as_vector
from .trajectory import BUMPS

#: Sampling period (s) of the search for crossings.
CROSSING_PERIOD = 0.01
_LIFT = BUMPS[0]
_LIFT_DERIVATIVES = (_LIFT, _LIFT.deriv(1), _LIFT.deriv(2))


@dataclass(frozen=True)
class Crossing:
    """One crossing of q21 through a multiple of π at ``time`` (s), and its condition."""

    time: float
    condition: CrossingCondition


def crossing_times(trajectory, period: float = CROSSING_PERIOD) -> list[float]:
    """The times (s) at which ``trajectory``'s q21 crosses a multiple of π (sin q21 changes
    sign), found on a grid of ``period`` and refined by bisection to 1e-10 s."""
    if not getattr(trajectory, "moves", True):
        return []
    t = np.arange(trajectory.start, trajectory.end + 0.5 * period, period)

    def sine(times):
        return np.sin(evaluate_checked(trajectory, np.atleast_1d(times))[0][:, 3])

    s = sine(t)
    times = []
    for k in np.flatnonzero(s == 0.0):
        times.append(float(t[k]))
    for k in np.flatnonzero(s[:-1] * s[1:] < 0.0):
        low, high = float(t[k]), float(t[k + 1])
        sign_low = np.sign(s[k])
        while high - low > 1e-10:
            middle = 0.5 * (low + high)
            if np.sign(sine(middle)[0]) == sign_low:
                low = middle
            else:
                high = middle
        times.append(0.5 * (low + high))
    return sorted(times)


def crossings(robot: Robot, trajectory, period: float = CROSSING_PERIOD) -> list[Crossing]:
    """Every :class:`Crossing` of ``trajectory``, in time order, with its condition
    computed from Pinocchio's terms at the crossing."""
    out = []
    for time in crossing_times(trajectory, period):
        q_p, qd_p, qdd_p = (a[0] for a in trajectory.evaluate(np.array([time])))
        q_p = q_p.copy()
        q_p[3] = math.pi * round(q_p[3] / math.pi)  # exactly aligned
        out.append(Crossing(time, crossing_condition(robot, q_p, qd_p, qdd_p)))
    return out


@dataclass(frozen=True)
class FlipTrajectory(Trajectory):
    """:class:`~flypar.Trajectory` with the tool lifted mid-edge: on edge k, the bump
    ``lifts[k] β_1`` on z (β_1 = 1024 τ⁵ (1 − τ)⁵, 1 at its centre) over the ``lift_time``
    (s) centred on the edge's middle, zero with four derivatives at its ends."""

    lifts: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lift_time: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        lifts = np.atleast_1d(np.asarray(self.lifts, dtype=float))
        if lifts.size == 0:
            lifts = np.zeros(len(self.durations))
        if lifts.shape != (len(self.durations),) or not np.all(np.isfinite(lifts)):
            raise InputError(f"lifts must be {len(self.durations)} finite heights (m)")
        if not (0.0 < self.lift_time <= float(self.durations.min())):
            raise InputError(
                f"lift_time must lie in (0, {float(self.durations.min()):g}] s (an edge), "
                f"got {self.lift_time!r}"
            )
        object.__setattr__(self, "lifts", lifts)

    def evaluate(self, t):
        """q_p^d, q̇_p^d, q̈_p^d at each time of ``t`` (N,), each (N, 4)."""
        position, rate, acceleration = super().evaluate(t)
        if not self.moves or not np.any(self.lifts):
            return position, rate, acceleration
        t = np.atleast_1d(np.asarray(t, dtype=float))
        middles = self.waypoint_times[:-1] + 0.5 * self.durations
        T = self.lift_time
        for k, middle in enumerate(middles):
            tau = (t - middle) / T + 0.5
            inside = (tau > 0.0) & (tau < 1.0)
            if not inside.any():
                continue
            b, db, ddb = (d(tau[inside]) for d in _LIFT_DERIVATIVES)
            position[inside, 1] += self.lifts[k] * b
            rate[inside, 1] += self.lifts[k] * db / T
            acceleration[inside, 1] += self.lifts[k] * ddb / T**2
        return position, rate, acceleration


def mirrored(q_p: np.ndarray) -> np.ndarray:
    """The chain pose (4,) of the other assembly mode with the same tool position and the
    links mirrored about the horizontal: φ → −φ, q21 → 2π − q21."""
    q = np.array(q_p, dtype=float)
    q[2], q[3] = -q[2], 2.0 * math.pi - q[3]
    return q


def flip_trajectory(
    robot: Robot | None = None,
    q_p: np.ndarray | None = None,
    duration: float = 2.5,
    start: float = SQUARE_START,
    lift_time: float = 1.1,
) -> FlipTrajectory:
    """From the pose ``q_p`` (default: the start pose) to its :func:`mirrored` pose in
    ``duration`` (s) from ``start`` (s), the tool lifted over ``lift_time`` (s) about the
    crossing so that the crossing condition holds there exactly.

    The shape follows the degree-9 profile, so the links align mid-edge (q21 = π, φ = 0:
    the bar horizontal). The condition is affine in the lift's height: it is solved from
    two evaluations of Pinocchio's terms at the crossing.

    Its joint forces stay bounded, but the drones cannot fly it: at the crossing φ̈ = 0, so
    their joints fall with the tool at −g, and its open-loop inverse asks rotor forces far
    beyond 0–12 N (docs/reconfiguration.md, "What is not done").
    """
    robot = load_robot() if robot is None else robot
    q_p = default_configuration()[[1, 2, 5, 6]] if q_p is None else as_vector(q_p, 4, "q_p")
    for name, value in (("duration", duration), ("lift_time", lift_time)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise InputError(f"{name} must be a positive number of seconds, got {value!r}")
    if not (0.0 < q_p[3] < math.pi):
        raise InputError(
            f"a flip starts with the tool below the drones (0 < q21 < π), got q21 = {q_p[3]:g} rad"
        )
    waypoints = np.array([q_p, mirrored(q_p)])

    def build(lift: float) -> FlipTrajectory:
        return FlipTrajectory(waypoints, np.array([duration]), start, np.array([lift]), lift_time)

    middle = start + 0.5 * duration
    residual = [_residual_at(robot, build(lift), middle) for lift in (0.0, 1.0)]
    lift = -residual[0] / (residual[1] - residual[0])
    return build(lift)


def _residual_at(robot: Robot, trajectory: Trajectory, time: float) -> float:
    q_p, qd_p, qdd_p = (a[0] for a in trajectory.evaluate(np.array([time])))
    return crossing_condition(robot, q_p, qd_p, qdd_p).force


__all__ = [
    "CROSSING_PERIOD",
    "Crossing",
    "FlipTrajectory",
    "crossing_times",
    "crossings",
    "flip_trajectory",
    "mirrored",
]
