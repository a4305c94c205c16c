"""An open-tree Pinocchio model of the robot, built in code: the independent 3D reference.

Its coordinates are (x, y, z, ψ, θ, φ) of B1 (a translation and a ZYX spherical joint,
whose velocity is the Euler angles' rates) and the three joint angles, so that it
maps onto the paper's q9 by a constant matrix T: ``q_open = T q9``, ``v_open = T v9``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from flypar import RobotParams


def build_open_tree(p: RobotParams) -> tuple[pin.Model, np.ndarray]:
    """The open 9-DoF tree of ``p`` and T (9, 9). Joints are added depth-first."""
    l, d = p.link_length, p.joint_offset
    model = pin.Model()
    model.gravity.linear = np.array([0.0, 0.0, -p.gravity])
    tube = pin.Inertia(
        p.link_mass,
        np.array([0.0, l / 2, 0.0]),
        np.diag([p.link_mass * l**2 / 12, p.link_axial_inertia, p.link_mass * l**2 / 12]),
    )
    tool = pin.Inertia(p.effector_mass, np.zeros(3), np.eye(3) * p.effector_inertia)

    def drone(offset: float) -> pin.Inertia:
        return pin.Inertia(p.drone_mass, np.array([0.0, offset, 0.0]), p.drone_inertia_matrix)

    at_l = pin.SE3(np.eye(3), np.array([0.0, l, 0.0]))
    base = model.addJoint(0, pin.JointModelTranslation(), pin.SE3.Identity(), "translation")
    b1 = model.addJoint(base, pin.JointModelSphericalZYX(), pin.SE3.Identity(), "zyx")
    model.appendBodyToJoint(b1, tube + tool, pin.SE3.Identity())
    j1 = model.addJoint(b1, pin.JointModelRX(), at_l, "joint1")  # angle φ1 − φ
    model.appendBodyToJoint(j1, drone(d), pin.SE3.Identity())
    j3 = model.addJoint(b1, pin.JointModelRX(), pin.SE3.Identity(), "joint3")  # q21
    model.appendBodyToJoint(j3, tube, pin.SE3.Identity())
    j2 = model.addJoint(j3, pin.JointModelRX(), at_l, "joint2")  # φ2 − φ − q21
    model.appendBodyToJoint(j2, drone(-d), pin.SE3.Identity())
    T = np.zeros((9, 9))
    T[:6, :6] = np.eye(6)
    T[model.idx_qs[j1], [7, 5]] = (1.0, -1.0)
    T[model.idx_qs[j3], 6] = 1.0
    T[model.idx_qs[j2], [8, 5, 6]] = (1.0, -1.0, -1.0)
    model.addFrame(pin.Frame("G1", j1, pin.SE3(np.eye(3), np.array([0.0, d, 0.0])), pin.OP_FRAME))
    model.addFrame(pin.Frame("G2", j2, pin.SE3(np.eye(3), np.array([0.0, -d, 0.0])), pin.OP_FRAME))
    return model, T


def open_tree_dynamics(model: pin.Model, T: np.ndarray, q9, v9):
    """M (9, 9), c (9,) and J (12, 9) of the open tree in the paper's coordinates."""
    data = model.createData()
    q, v = T @ q9, T @ v9
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    c = pin.nonLinearEffects(model, data, q, v)
    pin.computeJointJacobians(model, data, q)
    J = np.vstack(
        [
            pin.getFrameJacobian(model, data, model.getFrameId(name), pin.ReferenceFrame.LOCAL)
            for name in ("G1", "G2")
        ]
    )
    return T.T @ M @ T, T.T @ c, J @ T
