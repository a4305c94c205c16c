"""The Type-2 singularity and the condition for crossing it (docs/reconfiguration.md).

Where the two links are aligned (q21 = 0 or π), ``det J_p = −l² sin q21`` vanishes and J_p
(eq. 2) has a null vector ``u``: the tool moving across the bar with both joints ① and ②
fixed. The drones act on the chain only through its joints, so along ``u`` they apply
nothing: eq. (6) reads ``J_pᵀ [f_p1; f_p2] = M_p q̈_p + c_p``, and its projection on ``u``,

    uᵀ (M_p q̈_p + c_p) = 0                                   (the crossing condition)

is a condition on the motion, not on the inputs (Briot & Arakelian, IJRR 2008). Where it
holds, eq. (7)'s joint forces stay bounded as the crossing is approached (their limit is
l'Hôpital's); where it does not, they grow like ``1 / |t − t_c|``.

``u`` is scaled so that its tool part is a unit vector ``n`` across the bar: the residual
``uᵀ (M_p q̈_p + c_p)`` is then the force (N) along ``n`` that the motion asks of no one.
Everything here is computed from Pinocchio's J_p, M_p and c_p (:mod:`.kinematics`,
:mod:`.dynamics`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..validation import as_vector
from .dynamics import chain_dynamics, chain_joint_forces
from .kinematics import chain_jacobian
from .model import Q_P, RobotModel


@dataclass(frozen=True)
class CrossingCondition:
    """The crossing condition at one state of the chain.

    Attributes
    ----------
    u : (4,) the null direction of J_p in q̇_p = [ẏ, ż, φ̇, q̇21] (m/s, rad/s per m/s of the
        tool), its tool part the unit vector ``across``.
    across : (2,) the unit vector (y, z) across the bar the tool moves along ``u``; its z
        component ≥ 0 (for a vertical bar, its y component > 0).
    force : uᵀ (M_p q̈_p + c_p) (N): what the motion asks along ``u``; 0 where it may cross.
    tool_acceleration : the motion's tool acceleration along ``across`` (m/s²).
    needed_acceleration : the tool acceleration along ``across`` (m/s²) for which ``force``
        vanishes, the other accelerations (the tool's along the bar, φ̈, q̈21) kept.
    """

    u: np.ndarray
    across: np.ndarray
    force: float
    tool_acceleration: float
    needed_acceleration: float


def null_direction(robot: RobotModel, q_p: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(u, across)`` at the chain pose ``q_p`` (4,): J_p's right singular vector of its
    smallest singular value (its null vector where the links are aligned), scaled as
    :class:`CrossingCondition` says."""
    q9 = _planar_state(q_p)
    _, _, vt = np.linalg.svd(chain_jacobian(robot, q9))
    u = vt[-1]
    tool = u[:2]
    norm = float(np.linalg.norm(tool))
    if norm < 1e-9:  # the null motion does not move the tool: not a crossing of the bar
        raise ValueError(f"J_p's weakest direction at q_p = {q_p} leaves the tool still")
    u = u / norm
    across = u[:2]
    if across[1] < -1e-12 or (abs(across[1]) <= 1e-12 and across[0] < 0.0):
        u, across = -u, -across
    return u, across.copy()


def crossing_condition(
    robot: RobotModel, q_p: ArrayLike, qd_p: ArrayLike, qdd_p: ArrayLike
) -> CrossingCondition:
    """The :class:`CrossingCondition` of the chain's motion (q_p, q̇_p, q̈_p) (each (4,))."""
    q_p = as_vector(q_p, 4, "q_p")
    qd_p = as_vector(qd_p, 4, "qd_p")
    qdd_p = as_vector(qdd_p, 4, "qdd_p")
    u, across = null_direction(robot, q_p)
    v9 = np.zeros(9)
    v9[list(Q_P)] = qd_p
    M_p, c_p = chain_dynamics(robot, _planar_state(q_p), v9)
    force = float(u @ (M_p @ qdd_p + c_p))  # the crossing condition's residual
    tool = float(across @ qdd_p[:2])
    shift = np.concatenate([across, [0.0, 0.0]])  # the tool accelerating across the bar
    needed = tool - force / float(u @ M_p @ shift)
    return CrossingCondition(u, across, force, tool, needed)


#: |sin q21| below which :func:`plan_joint_forces` takes a sample's forces as their limit,
#: the mean of two samples :data:`LIMIT_STEP` (s) to either side (l'Hôpital's, numerically).
LIMIT_BAND = 1e-6
LIMIT_STEP = 1e-4


def plan_joint_forces(robot: RobotModel, trajectory, times: ArrayLike) -> np.ndarray:
    """Eq. (7)'s joint forces ``f_p^d = J_p⁻ᵀ (M_p q̈_p^d + c_p)`` (N, 4) (N) of a chain
    reference at ``times`` (N,) (s), at the desired state: what the drones apply to the
    chain along the plan. Through a crossing that keeps the crossing condition they stay
    bounded; at a sample where the links are aligned (|sin q21| < :data:`LIMIT_BAND`) they
    are their limit there. ``trajectory``: anything with ``evaluate(t)`` (q_p, q̇_p, q̈_p)."""
    times = np.atleast_1d(np.asarray(times, dtype=float))
    q_p, qd_p, qdd_p = trajectory.evaluate(times)
    forces = np.empty((len(times), 4))
    q9, v9 = np.zeros(9), np.zeros(9)
    for k, t in enumerate(times):
        if abs(np.sin(q_p[k, 3])) < LIMIT_BAND:
            sides = plan_joint_forces(robot, trajectory, [t - LIMIT_STEP, t + LIMIT_STEP])
            forces[k] = sides.mean(axis=0)
            continue
        q9[list(Q_P)], v9[list(Q_P)] = q_p[k], qd_p[k]
        forces[k] = chain_joint_forces(robot, q9, v9, qdd_p[k], checked=False)
    return forces


def _planar_state(q_p: np.ndarray) -> np.ndarray:
    q9 = np.zeros(9)
    q9[list(Q_P)] = q_p
    return q9


__all__ = ["CrossingCondition", "crossing_condition", "null_direction", "plan_joint_forces"]
