"""The drones' rolls a chain reference asks for, the drones' centrifugal force included.

Eq. (11) in drone i's frame reads ``R_i F_i = [0, f_i] − p_i``, with ``F_i = M_t q̈_p + c_t``
(rows 2i−1, 2i: the planar force the drone must apply at its joint, its own translation
included) and ``p_i = [−m_d d_i φ̇_i², m_d d_i φ̈_i]`` (eq. 10). Its first row has no input,
because a thrust has no component along the drone's body y. With ``F_i = |F_i| (−sin α_i,
cos α_i)``, α_i being eq. (25)'s roll, that row is the **roll condition**::

    |F_i| sin(φ_i − α_i) = m_d d_i φ̇_i²                          (exact)

and the second row the thrust ``f_i = F_i · z_i + m_d d_i φ̈_i`` (eq. 22 with eq. 29). The
paper's eq. (25) sets φ_i = α_i, which is exact at rest only: rolling, the drone's CoM
turns about its joint at the radius d_i and its centrifugal force must be balanced by a
thrust tilted away from α_i. With the signed offsets (d_1 = +d, d_2 = −d), drone 1 rolls on
one side of α_1 and drone 2 on the other of α_2.

Roll reversals. The roll's rate can only vanish where φ_i = α_i, i.e. where α_i turns
(α̇_i = 0). Expanding about such a turn, α ≈ α_0 + a t²/2 and φ ≈ α_0 + c t², the condition
asks ``4 m_d d_i c² − |F| c + |F| a / 2 = 0``: a real c (a smooth roll through the turn)
exists only if ``8 m_d d_i a / |F| ≤ 1``, the **reversal ratio** (docs/agility.md). Above 1
the chain's reference has no roll that produces it: no controller flies it.

Everything here is computed before a run, from Pinocchio's M_t and c_t at the desired chain
(they do not depend on the drones' rolls): :func:`roll_profile` samples them, solves the
condition by a fixed point, and :func:`roll_reversals` lists the turns and their ratios.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import linalg

from ..robot.dynamics import passive_chain_terms
from ..robot.model import Q_P
from ..robot.robot import Robot
from .trajectory_template import evaluate_checked

#: F = M_t q̈_p + c_t (N, 4) of eq. (11) at desired chain states q_p, q̇_p, q̈_p (N, 4) each:
#: Pinocchio's, in Python (:func:`python_chain_forces`) or compiled
#: (:func:`flypar.engine.compiled_chain_forces`).
ChainForces = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
#: Sampling period (s) of a profile made for the checks (a run's uses its control period).
PROFILE_PERIOD = 2e-3
#: Iterations and step tolerance (rad) of Newton's method on the rolls.
NEWTON_ITERATIONS = 30
NEWTON_TOLERANCE = 1e-12
#: How far (s) before its start and after its end a trajectory's rolls are solved for.
MOTION_MARGIN = 0.05


def python_chain_forces(robot: Robot) -> ChainForces:
    """The reference's :data:`ChainForces` of ``robot``: eq. (11) with
    :func:`flypar.robot.dynamics.passive_chain_terms` at each state (the drones level: M_t
    and c_t do not depend on their rolls)."""

    def chain_forces(q_p: np.ndarray, qd_p: np.ndarray, qdd_p: np.ndarray) -> np.ndarray:
        q9, v9 = np.zeros(9), np.zeros(9)
        forces = np.empty((len(q_p), 4))
        for k in range(len(q_p)):
            q9[list(Q_P)], v9[list(Q_P)] = q_p[k], qd_p[k]
            M_t, c_t = passive_chain_terms(robot, q9, v9)
            forces[k] = M_t @ qdd_p[k] + c_t  # eq. (11)
        return forces

    return chain_forces


@dataclass(frozen=True)
class RollProfile:
    """What a chain reference asks of the drones, sampled at ``t``.

    Attributes
    ----------
    t : (N,) times (s), evenly spaced by ``dt``.
    joint_forces : (N, 4) F = M_t q̈_p^d + c_t (N), [F_1y, F_1z, F_2y, F_2z] (eq. 11).
    alpha : (N, 2) eq. (25)'s rolls α_i (rad), unwrapped along t.
    force : (N, 2) |F_i| (N).
    roll, roll_rate, roll_acceleration : (N, 2) the exact rolls φ_i (rad) of the roll
        condition and their first two derivatives (rad/s, rad/s²).
    thrust : (N, 2) f_i = F_i · z_i + m_d d_i φ̈_i (N).
    converged : whether the rolls solve the condition (they do not where a reversal
        ratio exceeds 1: there is no exact roll).
    """

    t: np.ndarray
    dt: float
    joint_forces: np.ndarray
    alpha: np.ndarray
    force: np.ndarray
    roll: np.ndarray
    roll_rate: np.ndarray
    roll_acceleration: np.ndarray
    thrust: np.ndarray
    converged: bool

    def at(self, k: int) -> np.ndarray:
        """[φ_1, φ_2, φ̇_1, φ̇_2, φ̈_1, φ̈_2] (6,) at sample ``k``: a cascade's roll reference."""
        return np.concatenate([self.roll[k], self.roll_rate[k], self.roll_acceleration[k]])

    def table(self) -> np.ndarray:
        """(N, 6) :meth:`at` of every sample (the compiled loop's roll reference)."""
        return np.hstack([self.roll, self.roll_rate, self.roll_acceleration])


def roll_profile(
    robot: Robot,
    trajectory,
    t: ArrayLike | None = None,
    chain_forces: ChainForces | None = None,
    dt: float = PROFILE_PERIOD,
) -> RollProfile:
    """The exact rolls of ``trajectory`` at the evenly spaced times ``t`` (N,) (s; default:
    its motion, with 0.1 s on each side, every ``dt``).

    F is sampled at every time; the condition ``|F| sin(φ − α) = m_d d φ̇²`` is solved on
    the samples by Newton's method, φ̇ and φ̈ by central differences. Where a reversal's
    ratio exceeds 1 there is no smooth solution: the profile then holds eq. (25)'s rolls
    (φ = α) and ``converged`` is False.
    """
    if t is None:
        t = np.arange(trajectory.start - 0.1, trajectory.end + 0.1 + 0.5 * dt, dt)
    t = np.asarray(t, dtype=float)
    if len(t) > 1:
        dt = float(t[1] - t[0])
    chain_forces = python_chain_forces(robot) if chain_forces is None else chain_forces
    F = chain_forces(*evaluate_checked(trajectory, t))
    F_y, F_z = F[:, [0, 2]], F[:, [1, 3]]
    alpha = np.unwrap(np.arctan2(-F_y, F_z), axis=0)  # eq. (25), corrected
    force = np.hypot(F_y, F_z)
    inertia = robot.params.drone_mass * np.array(robot.params.offsets)  # m_d d_i (kg·m)
    roll, converged = alpha.copy(), True
    worst = worst_reversal(_reversals(robot, t, dt, alpha, force))
    if worst is not None and worst.ratio > 1.0:
        converged = False
    else:
        for i in range(2):
            roll[:, i], ok = _solve_roll(alpha[:, i], force[:, i], inertia[i], dt)
            converged &= ok
        if not converged:
            roll = alpha.copy()
    rate = _derivative(roll, dt)
    acceleration = _derivative(rate, dt)
    thrust = -np.sin(roll) * F_y + np.cos(roll) * F_z + inertia * acceleration  # eq. (22), (29)
    return RollProfile(t, dt, F, alpha, force, roll, rate, acceleration, thrust, converged)


def roll_table(
    robot: Robot, trajectory, n: int, dt: float, chain_forces: ChainForces | None = None
) -> np.ndarray:
    """:meth:`RollProfile.table` (n + 1, 6) at a run's ticks ``k dt``, k = 0 … n: the exact
    rolls of ``trajectory`` over its motion; before and after it the robot is at rest, and
    so are its rolls (eq. 25's, without rate)."""
    times = np.arange(n + 1) * dt
    moving = (times > trajectory.start - MOTION_MARGIN) & (times < trajectory.end + MOTION_MARGIN)
    chain_forces = python_chain_forces(robot) if chain_forces is None else chain_forces
    table = np.zeros((n + 1, 6))
    if np.count_nonzero(moving) >= 3:
        inside = roll_profile(robot, trajectory, times[moving], chain_forces)
        table[moving] = inside.table()
    _, rate, acceleration = evaluate_checked(trajectory, times)
    rest = ~moving | (~np.any(rate, axis=1) & ~np.any(acceleration, axis=1))
    if rest.any():  # at rest eq. (25) is exact and the rolls do not move
        F = chain_forces(*evaluate_checked(trajectory, times[rest]))
        table[rest] = 0.0
        table[rest, :2] = np.arctan2(-F[:, [0, 2]], F[:, [1, 3]])
    return table


def _solve_roll(alpha: np.ndarray, force: np.ndarray, inertia: float, dt: float):
    """φ (N,) with ``|F| sin(φ − α) = m_d d φ̇²`` at every sample, φ̇ by central differences,
    by Newton's method from φ = α; and whether it converged.

    The condition's slow solution is a boundary-layer problem (forward in time it grows
    where m_d d φ̇ > 0, backward where it is < 0), so it is solved on the whole grid at once:
    each step solves the banded system of the residual's Jacobian
    ``diag(|F| cos(φ − α)) − diag(2 m_d d φ̇) G``, G the difference matrix of
    :func:`_derivative`.
    """
    n = len(alpha)
    if n < 3:
        return alpha.copy(), True
    # G's bands (2nd-order one-sided rows at the ends): G[k, k + j] = bands[j][k]
    h = 1.0 / (2.0 * dt)
    upper1, lower1 = np.full(n, h), np.full(n, -h)
    upper1[0], lower1[-1] = 4.0 * h, -4.0 * h
    diagonal = np.zeros(n)
    diagonal[0], diagonal[-1] = -3.0 * h, 3.0 * h
    roll = alpha.copy()
    for _ in range(NEWTON_ITERATIONS):
        rate = _derivative(roll, dt)
        residual = force * np.sin(roll - alpha) - inertia * rate**2  # the roll condition
        b = -2.0 * inertia * rate  # the residual's derivative by φ̇
        ab = np.zeros((5, n))
        ab[2] = force * np.cos(roll - alpha) + b * diagonal
        ab[1, 1:] = (b * upper1)[:-1]  # row k, column k + 1
        ab[3, :-1] = (b * lower1)[1:]  # row k, column k − 1
        ab[0, 2] = b[0] * -h  # row 0, column 2
        ab[4, n - 3] = b[-1] * h  # row n − 1, column n − 3
        try:
            step = linalg.solve_banded((2, 2), ab, residual)
        except (linalg.LinAlgError, ValueError):
            return roll, False
        if not np.all(np.isfinite(step)):
            return roll, False
        roll -= step
        if np.max(np.abs(step)) < NEWTON_TOLERANCE:
            rate = _derivative(roll, dt)
            residual = force * np.sin(roll - alpha) - inertia * rate**2
            return roll, bool(np.max(np.abs(residual / force)) < 1e-9)
    return roll, False


def _derivative(x: np.ndarray, dt: float) -> np.ndarray:
    """d/dt of the samples ``x`` (N, ...) spaced by ``dt``: central differences."""
    if len(x) < 3:
        return np.zeros_like(x)
    return np.gradient(x, dt, axis=0, edge_order=2)


@dataclass(frozen=True)
class RollReversal:
    """A turn of eq. (25)'s roll α_i (α̇_i = 0) and how hard it is to roll through it."""

    time: float
    """When (s)."""
    drone: int
    """Which drone (1 or 2)."""
    ratio: float
    """8 m_d d_i α̈_i / |F_i| (–): above 1 no roll produces the chain's reference."""
    alpha_acceleration: float
    """α̈_i there (rad/s²)."""
    force: float
    """|F_i| there (N)."""


def roll_reversals(robot: Robot, profile: RollProfile) -> list[RollReversal]:
    """The turns of α (where α̇ changes sign) of ``profile``, in time order."""
    return _reversals(robot, profile.t, profile.dt, profile.alpha, profile.force)


def reversals_of(
    robot: Robot, trajectory, chain_forces: ChainForces | None = None, dt: float = PROFILE_PERIOD
) -> list[RollReversal]:
    """The turns of eq. (25)'s rolls along ``trajectory``'s motion, sampled every ``dt`` (s),
    in time order: :func:`roll_reversals` without solving for the rolls."""
    chain_forces = python_chain_forces(robot) if chain_forces is None else chain_forces
    t = np.arange(trajectory.start, trajectory.end + 0.5 * dt, dt)
    if len(t) < 3:
        return []
    F = chain_forces(*evaluate_checked(trajectory, t))
    alpha = np.unwrap(np.arctan2(-F[:, [0, 2]], F[:, [1, 3]]), axis=0)  # eq. (25), corrected
    return _reversals(robot, t, dt, alpha, np.hypot(F[:, [0, 2]], F[:, [1, 3]]))


def _reversals(robot: Robot, t, dt, alpha, force) -> list[RollReversal]:
    inertia = robot.params.drone_mass * np.array(robot.params.offsets)
    alpha_rate = _derivative(alpha, dt)
    alpha_acceleration = _derivative(alpha_rate, dt)
    turns = []
    for i in range(2):
        w = alpha_rate[:, i]
        for k in np.flatnonzero(np.sign(w[:-1]) * np.sign(w[1:]) < 0):
            s = w[k] / (w[k] - w[k + 1])  # where α̇ crosses zero between samples k and k + 1
            a = (1 - s) * alpha_acceleration[k, i] + s * alpha_acceleration[k + 1, i]
            f = (1 - s) * force[k, i] + s * force[k + 1, i]
            time = (1 - s) * t[k] + s * t[k + 1]
            ratio = 8.0 * inertia[i] * a / f
            turns.append(RollReversal(float(time), i + 1, float(ratio), float(a), float(f)))
    return sorted(turns, key=lambda turn: turn.time)


def smooth_reversal_ratio(robot: Robot, profile: RollProfile, turn_rate: float) -> np.ndarray:
    """(N, 2) ``8 m_d d_i α̈_i / |F_i| − (α̇_i / turn_rate)²`` at every sample of ``profile``:
    a turn's reversal ratio where α̇ = 0, far below it away from any turn, and smooth in the
    reference where the turns' ratios jump (a turn appearing): what a planner can hold
    below the limit with gradients."""
    inertia = robot.params.drone_mass * np.array(robot.params.offsets)
    rate = np.gradient(profile.alpha, profile.dt, axis=0)
    ratio = 8.0 * inertia * np.gradient(rate, profile.dt, axis=0) / profile.force
    return ratio - (rate / turn_rate) ** 2


def worst_reversal(turns: list[RollReversal]) -> RollReversal | None:
    """The reversal of ``turns`` with the largest ratio (None: there is none)."""
    return max(turns, key=lambda turn: turn.ratio) if turns else None


def first_infeasible(turns: list[RollReversal], limit: float = 1.0) -> RollReversal | None:
    """The first reversal of ``turns`` whose ratio exceeds ``limit`` (None: none does)."""
    return next((turn for turn in turns if turn.ratio > limit), None)


def slowest_needed(
    robot: Robot,
    retime: Callable[[float], object],
    limit: float = 1.0,
    chain_forces: ChainForces | None = None,
    upper: float = 4.0,
    tolerance: float = 1e-3,
) -> float | None:
    """The smallest time scale λ ≥ 1 at which the trajectory ``retime(λ)`` (its edges λ times
    longer) has every reversal ratio at most ``limit``, by bisection to ``tolerance``; None
    when even ``upper`` does not."""

    def feasible(scale: float) -> bool:
        worst = worst_reversal(reversals_of(robot, retime(scale), chain_forces))
        return worst is None or worst.ratio <= limit

    if feasible(1.0):
        return 1.0
    if not feasible(upper):
        return None
    low, high = 1.0, upper
    while high - low > tolerance:
        middle = 0.5 * (low + high)
        low, high = (low, middle) if feasible(middle) else (middle, high)
    return high


__all__ = [
    "ChainForces",
    "RollProfile",
    "RollReversal",
    "first_infeasible",
    "python_chain_forces",
    "reversals_of",
    "roll_profile",
    "roll_reversals",
    "roll_table",
    "slowest_needed",
    "smooth_reversal_ratio",
    "worst_reversal",
]
