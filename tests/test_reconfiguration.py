"""Crossing the Type-2 singularity: the condition against a hand derivation, the joint
forces along a crossing that keeps it and one that does not, and the check before a run."""

import math
from dataclasses import replace

import numpy as np
import pytest
from planar_lagrangian import planar_model

import flypar
from flypar.control.interaction import ceiling_plan
from flypar.planning.crossing import FlipTrajectory, crossings, flip_trajectory, mirrored
from flypar.robot.dynamics import chain_dynamics
from flypar.robot.kinematics import chain_jacobian
from flypar.robot.singularity import crossing_condition


@pytest.fixture(scope="module")
def flip(robot):
    return flip_trajectory(robot)


@pytest.fixture(scope="module")
def plain(flip):
    """The same shapes without the lift: the tool at its height through the crossing."""
    return FlipTrajectory(flip.waypoints, flip.durations, flip.start, np.zeros(1), flip.lift_time)


def _joint_forces(robot, trajectory, t) -> float:
    """|w| = |J_p⁻ᵀ (M_p q̈_p + c_p)| (N), eq. (7), at ``t`` (off the crossing itself)."""
    q_p, qd_p, qdd_p = (a[0] for a in trajectory.evaluate(np.array([t])))
    q9, v9 = np.zeros(9), np.zeros(9)
    q9[[1, 2, 5, 6]], v9[[1, 2, 5, 6]] = q_p, qd_p
    M_p, c_p = chain_dynamics(robot, q9, v9)
    return float(np.linalg.norm(np.linalg.solve(chain_jacobian(robot, q9).T, M_p @ qdd_p + c_p)))


def test_the_condition_matches_the_hand_derivation_for_a_horizontal_bar(robot):
    """Bar horizontal (φ = 0, q21 = π): joints ① and ② fixed, the tool moving up at 1 m/s
    turns link 1 at −1/l and q21 at 2/l. At rest, gravity asks (m_e + m_l) g along it (the
    links' CoMs move half as fast as the tool), and only a free fall cancels it."""
    p = robot.params
    l, g = p.link_length, p.gravity
    q_p = np.array([0.1, 1.5, 0.0, math.pi])
    at_rest = crossing_condition(robot, q_p, np.zeros(4), np.zeros(4))
    u = np.array([0.0, 1.0, -1.0 / l, 2.0 / l])
    np.testing.assert_allclose(at_rest.u, u, atol=1e-12)
    np.testing.assert_allclose(at_rest.across, [0.0, 1.0], atol=1e-12)
    assert at_rest.force == pytest.approx((p.effector_mass + p.link_mass) * g, rel=1e-12)
    assert at_rest.needed_acceleration == pytest.approx(-g, rel=1e-12)
    # in motion: uᵀ (M q̈ + c) from the Lagrangian of the planar chain (sympy)
    M_fn, c_fn = planar_model(p, with_drones=False)
    rng = np.random.default_rng(3)
    for _ in range(3):
        qd_p, qdd_p = rng.normal(size=4), rng.normal(size=4)
        condition = crossing_condition(robot, q_p, qd_p, qdd_p)
        hand = u @ (M_fn(q_p) @ qdd_p + c_fn(q_p, qd_p))
        assert condition.force == pytest.approx(hand, rel=1e-9, abs=1e-9)


def test_the_flip_lifts_the_tool_into_a_free_fall_at_the_crossing(robot, flip):
    (crossing,) = crossings(robot, flip)
    assert crossing.time == pytest.approx(flip.start + 0.5 * flip.durations[0], abs=1e-8)
    c = crossing.condition
    assert abs(c.force) < 1e-8
    assert c.tool_acceleration == pytest.approx(-robot.params.gravity, abs=1e-6)
    assert flip.lifts[0] == pytest.approx(0.297, abs=1e-3)  # 1.5 m up to 1.797 m
    np.testing.assert_allclose(flip.waypoints[1], mirrored(flip.waypoints[0]))
    assert flip.waypoints[1, 3] == pytest.approx(math.radians(300.0))  # the other mode


def test_the_joint_forces_stay_bounded_only_where_the_condition_holds(robot, flip, plain):
    """Eq. (7)'s |w| near the crossing: the flip's tends to a limit (0.63 N), the plain
    shapes' grows like 1 / |t − t_c| (2.52 N·s / |t − t_c|)."""
    t_c = crossings(robot, flip)[0].time
    kept = [_joint_forces(robot, flip, t_c + e) for e in (1e-3, 1e-4, 1e-5)]
    grown = [_joint_forces(robot, plain, t_c + e) for e in (1e-3, 1e-4, 1e-5)]
    assert max(kept) < 1.0 and kept[1] == pytest.approx(kept[2], rel=0.02)
    assert grown[1] / grown[0] == pytest.approx(10.0, rel=0.01)
    assert grown[2] / grown[1] == pytest.approx(10.0, rel=0.01)
    assert grown[2] * 1e-5 == pytest.approx(2.52, abs=0.01)
    times = np.linspace(flip.start, flip.end, 1001)
    times = times[np.abs(times - t_c) > 1e-6]
    assert max(_joint_forces(robot, flip, t) for t in times) < 20.0  # 17.7 N


def test_a_crossing_that_breaks_the_condition_is_refused_before_the_run(plain):
    with pytest.raises(flypar.TrajectoryError) as info:
        flypar.simulate("stabilise", trajectory=plain, duration=8.0)
    message = str(info.value)
    assert "t = 4.250 s" in message and "needs 7.36 N along the bar's uncontrollable" in message
    assert "accelerate at -9.81 m/s² across the bar" in message and "gives 0.00" in message


def test_a_planned_crossing_passes_the_band_and_an_unplanned_entry_does_not(flip):
    """Unwrapped angles: the flip's q21 = 300° is the other mode, not a unit mistake. Its
    crossing keeps the condition, so the band is no stop there; the lift flip is refused
    further on, by the drones' rolls (they fall freely with the tool at the crossing). A
    reference that enters the band without crossing it is refused as before."""
    with pytest.raises(flypar.TrajectoryError, match="the drones' rolls cannot produce"):
        flypar.simulate("stabilise", trajectory=flip, duration=8.0)
    into = flypar.Trajectory(np.array([flip.waypoints[0], [0.0, 1.5, 0.03, math.pi - 0.03]]), [3.0])
    with pytest.raises(flypar.TrajectoryError, match="singular band.*does not cross it there"):
        flypar.simulate("stabilise", trajectory=into, duration=4.0)
    degrees = flypar.Trajectory(np.array([flip.waypoints[0], [0.0, 1.5, 60.0, 60.0]]), [2.0])
    with pytest.raises(flypar.TrajectoryError, match=r"outside \[−2π, 2π\].*did you mean"):
        flypar.simulate("stabilise", trajectory=degrees, duration=3.0)


def test_the_flip_refuses_bad_input(robot):
    with pytest.raises(flypar.InputError, match="q_p must have shape"):
        flip_trajectory(robot, q_p=np.array([0.0, 1.5, 1.0]))
    with pytest.raises(flypar.InputError, match="duration must be a positive number"):
        flip_trajectory(robot, duration=-1.0)
    with pytest.raises(flypar.InputError, match="tool below the drones"):
        flip_trajectory(robot, q_p=np.array([0.0, 1.5, -1.0, 4.0]))


def test_the_swing_flip_is_within_the_drones_limits_open_loop(robot):
    """The V swung through the crossing while the drones sink: its open-loop inverse with
    the exact rolls (1 ms) keeps the rotors within 0–12 N, its rolls exist, and its joint
    forces tend to 3.52 N at the crossing (at most 14.2 N)."""
    from flypar.control.rolls import roll_reversals
    from flypar.planning.crossing import search_swing_flip, swing_flip, swing_violation
    from flypar.planning.inverse import DemandEvaluator

    flip = swing_flip(robot)
    (crossing,) = crossings(robot, flip)
    assert abs(crossing.condition.force) < 1e-9 and swing_violation(robot, flip) == 0.0
    demand = DemandEvaluator(robot)(flip, t=np.arange(flip.start, flip.end, 1e-3) + 3.7e-4)
    forces = demand.rotor_forces
    assert 0.0 <= forces.min() and forces.max() <= 12.0  # 0.006–11.87 N
    assert demand.rolls.converged and np.degrees(np.abs(demand.rolls.roll).max()) < 30.0
    assert max(turn.ratio for turn in roll_reversals(robot, demand.rolls)) < 0.9  # 0.84
    assert demand.drone_distance.min() > 0.9
    near = [_joint_forces(robot, flip, crossing.time + e) for e in (1e-4, 1e-5)]
    assert near[0] == pytest.approx(near[1], rel=0.01) and near[1] == pytest.approx(3.52, abs=0.01)
    ends = flip.evaluate(np.array([flip.start, flip.end]))
    np.testing.assert_allclose(ends[1], 0.0, atol=1e-12)  # from rest to rest
    np.testing.assert_allclose(ends[0][1, 2:], mirrored(ends[0][0])[2:])
    _, violation = search_swing_flip(robot, max_evaluations=5)  # the search keeps it
    assert violation == 0.0


# -- the chain loop through a crossing -----------------------------------------------------
@pytest.fixture(scope="module")
def swing(robot):
    from flypar.planning.crossing import swing_flip

    return swing_flip(robot)


def test_the_plan_joint_forces_are_their_limit_at_the_crossing(robot, swing):
    """At the crossing instant eq. (7) is 0/0: the sample is the mean of its two sides, and
    the forces run through it continuously (the condition holds)."""
    from flypar.robot.singularity import plan_joint_forces

    t_c = swing.crossing_time
    at, before, after = plan_joint_forces(robot, swing, [t_c, t_c - 1e-3, t_c + 1e-3])
    assert np.all(np.isfinite(at))
    np.testing.assert_allclose(at, 0.5 * (before + after), atol=2e-3)
    assert np.linalg.norm(at) == pytest.approx(3.52, abs=0.01)


def test_the_damped_inversion_is_eq_7_off_the_band_and_the_plan_along_u(robot, rng):
    """Where J_p is well conditioned (λ² ≪ σ²) the damped solve is eq. (22); with the links
    exactly aligned the drones' forces along the null direction are the plan's, and the
    rest still answers the feedback."""
    from flypar.control.crossing import damped_chain_forces
    from flypar.robot.dynamics import tick_terms

    m_d = robot.params.drone_mass
    q9 = flypar.default_configuration()
    v9 = rng.uniform(-0.5, 0.5, 9)
    terms = tick_terms(robot, q9, v9)
    asked, plan = rng.normal(size=4), rng.normal(size=4)
    exact = terms.M_t @ asked + terms.c_t
    damped = damped_chain_forces(terms, asked, np.r_[1e-14, plan], None, m_d)
    np.testing.assert_allclose(damped, exact, rtol=1e-9, atol=1e-9)
    q9[5], q9[6] = 0.0, math.pi  # the bar horizontal: J_p singular
    terms = tick_terms(robot, q9, v9)
    U, sigma, _ = np.linalg.svd(terms.J_p)
    assert sigma[-1] < 1e-12
    f_u = damped_chain_forces(terms, asked, np.r_[0.05**2, plan], None, m_d)
    f_p = f_u - m_d * (terms.J_p @ asked + terms.drift)
    assert np.all(np.isfinite(f_u)) and np.abs(f_u).max() < 100.0
    assert U[:, -1] @ f_p == pytest.approx(U[:, -1] @ plan, abs=1e-9)
    other = damped_chain_forces(terms, asked + np.r_[0.0, 1.0, 0.0, 0.0], np.r_[0.05**2, plan],
                                None, m_d)  # fmt: skip
    assert np.abs(other - f_u).max() > 0.5  # the tool's z is still fed back


def test_one_tick_through_a_crossing_equals_the_reference(robot, rng, swing):
    """From identical inputs and history, near and at the crossing: the damped inversion and
    the disturbance held through it, in both engines."""
    from flypar.control.crossing import crossing_table
    from flypar.control.rolls import python_chain_forces, roll_table
    from flypar.engine import CompiledController

    dt, n = 1e-3, int(swing.end / 1e-3)
    settings = flypar.ControllerSettings()
    table = crossing_table(robot, swing, n, dt, settings.crossing_band, settings.crossing_damping)
    rolls = roll_table(robot, swing, n, dt, python_chain_forces(robot))
    inside = np.flatnonzero(table[:, 0] > 0.0)
    assert inside.size > 20 and table[inside[0] - 1, 0] == 0.0
    reference = flypar.control.CascadeController(robot, settings)
    compiled = CompiledController(robot, settings)
    for k in range(inside[0] - 5, inside[-1] + 5):
        q_p, qd_p, qdd_p = (a[0] for a in swing.evaluate([k * dt]))
        q9, v9 = np.zeros(9), np.zeros(9)
        q9[[1, 2, 5, 6]], v9[[1, 2, 5, 6]] = q_p, qd_p
        q9[[7, 8]], v9[[7, 8]] = rolls[k, :2], rolls[k, 2:4]
        q9 += rng.uniform(-1e-3, 1e-3, 9)
        b = rng.normal(scale=0.1, size=9)
        inputs = (q9, v9, q_p, qd_p, qdd_p, b)
        extra = {"rolls": rolls[k], "crossing": table[k]}
        a, c = reference.step(*inputs, **extra), compiled.step(*inputs, **extra)
        for name in ("rotor_forces", "thrusts", "torques", "attitude_desired", "chain_forces"):
            error = np.abs(getattr(c, name) - getattr(a, name)).max()
            assert error < 1e-9 * (1.0 + np.abs(getattr(a, name)).max()), (k, name)
        assert np.abs(a.chain_forces).max() < 60.0, k  # bounded where J_p⁻ᵀ is not


# -- the flip and the ceiling push, flown ----------------------------------------------------
def test_the_tilted_flip_keeps_a_margin_to_the_rotor_limits_open_loop(robot):
    """The bar crosses tilted by 75°: the condition asks the tool to fall across it at
    g cos 75° only, and the drones keep their thrust. Its open-loop inverse (exact rolls,
    1 ms) keeps every rotor 2 N inside its limits, the rolls small and existing, the drones'
    discs apart across (never stacked) and everything well above the ground."""
    from flypar.control.rolls import roll_reversals
    from flypar.planning.crossing import tilted_flip
    from flypar.planning.inverse import DemandEvaluator

    flip = tilted_flip(robot)
    (crossing,) = crossings(robot, flip)
    c = crossing.condition
    assert abs(c.force) < 1e-9
    g, tilt = robot.params.gravity, flip.params.tilt
    assert c.tool_acceleration == pytest.approx(-g * math.cos(tilt), rel=0.05)  # −2.5 m/s²
    demand = DemandEvaluator(robot)(flip, t=np.arange(flip.start, flip.end, 1e-3) + 3.7e-4)
    forces = demand.rotor_forces
    assert 2.0 <= forces.min() and forces.max() <= 10.0
    assert demand.rolls.converged and np.degrees(np.abs(demand.rolls.roll).max()) < 25.0
    assert max(turn.ratio for turn in roll_reversals(robot, demand.rolls)) < 0.7  # 0.63
    drones = [np.array([robot.joint_positions(q)[k] for q in demand.q9[::5]]) for k in ("G1", "G2")]
    assert np.abs(drones[0][:, 1] - drones[1][:, 1]).min() > 2.0 * robot.params.arm_length
    assert min(drones[0][:, 2].min(), drones[1][:, 2].min(), demand.q9[:, 2].min()) > 0.9
    ends = flip.evaluate(np.array([flip.start, flip.end]))
    np.testing.assert_allclose(ends[1], 0.0, atol=1e-12)  # from rest to rest
    np.testing.assert_allclose(ends[0][1, 2:], mirrored(ends[0][0])[2:])


@pytest.fixture(scope="module")
def flips():
    """The flip scenario, noise ±1e-3, seeds 0–4 (compiled)."""
    return [flypar.simulate("flip", seed=seed) for seed in range(5)]


def test_the_flip_goes_through_the_other_mode_and_back(flips):
    """Both crossings flown: bounded through each, the other mode held, the start mode at
    the end (targets: ≤ 20 mm within ±0.1 s of a crossing, ≤ 5 mm elsewhere)."""
    for result in flips:
        crossed = result.summary["crossings"]
        assert len(crossed["times_s"]) == 2 and crossed["mode_at_end"] == 1
        assert crossed["effector_error_near_mm"]["max"] < 2.0  # 1.0–1.3 mm
        assert crossed["effector_error_outside_mm"]["rms"] < 1.5  # 0.4–1.1 mm
        assert crossed["effector_error_outside_mm"]["max"] < 5.0
        held = (result.t > crossed["times_s"][0] + 1.5) & (result.t < crossed["times_s"][1] - 1.5)
        assert held.any() and np.all(np.sin(result.q[held, 6]) < -0.5)  # the tool above
        np.testing.assert_allclose(result.q[-1, [1, 2, 5, 6]], result.q_p_desired[-1], atol=1e-3)
    # the rotor commands after 50 ms within 0–12 N, and more than 1 N inside: 1.20–1.68 N
    # from the lower limit with the quieter estimate (docs/reconfiguration.md)
    for result in flips:
        commands = result.rotor_forces_commanded[result.t > 0.05]
        assert commands.min() > 1.0 and commands.max() < 11.0


def test_the_flip_completes_with_a_tool_heavier_than_the_model(robot):
    for seed in range(5):
        result = flypar.simulate(
            "flip", seed=seed, plant_params=flypar.RobotParams(effector_mass=0.55)
        )
        crossed = result.summary["crossings"]
        assert crossed["mode_at_end"] == 1 and crossed["effector_error_outside_mm"]["rms"] < 5.0


def test_the_ceiling_push_flips_on_its_own_and_slides(robot):
    """A ceiling at 2.8 m over the robot: only the tool above the drones reaches it, so the
    push flips first, then presses 2 N and slides 0.2 m along it."""
    for seed in range(5):
        result = flypar.simulate("ceiling", seed=seed)
        s = result.summary
        assert len(s["crossings"]["times_s"]) == 1
        assert s["contact_losses"]["count"] == 0
        assert s["normal_force_error_N"]["rms"] < 0.15  # 0.025–0.031 N
        along = math.hypot(s["tangential_error_mm"]["rms"], s["lateral_x_mm"]["rms"])
        assert along < 2.0  # 0.2–0.4 mm: y along the slide and x
        assert np.sin(result.q[-1, 6]) < -0.5  # it stays in the other mode
        commands = result.rotor_forces_commanded[result.t > 0.05]
        assert commands.min() > 1.0 and commands.max() < 11.0  # 1.35–1.68 N to 9.99 N


@pytest.mark.parametrize("drones, tool", [(1.03, 0.9), (0.97, 1.1)])
def test_the_ceiling_push_carries_a_robot_heavier_or_lighter_than_its_model(drones, tool):
    """The plant's drones 3 % off the model's and the tool 10 % the other way: on a ceiling
    the weight the model gets wrong lies along the wall's normal. The tare keeps it from
    being taken for the ceiling's force, and cancelled (before it, the tool sagged away
    from the ceiling and the run found no contact)."""
    model = flypar.RobotParams()
    plant = flypar.RobotParams(
        drone_mass=drones * model.drone_mass, effector_mass=tool * model.effector_mass
    )
    result = flypar.simulate("ceiling", plant_params=plant)
    s = result.summary
    assert s["contact_losses"]["count"] == 0
    assert s["normal_force_error_N"]["rms"] < 0.15  # 0.022–0.024 N
    assert math.hypot(s["tangential_error_mm"]["rms"], s["lateral_x_mm"]["rms"]) < 2.0
    commands = result.rotor_forces_commanded[result.t > 0.05]
    assert commands.min() > 0.0 and commands.max() < 12.0


def test_a_reconfiguration_quiets_the_chain_disturbance_estimate():
    """The flip and the ceiling push estimate the chain's disturbance at a quarter of the
    default rate: half the noise the robot feels from the estimate (which reaches the
    rotor commands), everything else as it is; the other tasks keep the defaults, and an
    estimator of one's own wins."""
    from flypar.control.estimator import felt_disturbance_noise
    from flypar.control.presets import RECONFIGURATION_RATE, reconfiguration_estimator
    from flypar.robot.model import Y, Z

    default, quiet = flypar.EstimatorSettings(), reconfiguration_estimator()
    changed = [k for k in range(9) if quiet.disturbance_noise[k] != default.disturbance_noise[k]]
    assert changed == [Y, Z] and quiet.disturbance_noise[Y] == RECONFIGURATION_RATE
    std, dt = 1e-3 / math.sqrt(3.0), 1e-3  # the default sensor's ±1e-3, the tick
    felt = [felt_disturbance_noise(dt, std, 0.5, e.disturbance_noise[Y]) for e in (default, quiet)]
    assert felt[1] / felt[0] == pytest.approx(0.50, abs=0.02)  # 0.0156 → 0.0078 m/s²
    slower = replace(default, disturbance_noise=(0.1,) * 9)
    assert reconfiguration_estimator(slower) == slower  # a lower rate is kept
    assert flypar.Flip().default_estimator() == quiet
    assert flypar.Push(plan=ceiling_plan()).default_estimator() == quiet
    assert flypar.Push().default_estimator() == default  # the wall push: as it was
    assert flypar.Square().default_estimator() == default
    run = flypar.Run(flypar.Flip(), vehicle=flypar.Vehicle(estimator=slower))
    assert run.estimator_settings() == slower


def test_the_flip_and_the_ceiling_refuse_what_they_cannot_do(robot):
    from flypar.planning.crossing import TiltedParams, tilted_flip

    with pytest.raises(flypar.InputError, match="tool below the drones"):
        tilted_flip(robot, q_p=np.array([0.0, 1.5, -1.0, 4.0]))
    with pytest.raises(flypar.InputError, match="tilt must lie in"):
        TiltedParams(tilt=2.0)
    with pytest.raises(flypar.InputError, match="hold_time must be a positive"):
        flypar.Flip(hold_time=0.0)
    short = flypar.PushPlan(phi=math.radians(-60.0), q21=math.radians(300.0), reconfigure_time=3.0)
    with pytest.raises(flypar.InputError, match="leave no time after"):
        flypar.simulate("ceiling", push=short)
    with pytest.raises(flypar.InputError, match="only the cascade in the direct mode"):
        flypar.simulate("flip", offboard=True)  # the autopilots' cascade does not cross


def test_flypar_flip_and_ceiling_write_the_run(tmp_path, capsys):
    from flypar.cli import main

    out = tmp_path / "flip"
    assert main(["flip", "--duration", "7", "--out", str(out), "--no-replay"]) == 0
    text = capsys.readouterr().out
    assert "crossings of q21 = π" in text and "at 6.00" in text
    assert (out / "fig10_flip.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ceiling = tmp_path / "ceiling"
    assert main(["ceiling", "--duration", "9", "--out", str(ceiling), "--no-replay"]) == 0
    text = capsys.readouterr().out
    assert "gains.lateral = 1.0" in text  # the ceiling push's own loop
    assert text.startswith("push on a ceiling (window ")
    with pytest.raises(SystemExit) as info:
        main(["ceiling", "--force", "-1", "--out", str(tmp_path / "bad")])
    assert info.value.code == 2 and "usage: flypar ceiling" in capsys.readouterr().err


def test_the_flip_search_keeps_the_default_flip_and_its_margins(robot):
    """TILTED_FLIP is where the search ends: a few more evaluations do not lose margin."""
    from flypar.planning.crossing import FLIP_LIMITS, flip_margins, search_tilted_flip, tilted_flip

    margins = flip_margins(robot, tilted_flip(robot))
    assert margins.rotor == pytest.approx(2.31, abs=0.01) and margins.converged
    assert margins.reversal < FLIP_LIMITS["reversal"] and margins.roll < FLIP_LIMITS["roll"]
    assert margins.across > FLIP_LIMITS["across"] and margins.height > FLIP_LIMITS["height"]
    flip, found = search_tilted_flip(robot, max_evaluations=15)
    assert found.rotor >= margins.rotor - 1e-9 and flip.params.duration <= 6.0
