"""The robot in MuJoCo: its MJCF model, and MuJoCo as the plant (an engine no one here wrote)."""

from __future__ import annotations

import numpy as np
import pytest

import flypar
from flypar.cli import main

mujoco = pytest.importorskip("mujoco")

from flypar.mjcf import ACTUATORS, mjcf_string  # noqa: E402
from flypar.mujoco_plant import MujocoPlant  # noqa: E402


def test_the_mjcf_model_is_the_robot(robot):
    model = mujoco.MjModel.from_xml_string(mjcf_string())
    assert (model.nq, model.nv, model.nu) == (10, 9, 8)  # a free joint and three hinges
    assert [model.actuator(k).name for k in range(8)] == list(ACTUATORS)
    assert sum(model.body_mass) == pytest.approx(robot.params.total_mass, rel=1e-12)
    assert model.nmesh == 1  # the hector mesh, inline
    heavy = mujoco.MjModel.from_xml_string(mjcf_string(flypar.RobotParams(effector_mass=0.6)))
    assert sum(heavy.body_mass) == pytest.approx(robot.params.total_mass + 0.1, rel=1e-12)


def test_mujoco_tumbles_as_flypars_plant_does(robot):
    """Same initial state, same (non-hovering) rotor forces: 0.5 s of tumbling in both."""
    q9 = flypar.default_configuration()
    v9 = np.array([0.1, -0.2, 0.3, 0.4, -0.3, 0.5, -0.6, 0.8, -0.7])
    hover = flypar.hover_equilibrium(robot, q9[list(flypar.Q_P)])
    forces = hover.rotor_forces + np.array([0.5, -0.3, 0.2, 0.4, -0.2, 0.3, -0.4, 0.1])
    ours, theirs = flypar.Plant(robot), MujocoPlant(robot)
    ours.reset(q9, v9)
    theirs.reset(q9, v9)
    assert theirs.paper_state()[1] == pytest.approx(v9, abs=1e-15)
    worst = 0.0
    for _ in range(500):
        ours.step(forces)
        theirs.step(forces)
        worst = max(worst, float(np.abs(ours.q9 - theirs.q9).max()))
    assert worst < 1e-6  # measured: 5e-12 (m, rad)
    assert np.abs(ours.q9 - q9).max() > 0.3  # it did tumble


def test_the_square_on_mujoco_tracks(tmp_path):
    result = flypar.simulate("square", plant="mujoco")
    assert result.summary["plant"] == "mujoco"
    assert result.summary["effector_error_mm"]["rms"] <= 1.0


def test_the_mjcf_command_and_bad_plants(tmp_path, capsys):
    out = tmp_path / "robot.xml"
    assert main(["mjcf", "--out", str(out)]) == 0
    assert mujoco.MjModel.from_xml_path(str(out)).nu == 8
    with pytest.raises(flypar.InputError, match="unknown plant"):
        flypar.simulate("stabilise", plant="bullet")
    with pytest.raises(SystemExit) as exit_info:
        main(["stabilise", "--plant", "bullet", "--out", str(tmp_path / "x")])
    assert exit_info.value.code == 2
    assert "usage: flypar stabilise" in capsys.readouterr().err


def test_the_push_on_mujoco_presses_as_on_flypars_plant():
    from flypar.interaction import PushPlan

    short = PushPlan(slide=0.1, slide_time=2.0, hold_time=0.5, tail=0.2)
    ours = flypar.simulate("push", push=short).summary
    theirs = flypar.simulate("push", push=short, plant="mujoco").summary
    assert theirs["contact_losses"]["count"] == 0
    assert theirs["normal_force_error_N"]["rms"] == pytest.approx(
        ours["normal_force_error_N"]["rms"], rel=0.05
    )
