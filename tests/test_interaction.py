"""Contact, force/position control, the push scenario and the robot's force capability."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import flypar
from flypar.cli import main
from flypar.control.interaction import PushPlan, push_wall
from flypar.robot.capability import force_capability
from flypar.robot.model import default_configuration
from flypar.world.contact import FRICTION_VELOCITY, Wall, robot_clearance

#: The paper's cascade: eq. (25)'s rolls and their filtered derivatives (§5.1), which the
#: runs recorded before the exact rolls (docs/agility.md) were flown with.
PAPER = flypar.ControllerSettings(attitude_feedforward="measured")

BEFORE = Path(__file__).resolve().parent / "data" / "runs_before_contact.npz"
N_OUT = np.array([0.0, -1.0, 0.0])  # the push wall's normal
#: A shorter push (a 0.1 m slide in 2 s): the same touch, press and slide speed.
SHORT = PushPlan(slide=0.1, slide_time=2.0, hold_time=0.5, tail=0.2)


# -- the contact law ----------------------------------------------------------------
def test_the_normal_force_is_the_pad_spring_and_damper_and_never_pulls():
    wall = Wall(point=(0.0, 0.5, 0.0), normal=(0.0, -2.0, 0.0), stiffness=1000.0, damping=10.0)
    assert wall.normal == (0.0, -1.0, 0.0)
    for depth in (1e-4, 1e-3, 5e-3):
        force = wall.force([0.0, 0.5 + depth, 1.0], [0.0, 0.0, 0.0])
        assert force == pytest.approx([0.0, -1000.0 * depth, 0.0], rel=1e-12)
    # moving in at 0.1 m/s adds c δ̇ = 1 N; leaving fast, the pad cannot pull
    assert wall.force([0.0, 0.501, 1.0], [0.0, 0.1, 0.0])[1] == pytest.approx(-2.0)
    assert not wall.force([0.0, 0.501, 1.0], [0.0, -0.2, 0.0]).any()
    assert not wall.force([0.0, 0.499, 1.0], [0.0, 1.0, 0.0]).any()  # in front of the face


def test_friction_opposes_sliding_and_is_bounded_by_mu_times_the_normal_force():
    wall = Wall(point=(0.0, 0.5, 0.0), normal=(0.0, -1.0, 0.0), friction=0.3)
    p = [0.0, 0.502, 1.0]  # 2 N of normal force
    fast = wall.force(p, [0.0, 0.0, 0.1])
    assert fast[2] == pytest.approx(-0.3 * 2.0, rel=1e-12)  # Coulomb: μ F_n, against v
    slow = wall.force(p, [0.0, 0.0, 0.5 * FRICTION_VELOCITY])
    assert slow[2] == pytest.approx(-0.15 * 2.0, rel=1e-12)  # viscous below v_s
    assert not wall.force(p, [0.0, 0.0, 0.0])[[0, 2]].any()  # at rest: none
    for v in np.random.default_rng(1).normal(0.0, 0.05, (50, 3)):
        f = wall.force(p, v)
        normal = -f[1]
        assert normal >= 0.0
        assert math.hypot(f[0], f[2]) <= 0.3 * normal * (1 + 1e-12)
        if math.hypot(v[0], v[2]) > 1e-9:
            assert f[0] * v[0] + f[2] * v[2] <= 0.0  # it dissipates


def test_a_block_ends_at_its_top():
    block = push_wall()
    assert block.force([0.0, 0.51, 1.95], [0.0, 0.0, 0.0]).tolist() == [0.0, 0.0, 0.0]
    assert block.distance([0.0, 0.6, 2.0]) == pytest.approx(0.1)  # above the top
    assert block.distance([0.0, 0.3, 2.0]) == pytest.approx(math.hypot(0.2, 0.1))  # beyond the edge
    assert block.distance([0.0, 0.6, 1.0]) == pytest.approx(-0.1)  # inside


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"normal": (0.0, 0.0, 0.0)}, "normal"),
        ({"normal": (0.0, math.nan, 0.0)}, "normal"),
        ({"normal": (0.0, math.inf, 1.0)}, "normal"),
        ({"stiffness": -1.0}, "stiffness"),
        ({"stiffness": 0.0}, "stiffness"),
        ({"damping": -0.1}, "damping"),
        ({"friction": -0.3}, "friction"),
        ({"friction": math.nan}, "friction"),
        ({"top": 1.9, "normal": (0.0, -1.0, 1.0)}, "normal"),
    ],
)
def test_a_bad_wall_is_refused_by_name(kwargs, field):
    with pytest.raises(flypar.ParameterError) as info:
        Wall(**kwargs)
    assert info.value.field == field


def test_the_plant_applies_the_walls_force_at_the_tool_through_pinocchio(robot):
    """The wall's force, applied by the plant at a penetrating state, gives the acceleration
    of the same force given as an external force at the tool."""
    wall = Wall(point=(0.0, 0.5, 0.0), normal=(0.0, -1.0, 0.0), friction=0.3)
    with_wall = flypar.Plant(robot, environment=[wall])
    bare = flypar.Plant(robot)
    q9 = flypar.default_configuration()
    q9[1] = 0.503
    v9 = np.zeros(9)
    v9[[1, 2]] = (0.01, 0.2)
    for plant in (with_wall, bare):
        plant.reset(q9, v9)
    force = with_wall.contact_force()
    assert force == pytest.approx(wall.force(q9[:3], v9[:3]), rel=1e-12)
    assert force[1] < -2.9 and force[2] < 0.0  # pushes the tool out, drags it down
    q, v = with_wall.state
    wrenches = np.zeros((2, 6))
    external = np.zeros((3, 3))
    external[0] = force
    expected = bare.acceleration(q, v, wrenches, external)
    assert with_wall.acceleration(q, v, wrenches) == pytest.approx(expected, abs=1e-12)


# -- runs without a wall are those before contact existed ---------------------------
@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_runs_without_a_wall_are_those_before(engine):
    """Recorded in tests/data/runs_before_contact.npz, every 25th tick, by the code before,
    bit for bit; compared over the first half second, while the engines' last-bit
    differences, which the encoders' quantisation lets the unstable chain grow (tenfold per
    0.12 s with the disturbance estimation on, see test_robustness), are still below 1e-9."""
    before = np.load(BEFORE)
    square = flypar.simulate("square", duration=4.0, engine=engine, controller=PAPER)
    disturbed = flypar.simulate(
        "square",
        duration=4.0,
        controller=PAPER,
        plant_params=flypar.RobotParams(rotor_time_constant=0.01),  # not told to the controller
        disturbances=flypar.Disturbances(
            tool_force=(0, 0.5, 0), tool_force_start=3.5, wind_std=0.2
        ),
        engine=engine,
    )
    for tag, run in (("square", square), ("disturbed", disturbed)):
        for name in ("q", "v_estimated", "rotor_forces_commanded", "disturbance_estimated"):
            recorded = before[f"{tag}_{name}"][:21]  # ticks 0, 25, ..., 500
            error = np.abs(getattr(run, name)[:501:25] - recorded)
            assert np.all(error <= 1e-9 * np.maximum(np.abs(recorded), 1.0)), (tag, name)
        assert not run.in_contact.any() and not run.contact_force.any()
        assert not run.force_desired.any()


# -- the push scenario --------------------------------------------------------------
@pytest.fixture(scope="module")
def push():
    return flypar.simulate("push")


def test_the_push_meets_its_numbers(push):
    s = push.summary
    assert s["window_reason"] == "the slide along the wall"
    assert s["window_s"] == pytest.approx([s["phases_s"]["slide"], s["phases_s"]["hold"]])
    assert s["normal_force_error_N"]["rms"] <= 0.15
    assert s["normal_force_error_N"]["max"] <= 0.5
    assert s["tangential_error_mm"]["rms"] <= 2.0
    assert s["lateral_x_mm"]["rms"] <= 2.0
    assert s["force_overshoot_N"] <= 0.5
    assert s["contact_losses"] == {"count": 0, "times_s": []}
    low, high = s["rotor_force_range_after_20ms_N"]
    assert 0.0 <= low and high <= 12.0
    assert s["force_sensor"] and s["interaction_mode"] == "force"


def test_the_push_follows_its_plan(push):
    phases = push.summary["phases_s"]
    assert list(phases) == [
        "reconfigure",
        "approach",
        "found",
        "press",
        "slide",
        "hold",
        "back_off",
        "withdraw",
        "end",
    ]
    # found within 1 cm of the face, touched within the next second; the run ends 1 s later
    assert 7.0 < phases["found"] < 7.0 + 0.02 / 0.02
    assert phases["found"] < phases["press"] < phases["found"] + 1.5
    assert push.t[-1] == pytest.approx(phases["end"] + 1.0)
    k = int(np.searchsorted(push.t, phases["approach"]))
    assert np.degrees(push.q[k, 5:7]) == pytest.approx([100.0, 60.0], abs=0.5)
    slide = (push.t >= phases["slide"]) & (push.t <= phases["hold"])
    assert push.in_contact[slide].all()
    assert (push.contact_force[slide] @ N_OUT).mean() == pytest.approx(2.0, abs=0.02)
    assert push.q[slide, 2].max() - push.q[slide, 2].min() == pytest.approx(0.2, abs=3e-3)
    assert not push.in_contact[-200:].any()  # backed off
    assert push.q[-1, 1] == pytest.approx(0.5 - 0.05, abs=0.01)


def test_the_push_keeps_the_links_and_drones_clear_of_the_block(push, robot):
    block = push.options.environment[0]
    smallest = {}
    for q9 in push.q[::20]:
        for body, clearance in robot_clearance(robot, q9, [block]).items():
            smallest[body] = min(smallest.get(body, math.inf), clearance)
    # link 1 leans 10° away from the face: 3 cm up from the tool it is 5 mm clear, less
    # the pad's 2 mm compression
    assert 0.002 < smallest["link1"] < 0.01
    assert smallest["link2"] > 0.02  # it leaves the tool at 160°, away from the face
    # drone 1's disc is closest to the block's top while it rolls in the stabilisation
    assert smallest["drone1"] > 0.04 and smallest["drone2"] > 0.3


@pytest.mark.parametrize("force", [1.0, 5.0])
def test_the_push_completes_from_1_to_5_newtons(force):
    result = flypar.simulate("push", force=force, push=SHORT)
    s = result.summary
    assert s["contact_losses"]["count"] == 0
    low, high = s["rotor_force_range_after_20ms_N"]
    assert 0.0 <= low and high <= 12.0
    assert s["normal_force_error_N"]["rms"] <= 0.1 * force + 0.1


def test_a_stiff_wall_does_not_chatter_and_rebounds_at_most_once_at_the_touch():
    """On 5000 N/m the tool's 2.2 kg ring at 48 rad/s: the touch at 3 mm/s rebounds off the
    pad half a period (65 ms) later, before the press can build up through the rolls. In 11
    of seeds 0–13 that one rebound leaves the face for a tick (docs/control.md); nothing
    after it does."""
    result = flypar.simulate("push", environment=[push_wall(stiffness=5000.0)], push=SHORT)
    s = result.summary
    losses = s["contact_losses"]
    assert losses["count"] <= 1
    half_period = math.pi * math.sqrt(2.2 / 5000.0)
    for t in losses["times_s"]:
        assert t - s["first_touch_s"] < 1.5 * half_period
    assert s["normal_force_error_N"]["rms"] <= 0.4


def test_the_model_s_own_error_along_the_normal_is_tared_not_taken_for_the_wall(robot):
    """The disturbance estimate's normal part at the tool while the tool flies free is the
    model's error (a robot heavier than its model, on a ceiling), not the wall's: without a
    force sensor it is not taken for a contact force, and it stays cancelled."""
    from flypar.control.cascade import CascadeController, ContactReference, InteractionSettings
    from flypar.robot.model import Q_P

    q9, v9 = default_configuration(), np.zeros(9)
    q_p = q9[list(Q_P)]
    b = np.zeros(9)
    b[2] = -0.05  # the tool falls 0.05 m/s² faster than the model says
    free = ContactReference(normal=np.array([0.0, 0.0, 1.0]), force_desired=0.0)
    seen = {}
    for tare_time in (0.0, 0.2):
        settings = flypar.ControllerSettings(interaction=InteractionSettings(tare_time=tare_time))
        cascade = CascadeController(robot, settings)
        for _ in range(2000):  # 2 s in free flight, moving in
            out = cascade.step(q9, v9, q_p, np.zeros(4), np.zeros(4), b, free)
        seen[tare_time] = out.contact_force
    weight_error = cascade.unexplained_tool_force(b)
    assert weight_error[2] < -0.01
    assert seen[0.0][2] == pytest.approx(weight_error[2], rel=1e-9)  # taken for the wall
    assert abs(seen[0.2][2]) < 1e-6 * abs(weight_error[2])  # tared: e^-10 of it is left


def test_an_interaction_setting_of_ones_own_is_checked_and_recorded():
    """A push's controller settings of one's own: a malformed ``interaction`` is refused by
    name, and a tare time other than the default is in the summary."""
    with pytest.raises(flypar.ParameterError, match="must be a flypar.InteractionSettings"):
        flypar.ControllerSettings(interaction={"tare_time": 0.0})
    with pytest.raises(flypar.ParameterError, match="tare_time"):
        flypar.InteractionSettings(tare_time=-1.0)
    own = replace(
        flypar.Push().default_controller(), interaction=flypar.InteractionSettings(tare_time=0.0)
    )
    result = flypar.simulate("push", controller=own, duration=1.0)
    differs = result.summary["controller_differs"]
    assert differs == {"interaction.tare_time": 0.0, "keep_torques": True}


def test_a_tool_heavier_than_the_model_still_presses_right():
    heavy = flypar.RobotParams(effector_mass=0.6)  # 20 % above the controller's 0.5 kg
    result = flypar.simulate("push", plant_params=heavy, push=SHORT)
    assert result.summary["plant_differs"] == {"effector_mass": [0.5, 0.6]}
    assert result.summary["normal_force_error_N"]["rms"] <= 0.2


def test_impedance_control_presses_without_force_feedback():
    result = flypar.simulate("push", mode="impedance", push=SHORT)
    s = result.summary
    assert s["interaction_mode"] == "impedance"
    assert s["contact_losses"]["count"] == 0
    # a 100 N/m spring in series with the 1000 N/m pad: a steady error, no integral
    assert 0.05 < s["normal_force_error_N"]["rms"] < 0.4


def test_the_push_without_a_force_sensor_on_a_smooth_wall():
    result = flypar.simulate(
        "push",
        sensors=flypar.SensorSettings(force_sensor=False),
        environment=[push_wall(friction=0.0)],
        push=SHORT,
    )
    s = result.summary
    assert not s["force_sensor"]
    assert s["contact_losses"]["count"] == 0
    assert s["normal_force_error_N"]["rms"] <= 0.15


def test_the_push_log_documents_its_new_columns(push, tmp_path):
    paths = push.save(tmp_path)
    for name in ("push1_path", "push2_force", "push3_rotor_forces"):
        assert paths[name].stat().st_size > 10_000
    log = np.load(paths["log"])
    for name in ("contact_force", "in_contact", "force_desired", "force_measured"):
        assert name in log.files
        assert f"`{name}`" in (Path(__file__).parents[1] / "docs" / "log.md").read_text()
    assert log["contact_force"].shape == (len(push.t), 3)


# -- capability ------------------------------------------------------------------------
def _hand_statics(p: flypar.RobotParams, q_p, push) -> np.ndarray:
    """The 8 rotor forces holding the planar chain at rest while the tool pushes with
    ``push`` (y, z) (N) on the environment: free bodies of the links and the drones."""
    _, _, phi, q21 = q_p
    l, g, m_l, m_e, m_d, d, L = (
        p.link_length,
        p.gravity,
        p.link_mass,
        p.effector_mass,
        p.drone_mass,
        p.joint_offset,
        p.arm_length,
    )
    a1 = l * np.array([math.cos(phi), math.sin(phi)])  # r1 − p3
    a2 = l * np.array([math.cos(phi + q21), math.sin(phi + q21)])  # r2 − p3

    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    # unknowns [f1y, f1z, f2y, f2z]: the drones' forces on the chain at r1, r2
    A = np.zeros((4, 4))
    rhs = np.zeros(4)
    A[0, [0, 2]] = 1.0  # forces along y
    A[1, [1, 3]] = 1.0  # along z
    rhs[:2] = np.array([0.0, (m_e + 2 * m_l) * g]) + np.asarray(push)  # weight + reaction
    A[2, :2] = [-a1[1], a1[0]]  # link 1 about the tool: a1 × f1 + a1/2 × (−m_l g e_z) = 0
    rhs[2] = -cross(0.5 * a1, [0.0, -m_l * g])
    A[3, 2:] = [-a2[1], a2[0]]  # link 2 about the tool
    rhs[3] = -cross(0.5 * a2, [0.0, -m_l * g])
    f = np.linalg.solve(A, rhs).reshape(2, 2)
    rotors = []
    for f_i, d_i in zip(f, (d, -d), strict=True):
        thrust_vector = f_i + np.array([0.0, m_d * g])
        T = float(np.hypot(*thrust_vector))
        roll = math.atan2(-thrust_vector[0], thrust_vector[1])
        r_minus_G = -d_i * np.array([math.cos(roll), math.sin(roll)])
        tau_x = cross(r_minus_G, f_i)  # balances the joint's moment about the CoM
        rotors += [T / 4, T / 4 + tau_x / (2 * L), T / 4, T / 4 - tau_x / (2 * L)]
    return np.array(rotors)


def _bisection(p, q_p, u) -> float:
    def ok(F):
        r = _hand_statics(p, q_p, F * np.asarray(u))
        return r.min() >= p.rotor_force_min and r.max() <= p.rotor_force_max

    low, high = 0.0, 1.0
    while ok(high):
        low, high = high, 2.0 * high
    while high - low > 1e-10:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if ok(mid) else (low, mid)
    return low


def test_the_hand_statics_are_the_models(robot):
    """The free-body statics above give the rotor forces of flypar.hover_equilibrium."""
    q_p = [0.3, 1.5, math.radians(100.0), math.radians(60.0)]
    for push in ((0.0, 0.0), (2.0, 0.6), (-1.0, 3.0)):
        model = flypar.hover_equilibrium(robot, q_p, tool_force=(0.0, -push[0], -push[1]))
        assert _hand_statics(robot.params, q_p, push) == pytest.approx(model.rotor_forces, abs=1e-9)


def test_the_push_on_a_ceiling_at_a_symmetric_pose_matches_the_hand_value(robot):
    """At the symmetric V φ = q21 = 60° (the links mirror each other about the vertical
    through the tool) each drone carries half of the chain's weight and of the push F.
    From link 1's moment about the tool, f_1y = cot φ (f_1z − m_l g / 2); drone 1 then
    rolls to hold f_1 + m_d g e_z with its thrust T and balances the joint's moment with
    τ_x = L (f2 − f4): its rotor 4 carries T/4 − τ_x / (2L), and F_max makes it 12 N."""
    p = robot.params
    phi = math.radians(60.0)

    def rotor4(F):
        f1z = 0.5 * ((p.effector_mass + 2 * p.link_mass) * p.gravity + F)
        f1y = (f1z - 0.5 * p.link_mass * p.gravity) / math.tan(phi)
        ty, tz = f1y, f1z + p.drone_mass * p.gravity
        roll = math.atan2(-ty, tz)
        tau_x = -p.joint_offset * (math.cos(roll) * f1z - math.sin(roll) * f1y)
        return math.hypot(ty, tz) / 4 - tau_x / (2 * p.arm_length)

    low, high = 0.0, 100.0  # rotor 4 rises monotonically with F: solve rotor4(F) = 12 N
    for _ in range(200):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if rotor4(mid) <= p.rotor_force_max else (low, mid)
    capability = force_capability(robot, [0.0, 1.5, phi, phi], (0.0, 1.0))
    assert capability == pytest.approx(low, abs=1e-6)
    assert capability == pytest.approx(14.0698, abs=1e-3)


def test_the_capability_agrees_with_a_bisection_on_the_hand_statics(robot):
    for phi in (40.0, 70.0, 100.0, 130.0):
        for q21 in (40.0, 60.0, 90.0, 120.0):
            q_p = [0.0, 1.5, math.radians(phi), math.radians(q21)]
            if _hand_statics(robot.params, q_p, (0.0, 0.0)).min() < 0.0:
                continue  # cannot hover at all
            if _hand_statics(robot.params, q_p, (0.0, 0.0)).max() > 12.0:
                continue
            for u in ((1.0, 0.0), (0.0, 1.0), (-0.6, -0.8)):
                expected = _bisection(robot.params, q_p, u)
                assert force_capability(robot, q_p, u) == pytest.approx(expected, abs=1e-6), (
                    phi,
                    q21,
                    u,
                )


def test_the_capability_does_not_depend_on_where_the_tool_is(robot):
    shape = [math.radians(100.0), math.radians(60.0)]
    here = force_capability(robot, [0.0, 1.5, *shape], (1.0, 0.0))
    there = force_capability(robot, [0.7, 2.4, *shape], (1.0, 0.0))
    assert here == pytest.approx(there, abs=1e-9)


def test_a_push_beyond_the_capability_is_refused_and_one_just_below_completes(robot):
    with pytest.raises(flypar.ParameterError, match=r"at most 5\.21\d N") as info:
        flypar.simulate("push", force=5.3)
    assert info.value.field == "force"
    result = flypar.simulate("push", force=5.1, push=SHORT)  # 98 % of the capability
    assert result.summary["contact_losses"]["count"] == 0


# -- bad input --------------------------------------------------------------------------
def test_bad_pushes_are_refused_before_the_run():
    with pytest.raises(flypar.ParameterError, match="force"):
        flypar.simulate("push", force=0.0)
    with pytest.raises(flypar.ParameterError, match="force"):
        flypar.simulate("push", force=-1.0)
    with pytest.raises(flypar.ParameterError, match="penetrates"):  # the tool starts inside
        flypar.simulate("push", environment=[Wall(point=(0.0, 0.2, 0.0), normal=(0.0, 1.0, 0.0))])
    with pytest.raises(flypar.ParameterError, match="drone 1"):  # drone 1 starts in it
        flypar.simulate(
            "push", environment=[Wall(point=(0.0, 0.5, 0.0), normal=(0, -1, 0), top=2.2)]
        )
    with pytest.raises(flypar.TrajectoryError, match="link 1") as info:  # leaning in
        flypar.simulate("push", push=PushPlan(phi=math.radians(80.0)))
    assert info.value.value < 0.0
    with pytest.raises(flypar.InputError, match="push scenario"):
        flypar.simulate("square", force=2.0)
    with pytest.raises(flypar.ParameterError, match="environment"):
        flypar.simulate("square", environment=["a wall"])


def test_a_trajectory_that_drives_a_drone_into_a_wall_is_refused():
    """Any scenario with walls: the planned motion is checked, not only the push's."""
    start = flypar.default_configuration()[list(flypar.Q_P)]
    up = flypar.Trajectory([start, start + [0.0, 0.4, 0.0, 0.0]], [2.0], start=1.0)
    roof = Wall(point=(0.0, 0.0, 2.3), normal=(0.0, 0.0, -1.0))  # a ceiling at 2.3 m
    with pytest.raises(flypar.TrajectoryError, match=r"drone \d \(its rotor disc\)") as info:
        flypar.simulate("stabilise", trajectory=up, environment=[roof])
    assert 1.0 < info.value.time < 3.0
    far = Wall(point=(0.0, 3.0, 0.0), normal=(0.0, -1.0, 0.0))
    result = flypar.simulate("stabilise", duration=1.0, environment=[far])
    assert not result.in_contact.any() and not result.contact_force.any()


def test_the_push_command_refuses_bad_flags(capsys, tmp_path):
    for flags in (
        ["--force", "0"],
        ["--wall-stiffness", "-5"],
        ["--friction", "-0.1"],
        ["--mode", "hybrid"],
        ["--force", "8"],
    ):
        with pytest.raises(SystemExit) as exit_info:
            code = main(["push", "--out", str(tmp_path / "p"), *flags])
            raise SystemExit(code)
        assert exit_info.value.code == 2, flags
        err = capsys.readouterr().err
        assert "usage: flypar push" in err


def test_the_capability_command_prints_and_draws(tmp_path, capsys):
    assert (
        main(["capability", "--phi", "60", "--q21", "60", "--step", "40", "--out", str(tmp_path)])
        == 0
    )
    out = capsys.readouterr().out
    assert "along +z:   14.070" in out
    assert (tmp_path / "capability.png").stat().st_size > 20_000


# -- the block's top, and pushes that stop early ------------------------------------
@pytest.mark.parametrize("top", [1.4, 1.5])
def test_a_block_with_no_face_at_the_tool_is_refused_by_its_top(top):
    wall = Wall(point=(0.0, 0.5, 0.0), normal=(0.0, -1.0, 0.0), top=top)
    with pytest.raises(flypar.ParameterError, match="no face to push") as info:
        flypar.simulate("push", environment=[wall])
    assert info.value.field == "top"
    assert f"z = 1.5 m (the block's top is {top:g} m)" in str(info.value)


@pytest.mark.parametrize("top", [1.65, 1.7, 1.705])
def test_a_slide_that_would_leave_the_face_is_refused(top):
    """The slide takes the tool from 1.5 to 1.7 m: the face must reach 1 cm above that."""
    wall = Wall(point=(0.0, 0.5, 0.0), normal=(0.0, -1.0, 0.0), top=top)
    with pytest.raises(flypar.ParameterError, match="the slide leaves the face") as info:
        flypar.simulate("push", environment=[wall])
    assert "to 1.7 m" in str(info.value)
    shorter = PushPlan(slide=round(top - 1.5 - 0.0101, 4))  # what the message proposes
    start_q_p = flypar.default_configuration()[list(flypar.Q_P)]
    task = flypar.control.interaction.PushTask(shorter, wall, start_q_p)
    assert task.contact_point[2] == pytest.approx(1.5)


@pytest.mark.parametrize("duration", [8.9, 9.0, 9.5])
def test_a_push_that_ends_before_the_slide_has_a_summary_of_the_whole_run(duration, tmp_path):
    """Between the touch (8.85 s) and the slide (9.85 s) the slide's window is empty."""
    result = flypar.simulate("push", duration=duration)
    s = result.summary
    assert s["window_s"] == [0.0, duration]
    assert s["window_reason"].startswith(f"the whole run: it stopped at {duration:g} s, before")
    assert "the slide along the wall" in s["window_reason"]
    assert 0.0 < s["normal_force_error_N"]["max"] < 1.0
    assert s["effector_error_mm"]["rms"] < 5.0
    paths = result.save(tmp_path / "run")
    assert {"push1_path", "push2_force", "replay"} <= set(paths)


def test_a_push_that_diverges_before_the_slide_keeps_its_log_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    flags = ["--tool-force", "0,-20,0", "--tool-force-start", "8.9", "--quiet"]
    assert main(["push", *flags, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "diverged" in err and "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert 8.9 < summary["diverged"]["time_s"] < 9.85
    assert summary["window_s"][0] == 0.0
    assert (out / "push2_force.png").stat().st_size > 0 and (out / "log.npz").exists()
