"""The dynamic model of paper §3, computed by Pinocchio on the cut, welded model.

How nine-coordinate dynamics come out of the 15-velocity constrained model
--------------------------------------------------------------------------
On the constraint manifold Pinocchio's state is a function of the paper's
coordinates: ``q = q(q9)``, ``v = S(q9) v9`` (:meth:`RobotModel.velocity_map`), and
``a = S q̈9 + Ṡ v9``. The constraint forces do no work along S (``J_c S = 0``),
so projecting the tree's equations ``M15 a + nle15 = τ + J_cᵀ λ`` with Sᵀ gives
the paper's eq. (14) exactly::

    M = Sᵀ M15 S                   (Pinocchio's CRBA)
    c = Sᵀ rnea(q, v, a = Ṡ v9)     (Pinocchio's RNEA at the drift acceleration)

``Ṡ v9`` (the acceleration when q̈9 = 0) is zero for the three joint angles, comes
from Pinocchio's roll-pitch-yaw Jacobian and its time derivative for B1's free
flyer, and for drone 2's free flyer solves the weld's acceleration equation
(equal LOCAL spatial accelerations of the two cut frames).

The passive chain alone (§3.2) uses the same kinematics on ``RobotModel.chain_model``,
the model with massless drones, restricted to ``q_p = [y, z, φ, q21]``.

Discrepancies with the printed paper (derivation in ``docs/derivations.md``):
``M_t`` rows 2 and 4 carry ``+m_d l c_i`` (printed ``−``), ``c_t``'s ``q̇12`` is
``q̇21``, and ``Ψ = [[0, 1, 0, 0], [0, 0, 0, 1]]ᵀ``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..validation import as_vector
from .coordinates import PHI, PHI1, PHI2, PSI, Q_A, Q_P, THETA, X
from .kinematics import chain_jacobian_from, check_singularity, planar_projection

if TYPE_CHECKING:
    from .model import RobotModel

LOCAL = pin.ReferenceFrame.LOCAL
WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: Rows of J (12×9) that carry the six input torques τ = [τ1x, τ1y, τ1z, τ2x, τ2y, τ2z].
TORQUE_ROWS = (3, 4, 5, 9, 10, 11)
#: Rows of J that carry the two thrusts f = [f1z, f2z] (eq. 3: along each body z axis).
THRUST_ROWS = (2, 8)
#: Ψ of eq. (11), (4, 2): places the thrusts in the drones' planar force vectors.
PSI_MATRIX = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])


@dataclass(frozen=True)
class State:
    """Pinocchio's view of one state in the paper's coordinates.

    Attributes
    ----------
    q : (17,) configuration; v : (15,) velocity ``S v9``;
    S : (15, 9) velocity map; a_drift : (15,) acceleration ``Ṡ v9`` (q̈9 = 0).
    """

    q9: np.ndarray
    v9: np.ndarray
    q: np.ndarray
    v: np.ndarray
    S: np.ndarray
    a_drift: np.ndarray


def evaluate_state(robot: RobotModel, q9: ArrayLike, v9: ArrayLike) -> State:
    """q, v, S and Ṡ v9 at (q9, v9); leaves forward kinematics (q, v, Ṡ v9) in ``robot.data``."""
    q9 = as_vector(q9, 9, "q9")
    v9 = as_vector(v9, 9, "v9")
    model, data, i = robot.model, robot.data, robot.idx
    q = robot.to_pinocchio(q9)
    S = robot.velocity_map(q9, q)  # leaves the joint Jacobians of q in data
    J_tip = pin.getFrameJacobian(model, data, robot.frame_ids["link2_tip"], LOCAL)
    v = S @ v9
    a = np.zeros(robot.nv)
    root_lin, root_ang = slice(i.root_v, i.root_v + 3), slice(i.root_v + 3, i.root_v + 6)
    a[root_lin] = -np.cross(v[root_ang], v[root_lin])  # d/dt (Rᵀ) ṗ3
    rpy, rpy_dot = q9[[PHI, THETA, PSI]], v9[[PHI, THETA, PSI]]
    a[root_ang] = pin.rpy.computeRpyJacobianTimeDerivative(rpy, rpy_dot) @ rpy_dot
    pin.forwardKinematics(model, data, q, v, a)
    cut_a, cut_b = (
        pin.getFrameAcceleration(model, data, robot.frame_ids[name], LOCAL).vector
        for name in ("link2_cut", "link2_tip")
    )
    ff2 = slice(i.drone2_v, i.drone2_v + 6)
    a[ff2] = np.linalg.solve(J_tip[:, ff2], cut_a - cut_b)
    pin.forwardKinematics(model, data, q, v, a)
    return State(q9, v9, q, v, S, a)


def projected_inertia(model: pin.Model, data: pin.Data, q: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Sᵀ M15 S, symmetric to the last bit: the mass matrix in S's coordinates."""
    M15 = pin.crba(model, data, q)
    M15 = np.triu(M15) + np.triu(M15, 1).T  # CRBA fills the upper triangle
    M = S.T @ M15 @ S
    return 0.5 * (M + M.T)


# ---------------------------------------------------------------------------
# Full robot, paper §3.3 (eq. 12–17)
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class FullDynamics:
    """Eq. (14)–(17) at one state: ``M q̈9 + c = Jᵀ [w1; w2]``.

    Attributes
    ----------
    M : (9, 9) generalized inertia (kg, kg·m, kg·m²), eq. (14).
    c : (9,) gravity, Coriolis and centrifugal effects (N, N·m), eq. (14).
    J : (12, 9) drone body twists at their CoMs (eq. 1); Jᵀ maps the wrenches (eq. 13).
    J_tau : (6, 9) rows of J for the torques τ = [τ1x, τ1y, τ1z, τ2x, τ2y, τ2z] (eq. 17).
    J_f : (2, 9) rows of J for the thrusts f = [f1z, f2z] (eq. 17).
    M_inv_a : (4, 9) rows of M⁻¹ of q_a = [ψ, θ, φ1, φ2] (eq. 16).
    A_tau : (4, 6) ``M_inv_a J_tauᵀ`` (eq. 17).
    """

    M: np.ndarray
    c: np.ndarray
    J: np.ndarray
    J_tau: np.ndarray
    J_f: np.ndarray
    M_inv_a: np.ndarray
    A_tau: np.ndarray

    def generalized_force(self, f: ArrayLike, tau: ArrayLike) -> np.ndarray:
        """``J_fᵀ f + J_τᵀ τ`` (9,): the drones' thrusts (2,) and torques (6,) in q9 space."""
        return self.J_f.T @ np.asarray(f, float) + self.J_tau.T @ np.asarray(tau, float)

    def acceleration(self, f: ArrayLike, tau: ArrayLike) -> np.ndarray:
        """q̈9 (9,) of eq. (15) under thrusts ``f`` (2,) and torques ``tau`` (6,)."""
        return np.linalg.solve(self.M, self.generalized_force(f, tau) - self.c)


def full_dynamics(robot: RobotModel, q9: ArrayLike, v9: ArrayLike) -> FullDynamics:
    """M, c, J, J_τ, J_f, M_inv,a and A_τ of eq. (14)–(17) at (q9, v9), from Pinocchio."""
    state = evaluate_state(robot, q9, v9)
    model, data = robot.model, robot.data
    J = np.vstack(
        [
            pin.getFrameJacobian(model, data, robot.frame_ids[name], LOCAL) @ state.S
            for name in ("drone1_com", "drone2_com")
        ]
    )
    M = projected_inertia(model, data, state.q, state.S)  # eq. (14)
    c = state.S.T @ pin.rnea(model, data, state.q, state.v, state.a_drift)
    J_tau, J_f = J[list(TORQUE_ROWS)], J[list(THRUST_ROWS)]
    M_inv_a = np.linalg.inv(M)[list(Q_A)]  # eq. (16)
    return FullDynamics(M, c, J, J_tau, J_f, M_inv_a, M_inv_a @ J_tau.T)  # eq. (17)


def mass_matrix(robot: RobotModel, q9: ArrayLike) -> np.ndarray:
    """M (9, 9) of eq. (14) at ``q9``."""
    q9 = as_vector(q9, 9, "q9")
    q = robot.to_pinocchio(q9)
    return projected_inertia(robot.model, robot.data, q, robot.velocity_map(q9, q))


def nonlinear_effects(robot: RobotModel, q9: ArrayLike, v9: ArrayLike) -> np.ndarray:
    """c (9,) of eq. (14): gravity, Coriolis and centrifugal effects at (q9, v9)."""
    state = evaluate_state(robot, q9, v9)
    return state.S.T @ pin.rnea(robot.model, robot.data, state.q, state.v, state.a_drift)


# ---------------------------------------------------------------------------
# Passive chain, paper §3.2 (eq. 4–11)
# ---------------------------------------------------------------------------
def _planar(q9: ArrayLike, v9: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    q9 = planar_projection(as_vector(q9, 9, "q9"))
    v9 = as_vector(v9, 9, "v9").copy()
    v9[[X, PSI, THETA]] = 0.0
    return q9, v9


def _chain_terms(robot: RobotModel, state: State) -> tuple[np.ndarray, np.ndarray]:
    """M_p (4, 4) and c_p (4,) at an evaluated planar state."""
    model, data = robot.chain_model, robot.chain_data
    S_p = state.S[:, list(Q_P)]
    M_p = projected_inertia(model, data, state.q, S_p)
    return M_p, S_p.T @ pin.rnea(model, data, state.q, state.v, state.a_drift)


def _chain_jacobian_and_drift(robot: RobotModel, state: State) -> tuple[np.ndarray, np.ndarray]:
    """J_p (4, 4) and J̇_p q̇_p (4,): planar velocity map and drift acceleration of r1, r2.

    Needs the joint Jacobians and forward kinematics of ``state`` in ``robot.data``.
    """
    drift = np.empty(4)
    for row, joint in ((0, "joint1"), (2, "joint2")):
        acceleration = pin.getClassicalAcceleration(
            robot.model, robot.data, robot.joint_ids[joint], WORLD_ALIGNED
        )
        drift[row : row + 2] = acceleration.linear[1:3]
    return chain_jacobian_from(robot, state.S), drift


def chain_dynamics(
    robot: RobotModel, q9: ArrayLike, v9: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """M_p (4, 4) and c_p (4,) of eq. (6): the planar passive chain alone (links and tool).

    For q_p = [y, z, φ, q21], at the projection x = ψ = θ = 0 (and ẋ = ψ̇ = θ̇ = 0).
    """
    state = evaluate_state(robot, *_planar(q9, v9))
    return _chain_terms(robot, state)


def chain_joint_forces(
    robot: RobotModel, q9: ArrayLike, v9: ArrayLike, qdd_p: ArrayLike, checked: bool = True
) -> np.ndarray:
    """Eq. (7): [f_p1; f_p2] (4,) (N), the planar (y, z) forces the drones exert on the chain.

    Raises :class:`~flypar.errors.SingularityError` near a Type-2 singularity, unless
    ``checked`` is False (a planned crossing: :func:`flypar.robot.singularity.plan_joint_forces`).
    """
    qdd_p = as_vector(qdd_p, 4, "qdd_p")
    q9, v9 = _planar(q9, v9)
    if checked:
        check_singularity(q9)
    state = evaluate_state(robot, q9, v9)
    J_p, _ = _chain_jacobian_and_drift(robot, state)
    M_p, c_p = _chain_terms(robot, state)
    return np.linalg.solve(J_p.T, M_p @ qdd_p + c_p)


def drone_rotation(roll: float) -> np.ndarray:
    """R_i (2, 2) of eq. (8): the rotation by −φ_i in the vertical plane (world → drone)."""
    c, s = np.cos(roll), np.sin(roll)
    return np.array([[c, s], [-s, c]])


def rotation_inverse(q9: ArrayLike) -> np.ndarray:
    """R_inv (4, 4) of eq. (11): blockdiag(R_1⁻¹, R_2⁻¹)."""
    q9 = as_vector(q9, 9, "q9")
    R_inv = np.zeros((4, 4))
    R_inv[:2, :2] = drone_rotation(q9[PHI1]).T
    R_inv[2:, 2:] = drone_rotation(q9[PHI2]).T
    return R_inv


def drone_coupling(robot: RobotModel, v9: ArrayLike, roll_accelerations: ArrayLike) -> np.ndarray:
    """p = [p_1; p_2] (4,) of eq. (10): ``p_i = [−m_d d_i φ̇_i², m_d d_i φ̈_i]`` (N).

    ``roll_accelerations`` is [φ̈1, φ̈2] (rad/s²); the offsets are signed (d_1 = +d, d_2 = −d).
    """
    v9 = as_vector(v9, 9, "v9")
    roll_acc = as_vector(roll_accelerations, 2, "roll_accelerations")
    m = robot.params.drone_mass
    (d1, d2), w1, w2 = robot.params.offsets, v9[PHI1], v9[PHI2]
    return np.array([-m * d1 * w1**2, m * d1 * roll_acc[0], -m * d2 * w2**2, m * d2 * roll_acc[1]])


def passive_chain_model(
    robot: RobotModel, q9: ArrayLike, v9: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """M_t (4, 4) and c_t (4,) of eq. (11): ``R_inv (Ψ f − p) = M_t q̈_p + c_t``.

    ``M_t = J_p⁻ᵀ M_p + m_d J_p`` and ``c_t = J_p⁻ᵀ c_p + m_d (J̇_p q̇_p − [g; g])``
    (eq. 7 into eq. 8–9). Like eq. (2), eq. (11) lives in the plane: off the plane
    it is evaluated at the projection x = ψ = θ = 0, ẋ = ψ̇ = θ̇ = 0.

    Raises :class:`~flypar.errors.SingularityError` near a Type-2 singularity.
    """
    q9, v9 = _planar(q9, v9)
    check_singularity(q9)
    M_t, c_t, *_ = _passive_chain(robot, q9, v9)
    return M_t, c_t


def _passive_chain(robot: RobotModel, q9: np.ndarray, v9: np.ndarray):
    """M_t, c_t of eq. (11), J_p of eq. (2), M_p, c_p of eq. (6) and the joints' drift
    acceleration minus gravity ``J̇_p q̇_p − [g; g]`` (4,) at a planar (q9, v9), unchecked."""
    state = evaluate_state(robot, q9, v9)
    J_p, drift = _chain_jacobian_and_drift(robot, state)
    M_p, c_p = _chain_terms(robot, state)
    m, g = robot.params.drone_mass, robot.params.gravity
    drift = drift - np.array([0.0, -g, 0.0, -g])
    try:
        M_t = np.linalg.solve(J_p.T, M_p) + m * J_p  # eq. (11)
        c_t = np.linalg.solve(J_p.T, c_p) + m * drift
    except np.linalg.LinAlgError:  # the links exactly aligned: eq. (7) has no solution
        M_t, c_t = np.full((4, 4), np.inf), np.full(4, np.inf)
    return M_t, c_t, J_p, M_p, c_p, drift


def passive_chain_terms(robot: RobotModel, q9: np.ndarray, v9: np.ndarray):
    """M_t (4, 4) and c_t (4,) of eq. (11) at the plane's projection of (q9, v9) (9,),
    unchecked (:func:`passive_chain_model` checks the singularity)."""
    M_t, c_t, *_ = _passive_chain(robot, *_planar(q9, v9))
    return M_t, c_t


# ---------------------------------------------------------------------------
# One control tick's terms (the compiled engine mirrors this: flypar/cpp/robot/dynamics.cpp)
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class TickTerms:
    """Every model term one tick of the cascade needs, at one measured state.

    Attributes
    ----------
    M_t : (4, 4), c_t : (4,) eq. (11), at the plane's projection.
    c : (9,) eq. (14).
    J_f : (2, 9), J_tau : (6, 9) eq. (17).
    M_inv_a : (4, 9) eq. (16); A_tau : (4, 6) eq. (17).
    A_tau_pinv : (6, 4) the minimum-norm pseudo-inverse ``A_τᵀ (A_τ A_τᵀ)⁻¹`` (eq. 28).
    M : (9, 9) eq. (14); J_p : (4, 4) eq. (2), at the plane's projection.
    x_G, vx_G : the CoM along x (m) and its rate (m/s), eq. (18)-(20).
    h_G : the CoM's height above the tool (m): a pitch θ moves the CoM by h_G sin θ along x
    relative to the tool.
    M_p : (4, 4), c_p : (4,) eq. (6); drift : (4,) ``J̇_p q̇_p − [g; g]``, so that
    ``M_t = J_p⁻ᵀ M_p + m_d J_p`` and ``c_t = J_p⁻ᵀ c_p + m_d drift`` (eq. 11): the terms
    the chain loop's inversion through a crossing uses where J_p⁻ᵀ is ill-conditioned.
    """

    M_t: np.ndarray
    c_t: np.ndarray
    c: np.ndarray
    J_f: np.ndarray
    J_tau: np.ndarray
    M_inv_a: np.ndarray
    A_tau: np.ndarray
    A_tau_pinv: np.ndarray
    M: np.ndarray
    J_p: np.ndarray
    x_G: float
    vx_G: float
    h_G: float = 0.0
    M_p: np.ndarray | None = None
    c_p: np.ndarray | None = None
    drift: np.ndarray | None = None

    def solve_M(self, b: np.ndarray) -> np.ndarray:
        """M⁻¹ b (eq. 15)."""
        return np.linalg.solve(self.M, b)

    def solve_J_pT(self, b: np.ndarray) -> np.ndarray:
        """J_p⁻ᵀ b (eq. 7)."""
        return np.linalg.solve(self.J_p.T, b)


def tick_terms(robot: RobotModel, q9: ArrayLike, v9: ArrayLike) -> TickTerms:
    """The :class:`TickTerms` at the measured (q9, v9) (9,), from the functions above.

    No singularity check: the control loop stops a run at the singular band itself.
    """
    M_t, c_t, J_p, M_p, c_p, drift = _passive_chain(robot, *_planar(q9, v9))
    full = full_dynamics(robot, q9, v9)
    A_tau = full.A_tau
    A_tau_pinv = A_tau.T @ np.linalg.inv(A_tau @ A_tau.T)  # eq. (28), minimum norm
    com, vcom = center_of_mass(robot, q9, v9)
    return TickTerms(
        M_t=M_t,
        c_t=c_t,
        c=full.c,
        J_f=full.J_f,
        J_tau=full.J_tau,
        M_inv_a=full.M_inv_a,
        A_tau=A_tau,
        A_tau_pinv=A_tau_pinv,
        M=full.M,
        J_p=J_p,
        x_G=float(com[0]),
        vx_G=float(vcom[0]),
        h_G=float(com[2] - q9[2]),
        M_p=M_p,
        c_p=c_p,
        drift=drift,
    )


# ---------------------------------------------------------------------------
# Out of the plane, paper §3.4 (eq. 18)
# ---------------------------------------------------------------------------
def total_mass(robot: RobotModel) -> float:
    """m_t, the robot's total mass (kg), from Pinocchio's model."""
    return float(pin.computeTotalMass(robot.model))


def center_of_mass(
    robot: RobotModel, q9: ArrayLike, v9: ArrayLike | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The robot's CoM ``x_G`` (3,) (m) and its velocity (3,) (m/s; zeros without ``v9``)."""
    q9 = as_vector(q9, 9, "q9")
    v9 = np.zeros(9) if v9 is None else as_vector(v9, 9, "v9")
    q, v = robot.to_pinocchio(q9, v9)
    pin.centerOfMass(robot.model, robot.data, q, v)
    return robot.data.com[0].copy(), robot.data.vcom[0].copy()


def lateral_acceleration(
    robot: RobotModel, q9: ArrayLike, thrusts: ArrayLike, small_angle: bool = True
) -> float:
    """ẍ_G (m/s²) of eq. (18): ``m_t ẍ_G = sin θ (cos φ1 f1z + cos φ2 f2z)``, for ψ = 0.

    With ``small_angle`` (the paper's form) sin θ is replaced by θ.
    """
    q9 = as_vector(q9, 9, "q9")
    f = as_vector(thrusts, 2, "thrusts")
    vertical = np.cos(q9[PHI1]) * f[0] + np.cos(q9[PHI2]) * f[1]
    theta = q9[THETA] if small_angle else np.sin(q9[THETA])
    return float(theta * vertical / total_mass(robot))


__all__ = [
    "PSI_MATRIX",
    "FullDynamics",
    "State",
    "TickTerms",
    "center_of_mass",
    "chain_dynamics",
    "chain_joint_forces",
    "drone_coupling",
    "drone_rotation",
    "evaluate_state",
    "full_dynamics",
    "lateral_acceleration",
    "mass_matrix",
    "nonlinear_effects",
    "passive_chain_model",
    "rotation_inverse",
    "tick_terms",
    "total_mass",
]
