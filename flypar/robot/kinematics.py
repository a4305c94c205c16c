"""Kinematics of paper §2 from Pinocchio: joint positions, J (eq. 1), J_p (eq. 2), singularity.

Every function takes the robot's model (:class:`~flypar.robot.model.RobotModel`) and the
paper's coordinates ``q9`` (9,); the matching :class:`~flypar.robot.robot.Robot` methods
call them.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import SingularityError
from ..validation import as_vector
from .coordinates import PSI, Q21, Q_P, THETA, X

if TYPE_CHECKING:
    from .model import RobotModel

#: Default threshold on |sin q21| below which a configuration counts as singular (≈ 2.9°).
SINGULARITY_THRESHOLD = 0.05

LOCAL = pin.ReferenceFrame.LOCAL
WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def planar_projection(q9: np.ndarray) -> np.ndarray:
    """q9 with x = ψ = θ = 0: the vertical-plane configuration of eq. (2) and (11)."""
    projected = np.array(q9, dtype=float)
    projected[[X, PSI, THETA]] = 0.0
    return projected


def joint_positions(robot: RobotModel, q9: ArrayLike) -> dict[str, np.ndarray]:
    """World positions (m, each (3,)): joints ① ``r1``, ② ``r2``, ③ ``r3``, CoMs ``G1``, ``G2``."""
    q = robot.to_pinocchio(q9)
    model, data = robot.model, robot.data
    pin.forwardKinematics(model, data, q)
    positions = {
        "r1": data.oMi[robot.joint_ids["joint1"]].translation.copy(),
        "r2": data.oMi[robot.joint_ids["joint2"]].translation.copy(),
    }
    for key, frame in (("r3", "tool"), ("G1", "drone1_com"), ("G2", "drone2_com")):
        placement = pin.updateFramePlacement(model, data, robot.frame_ids[frame])
        positions[key] = placement.translation.copy()
    return positions


def drone_jacobian(robot: RobotModel, q9: ArrayLike) -> np.ndarray:
    """J (12, 9) of eq. (1).

    Rows 0–5: drone 1's twist (linear, angular) at G1 in its body frame D1;
    rows 6–11: drone 2's at G2 in D2. Pinocchio's LOCAL frame Jacobians of
    ``drone1_com`` and ``drone2_com`` times the velocity map S.
    """
    q9 = as_vector(q9, 9, "q9")
    q = robot.to_pinocchio(q9)
    S = robot.velocity_map(q9, q)  # leaves the joint Jacobians of q in robot.data
    J = np.empty((12, 9))
    for row, name in ((0, "drone1_com"), (6, "drone2_com")):
        frame = pin.getFrameJacobian(robot.model, robot.data, robot.frame_ids[name], LOCAL)
        J[row : row + 6] = frame @ S
    return J


def chain_jacobian(robot: RobotModel, q9: ArrayLike) -> np.ndarray:
    """J_p (4, 4) of eq. (2): q̇_p = [ẏ, ż, φ̇, q̇21] → [ṙ1; ṙ2] (planar y, z components).

    Eq. (2) lives in the vertical plane: off the plane it is evaluated at the
    projection x = ψ = θ = 0 of ``q9``.
    """
    planar = planar_projection(as_vector(q9, 9, "q9"))
    q = robot.to_pinocchio(planar)
    return chain_jacobian_from(robot, robot.velocity_map(planar, q))


def chain_jacobian_from(robot: RobotModel, S: np.ndarray) -> np.ndarray:
    """J_p (4, 4) from the velocity map ``S`` (15, 9) of a planar state.

    Needs that state's joint Jacobians in ``robot.data`` (``velocity_map`` leaves them).
    """
    J_p = np.empty((4, 4))
    for row, joint in ((0, "joint1"), (2, "joint2")):
        J_joint = pin.getJointJacobian(
            robot.model, robot.data, robot.joint_ids[joint], WORLD_ALIGNED
        )
        J_p[row : row + 2] = (J_joint[1:3] @ S)[:, Q_P]
    return J_p


def singularity_margin(q9: ArrayLike) -> float:
    """|sin q21| (dimensionless): 0 when the links are aligned (Type-2 singularity)."""
    return float(abs(np.sin(as_vector(q9, 9, "q9")[Q21])))


def check_singularity(q9: ArrayLike, threshold: float | None = None) -> None:
    """Raise :class:`SingularityError` if ``|sin q21| < threshold``; warn within twice that.

    ``threshold`` defaults to :data:`SINGULARITY_THRESHOLD`.
    """
    threshold = SINGULARITY_THRESHOLD if threshold is None else threshold
    margin = singularity_margin(q9)
    q21 = float(np.asarray(q9, dtype=float)[Q21])
    if margin < threshold:
        raise SingularityError(
            f"q21 = {q21:.6g} rad: |sin q21| = {margin:.3g} is below the singularity "
            f"threshold {threshold:g} (the two links are nearly aligned, J_p is nearly singular)"
        )
    if margin < 2.0 * threshold:
        warnings.warn(
            f"q21 = {q21:.6g} rad is close to a Type-2 singularity (|sin q21| = {margin:.3g})",
            stacklevel=2,
        )
