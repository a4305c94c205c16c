"""The robot in MuJoCo: its MJCF model, and MuJoCo as the plant (an engine no one here wrote)."""

from __future__ import annotations

import numpy as np
import pytest

import flypar
from flypar.cli import main

mujoco = pytest.importorskip("mujoco")

from flypar.robot.mjcf import (  # noqa: E402
    ACTUATORS,
    HOME_KEY,
    home,
    mjcf_string,
    q9_to_qpos,
    qpos_to_q9,
    qvel_to_v9,
    v9_to_qvel,
)
from flypar.world.mujoco_plant import MujocoPlant  # noqa: E402


def test_the_mjcf_model_is_the_robot(robot):
    model = mujoco.MjModel.from_xml_string(mjcf_string())
    assert (model.nq, model.nv, model.nu) == (10, 9, 8)  # a free joint and three hinges
    assert [model.actuator(k).name for k in range(8)] == list(ACTUATORS)
    assert sum(model.body_mass) == pytest.approx(robot.params.total_mass, rel=1e-12)
    assert model.nmesh == 1  # the hector mesh, inline
    heavy = mujoco.MjModel.from_xml_string(mjcf_string(flypar.RobotParams(effector_mass=0.6)))
    assert sum(heavy.body_mass) == pytest.approx(robot.params.total_mass + 0.1, rel=1e-12)


def test_the_home_key_hovers_at_the_default_pose(tmp_path, robot):
    """The MJCF that `flypar mjcf` writes starts hovering from its key, not folded."""
    out = tmp_path / "robot.xml"
    assert main(["mjcf", "--out", str(out)]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    data = mujoco.MjData(model)
    key = model.key(HOME_KEY)
    hover = flypar.hover_equilibrium(robot, flypar.default_configuration()[list(flypar.Q_P)])
    assert np.array_equal(key.ctrl, hover.rotor_forces)  # written exactly
    assert qpos_to_q9(key.qpos) == pytest.approx(hover.q9, abs=1e-15)
    assert hover.q9[list(flypar.Q_P)] == pytest.approx([0.0, 1.5, np.pi / 3, np.pi / 3])
    assert np.degrees(hover.q9[[7, 8]]) == pytest.approx([-6.2497, 6.2497], abs=1e-4)
    mujoco.mj_resetDataKeyframe(model, data, key.id)
    tool = data.site("tool")
    for _ in range(int(round(1.0 / model.opt.timestep))):  # 1 s, the README's snippet
        mujoco.mj_step(model, data)
    # an exact equilibrium: measured 1.5e-16 m after 1 s, 4e-14 m after 4 s
    assert np.linalg.norm(tool.xpos - [0.0, 0.0, 1.5]) < 1e-12
    assert np.abs(qpos_to_q9(data.qpos) - hover.q9).max() < 1e-12
    # MuJoCo's qpos0, the folded pose, falls (today's README snippet: z = -1.67 m after 1 s)
    mujoco.mj_resetData(model, data)
    data.ctrl[:] = key.ctrl
    for _ in range(int(round(1.0 / model.opt.timestep))):
        mujoco.mj_step(model, data)
    assert tool.xpos[2] < 0.0


def test_q9_and_qpos_map_onto_each_other_and_onto_flypars_kinematics(robot):
    rng = np.random.default_rng(7)
    model = mujoco.MjModel.from_xml_string(mjcf_string(meshes=False))
    data = mujoco.MjData(model)
    for _ in range(20):
        q9 = rng.uniform(-np.pi, np.pi, 9)
        q9[:3] = rng.uniform(-2.0, 2.0, 3)
        q9[4] = rng.uniform(-1.5, 1.5)  # θ within (−π/2, π/2), where rpy is one-to-one
        v9 = rng.normal(0.0, 2.0, 9)
        qpos, qvel = q9_to_qpos(q9), v9_to_qvel(q9, v9)
        assert qpos.shape == (10,) and qvel.shape == (9,)
        assert qpos_to_q9(qpos) == pytest.approx(q9, abs=1e-12)
        assert qvel_to_v9(qpos, qvel) == pytest.approx(v9, abs=1e-12)
        # the MJCF's bodies where flypar's model has them
        data.qpos[:], data.qvel[:] = qpos, qvel
        mujoco.mj_forward(model, data)
        ours = robot.joint_positions(q9)
        assert data.site("tool").xpos == pytest.approx(ours["r3"], abs=1e-12)
        assert data.site("drone1_com").xpos == pytest.approx(ours["G1"], abs=1e-12)
        assert data.site("drone2_com").xpos == pytest.approx(ours["G2"], abs=1e-12)
    assert q9_to_qpos(home().q9) == pytest.approx(model.key(HOME_KEY).qpos, abs=0.0)
    with pytest.raises(flypar.InputError, match="qpos"):
        qpos_to_q9(np.zeros(9))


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
    from flypar.control.interaction import PushPlan

    short = PushPlan(slide=0.1, slide_time=2.0, hold_time=0.5, tail=0.2)
    ours = flypar.simulate("push", push=short).summary
    theirs = flypar.simulate("push", push=short, plant="mujoco").summary
    assert theirs["contact_losses"]["count"] == 0
    assert theirs["normal_force_error_N"]["rms"] == pytest.approx(
        ours["normal_force_error_N"]["rms"], rel=0.05
    )
