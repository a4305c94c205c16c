"""RobotParams: the default parameters, the hector quadrotor's inertia, TOML, validation."""

from __future__ import annotations

import importlib.metadata
import re

import numpy as np
import pytest

from flypar import ParameterError, ResourceError, RobotParams
from flypar.robot import params as params_module


def test_defaults_are_the_documented_ones():
    p = RobotParams()
    assert p.drone_mass == 1.477
    np.testing.assert_array_equal(p.drone_inertia_matrix, np.diag([0.01152, 0.01152, 0.0218]))
    assert (p.arm_length, p.yaw_moment_coefficient) == (0.25, 0.016)
    assert (p.rotor_force_min, p.rotor_force_max) == (0.0, 12.0)
    assert (p.joint_offset, p.link_length, p.link_mass) == (0.20, 0.60, 0.25)
    assert (p.link_axial_inertia, p.effector_mass, p.effector_inertia) == (2.5e-5, 0.5, 1e-4)
    assert p.offsets == (0.2, -0.2)
    assert p.total_mass == pytest.approx(3.954, abs=1e-12)


def test_hector_is_read_from_example_robot_data():
    share = params_module.example_robot_data_share()
    assert (share / params_module.HECTOR_URDF).is_file()
    assert "cmeel.prefix" in str(share) or share.name == "share"


def test_missing_example_robot_data_is_a_clear_error(monkeypatch):
    def not_installed(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(params_module.importlib.metadata, "files", not_installed)
    params_module.example_robot_data_share.cache_clear()
    try:
        with pytest.raises(ResourceError, match="example-robot-data"):
            params_module.example_robot_data_share()
    finally:
        monkeypatch.undo()
        params_module.example_robot_data_share.cache_clear()


def test_toml_round_trip(tmp_path):
    p = RobotParams(
        link_length=0.5, drone_inertia=((0.02, 0.001, 0), (0.001, 0.02, 0), (0, 0, 0.03))
    )
    path = tmp_path / "robot.toml"
    p.save(path)
    assert RobotParams.load(path) == p


def test_toml_partial_file_keeps_defaults(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("link_length = 0.7\n")
    p = RobotParams.load(path)
    assert p.link_length == 0.7 and p.drone_mass == RobotParams().drone_mass


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("drone_mass", 0.0),
        ("link_mass", -0.1),
        ("effector_mass", 0.0),
        ("link_length", 0.0),
        ("arm_length", -0.25),
        ("joint_offset", -0.1),
        ("gravity", 0.0),
    ],
)
def test_non_positive_values_are_rejected(field, value):
    with pytest.raises(ParameterError, match=re.escape(repr(field))) as info:
        RobotParams(**{field: value})
    assert info.value.field == field and info.value.value == value


def test_inertia_not_positive_definite():
    bad = ((0.01, 0.0, 0.0), (0.0, -0.01, 0.0), (0.0, 0.0, 0.02))
    with pytest.raises(ParameterError, match="positive definite") as info:
        RobotParams(drone_inertia=bad)
    assert info.value.field == "drone_inertia"


def test_inertia_not_symmetric_or_wrong_shape():
    with pytest.raises(ParameterError, match="symmetric"):
        RobotParams(drone_inertia=((0.01, 0.005, 0.0), (0.0, 0.01, 0.0), (0.0, 0.0, 0.02)))
    with pytest.raises(ParameterError, match="3×3"):
        RobotParams(drone_inertia=((0.01, 0.0), (0.0, 0.01)))


def test_offset_must_be_inside_the_drone():
    with pytest.raises(ParameterError, match="arm_length") as info:
        RobotParams(joint_offset=0.25)
    assert info.value.field == "joint_offset" and info.value.value == 0.25


def test_rotor_limits_in_order():
    with pytest.raises(ParameterError, match="rotor_force_max"):
        RobotParams(rotor_force_min=5.0, rotor_force_max=4.0)
    with pytest.raises(ParameterError, match="rotor_force_min"):
        RobotParams(rotor_force_min=-1.0)


def test_wrong_type():
    with pytest.raises(ParameterError, match="link_length.*number"):
        RobotParams(link_length="long")


def test_unknown_key(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("link_lenght = 0.6\n")
    with pytest.raises(ParameterError, match="link_lenght.*unknown key"):
        RobotParams.load(path)


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ParameterError, match="cannot be read") as info:
        RobotParams.load(tmp_path / "nope.toml")
    assert info.value.field == "file"
    bad = tmp_path / "bad.toml"
    bad.write_text("link_length = = 3\n")
    with pytest.raises(ParameterError, match="not valid TOML"):
        RobotParams.load(bad)
