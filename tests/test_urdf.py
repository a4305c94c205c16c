"""The URDF: generated from the parameters, checked in, loadable by yourdfpy and Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from flypar import RobotParams, load_robot
from flypar.cli import main
from flypar.robot.model import load_visual_model
from flypar.robot.params import example_robot_data_share
from flypar.robot.urdf import CUT_FRAMES, DEFAULT_URDF, urdf_string

LINKS = {"world", "link1", "tool", "drone1", "drone1_com", "link2", "link2_cut"}
LINKS |= {"drone2", "drone2_com", "link2_tip"}


def test_checked_in_urdf_is_regenerated_from_the_defaults():
    assert DEFAULT_URDF.read_text() == urdf_string(RobotParams())


def test_cli_writes_the_same_file(tmp_path):
    out = tmp_path / "robot.urdf"
    assert main(["urdf", "--out", str(out)]) == 0
    assert out.read_text() == DEFAULT_URDF.read_text()


def test_cli_with_params_file(tmp_path):
    params = tmp_path / "p.toml"
    params.write_text("link_length = 0.5\n")
    out = tmp_path / "robot.urdf"
    assert main(["urdf", "--params", str(params), "--out", str(out)]) == 0
    assert 'length="0.5"' in out.read_text()


def _package_handler(fname: str) -> str:
    prefix = "package://"
    assert fname.startswith(prefix), fname
    return str(example_robot_data_share() / fname[len(prefix) :])


def test_loads_in_yourdfpy_with_meshes():
    urdf = yourdfpy.URDF.load(str(DEFAULT_URDF), filename_handler=_package_handler)
    assert set(urdf.link_map) == LINKS
    types = sorted(j.type for j in urdf.joint_map.values())
    assert types == ["fixed"] * 4 + ["floating"] * 2 + ["revolute"] * 3
    masses = [link.inertial.mass for link in urdf.link_map.values() if link.inertial]
    assert sum(masses) == pytest.approx(3.954, abs=1e-12)
    # the hector mesh is found and loaded for both drones
    assert urdf.scene is not None
    hector = [name for name in urdf.scene.geometry if name.startswith("hector")]
    assert len(hector) >= 2  # the .dae holds several meshes, each drone has them all
    # at the zero configuration the two drone meshes overlap at the origin: the scene is
    # about a rotor span (2 L = 0.5 m) wide, far more than a link cylinder
    assert urdf.scene.extents[0] > 0.4


def test_loads_in_pinocchio():
    model = pin.buildModelFromUrdf(str(DEFAULT_URDF))
    assert (model.nq, model.nv) == (17, 15)
    assert model.njoints - 1 == 5  # two free-flyers, three revolutes
    names = [model.names[i] for i in range(1, model.njoints)]
    assert sorted(names) == ["drone2_floating", "joint1", "joint2", "joint3", "link1_floating"]
    assert sum(inertia.mass for inertia in model.inertias) == pytest.approx(3.954, abs=1e-12)
    for frame in CUT_FRAMES:
        assert model.existFrame(frame)


def test_visual_geometry_loads_in_pinocchio(robot):
    visual = load_visual_model(robot)
    names = [g.name for g in visual.geometryObjects]
    assert len(names) == 5  # two drones, two link cylinders, the tool sphere
    meshes = [g.meshPath for g in visual.geometryObjects if g.meshPath.endswith(".dae")]
    assert len(meshes) == 2 and all("hector_description" in m for m in meshes)


def test_inertials_are_the_parameters():
    p = RobotParams()
    urdf = yourdfpy.URDF.load(str(DEFAULT_URDF), load_meshes=False, build_scene_graph=False)
    link1 = urdf.link_map["link1"].inertial
    np.testing.assert_allclose(link1.origin[:3, 3], [0.0, p.link_length / 2, 0.0])
    np.testing.assert_allclose(
        np.diag(link1.inertia), [0.25 * 0.36 / 12, 2.5e-5, 0.25 * 0.36 / 12], rtol=1e-15
    )
    halves = [urdf.link_map[name].inertial for name in ("link2", "link2_tip")]
    assert sum(h.mass for h in halves) == p.link_mass
    np.testing.assert_allclose(halves[0].inertia + halves[1].inertia, link1.inertia)
    tool = urdf.link_map["tool"].inertial
    assert tool.mass == p.effector_mass
    np.testing.assert_array_equal(tool.inertia, np.eye(3) * 1e-4)
    for name in ("drone1", "drone2"):
        drone = urdf.link_map[name].inertial
        assert drone.mass == p.drone_mass
        np.testing.assert_array_equal(drone.inertia, p.drone_inertia_matrix)


def test_generated_model_for_other_params():
    robot = load_robot(RobotParams(link_length=0.8, effector_mass=1.0))
    assert robot.urdf_path is None
    assert sum(i.mass for i in robot.model.inertias) == pytest.approx(2 * 1.477 + 0.5 + 1.0)
