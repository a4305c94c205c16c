"""The robot in MuJoCo: an MJCF model generated from :class:`~flypar.RobotParams`.

MuJoCo gets the *equivalent tree rooted at the tool*, not the cut chain with a weld:
the robot is a serial chain drone 1 – B1 – B2 – drone 2, so a tree with a free joint on
B1 (whose frame is F', at the tool) and three hinges (①, ③, ②) is the same 9-DoF
mechanism exactly. flypar's Pinocchio model cuts it at joint ② to mirror the paper's
parallel-robot modelling; in MuJoCo a weld equality would be a soft constraint
(``solref``/``solimp``) that the solver keeps only approximately, so the tree is the
faithful choice. Its coordinates are the paper's: the free joint is (x, y, z) of the
tool and the orientation R = Rz(ψ) Ry(θ) Rx(φ) of F', then φ1 − φ, q21, φ2 − φ − q21:
:func:`q9_to_qpos` and :func:`qpos_to_q9` map the paper's q9 onto MuJoCo's ``qpos`` (10,)
and back, :func:`v9_to_qvel` and :func:`qvel_to_v9` the rates onto ``qvel`` (9,).

MuJoCo's ``qpos0`` (all hinges at 0) is the folded, singular pose: both links on top of
each other. The model's keyframe ``home`` (:data:`HOME_KEY`) is the hover at the
default pose (:func:`home`): the tool at (0, 0, 1.5) m, φ = q21 = 60°, each drone
rolled as the hover needs (φ1 = −6.25°, φ2 = +6.25° for the default robot), at rest,
with ``ctrl`` the hover's eight rotor forces;
``mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)`` starts there. The
hover is an exact equilibrium, not a stable one: from the key with its ``ctrl`` held,
MuJoCo keeps the tool within 2e-16 m of (0, 0, 1.5) for 1 s (4e-14 m after 4 s), but a
tilt error ε (rad) makes it drift about ½ g ε t² (1 mrad of pitch: 5 mm after 1 s,
0.5 m after 10 s); only a controller holds it against errors.

Each drone has its hector mesh (or a box with ``meshes=False``), one site per rotor
and one actuator per rotor force: a motor on the site's z axis, its yaw moment ±c_tau
per newton (rotors 1 and 3 one way, 2 and 4 the other), within the rotor limits.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..validation import as_vector
from .coordinates import PHI, PHI1, PHI2, PSI, Q21, Q_P, THETA
from .equilibrium import HoverEquilibrium, hover_equilibrium
from .model import default_configuration
from .params import HECTOR_MESH_URI, RobotParams, example_robot_data_share
from .robot import load_robot

#: Names of the eight actuators, drone 1's rotors 1–4 then drone 2's: the plant's order.
ACTUATORS = tuple(f"drone{i}_rotor{k}" for i in (1, 2) for k in (1, 2, 3, 4))
#: Name of the keyframe of the hover at the default pose (see :func:`home`).
HOME_KEY = "home"


# -- the paper's coordinates and MuJoCo's --------------------------------------
def q9_to_qpos(q9: ArrayLike) -> np.ndarray:
    """MuJoCo's ``qpos`` (10,) of the paper's configuration ``q9`` (9,).

    Parameters
    ----------
    q9 : array_like, shape (9,)
        ``[x, y, z, ψ, θ, φ, q21, φ1, φ2]`` (m, rad), :data:`flypar.COORDINATES`.

    Returns
    -------
    numpy.ndarray, shape (10,)
        The free joint's tool position (x, y, z) and unit quaternion (w, x, y, z) of
        R = Rz(ψ) Ry(θ) Rx(φ), then the hinges ① φ1 − φ, ③ q21, ② φ2 − φ − q21.
    """
    q9 = as_vector(q9, 9, "q9")
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(q9[PHI], q9[THETA], q9[PSI]))
    return np.array(
        [
            *q9[:3],
            quat.w,
            quat.x,
            quat.y,
            quat.z,
            q9[PHI1] - q9[PHI],
            q9[Q21],
            q9[PHI2] - q9[PHI] - q9[Q21],
        ]
    )


def _rpy(qpos: np.ndarray) -> np.ndarray:
    """(φ, θ, ψ) of the free joint's quaternion (normalised first)."""
    w, x, y, z = qpos[3:7]
    R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    return pin.rpy.matrixToRpy(R)


def qpos_to_q9(qpos: ArrayLike) -> np.ndarray:
    """The paper's ``q9`` (9,) of MuJoCo's ``qpos`` (10,); the inverse of :func:`q9_to_qpos`.

    Parameters
    ----------
    qpos : array_like, shape (10,)
        MuJoCo's ``data.qpos`` of the model of :func:`mjcf_string`.

    Returns
    -------
    numpy.ndarray, shape (9,)
        ``[x, y, z, ψ, θ, φ, q21, φ1, φ2]`` (m, rad), with θ in [−π/2, π/2] and
        φ, ψ in [−π, π] (Pinocchio's ``matrixToRpy``); φ1, φ2 are φ plus the hinges.
    """
    qpos = as_vector(qpos, 10, "qpos")
    phi, theta, psi = _rpy(qpos)
    return np.array([*qpos[:3], psi, theta, phi, qpos[8], phi + qpos[7], phi + qpos[8] + qpos[9]])


def v9_to_qvel(q9: ArrayLike, v9: ArrayLike) -> np.ndarray:
    """MuJoCo's ``qvel`` (9,) of the rates ``v9`` = dq9/dt (9,) at ``q9`` (9,).

    Parameters
    ----------
    q9 : array_like, shape (9,)
        The configuration (m, rad): the angular velocity depends on (φ, θ).
    v9 : array_like, shape (9,)
        dq9/dt (m/s, rad/s).

    Returns
    -------
    numpy.ndarray, shape (9,)
        The tool's linear velocity (world), F's angular velocity in F' (body frame, as
        MuJoCo's free joint has it), then the rates of hinges ①, ③, ②.
    """
    q9, v9 = as_vector(q9, 9, "q9"), as_vector(v9, 9, "v9")
    rpy = q9[[PHI, THETA, PSI]]
    omega = pin.rpy.computeRpyJacobian(rpy) @ v9[[PHI, THETA, PSI]]
    return np.array([*v9[:3], *omega, v9[PHI1] - v9[PHI], v9[Q21], v9[PHI2] - v9[PHI] - v9[Q21]])


def qvel_to_v9(qpos: ArrayLike, qvel: ArrayLike) -> np.ndarray:
    """dq9/dt (9,) of MuJoCo's ``qvel`` (9,) at ``qpos`` (10,); the inverse of :func:`v9_to_qvel`.

    Parameters
    ----------
    qpos : array_like, shape (10,)
        MuJoCo's ``data.qpos``.
    qvel : array_like, shape (9,)
        MuJoCo's ``data.qvel``.

    Returns
    -------
    numpy.ndarray, shape (9,)
        ``[ẋ, ẏ, ż, ψ̇, θ̇, φ̇, q̇21, φ̇1, φ̇2]`` (m/s, rad/s); singular at θ = ±π/2.
    """
    qpos, qvel = as_vector(qpos, 10, "qpos"), as_vector(qvel, 9, "qvel")
    rpy = _rpy(qpos)
    phi_rate, theta_rate, psi_rate = np.linalg.solve(pin.rpy.computeRpyJacobian(rpy), qvel[3:6])
    return np.array(
        [
            *qvel[:3],
            psi_rate,
            theta_rate,
            phi_rate,
            qvel[7],
            phi_rate + qvel[6],
            phi_rate + qvel[7] + qvel[8],
        ]
    )


def home(params: RobotParams | None = None) -> HoverEquilibrium:
    """The hover that the MJCF's ``home`` keyframe holds (the defaults when ``None``).

    :func:`flypar.hover_equilibrium` at the default pose's chain
    (:func:`flypar.default_configuration`: the tool at (0, 0, 1.5) m, φ = q21 = 60°):
    the key's ``qpos`` is ``q9_to_qpos(home().q9)`` (the drones rolled as the hover
    needs), its ``qvel`` zero, its ``ctrl`` ``home().rotor_forces`` (8,) (N, in
    :data:`ACTUATORS`' order).
    """
    robot = load_robot(RobotParams() if params is None else params)
    return hover_equilibrium(robot, default_configuration()[list(Q_P)])


@functools.lru_cache(maxsize=1)
def _hector_mesh() -> tuple[np.ndarray, np.ndarray]:
    """The hector quadrotor's visual mesh: vertices (n, 3) (m) and triangles (k, 3)."""
    import trimesh

    path = example_robot_data_share() / HECTOR_MESH_URI.removeprefix("package://")
    mesh = trimesh.load(path, force="mesh")
    return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=int)


def _vec(values) -> str:
    return " ".join(f"{float(v):.12g}" for v in values)


def _exact(values) -> str:
    """Numbers as Python writes them back exactly (the keyframe is an exact equilibrium)."""
    return " ".join(repr(float(v)) for v in values)


def _drone(name: str, p: RobotParams, offset: float, meshes: bool) -> str:
    I = p.drone_inertia  # noqa: E741
    full = (I[0][0], I[1][1], I[2][2], I[0][1], I[0][2], I[1][2])
    geom = (
        f'<geom type="mesh" mesh="hector" pos="0 {offset:.12g} 0" contype="0" conaffinity="0"'
        ' mass="0" rgba="0.2 0.2 0.2 1"/>'
        if meshes
        else f'<geom type="box" size="{p.arm_length} {p.arm_length} 0.02" pos="0 {offset:.12g} 0"'
        ' contype="0" conaffinity="0" mass="0" rgba="0.2 0.2 0.2 1"/>'
    )
    sites = []
    for k in range(4):
        angle = k * math.pi / 2.0
        x, y = p.arm_length * math.cos(angle), offset + p.arm_length * math.sin(angle)
        sites.append(f'<site name="{name}_rotor{k + 1}" pos="{x:.12g} {y:.12g} 0" size="0.02"/>')
    com = f'<site name="{name}_com" pos="0 {offset:.12g} 0" size="0.01"/>'
    return (
        f'<inertial pos="0 {offset:.12g} 0" mass="{p.drone_mass:.12g}" fullinertia="{_vec(full)}"/>'
        + geom
        + com
        + "".join(sites)
    )


def mjcf_string(params: RobotParams | None = None, meshes: bool = True) -> str:
    """The MJCF model (str) of the robot of ``params`` (the defaults when ``None``).

    Parameters
    ----------
    params : RobotParams, optional
        The robot; :class:`~flypar.RobotParams` ``()`` when ``None``.
    meshes : bool
        The hector mesh for each drone (inline), or a box when ``False``.

    Returns
    -------
    str
        The model, with the keyframe :data:`HOME_KEY` (``"home"``): the hover of
        :func:`home`, its ``qpos``, zero ``qvel`` and the rotor forces in ``ctrl``.
    """
    p = RobotParams() if params is None else params
    hover = home(p)
    l, m_l = p.link_length, p.link_mass  # noqa: E741
    across = m_l * l * l / 12.0
    tube = _vec((across, p.link_axial_inertia, across))
    tool = _vec((p.effector_inertia,) * 3)
    d = p.joint_offset
    mesh_asset = ""
    if meshes:  # MuJoCo reads no COLLADA: the hector mesh goes inline, through trimesh
        vertices, faces = _hector_mesh()
        mesh_asset = (
            f'<asset><mesh name="hector" vertex="{_vec(vertices.ravel())}" '
            f'face="{" ".join(map(str, faces.ravel()))}"/></asset>'
        )
    actuators = []
    limits = f'ctrllimited="true" ctrlrange="{p.rotor_force_min:.12g} {p.rotor_force_max:.12g}"'
    for name in ACTUATORS:
        k = int(name[-1])
        sign = 1.0 if k in (1, 3) else -1.0
        gear = _vec((0, 0, 1, 0, 0, sign * p.yaw_moment_coefficient))
        actuators.append(f'<motor name="{name}" site="{name}" gear="{gear}" {limits}/>')
    link_look = 'size="0.012" mass="0" rgba="0.5 0.5 0.5 1"'
    return f"""<mujoco model="flying_parallel_robot">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="1e-4" integrator="RK4" gravity="0 0 {-p.gravity:.12g}">
    <flag contact="disable"/>
  </option>
  {mesh_asset}
  <worldbody>
    <light pos="0 0 5" dir="0 0 -1"/>
    <body name="link1" pos="0 0 1.5">
      <freejoint name="tool_free"/>
      <inertial pos="0 {l / 2:.12g} 0" mass="{m_l:.12g}" diaginertia="{tube}"/>
      <geom type="capsule" fromto="0 0 0 0 {l:.12g} 0" {link_look}/>
      <body name="tool">
        <inertial pos="0 0 0" mass="{p.effector_mass:.12g}" diaginertia="{tool}"/>
        <geom type="sphere" size="0.03" mass="0" rgba="1 0.5 0 1"/>
        <site name="tool" size="0.01"/>
      </body>
      <body name="drone1" pos="0 {l:.12g} 0">
        <joint name="joint1" type="hinge" axis="1 0 0"/>
        {_drone("drone1", p, d, meshes)}
      </body>
      <body name="link2">
        <joint name="joint3" type="hinge" axis="1 0 0"/>
        <inertial pos="0 {l / 2:.12g} 0" mass="{m_l:.12g}" diaginertia="{tube}"/>
        <geom type="capsule" fromto="0 0 0 0 {l:.12g} 0" {link_look}/>
        <body name="drone2" pos="0 {l:.12g} 0">
          <joint name="joint2" type="hinge" axis="1 0 0"/>
          {_drone("drone2", p, -d, meshes)}
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    {"".join(actuators)}
  </actuator>
  <keyframe>
    <key name="{HOME_KEY}" qpos="{_exact(q9_to_qpos(hover.q9))}"
      ctrl="{_exact(hover.rotor_forces)}"/>
  </keyframe>
</mujoco>
"""


def write_mjcf(path, params: RobotParams | None = None, meshes: bool = True) -> Path:
    """Write :func:`mjcf_string` to ``path``; return it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(mjcf_string(params, meshes))
    return path


__all__ = [
    "ACTUATORS",
    "HOME_KEY",
    "home",
    "mjcf_string",
    "q9_to_qpos",
    "qpos_to_q9",
    "qvel_to_v9",
    "v9_to_qvel",
    "write_mjcf",
]
