"""Static hover: the drone rolls, wrenches and rotor forces that hold a chain pose at rest."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import FlyparError
from ..validation import as_vector
from .allocation import wrenches_to_rotor_forces
from .dynamics import full_dynamics, passive_chain_model
from .kinematics import chain_jacobian
from .model import PHI1, PHI2, Q_P
from .robot import Robot


@dataclass(frozen=True)
class HoverEquilibrium:
    """A static equilibrium of the robot.

    Attributes
    ----------
    q9 : (9,) the configuration (x = ψ = θ = 0; rolls from eq. 11 at rest).
    rolls : (2,) drone rolls φ1, φ2 (rad).
    thrusts : (2,) f1z, f2z (N).
    torques : (6,) τ (N·m), the minimum-norm solution (the y and z moments are redundant).
    wrenches : (2, 6) body wrenches ``[0, 0, f_z, τx, τy, τz]``.
    rotor_forces : (8,) (N).
    """

    q9: np.ndarray
    rolls: np.ndarray
    thrusts: np.ndarray
    torques: np.ndarray
    wrenches: np.ndarray
    rotor_forces: np.ndarray


def hover_equilibrium(
    robot: Robot, q_p: ArrayLike, tool_force: ArrayLike | None = None
) -> HoverEquilibrium:
    """The hover that holds the chain at ``q_p = [y, z, φ, q21]`` (m, rad) at rest.

    At rest eq. (11) reads ``R_inv Ψ f = c_t``: each drone must push on its joint
    with the planar force ``c_t,i``, which it can only do along its body z axis,
    so ``φ_i = atan2(−c_t,iy, c_t,iz)`` and ``f_iz = |c_t,i|``. The torques then
    cancel the remaining static terms of eq. (14), ``J_τᵀ τ = c − J_fᵀ f``.

    ``tool_force`` (3,) is a force (N, world) the environment applies to the tool
    (a wall pushing back): its generalized force on q9 is ``[F; 0]`` (the tool's
    position is q9's first three coordinates), on the chain ``[F_y, F_z, 0, 0]``, so
    ``c_t`` becomes ``c_t − J_p⁻ᵀ [F_y, F_z, 0, 0]`` (eq. 7) and ``c`` becomes ``c − [F; 0]``.
    """
    q_p = as_vector(q_p, 4, "q_p")
    F = np.zeros(3) if tool_force is None else as_vector(tool_force, 3, "tool_force")
    q9 = np.zeros(9)
    q9[list(Q_P)] = q_p
    _, c_t = passive_chain_model(robot, q9, np.zeros(9))
    if F.any():
        J_p = chain_jacobian(robot, q9)
        c_t = c_t - np.linalg.solve(J_p.T, np.array([F[1], F[2], 0.0, 0.0]))
    forces = c_t.reshape(2, 2)
    rolls = np.arctan2(-forces[:, 0], forces[:, 1])
    thrusts = np.linalg.norm(forces, axis=1)
    q9[[PHI1, PHI2]] = rolls
    full = full_dynamics(robot, q9, np.zeros(9))
    rhs = full.c - full.J_f.T @ thrusts
    rhs[:3] -= F
    torques, *_ = np.linalg.lstsq(full.J_tau.T, rhs, rcond=None)
    residual = np.abs(full.J_tau.T @ torques - rhs).max()
    if residual > 1e-9:
        raise FlyparError(f"no static equilibrium at q_p = {q_p}: residual {residual:.3g} N")
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = thrusts
    wrenches[:, 3:] = torques.reshape(2, 3)
    rotor_forces = wrenches_to_rotor_forces(robot.params, thrusts, torques)
    return HoverEquilibrium(q9, rolls, thrusts, torques, wrenches, rotor_forces)
