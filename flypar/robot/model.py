"""The robot in Pinocchio: loading, the loop constraint, and the paper's coordinates.

The URDF (see :mod:`flypar.robot.urdf`) is a forest of two trees joined to the world
by free-flyers:

* tree A, rooted at link B1: ``link1_floating`` (6) → ``joint1`` ① (1, drone 1)
  and ``joint3`` ③ (1, half of B2);
* tree B, rooted at drone 2: ``drone2_floating`` (6) → ``joint2`` ② (1, the other
  half of B2).

Pinocchio's velocity has 15 entries; the 6D weld between frames ``link2_cut``
and ``link2_tip`` (:data:`flypar.robot.urdf.CUT_FRAMES`) removes 6, leaving the 9 DoF
of the paper's coordinates ``q9 = [x, y, z, ψ, θ, φ, q21, φ1, φ2]`` (paper §2).

B1 is the root because the paper's coordinates are the pose of its frame F'
(origin at joint ③): six of them are its free-flyer's configuration, two more
are joint angles of the same tree, and only drone 2's free-flyer (the far side
of the cut) has to be computed, by Pinocchio's forward kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..validation import as_vector
from .coordinates import COORDINATES, PHI, PHI1, PHI2, PSI, Q21, Q_A, Q_P, THETA, X, Y, Z
from .params import RobotParams, example_robot_data_share
from .urdf import CUT_FRAMES, urdf_string

_IDENTITY_XYZQUAT = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
__all__ = [
    "COORDINATES",
    "PHI",
    "PHI1",
    "PHI2",
    "PSI",
    "Q21",
    "Q_A",
    "Q_P",
    "THETA",
    "X",
    "Y",
    "Z",
    "RobotModel",
    "default_configuration",
    "load_visual_model",
    "model_difference",
]


def default_configuration() -> np.ndarray:
    """The default start pose (9,): p3 = (0, 0, 1.5) m, φ = q21 = 60°, drones level."""
    return np.array([0.0, 0.0, 1.5, 0.0, 0.0, np.pi / 3, np.pi / 3, 0.0, 0.0])


@dataclass(frozen=True)
class _Indices:
    """Where each joint of the Pinocchio model sits in q (17) and v (15)."""

    root_q: int
    root_v: int
    joint1_q: int
    joint1_v: int
    joint3_q: int
    joint3_v: int
    drone2_q: int
    drone2_v: int
    joint2_q: int
    joint2_v: int


class RobotModel:
    """The flying parallel robot in Pinocchio: its model, its loop constraint, its coordinates.

    What the kinematics and dynamics (:mod:`flypar.robot.kinematics`,
    :mod:`flypar.robot.dynamics`) compute on; :class:`~flypar.robot.robot.Robot` adds
    them as methods. Build one with :func:`~flypar.robot.robot.load_robot`. ``model`` and
    ``data`` are Pinocchio's; ``constraint_models`` holds the 6D weld that closes the chain
    at joint ②.
    Methods take the paper's coordinates ``q9`` (9,) and ``v9 = dq9/dt`` (9,).

    Attributes
    ----------
    params : RobotParams
    model : pinocchio.Model
        nq = 17, nv = 15.
    data : pinocchio.Data
        Scratch space of the methods below (not thread-safe: one Robot per thread).
    constraint_models : pinocchio.StdVec_RigidConstraintModel
        One ``CONTACT_6D`` weld of frame ``link2_cut`` to frame ``link2_tip``.
    constraint_datas : pinocchio.StdVec_RigidConstraintData
    cut_frame_ids : tuple of int
        Frame ids of ``link2_cut`` and ``link2_tip``.
    joint_angle_map : numpy.ndarray
        (3, 9): the joint angles [①, ③, ②] = ``joint_angle_map @ q9`` (rates likewise).
    chain_model, chain_data : pinocchio.Model, pinocchio.Data
        The same model with massless drones: the passive chain alone (paper §3.2).
    urdf_path : pathlib.Path or None
        The URDF file the model was read from (``None`` when built from a string).
    """

    def __init__(self, params: RobotParams, model: pin.Model, urdf_path: Path | None) -> None:
        self.params = params
        model.gravity.linear = np.array([0.0, 0.0, -params.gravity])
        self.model = model
        self.data = model.createData()
        self.urdf_path = urdf_path
        m = model
        jid = {name: m.getJointId(name) for name in ("link1_floating", "joint1", "joint3")}
        jid |= {name: m.getJointId(name) for name in ("drone2_floating", "joint2")}
        self.joint_ids = jid
        self.idx = _Indices(
            root_q=m.idx_qs[jid["link1_floating"]],
            root_v=m.idx_vs[jid["link1_floating"]],
            joint1_q=m.idx_qs[jid["joint1"]],
            joint1_v=m.idx_vs[jid["joint1"]],
            joint3_q=m.idx_qs[jid["joint3"]],
            joint3_v=m.idx_vs[jid["joint3"]],
            drone2_q=m.idx_qs[jid["drone2_floating"]],
            drone2_v=m.idx_vs[jid["drone2_floating"]],
            joint2_q=m.idx_qs[jid["joint2"]],
            joint2_v=m.idx_vs[jid["joint2"]],
        )
        self.frame_ids = {
            name: m.getFrameId(name) for name in ("tool", "drone1_com", "drone2_com", *CUT_FRAMES)
        }
        self.cut_frame_ids = tuple(self.frame_ids[name] for name in CUT_FRAMES)
        cut_a, cut_b = (m.frames[self.frame_ids[name]] for name in CUT_FRAMES)
        weld = pin.RigidConstraintModel(
            pin.ContactType.CONTACT_6D,
            m,
            cut_a.parentJoint,
            cut_a.placement,
            cut_b.parentJoint,
            cut_b.placement,
            pin.ReferenceFrame.LOCAL,
        )
        weld.name = "loop_closure_joint2"
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        self.constraint_models.append(weld)
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        self.constraint_datas.append(weld.createData())
        # The passive chain alone (paper §3.2): the same model with massless drones.
        self.chain_model = model.copy()
        for name in ("joint1", "drone2_floating"):  # the joints that carry the drones
            self.chain_model.inertias[jid[name]] = pin.Inertia.Zero()
        self.chain_data = self.chain_model.createData()
        # The three joint angles [①, ③, ②] = joint_angle_map @ q9 (and their rates from v9).
        self.joint_angle_map = np.zeros((3, 9))
        self.joint_angle_map[0, [PHI1, PHI]] = (1.0, -1.0)  # joint ① angle = φ1 − φ
        self.joint_angle_map[1, Q21] = 1.0  # joint ③ angle = q21
        self.joint_angle_map[2, [PHI2, PHI, Q21]] = (1.0, -1.0, -1.0)  # ② angle = φ2 − φ − q21

    # -- sizes ----------------------------------------------------------------
    @property
    def constraint_rows(self) -> int:
        """Number of scalar loop-closure constraints (6)."""
        return sum(int(c.residualSize()) for c in self.constraint_models)

    @property
    def nq(self) -> int:
        """Size of Pinocchio's configuration (17)."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Size of Pinocchio's velocity (15)."""
        return self.model.nv

    # -- coordinate maps ------------------------------------------------------
    def to_pinocchio(
        self, q9: ArrayLike, v9: ArrayLike | None = None
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Pinocchio's configuration (17,) — and velocity (15,) if ``v9`` is given.

        The loop is closed exactly: drone 2's free-flyer is placed by forward
        kinematics so that the two cut frames coincide.
        """
        q9 = as_vector(q9, 9, "q9")
        i = self.idx
        q = pin.neutral(self.model)
        rotation = pin.rpy.rpyToMatrix(q9[PHI], q9[THETA], q9[PSI])  # Rz(ψ) Ry(θ) Rx(φ)
        q[i.root_q : i.root_q + 7] = pin.SE3ToXYZQUAT(pin.SE3(rotation, q9[:3]))
        q[[i.joint1_q, i.joint3_q, i.joint2_q]] = self.joint_angle_map @ q9
        if v9 is None:
            return self.close_loop(q)
        v9 = as_vector(v9, 9, "v9")
        v = np.zeros(self.nv)
        v[i.root_v : i.root_v + 3] = rotation.T @ v9[:3]  # body-frame linear velocity
        rpy, rpy_dot = q9[[PHI, THETA, PSI]], v9[[PHI, THETA, PSI]]
        v[i.root_v + 3 : i.root_v + 6] = pin.rpy.computeRpyJacobian(rpy) @ rpy_dot  # body ω
        v[[i.joint1_v, i.joint3_v, i.joint2_v]] = self.joint_angle_map @ v9
        return self.close_loop(q, v)

    def close_loop(
        self, q: np.ndarray, v: np.ndarray | None = None
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Place drone 2's free-flyer so that the weld holds exactly: the projection on the loop.

        Tree A (B1's free-flyer, joints ① and ③) and joint ② are the independent
        coordinates; drone 2's configuration (and velocity, if ``v`` is given) is
        recomputed from them by Pinocchio's forward kinematics. ``q`` (17,) and
        ``v`` (15,) are modified in place and returned.
        """
        i, model, data = self.idx, self.model, self.data
        ff2_q, ff2_v = slice(i.drone2_q, i.drone2_q + 7), slice(i.drone2_v, i.drone2_v + 6)
        # Drone 2 at rest at the identity: then link2_tip's placement is the one in its frame.
        q[ff2_q] = _IDENTITY_XYZQUAT
        if v is None:
            pin.forwardKinematics(model, data, q)
        else:
            v[ff2_v] = 0.0
            pin.forwardKinematics(model, data, q, v)
        cut_id, tip_id = self.cut_frame_ids
        cut = pin.updateFramePlacement(model, data, cut_id)
        tip_in_drone2 = pin.updateFramePlacement(model, data, tip_id)
        q[ff2_q] = pin.SE3ToXYZQUAT(cut * tip_in_drone2.inverse())
        if v is None:
            return q
        # v_cut = Ad(tip→drone2)⁻¹ v_drone2 + (joint ②'s own motion), all in the cut frame.
        v_cut = pin.getFrameVelocity(model, data, cut_id, pin.ReferenceFrame.LOCAL)
        v_joint2 = pin.getFrameVelocity(model, data, tip_id, pin.ReferenceFrame.LOCAL)
        v[ff2_v] = tip_in_drone2.act(v_cut - v_joint2).vector
        return q, v

    def from_pinocchio(
        self, q: ArrayLike, v: ArrayLike | None = None
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """The paper's coordinates q9 (9,) — and v9 (9,) if ``v`` is given.

        Read from tree A's joints alone (B1's free-flyer, ① and ③) and joint ②;
        exact when the loop is closed.
        """
        q = as_vector(q, self.nq, "q")
        i = self.idx
        placement = pin.XYZQUATToSE3(q[i.root_q : i.root_q + 7])
        roll, pitch, yaw = pin.rpy.matrixToRpy(placement.rotation)
        q21 = q[i.joint3_q]
        q9 = np.array(
            [
                *placement.translation,
                yaw,
                pitch,
                roll,
                q21,
                roll + q[i.joint1_q],
                roll + q21 + q[i.joint2_q],
            ]
        )
        if v is None:
            return q9
        v = as_vector(v, self.nv, "v")
        rpy_dot = (
            pin.rpy.computeRpyJacobianInverse(np.array([roll, pitch, yaw]))
            @ v[i.root_v + 3 : i.root_v + 6]
        )
        roll_dot = rpy_dot[0]
        q21_dot = v[i.joint3_v]
        v9 = np.array(
            [
                *(placement.rotation @ v[i.root_v : i.root_v + 3]),
                rpy_dot[2],
                rpy_dot[1],
                roll_dot,
                q21_dot,
                roll_dot + v[i.joint1_v],
                roll_dot + q21_dot + v[i.joint2_v],
            ]
        )
        return q9, v9

    def velocity_map(self, q9: ArrayLike, q: np.ndarray | None = None) -> np.ndarray:
        """S (15, 9), the Jacobian of the map q9 → Pinocchio's q: ``v = S v9``.

        Tree A's rows come from the roll-pitch-yaw Jacobian and the joint-angle
        definitions; drone 2's free-flyer rows solve the weld's velocity
        constraint ``J_cut v = J_tip v`` (both 6×15 LOCAL frame Jacobians).

        ``q`` (Pinocchio's configuration of ``q9``) may be passed to save a call
        to :meth:`to_pinocchio`.
        """
        q9 = as_vector(q9, 9, "q9")
        if q is None:
            q = self.to_pinocchio(q9)
        i = self.idx
        S = np.zeros((self.nv, 9))
        rotation = pin.rpy.rpyToMatrix(q9[PHI], q9[THETA], q9[PSI])
        S[i.root_v : i.root_v + 3, X : Z + 1] = rotation.T  # body-frame linear velocity
        rpy_jacobian = pin.rpy.computeRpyJacobian(np.array([q9[PHI], q9[THETA], q9[PSI]]))
        S[i.root_v + 3 : i.root_v + 6, [PHI, THETA, PSI]] = rpy_jacobian  # body-frame ω
        S[[i.joint1_v, i.joint3_v, i.joint2_v]] = self.joint_angle_map
        J_cut, J_tip = self._cut_jacobians(q)
        ff2 = slice(i.drone2_v, i.drone2_v + 6)
        tip_joint2 = J_tip[:, [i.joint2_v]] @ S[[i.joint2_v]]
        S[ff2] = np.linalg.solve(J_tip[:, ff2], J_cut @ S - tip_joint2)
        return S

    def _cut_jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """LOCAL 6×15 Jacobians of the two cut frames at Pinocchio configuration ``q``."""
        pin.computeJointJacobians(self.model, self.data, q)
        return tuple(
            pin.getFrameJacobian(
                self.model, self.data, self.frame_ids[name], pin.ReferenceFrame.LOCAL
            )
            for name in CUT_FRAMES
        )

    def constraint_residual(self, q: ArrayLike) -> float:
        """Loop-closure error at Pinocchio's ``q``: max |log6(cut_a⁻¹ cut_b)| (m, rad)."""
        return self.unchecked_residual(as_vector(q, self.nq, "q"))

    def unchecked_residual(self, q: np.ndarray) -> float:
        """:meth:`constraint_residual` without the input check (hot path)."""
        pin.forwardKinematics(self.model, self.data, q)
        cut_a = pin.updateFramePlacement(self.model, self.data, self.cut_frame_ids[0])
        cut_b = pin.updateFramePlacement(self.model, self.data, self.cut_frame_ids[1])
        return float(np.abs(pin.log6(cut_a.actInv(cut_b)).vector).max())

    def summary(self) -> str:
        """A short human-readable description of the model."""
        p = self.params
        m = self.model
        lines = [
            "flying parallel robot (Six et al., IFAC 2017)",
            f"  URDF             {self.urdf_path or '(generated from the parameters)'}",
            f"  Pinocchio        {pin.__version__}: nq = {m.nq}, nv = {m.nv}, "
            f"{m.njoints - 1} joints, {m.nbodies - 1} bodies",
            f"  loop constraint  6D weld {CUT_FRAMES[0]} ↔ {CUT_FRAMES[1]} "
            f"({self.constraint_rows} rows, "
            f"{m.nv - self.constraint_rows} DoF left)",
            f"  total mass       {sum(i.mass for i in m.inertias):.3f} kg "
            f"(drones {p.drone_mass} kg each)",
            f"  links            l = {p.link_length} m, m_l = {p.link_mass} kg; "
            f"tool m_e = {p.effector_mass} kg; d = {p.joint_offset} m",
            f"  rotors           arm {p.arm_length} m, {p.rotor_force_min}–{p.rotor_force_max} N",
        ]
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(nq={self.nq}, nv={self.nv}, params={self.params!r})"


def model_difference(model: pin.Model, expected: pin.Model, tol: float = 1e-9) -> str | None:
    """The first difference between two Pinocchio models of the robot, or ``None``.

    Compares the joints (names and placements), the bodies' inertias (mass, CoM,
    rotational inertia) and the frames' placements, to ``tol``.
    """
    if list(model.names) != list(expected.names):
        return f"joints {list(model.names)} instead of {list(expected.names)}"
    for j, name in enumerate(expected.names):
        if j == 0:
            continue
        have, want = model.inertias[j], expected.inertias[j]
        if abs(have.mass - want.mass) > tol:
            return (
                f"the mass carried by joint {name!r} is {have.mass:.6g} kg, "
                f"the parameters give {want.mass:.6g} kg"
            )
        if not np.allclose(have.lever, want.lever, rtol=0.0, atol=tol) or not np.allclose(
            have.inertia, want.inertia, rtol=0.0, atol=tol
        ):
            return f"the inertia carried by joint {name!r} differs"
        if not model.jointPlacements[j].isApprox(expected.jointPlacements[j], tol):
            return (
                f"joint {name!r} sits at {model.jointPlacements[j].translation.round(6)}, "
                f"the parameters give {expected.jointPlacements[j].translation.round(6)} (m)"
            )
    for frame in expected.frames:
        if not model.existFrame(frame.name):
            return f"frame {frame.name!r} is missing"
        other = model.frames[model.getFrameId(frame.name)]
        if not other.placement.isApprox(frame.placement, tol):
            return (
                f"frame {frame.name!r} sits at {other.placement.translation.round(6)}, "
                f"the parameters give {frame.placement.translation.round(6)} (m)"
            )
    return None


def load_visual_model(robot: RobotModel) -> pin.GeometryModel:
    """The URDF's visual geometry (hector meshes, link cylinders, tool sphere) for ``robot``."""
    package_dirs = [str(example_robot_data_share())]
    if robot.urdf_path is not None:
        return pin.buildGeomFromUrdf(
            robot.model, str(robot.urdf_path), pin.GeometryType.VISUAL, package_dirs=package_dirs
        )
    return pin.buildGeomFromUrdfString(
        robot.model, urdf_string(robot.params), pin.GeometryType.VISUAL, package_dirs=package_dirs
    )
