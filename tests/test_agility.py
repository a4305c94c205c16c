"""The drones' centrifugal force: the roll condition, its reversal ratio, the exact rolls in
the cascade, the check before a run, and the planner (docs/agility.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import flypar
from flypar import Plant, RobotParams, Trajectory
from flypar.cli import main
from flypar.control.rolls import (
    first_infeasible,
    reversals_of,
    roll_profile,
    roll_reversals,
    slowest_needed,
    worst_reversal,
)
from flypar.engine import compiled_chain_forces
from flypar.errors import InputError, ParameterError, TrajectoryError
from flypar.planning import DemandEvaluator, PlanLimits, load_plan, plan, save_plan

Q_P0 = flypar.default_configuration()[[1, 2, 5, 6]]


@pytest.fixture(scope="module")
def robot():
    return flypar.load_robot()


@pytest.fixture(scope="module")
def forces(robot):
    return compiled_chain_forces(robot)


def square(t_e: float) -> Trajectory:
    return flypar.square(Q_P0, t_e)


def constant_shape(t_e: float, degrees: float = 60.0) -> Trajectory:
    waypoints = square(t_e).waypoints.copy()
    waypoints[:, 2:] = np.radians(degrees)
    return Trajectory(waypoints, np.full(4, t_e), 3.0)


# -- the roll condition ---------------------------------------------------------------
@pytest.mark.parametrize(
    ("t_e", "ratio"), [(1.5, 0.631), (1.35, 0.899), (1.25, 1.150), (1.0, 4.261)]
)
def test_the_paper_squares_reversal_ratios(robot, forces, t_e, ratio):
    worst = worst_reversal(reversals_of(robot, square(t_e), forces))
    assert worst.ratio == pytest.approx(ratio, abs=2e-3)


def test_a_constant_shape_is_infeasible_below_1_17_s(robot, forces):
    assert worst_reversal(reversals_of(robot, constant_shape(1.0), forces)).ratio == (
        pytest.approx(1.583, abs=2e-3)
    )
    scale = slowest_needed(robot, constant_shape, chain_forces=forces)  # t_e = 1.0 × scale
    assert scale == pytest.approx(1.17, abs=0.005)


def test_the_fastest_paper_square_is_1_307_s(robot, forces):
    scale = slowest_needed(robot, lambda s: square(1.0 * s), chain_forces=forces)
    assert scale == pytest.approx(1.307, abs=0.002)
    assert first_infeasible(reversals_of(robot, square(1.31), forces)) is None
    assert first_infeasible(reversals_of(robot, square(1.30), forces)) is not None


def test_the_exact_rolls_solve_the_condition_on_their_side_of_alpha(robot, forces):
    profile = roll_profile(robot, square(1.5), chain_forces=forces, dt=1e-3)
    assert profile.converged
    inertia = robot.params.drone_mass * np.array(robot.params.offsets)
    residual = profile.force * np.sin(profile.roll - profile.alpha) - inertia * profile.roll_rate**2
    assert np.abs(residual).max() < 1e-9
    tilt = profile.roll - profile.alpha
    assert tilt[:, 0].min() >= 0.0 and tilt[:, 1].max() <= 0.0  # d_1 > 0, d_2 < 0
    assert 0.015 < np.abs(tilt).max() < 0.03  # asin(m_d d φ̇² / |F|): up to 26 mrad
    # the centrifugal force changes the roll accelerations the torques must produce
    alpha_acc = np.gradient(np.gradient(profile.alpha, 1e-3, axis=0), 1e-3, axis=0)
    assert np.abs(profile.roll_acceleration - alpha_acc).max() > 0.5


def test_the_local_expansion_is_the_limit_of_the_rolls(robot, forces):
    """Below a ratio of 1 the rolls solved on a grid converge as it is refined; above it
    their acceleration grows without bound (a kink forms at the reversal), which is why a
    profile above 1 keeps eq. (25)'s rolls."""
    from flypar.control.rolls import _derivative, _solve_roll

    inertia = robot.params.drone_mass * np.array(robot.params.offsets)

    def peak_acceleration(t_e, dt):
        profile = roll_profile(robot, square(t_e), chain_forces=forces, dt=dt)
        peak = 0.0
        for i in range(2):
            roll, _ = _solve_roll(profile.alpha[:, i], profile.force[:, i], inertia[i], dt)
            peak = max(peak, np.abs(_derivative(_derivative(roll, dt), dt)).max())
        return peak

    below = [peak_acceleration(1.35, dt) for dt in (2e-3, 1e-3)]
    above = [peak_acceleration(1.25, dt) for dt in (2e-3, 1e-3)]
    assert below[1] == pytest.approx(below[0], rel=0.01)  # 12.9 rad/s²
    assert above[1] > 1.15 * above[0]  # 29 → 35 rad/s²


def test_an_infeasible_profile_says_so_and_keeps_eq_25(robot, forces):
    profile = roll_profile(robot, square(1.0), chain_forces=forces)
    assert not profile.converged and np.array_equal(profile.roll, profile.alpha)
    turns = roll_reversals(robot, profile)
    assert turns == sorted(turns, key=lambda turn: turn.time) and {t.drone for t in turns} == {1, 2}


# -- the cascade with the exact rolls ---------------------------------------------------
def _rms(run) -> float:
    return run.summary["effector_error_mm"]["rms"]


def test_the_fast_squares_track():
    """The paper's cascade: 1.56, 3.94 and 7.75 mm (73 clipped ticks) at 2, 1.5, 1.35 s."""
    for t_e, bound in ((2.0, 0.3), (1.5, 0.3), (1.35, 0.3)):  # measured 0.23, 0.22, 0.24
        run = flypar.simulate("square", t_e=t_e)
        assert _rms(run) <= bound, t_e
        after = run.rotor_forces_commanded[run.t >= 0.05]
        assert after.min() >= 0.0 and after.max() <= 12.0, t_e
    paper = flypar.ControllerSettings(attitude_feedforward="measured")
    assert _rms(flypar.simulate("square", t_e=1.5, controller=paper)) > 3.5


def test_the_engines_fly_the_exact_rolls_alike():
    options = dict(t_e=1.5, duration=5.0, noise=0.0, encoder_counts=None)
    compiled = flypar.simulate("square", **options)
    reference = flypar.simulate("square", engine="python", **options)
    assert np.abs(compiled.q - reference.q).max() < 1e-9
    assert np.abs(compiled.rotor_forces_commanded - reference.rotor_forces_commanded).max() < 1e-7


def test_one_tick_with_the_exact_rolls_is_the_same_in_both_engines(robot):
    settings = flypar.ControllerSettings()
    rng = np.random.default_rng(3)
    q9 = flypar.default_configuration() + rng.normal(0.0, 0.02, 9)
    v9 = rng.normal(0.0, 0.2, 9)
    reference = (q9[[1, 2, 5, 6]], rng.normal(0, 0.1, 4), rng.normal(0, 0.5, 4))
    rolls = np.array([0.1, -0.1, 0.8, -1.1, 3.0, -2.0])
    python = flypar.CascadeController(robot, settings)
    compiled = flypar.CompiledController(robot, settings)
    for _ in range(3):
        a = python.step(q9, v9, *reference, rolls=rolls)
        b = compiled.step(q9, v9, *reference, rolls=rolls)
    np.testing.assert_allclose(a.rotor_forces, b.rotor_forces, atol=1e-12)
    np.testing.assert_array_equal(a.attitude_rate_desired[2:], rolls[2:4])
    # the tilt of eq. (25)'s target: asin(m_d d_i φ̇_i² / |f_ui|), drone 1 up, drone 2 down
    plain = flypar.CascadeController(robot, flypar.ControllerSettings())
    untilted = plain.step(q9, v9, *reference)
    f_u = a.chain_forces
    tilt = np.arcsin(
        robot.params.drone_mass
        * np.array(robot.params.offsets)
        * rolls[2:4] ** 2
        / np.hypot(f_u[[0, 2]], f_u[[1, 3]])
    )
    np.testing.assert_allclose(a.attitude_desired[2:] - untilted.attitude_desired[2:], tilt)


# -- the check before a run -----------------------------------------------------------
def test_the_cli_refuses_te_1_before_the_run(tmp_path, capsys):
    status = main(["square", "--te", "1.0", "--quiet", "--out", str(tmp_path / "run")])
    assert status == 2
    err = capsys.readouterr().err
    assert "usage: flypar square" in err and "t = 3.314 s" in err and "drone 1's roll" in err
    assert "1.93 > 1" in err and "t_e = 1.307 s" in err and "--plan" in err
    assert not (tmp_path / "run").exists()


# -- the planner --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def planned_15(robot):
    return plan(robot=robot, t_e=1.5)


def test_the_planned_square_lowers_the_peak_at_1_5_s(planned_15):
    """Open loop and noise-free the planned peak is 13 % below the paper's shapes'; with the
    measurement noise the commands' jitter (0.47 N std, either shapes) adds more to the
    planned profile's flat top than to the paper's single peak (docs/agility.md)."""
    planned = planned_15
    assert planned.feasible and planned.initial.rotor_forces.max() == pytest.approx(8.98, abs=0.01)
    assert planned.peak_rotor_force <= 0.88 * planned.initial.rotor_forces.max()  # 7.80 N
    assert planned.params["worst_ratio"] <= 0.9
    assert np.array_equal(planned.shapes[0], np.degrees(Q_P0[2:]))  # the start pose kept
    peaks = {}
    for noise in (0.0, 1e-3):
        run = flypar.simulate("square", t_e=1.5, trajectory=planned.trajectory, noise=noise)
        paper = flypar.simulate("square", t_e=1.5, noise=noise)
        window = run.t >= 3.05
        peaks[noise] = [r.rotor_forces_commanded[window].max() for r in (run, paper)]
    assert _rms(run) <= 0.3
    assert peaks[0.0][0] <= 0.9 * peaks[0.0][1]  # measured: 7.86 against 8.98 N (−12.5 %)
    assert peaks[1e-3][0] <= 0.94 * peaks[1e-3][1]  # measured: 8.67 against 9.37 N (−7.5 %)


def test_the_plans_feedforward_flies_the_plant_open_loop(robot):
    """The planner's inverse dynamics against the plant: its rotor forces, applied open
    loop from a state on the plan, noise-free, keep the chain on it (2.3e-6 after 0.5 s)."""
    evaluator = DemandEvaluator(robot)
    demand = evaluator(square(1.5), t=np.arange(3.9, 4.6 + 1e-9, 1e-3))
    k0 = 100  # t = 4.0 s, mid-edge
    plant = Plant(robot)
    plant.reset(demand.q9[k0], demand.v9[k0])
    error = 0.0
    for k in range(k0, k0 + 500):
        assert plant.step(0.5 * (demand.rotor_forces[k] + demand.rotor_forces[k + 1])) is None
        q, _ = plant.paper_state()
        error = max(error, np.abs(q[[1, 2, 5, 6]] - demand.q9[k + 1, [1, 2, 5, 6]]).max())
    assert error < 1e-5


def test_a_heavy_tool_flies_planned_shapes():
    """1.5 kg, known: the paper's shapes need 13.2 N; planned at t_e = 6 s, 10.5 N."""
    heavy = RobotParams(effector_mass=1.5)
    robot = flypar.load_robot(heavy)
    with pytest.raises(flypar.ParameterError, match="needs 1[23].[0-9]+ N on rotor"):
        flypar.simulate("square", params=heavy, duration=4.0)
    planned = plan(robot=robot, t_e=6.0, shaped=False)  # corners alone suffice at 6 s
    assert planned.peak_rotor_force <= 11.0 and planned.initial.rotor_forces.max() > 12.5
    run = flypar.simulate("square", t_e=6.0, params=heavy, trajectory=planned.trajectory)
    assert _rms(run) <= 1.0  # measured 0.25
    assert run.rotor_forces_commanded[run.t >= 3.05].max() <= 11.5  # measured 11.36


def test_a_1_8_kg_tool_has_a_plan_within_the_rotor_limits():
    """At t_e = 3 s the corners' shapes alone do not carry it (13.1 N); mid-edge shapes do."""
    robot = flypar.load_robot(RobotParams(effector_mass=1.8))
    planned = plan(robot=robot, t_e=3.0, limits=PlanLimits(rotor_margin=0.0))
    assert planned.feasible and planned.demand.rotor_forces.min() >= 0.0
    assert 11.5 < planned.peak_rotor_force <= 12.0  # the start pose alone needs 11.52 N


def test_the_fastest_planned_square_flies_at_1_1_s(robot):
    planned = plan(robot=robot, t_e=1.1, shaped=True, polish=False)
    assert planned.feasible and planned.params["worst_ratio"] <= 0.9
    run = flypar.simulate("square", t_e=1.1, trajectory=planned.trajectory)
    assert _rms(run) <= 5.0  # measured 1.5


def test_a_path_no_shape_flies_is_refused_with_where_and_how_much():
    robot = flypar.load_robot(RobotParams(effector_mass=2.5))
    with pytest.raises(TrajectoryError, match=r"rotor \d of drone \d needs .* N at t = .* above"):
        plan(robot=robot, t_e=3.0, shaped=False)


def test_the_planner_refuses_bad_input(robot):
    with pytest.raises(ParameterError, match="objective"):
        plan(robot=robot, objective="fast")
    with pytest.raises(InputError, match="waypoints"):
        plan(np.zeros((3, 3)), robot=robot)
    with pytest.raises(InputError, match="start pose"):
        plan(np.array([[0.3, 1.5], [0.4, 1.5]]), robot=robot)
    with pytest.raises(InputError, match="edge time"):
        plan(robot=robot, t_e=-1.0)
    with pytest.raises(ParameterError, match="rotor_margin"):
        PlanLimits(rotor_margin=-1.0)
    with pytest.raises(ParameterError, match="tilt_max"):
        PlanLimits(tilt_max=95.0)
    corners = np.array([[0.0, 1.5, 1.0, 1.0], [0.4, 1.5, 1.0, 1.0]])
    with pytest.raises(InputError, match=r"waypoint 1 has φ = 60 rad.*did you mean 1.047 rad"):
        plan(corners * [1, 1, 60, 60], robot=robot)
    other_mode, missing = corners.copy(), corners.copy()
    other_mode[1, 3], missing[1, 1] = 4.0, np.nan
    with pytest.raises(InputError, match="waypoint 1 has q21 = 4 rad: the planner searches"):
        plan(other_mode, robot=robot)
    with pytest.raises(InputError, match="waypoint 1 has a value that is not finite"):
        plan(missing, robot=robot)
    with pytest.raises(ParameterError, match="rotor_margin.*leaves no force"):
        plan(robot=robot, limits=PlanLimits(rotor_margin=7.0))


def test_a_plan_on_disk_flies_from_the_cli(tmp_path, robot, capsys):
    assert main(["plan", "--te", "2.0", "--no-shaped", "--out", str(tmp_path / "plan")]) == 0
    written = json.loads((tmp_path / "plan" / "plan.json").read_text())
    assert written["summary"]["feasible"] and (tmp_path / "plan" / "plan_margin.png").exists()
    trajectory = load_plan(tmp_path / "plan" / "plan.json")
    np.testing.assert_allclose(trajectory.waypoints, written["waypoints"])
    out = tmp_path / "run"
    assert main(["square", "--te", "2.0", "--plan", str(tmp_path / "plan" / "plan.json"),
                 "--quiet", "--out", str(out), "--no-replay"]) == 0  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert summary["effector_error_mm"]["rms"] < 0.3 and summary["t_e_s"] == 2.0
    status = main(["square", "--te", "3", "--plan", str(tmp_path / "plan" / "plan.json"),
                   "--quiet", "--out", str(tmp_path / "other")])  # fmt: skip
    assert status == 2 and "--te 3 s disagrees with the edge times" in capsys.readouterr().err
    with pytest.raises(InputError, match="no plan"):
        load_plan(tmp_path / "missing.json")
    shaped = plan(robot=robot, t_e=1.5, max_iterations=2)  # a few steps: bumps to keep
    assert np.any(shaped.trajectory.bumps)
    again = load_plan(save_plan(shaped, tmp_path / "again.json"))
    np.testing.assert_array_equal(again.waypoints, shaped.trajectory.waypoints)
    np.testing.assert_array_equal(again.bumps, shaped.trajectory.bumps)
    assert again.durations.tolist() == [1.5] * 4


def test_a_timing_too_fast_for_any_plan_gets_a_slower_one_suggested(robot):
    with pytest.raises(TrajectoryError, match="roll reverses") as info:
        plan(robot=robot, t_e=0.95, shaped=False)
    message = str(info.value)
    slower = float(message.split("fly it from t_e = ")[1].split(" s")[0])
    assert 0.95 < slower < 1.31 and "flypar plan --fastest" in message


def test_the_kernels_joint_forces_are_the_references(robot, forces):
    """The checks and the exact rolls before a run use the kernel's F where it is built."""
    from flypar.control.rolls import python_chain_forces

    states = square(1.5).evaluate(np.linspace(3.0, 9.0, 61))
    np.testing.assert_allclose(forces(*states), python_chain_forces(robot)(*states), atol=1e-12)


def test_the_limits_report_says_what_it_did_not_search():
    from flypar.studies.limits import SquareLimits

    lines = SquareLimits(1.05, 1.62, 1.31, None, 3.0, 1.0, searched_fastest_planned=False).lines()
    assert "planned not searched (--quick)" in lines[1] and "planned 1.620 kg" in lines[0]


def test_a_rotor_margin_that_leaves_no_force_is_refused_before_the_search():
    from flypar.studies.limits import square_limits

    with pytest.raises(flypar.InputError, match="rotor_margin = 20 N leaves no force"):
        square_limits(rotor_margin=20.0)
