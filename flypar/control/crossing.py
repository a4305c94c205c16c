"""The chain loop through a planned crossing of the Type-2 singularity (docs/reconfiguration.md).

Eq. (22) asks the drones for ``f_u = M_t u_p + c_t`` with ``M_t = J_p⁻ᵀ M_p + m_d J_p`` and
``c_t = J_p⁻ᵀ c_p + m_d (J̇_p q̇_p − [g; g])`` (eq. 11). Where the links align, J_p⁻ᵀ
(eq. 7) divides the chain's demand ``r = M_p u_p + c_p`` along the null direction ``u`` by
J_p's smallest singular value σ: no force of the drones moves the chain along ``u``, so the
feedback there asks for forces without bound. Through a crossing the plan keeps the crossing
condition ``uᵀ (M_p q̈_p^d + c_p) = 0``, and its own joint forces ``f_p^d`` stay bounded
(:func:`flypar.robot.singularity.plan_joint_forces`). Near it the chain loop solves eq. (7)
in the damped least-squares sense about them:

    f_p = argmin |J_pᵀ f − r|² + λ² |f − f_p^d|²
        = f_p^d + (J_p J_pᵀ + λ² I)⁻¹ J_p (r − J_pᵀ f_p^d)

Along the directions J_p drives (singular values σ ≫ λ) this is eq. (7); along ``u``
(σ → 0) its gain σ / (σ² + λ²) vanishes and the drones apply the plan's forces: the
feedback drops ``u`` and flies the plan's feedforward taken to its limit. λ² rises from 0
at the band's edge, ``λ² = λ_0² (1 − s/s_b)²`` with ``s = |sin q21^d|`` of the plan
(:class:`~flypar.control.cascade.ControllerSettings`: ``crossing_band`` s_b,
``crossing_damping`` λ_0), so outside the band the cascade is the paper's, unchanged.

The table of :func:`crossing_table` carries, for every tick, ``[λ², f_p^d]`` (5,); both
engines read it as they read the exact rolls.
"""

from __future__ import annotations

import numpy as np

from ..robot.robot import Robot
from ..robot.singularity import plan_joint_forces


def crossing_weight(sine: np.ndarray, band: float, damping: float) -> np.ndarray:
    """λ² (m²) of the damped inversion where the plan's ``|sin q21^d|`` is ``sine``: 0 at and
    beyond ``band``, ``damping²`` where the links align."""
    s = np.abs(np.asarray(sine, dtype=float))
    return np.where(s < band, (damping * (1.0 - s / band)) ** 2, 0.0)


def crossing_table(
    robot: Robot, trajectory, n: int, dt: float, band: float, damping: float
) -> np.ndarray | None:
    """``[λ², f_p^d (4,)]`` at every tick k·dt, k = 0 … n: (n + 1, 5), or None where the
    plan never enters the band (|sin q21^d| < ``band``) and nothing changes. f_p^d is
    computed where λ² > 0 only (elsewhere zero, and unused)."""
    t = np.arange(n + 1) * dt
    sine = np.sin(trajectory.evaluate(t)[0][:, 3])
    weight = crossing_weight(sine, band, damping)
    inside = np.flatnonzero(weight > 0.0)
    if inside.size == 0:
        return None
    table = np.zeros((n + 1, 5))
    table[:, 0] = weight
    table[inside, 1:] = plan_joint_forces(robot, trajectory, t[inside])
    return table


def damped_chain_forces(
    terms, asked: np.ndarray, crossing: np.ndarray, F: np.ndarray | None, drone_mass: float
) -> np.ndarray:
    """f_u (4,) (N) of eq. (22) for the chain acceleration ``asked`` (4,), with eq. (7)
    solved about the plan's forces: ``crossing`` = ``[λ², f_p^d]`` (5,) of this tick, ``F``
    (3,) a known force of the environment on the tool (N, world) or None."""
    J_p = terms.J_p
    r = terms.M_p @ asked + terms.c_p  # eq. (6)'s right-hand side
    if F is not None:
        r = r - np.array([F[1], F[2], 0.0, 0.0])
    f_plan = crossing[1:]
    normal = J_p @ J_p.T + crossing[0] * np.eye(4)
    f_p = f_plan + np.linalg.solve(normal, J_p @ (r - J_p.T @ f_plan))
    return f_p + drone_mass * (J_p @ asked + terms.drift)  # eq. (11): f_u = f_p + m_d (...)


__all__ = ["crossing_table", "crossing_weight", "damped_chain_forces"]
