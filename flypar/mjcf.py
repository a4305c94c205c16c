"""The robot in MuJoCo: an MJCF model generated from :class:`~flypar.RobotParams`.

MuJoCo gets the *equivalent tree rooted at the tool*, not the cut chain with a weld:
the robot is a serial chain drone 1 – B1 – B2 – drone 2, so a tree with a free joint on
B1 (whose frame is F', at the tool) and three hinges (①, ③, ②) is the same 9-DoF
mechanism exactly. flypar's Pinocchio model cuts it at joint ② to mirror the paper's
parallel-robot modelling; in MuJoCo a weld equality would be a soft constraint
(``solref``/``solimp``) that the solver keeps only approximately, so the tree is the
faithful choice. Its coordinates are the paper's: the free joint is (x, y, z) of the
tool and the orientation R = Rz(ψ) Ry(θ) Rx(φ) of F', then φ1 − φ, q21, φ2 − φ − q21.

Each drone has its hector mesh (or a box with ``meshes=False``), one site per rotor
and one actuator per rotor force: a motor on the site's z axis, its yaw moment ±c_tau
per newton (rotors 1 and 3 one way, 2 and 4 the other), within the rotor limits.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from .params import HECTOR_MESH_URI, RobotParams, example_robot_data_share

#: Names of the eight actuators, drone 1's rotors 1–4 then drone 2's: the plant's order.
ACTUATORS = tuple(f"drone{i}_rotor{k}" for i in (1, 2) for k in (1, 2, 3, 4))


@functools.lru_cache(maxsize=1)
def _hector_mesh() -> tuple[np.ndarray, np.ndarray]:
    """The hector quadrotor's visual mesh: vertices (n, 3) (m) and triangles (k, 3)."""
    import trimesh

    path = example_robot_data_share() / HECTOR_MESH_URI.removeprefix("package://")
    mesh = trimesh.load(path, force="mesh")
    return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=int)


def _vec(values) -> str:
    return " ".join(f"{float(v):.12g}" for v in values)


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
    """The MJCF model (str) of the robot of ``params`` (the defaults when ``None``)."""
    p = RobotParams() if params is None else params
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
</mujoco>
"""


def write_mjcf(path, params: RobotParams | None = None, meshes: bool = True) -> Path:
    """Write :func:`mjcf_string` to ``path``; return it."""
    path = Path(path)
    path.write_text(mjcf_string(params, meshes))
    return path


__all__ = ["ACTUATORS", "mjcf_string", "write_mjcf"]
