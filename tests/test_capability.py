"""The capability command's bad poses, its map's grid, and a trajectory refused at a wall."""

from __future__ import annotations

import re

import pytest

import flypar
from flypar.cli import main
from flypar.robot.capability import check_angle_deg
from flypar.studies.capability_map import _map_axis, capability_figure
from flypar.world.contact import Wall


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--phi", "0", "--q21", "0"], "argument --q21: 0° must be out of the singular band"),
        (["--q21", "-2"], r"argument --q21: -2° must be out of the singular band .* 0\.0349"),
        (["--q21", "180"], "argument --q21: 180° must be out of the singular band"),
        (["--phi", "400"], r"argument --phi: 400° must be in \[-180, 180\] \(the angles are in"),
        (["--q21", "-181"], r"argument --q21: -181° must be in \[-180, 180\]"),
        (["--phi", "nan"], r"argument --phi: nan° must be in \[-180, 180\]"),
        (["--phi", "ten"], "argument --phi: 'ten' is not a number"),
        (["--phi", "170", "--q21", "170"], "φ = 170°, q21 = 170°: the pose cannot be held at"),
    ],
)
def test_a_bad_pose_is_refused_before_anything_is_printed(flags, message, tmp_path, capsys):
    out = tmp_path / "capability"
    with pytest.raises(SystemExit) as info:
        main(["capability", *flags, "--out", str(out)])
    assert info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("usage: flypar capability")
    assert re.search(message, captured.err), captured.err
    assert not out.exists()


def test_the_python_figure_refuses_the_same_angles():
    robot = flypar.load_robot()
    with pytest.raises(flypar.ParameterError, match=r"'phi_deg' = 400.*\[-180, 180\]"):
        capability_figure(robot, 400.0, 60.0)
    with pytest.raises(flypar.ParameterError, match=r"'q21_deg' = 0.*singular band"):
        capability_figure(robot, 100.0, 0.0)
    with pytest.raises(flypar.ParameterError, match=r"'q_p' = \(0\.0, 1\.5, .*held at rest"):
        capability_figure(robot, 170.0, 170.0)  # refused before the map is computed
    assert check_angle_deg("phi", -180) == -180.0
    assert check_angle_deg("q21", -60, singular_band=True) == -60.0


def test_the_map_widens_to_hold_the_pose():
    assert list(_map_axis(100.0, 40.0)) == [10.0, 50.0, 90.0, 130.0, 170.0]
    assert list(_map_axis(-60.0, 40.0)) == [-70.0, -30.0, 10.0, 50.0, 90.0, 130.0, 170.0]
    assert list(_map_axis(180.0, 40.0)) == [10.0, 50.0, 90.0, 130.0, 170.0, 210.0]
    axis = _map_axis(172.0, 15.0)
    assert axis[0] == 10.0 and axis[-1] - 7.5 <= 172.0 <= axis[-1] + 7.5


def test_the_star_of_a_pose_off_the_default_grid_is_on_the_map():
    """q21 = −60° (the other elbow) is a pose the robot holds; its star was off the map."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = capability_figure(flypar.load_robot(), 0.0, -60.0, step=80.0)
    for ax in fig.axes[:4]:
        (star,) = [line for line in ax.lines if line.get_marker() == "*"]
        (mesh,) = ax.collections
        corners = mesh.get_coordinates()  # the cells' corners (deg): the map's extent
        x, y = star.get_xdata()[0], star.get_ydata()[0]
        assert corners[..., 0].min() <= x <= corners[..., 0].max()
        assert corners[..., 1].min() <= y <= corners[..., 1].max()
    plt.close(fig)


def test_a_trajectory_error_gives_the_time_once():
    start = flypar.default_configuration()[list(flypar.Q_P)]
    up = flypar.Trajectory([start, start + [0.0, 0.4, 0.0, 0.0]], [2.0], start=1.0)
    roof = Wall(point=(0.0, 0.0, 2.3), normal=(0.0, 0.0, -1.0))  # a ceiling at 2.3 m
    with pytest.raises(flypar.TrajectoryError) as info:
        flypar.simulate("stabilise", trajectory=up, environment=[roof])
    text = str(info.value)
    assert text.startswith(f"t = {info.value.time:.3f} s: drone 1 (its rotor disc) would enter")
    assert len(re.findall(r"\bt = ", text)) == 1 and " s: " in text
