"""The robot's URDF, generated from :class:`~flypar.robot.params.RobotParams` with yourdfpy.

Shape of the tree (the robot is cut at joint ② and closed by a weld; see
``docs/model.md``)::

    world ──floating── link1 (B1, root) ──fixed──── tool       (frame F', joint ③ centre)
                         ├──joint1 (①)── drone1 ──fixed── drone1_com   (G1)
                         └──joint3 (③)── link2 (B2, half inertia) ──fixed── link2_cut
    world ──floating── drone2 (at G2) ──fixed── drone2_com            (G2)
                         └──joint2 (②)── link2_tip (B2, other half)

The loop constraint welds frame ``link2_cut`` (on link2, at joint ②'s centre,
oriented like B2) to frame ``link2_tip`` (the body reached through joint ②,
same point, same orientation): :data:`CUT_FRAMES`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yourdfpy
from lxml import etree

from .params import HECTOR_MESH_URI, RobotParams

#: The checked-in URDF of the default robot.
DEFAULT_URDF = Path(__file__).resolve().parents[2] / "urdf" / "flying_parallel_robot.urdf"
#: The two frames joined by the loop-closure weld: (on tree A, on tree B).
CUT_FRAMES = ("link2_cut", "link2_tip")
#: Radius of the link cylinders and of the tool sphere (visual only) (m).
LINK_RADIUS = 0.012
TOOL_RADIUS = 0.03
#: Angle range written in the URDF for the passive revolute joints (rad); not enforced.
JOINT_RANGE = np.pi


def _pose(xyz=(0.0, 0.0, 0.0), roll: float = 0.0) -> np.ndarray:
    """Homogeneous 4×4 transform: translation ``xyz`` and a rotation ``roll`` about x."""
    c, s = np.cos(roll), np.sin(roll)
    T = np.eye(4)
    T[:3, :3] = [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
    T[:3, 3] = xyz
    return T


def _inertial(mass: float, com, inertia) -> yourdfpy.Inertial:
    return yourdfpy.Inertial(origin=_pose(com), mass=mass, inertia=np.asarray(inertia, float))


def _tube_inertia(mass: float, length: float, axial: float) -> np.ndarray:
    """Inertia of a uniform tube along y, at its centre (kg·m²)."""
    across = mass * length**2 / 12.0
    return np.diag([across, axial, across])


def _material(name: str, rgba) -> yourdfpy.Material:
    return yourdfpy.Material(name=name, color=yourdfpy.Color(rgba=np.asarray(rgba, float)))


def _link_visual(length: float, material: yourdfpy.Material) -> yourdfpy.Visual:
    # URDF cylinders lie along z: turn them onto the link's y axis.
    return yourdfpy.Visual(
        name="tube",
        origin=_pose((0.0, length / 2.0, 0.0), roll=np.pi / 2.0),
        geometry=yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius=LINK_RADIUS, length=length)),
        material=material,
    )


def _drone_visual(offset: float) -> yourdfpy.Visual:
    return yourdfpy.Visual(
        name="hector",
        origin=_pose((0.0, offset, 0.0)),
        geometry=yourdfpy.Geometry(mesh=yourdfpy.Mesh(filename=HECTOR_MESH_URI)),
    )


def _revolute(name: str, parent: str, child: str, xyz, axis) -> yourdfpy.Joint:
    return yourdfpy.Joint(
        name=name,
        type="revolute",
        parent=parent,
        child=child,
        origin=_pose(xyz),
        axis=np.asarray(axis, float),
        limit=yourdfpy.Limit(effort=0.0, velocity=100.0, lower=-JOINT_RANGE, upper=JOINT_RANGE),
    )


def _fixed(name: str, parent: str, child: str, xyz=(0.0, 0.0, 0.0)) -> yourdfpy.Joint:
    return yourdfpy.Joint(name=name, type="fixed", parent=parent, child=child, origin=_pose(xyz))


def _floating(name: str, child: str) -> yourdfpy.Joint:
    return yourdfpy.Joint(name=name, type="floating", parent="world", child=child, origin=_pose())


def build_urdf(params: RobotParams | None = None) -> yourdfpy.URDF:
    """Build the robot's URDF from ``params`` (the defaults of docs/model.md when ``None``).

    Returns a :class:`yourdfpy.URDF` with no scene graph (no meshes are loaded).
    """
    p = RobotParams() if params is None else params
    l, d = p.link_length, p.joint_offset
    d1, d2 = p.offsets
    tube = _tube_inertia(p.link_mass, l, p.link_axial_inertia)
    grey = _material("link_grey", (0.6, 0.6, 0.65, 1.0))
    orange = _material("tool_orange", (0.95, 0.45, 0.1, 1.0))
    drone = p.drone_inertia_matrix
    links = [
        yourdfpy.Link(name="world"),
        # B1 carries the tool; its frame is at joint ③ with y' along B1 towards joint ①.
        yourdfpy.Link(
            name="link1",
            inertial=_inertial(p.link_mass, (0.0, l / 2.0, 0.0), tube),
            visuals=[_link_visual(l, grey)],
        ),
        yourdfpy.Link(
            name="tool",
            inertial=_inertial(p.effector_mass, (0.0, 0.0, 0.0), np.eye(3) * p.effector_inertia),
            visuals=[
                yourdfpy.Visual(
                    name="tool",
                    origin=_pose(),
                    geometry=yourdfpy.Geometry(sphere=yourdfpy.Sphere(radius=TOOL_RADIUS)),
                    material=orange,
                )
            ],
        ),
        # Drone 1's frame sits at joint ①; its CoM G1 is d1 along its own y axis.
        yourdfpy.Link(
            name="drone1",
            inertial=_inertial(p.drone_mass, (0.0, d1, 0.0), drone),
            visuals=[_drone_visual(d1)],
        ),
        yourdfpy.Link(name="drone1_com"),
        # B2 is split into two coincident halves of equal spatial inertia, welded at the cut.
        yourdfpy.Link(
            name="link2",
            inertial=_inertial(p.link_mass / 2.0, (0.0, l / 2.0, 0.0), tube / 2.0),
            visuals=[_link_visual(l, grey)],
        ),
        yourdfpy.Link(name="link2_cut"),
        # Drone 2's frame sits at its CoM G2, so its body wrench is its free-flyer's force.
        yourdfpy.Link(
            name="drone2",
            inertial=_inertial(p.drone_mass, (0.0, 0.0, 0.0), drone),
            visuals=[_drone_visual(0.0)],
        ),
        yourdfpy.Link(name="drone2_com"),
        yourdfpy.Link(
            name="link2_tip",
            inertial=_inertial(p.link_mass / 2.0, (0.0, -l / 2.0, 0.0), tube / 2.0),
        ),
    ]
    joints = [
        _floating("link1_floating", "link1"),
        _fixed("tool_fixed", "link1", "tool"),
        _revolute("joint1", "link1", "drone1", (0.0, l, 0.0), (1.0, 0.0, 0.0)),
        _fixed("drone1_com_fixed", "drone1", "drone1_com", (0.0, d1, 0.0)),
        _revolute("joint3", "link1", "link2", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
        _fixed("link2_cut_fixed", "link2", "link2_cut", (0.0, l, 0.0)),
        _floating("drone2_floating", "drone2"),
        _fixed("drone2_com_fixed", "drone2", "drone2_com"),
        # Axis −x: the joint angle is φ2 − φ − q21, drone 2's roll relative to B2 (docs/model.md).
        _revolute("joint2", "drone2", "link2_tip", (0.0, -d2, 0.0), (-1.0, 0.0, 0.0)),
    ]
    assert d == abs(d2)
    robot = yourdfpy.Robot(
        name="flying_parallel_robot", links=links, joints=joints, materials=[grey, orange]
    )
    return yourdfpy.URDF(
        robot=robot,
        build_scene_graph=False,
        load_meshes=False,
        filename_handler=yourdfpy.filename_handler_null,
    )


def urdf_string(params: RobotParams | None = None) -> str:
    """The URDF of ``params`` as XML text, as written to :data:`DEFAULT_URDF`."""
    element = build_urdf(params).write_xml()
    text = etree.tostring(element, xml_declaration=True, encoding="utf-8", pretty_print=True)
    text = text.decode()
    header = (
        "<!-- Generated by `flypar urdf` from flypar.RobotParams; do not edit by hand.\n"
        "     The tree is cut at joint 2: frames link2_cut and link2_tip are welded by a\n"
        "     6D loop constraint that flypar.load_robot builds (see docs/model.md). -->\n"
    )
    first_newline = text.index("\n") + 1 if text.startswith("<?xml") else 0
    return text[:first_newline] + header + text[first_newline:]


def write_urdf(path: str | Path | None = None, params: RobotParams | None = None) -> Path:
    """Write the URDF of ``params`` to ``path`` (default: :data:`DEFAULT_URDF`)."""
    path = Path(DEFAULT_URDF if path is None else path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(urdf_string(params))
    return path
