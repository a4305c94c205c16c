"""The controller's hot path: every model term of one tick, in one pass over Pinocchio.

:class:`ModelEvaluator` computes exactly what :mod:`flypar.dynamics` computes (that
module is the readable reference, and the tests hold the two equal to 1e-10), but
with preallocated buffers, no input validation, one forward-kinematics pass per
order, Pinocchio's SE(3) algebra instead of linear solves where the matrix is an
adjoint, and Eigen's small factorisations (through eigenpy) instead of NumPy's.
"""

from __future__ import annotations

from dataclasses import dataclass

import eigenpy
import numpy as np
import pinocchio as pin

from .model import PHI, PSI, Q_A, Q_P, THETA, Robot

LOCAL = pin.ReferenceFrame.LOCAL
WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_IDENTITY_XYZQUAT = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


@dataclass
class TickTerms:
    """The model terms one control tick needs (arrays are reused: copy to keep them)."""

    M_t: np.ndarray
    """(4, 4) eq. (11), at the plane's projection."""
    c_t: np.ndarray
    """(4,) eq. (11)."""
    c: np.ndarray
    """(9,) eq. (14)."""
    J_f: np.ndarray
    """(2, 9) eq. (17)."""
    J_tau: np.ndarray
    """(6, 9) eq. (17)."""
    M_inv_a: np.ndarray
    """(4, 9) eq. (16)."""
    A_tau: np.ndarray
    """(4, 6) eq. (17)."""
    A_tau_pinv: np.ndarray
    """(6, 4) minimum-norm pseudo-inverse ``A_τᵀ (A_τ A_τᵀ)⁻¹`` (eq. 28)."""
    M_llt: eigenpy.LLT
    """Cholesky factorisation of M (9, 9), eq. (14): ``M_llt.solve(b)`` is M⁻¹ b."""
    J_pT_lu: eigenpy.PartialPivLU
    """LU factorisation of J_pᵀ (4, 4), eq. (2): ``J_pT_lu.solve(Q)`` is J_p⁻ᵀ Q (eq. 7)."""
    x_G: float
    """CoM along x (m)."""
    vx_G: float
    """Its rate (m/s)."""


class ModelEvaluator:
    """Evaluates :class:`TickTerms` at measured states of ``robot``.

    Owns its own Pinocchio ``Data`` (two: full robot and passive chain), so it
    does not disturb ``robot.data``.
    """

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model, self.data = robot.model, robot.model.createData()
        self.chain_model, self.chain_data = robot.chain_model, robot.chain_model.createData()
        i = robot.idx
        self._i = i
        ids = robot.frame_ids
        self._cut, self._tip = ids["link2_cut"], ids["link2_tip"]
        self._g1, self._g2 = ids["drone1_com"], ids["drone2_com"]
        self._joint1 = robot.joint_ids["joint1"]
        nv = self.model.nv
        self.q = pin.neutral(self.model)
        self.v = np.zeros(nv)
        self.a = np.zeros(nv)
        self.S = np.zeros((nv, 9))
        self.S[[i.joint1_v, i.joint3_v, i.joint2_v]] = robot.joint_angle_map
        self._ff2_q = slice(i.drone2_q, i.drone2_q + 7)
        self._ff2_v = slice(i.drone2_v, i.drone2_v + 6)
        self._tree_a = np.r_[i.root_v : i.root_v + 6, i.joint1_v, i.joint3_v]
        self._rpy_columns = [PHI, THETA, PSI]
        self._lower = np.tril_indices(nv, -1)
        # joint ②'s motion in the tip frame (its own frame): column of J_tip, constant
        q0 = robot.to_pinocchio(np.array([0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0]))
        pin.computeJointJacobians(self.model, self.data, q0)
        self._joint2_axis = pin.getFrameJacobian(self.model, self.data, self._tip, LOCAL)[
            :, i.joint2_v
        ].copy()
        self._gravity4 = np.array([0.0, -robot.params.gravity, 0.0, -robot.params.gravity])
        self._drone_mass = robot.params.drone_mass
        self._E_a = np.eye(9)[:, list(Q_A)]
        self._llt9 = eigenpy.LLT(np.eye(9))
        self._llt4 = eigenpy.LLT(np.eye(4))
        self._eye4 = np.eye(4)
        self._J_p = np.zeros((4, 4))
        self._drift_p = np.zeros(4)
        self._q_p = list(Q_P)

    # -- state --------------------------------------------------------------
    def _load(self, q9: np.ndarray, v9: np.ndarray) -> None:
        """Fill q, v, S and the drift acceleration a = Ṡ v9 (and Jacobians) for (q9, v9)."""
        model, data, i = self.model, self.data, self._i
        q, v, a, S = self.q, self.v, self.a, self.S
        x, y, z, psi, theta, phi, q21, phi1, phi2 = q9.tolist()
        rpy = np.array([phi, theta, psi])
        rpy_dot = np.array([v9[PHI], v9[THETA], v9[PSI]])
        R = pin.rpy.rpyToMatrix(phi, theta, psi)
        q[i.root_q : i.root_q + 3] = (x, y, z)
        q[i.root_q + 3 : i.root_q + 7] = pin.Quaternion(R).coeffs()
        q[i.joint1_q] = phi1 - phi
        q[i.joint3_q] = q21
        q[i.joint2_q] = phi2 - phi - q21
        q[self._ff2_q] = _IDENTITY_XYZQUAT
        J_rpy = pin.rpy.computeRpyJacobian(rpy)
        v_lin = R.T @ v9[:3]
        omega = J_rpy @ rpy_dot
        v[i.root_v : i.root_v + 3] = v_lin
        v[i.root_v + 3 : i.root_v + 6] = omega
        _, _, _, _, _, phi_d, q21_d, phi1_d, phi2_d = v9.tolist()
        v[i.joint1_v] = phi1_d - phi_d
        v[i.joint3_v] = q21_d
        v[i.joint2_v] = phi2_d - phi_d - q21_d
        v[self._ff2_v] = 0.0
        # close the loop: drone 2 from tree A (see Robot.close_loop)
        pin.forwardKinematics(model, data, q, v)
        cut = pin.updateFramePlacement(model, data, self._cut)
        tip_in_drone2 = pin.updateFramePlacement(model, data, self._tip)
        v_cut = pin.getFrameVelocity(model, data, self._cut, LOCAL)
        v_joint2 = pin.getFrameVelocity(model, data, self._tip, LOCAL)
        q[self._ff2_q] = pin.SE3ToXYZQUAT(cut * tip_in_drone2.inverse())
        v[self._ff2_v] = tip_in_drone2.act(v_cut - v_joint2).vector
        # velocity map S; J_tip's drone-2 block is the adjoint of tip_in_drone2⁻¹.
        # J_cut has zero columns on tree B, so the stale drone-2 rows of S do not matter.
        S[i.root_v : i.root_v + 3, :3] = R.T
        S[i.root_v + 3 : i.root_v + 6, PSI : PHI + 1] = J_rpy[:, ::-1]  # columns ψ, θ, φ
        pin.computeJointJacobians(model, data, q)
        J_cut = pin.getFrameJacobian(model, data, self._cut, LOCAL)
        relative = J_cut @ S
        relative -= self._joint2_axis[:, None] * S[i.joint2_v]
        Ad = tip_in_drone2.action
        S[self._ff2_v] = Ad @ relative
        # drift acceleration Ṡ v9 (a is zero on the joints, and on drone 2 until solved)
        a[self._ff2_v] = 0.0
        a[i.root_v : i.root_v + 3] = pin.skew(v_lin) @ omega  # −ω × v (np.cross is slow)
        a[i.root_v + 3 : i.root_v + 6] = (
            pin.rpy.computeRpyJacobianTimeDerivative(rpy, rpy_dot) @ rpy_dot
        )
        pin.forwardKinematics(model, data, q, v, a)
        a_cut = pin.getFrameAcceleration(model, data, self._cut, LOCAL)
        a_tip = pin.getFrameAcceleration(model, data, self._tip, LOCAL)
        a[self._ff2_v] = Ad @ (a_cut - a_tip).vector

    def _mass_matrix(self, model: pin.Model, data: pin.Data, S: np.ndarray) -> np.ndarray:
        M15 = pin.crba(model, data, self.q)
        M15[self._lower] = M15.T[self._lower]  # only the upper triangle is guaranteed
        return S.T @ M15 @ S

    # -- terms ----------------------------------------------------------------
    def chain_terms(self, q9: np.ndarray, v9: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M_t (4, 4), c_t (4,) of eq. (11) at the plane's projection of (q9, v9)."""
        planar_q9, planar_v9 = q9.copy(), v9.copy()
        for k in (0, 3, 4):  # x, ψ, θ
            planar_q9[k] = planar_v9[k] = 0.0
        self._load(planar_q9, planar_v9)
        model, data = self.model, self.data
        S_p = self.S[:, self._q_p]  # columns y, z, φ, q21
        # J_p and J̇_p q̇_p from tree A's frames at joints ① and ② (eq. 2)
        J_p, drift = self._J_p, self._drift_p
        J_1 = pin.getJointJacobian(model, data, self._joint1, WORLD_ALIGNED)
        J_2 = pin.getFrameJacobian(model, data, self._cut, WORLD_ALIGNED)
        J_p[:2] = J_1[1:3] @ S_p
        J_p[2:] = J_2[1:3] @ S_p
        drift[:2] = pin.getClassicalAcceleration(model, data, self._joint1, WORLD_ALIGNED).linear[
            1:3
        ]
        drift[2:] = pin.getFrameClassicalAcceleration(model, data, self._cut, WORLD_ALIGNED).linear[
            1:3
        ]
        M_p = self._mass_matrix(self.chain_model, self.chain_data, S_p)
        c_p = S_p.T @ pin.rnea(self.chain_model, self.chain_data, self.q, self.v, self.a)
        lu = self._J_pT_lu = eigenpy.PartialPivLU(J_p.T)
        M_t = lu.solve(M_p) + self._drone_mass * J_p  # eq. (11)
        c_t = lu.solve(c_p) + self._drone_mass * (drift - self._gravity4)
        return M_t, c_t

    def tick_terms(self, q9: np.ndarray, v9: np.ndarray) -> TickTerms:
        """Every term of one control tick at the measured (q9, v9) (9,), unchecked."""
        M_t, c_t = self.chain_terms(q9, v9)
        self._load(q9, v9)
        model, data, S = self.model, self.data, self.S
        J_1 = pin.getFrameJacobian(model, data, self._g1, LOCAL) @ S
        J_2 = pin.getFrameJacobian(model, data, self._g2, LOCAL) @ S
        J_f = np.empty((2, 9))
        J_f[0], J_f[1] = J_1[2], J_2[2]
        J_tau = np.empty((6, 9))
        J_tau[:3], J_tau[3:] = J_1[3:], J_2[3:]
        M = self._mass_matrix(model, data, S)
        c = S.T @ pin.rnea(model, data, self.q, self.v, self.a)
        self._llt9.compute(M)
        M_inv_a = self._llt9.solve(self._E_a).T  # rows of M⁻¹ (M symmetric)
        A_tau = M_inv_a @ J_tau.T
        self._llt4.compute(A_tau @ A_tau.T)
        A_tau_pinv = A_tau.T @ self._llt4.solve(self._eye4)
        pin.centerOfMass(model, data, self.q, self.v, False)
        return TickTerms(
            M_t=M_t,
            c_t=c_t,
            c=c,
            J_f=J_f,
            J_tau=J_tau,
            M_inv_a=M_inv_a,
            A_tau=A_tau,
            A_tau_pinv=A_tau_pinv,
            M_llt=self._llt9,
            J_pT_lu=self._J_pT_lu,
            x_G=float(data.com[0][0]),
            vx_G=float(data.vcom[0][0]),
        )
