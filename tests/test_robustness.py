"""The plant is not the model: plant parameters, disturbances and their estimation.

The numbers are those of docs/robustness.md: the square (t_e = 3 s, noise ±1e-3,
seed 0), the controller on the default parameters. Runs are shortened where the
shorter run still shows the effect (a parameter error acts from the first tick); the
payload case flies the whole square.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import flypar
from flypar.cli import main
from flypar.control.estimator import (
    steady_state_gain,
    steady_state_gain_with_disturbance,
)
from flypar.errors import DivergenceError, ParameterError
from flypar.robot.dynamics import mass_matrix
from flypar.sim.loop import _Loop
from flypar.studies.robustness import CASES, recovery_time, run_case
from flypar.studies.sweep import mismatched_params, read_runs, sweep
from flypar.world.disturbances import RotorLag, Wind

#: The paper's cascade: eq. (25)'s rolls and their filtered derivatives (§5.1), which the
#: runs recorded before the exact rolls (docs/agility.md) were flown with.
PAPER = flypar.ControllerSettings(attitude_feedforward="measured")

REFERENCE = Path(__file__).resolve().parent / "data" / "reference_runs.npz"


# -- the paper's runs are unchanged -------------------------------------------------
@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_estimation_off_reproduces_the_runs_before_it(engine):
    """Without plant parameters, disturbances or their estimation, the runs are those of
    the code before them (recorded in tests/data/reference_runs.npz, every 25th tick).

    Recorded bit for bit by that code; both engines now compute the tick terms in another
    order (last-bit differences), which the encoders' quantisation lets the unstable chain
    grow until a count flips (docs/engine.md): the square is compared over its first second,
    the noise-free stabilisation over all of it.
    """
    reference = np.load(REFERENCE)
    square = flypar.simulate(
        "square", duration=4.0, disturbance_observer=False, engine=engine, controller=PAPER
    )
    for name in ("q", "v_estimated", "rotor_forces_commanded"):
        recorded = reference[f"square_{name}"][:41]  # ticks 0, 25, ..., 1000
        error = np.abs(getattr(square, name)[:1001:25] - recorded)
        assert np.all(error <= 1e-9 * np.maximum(np.abs(recorded), 1.0)), name
    hold = flypar.simulate(
        "stabilise",
        duration=1.0,
        noise=0.0,
        disturbance_observer=False,
        engine=engine,
        controller=PAPER,
    )
    assert np.abs(hold.q[::25] - reference["stabilise_q"]).max() < 1e-12
    forces = reference["stabilise_rotor_forces_commanded"]
    assert np.abs(hold.rotor_forces_commanded[::25] - forces).max() < 1e-8
    same = flypar.simulate(
        "stabilise",
        duration=1.0,
        noise=0.0,
        disturbance_observer=False,
        plant_params=flypar.RobotParams(),
        disturbances=flypar.Disturbances(),
        engine=engine,
        controller=PAPER,
    )
    assert np.array_equal(same.q, hold.q)
    assert same.plant_params is None and same.summary["plant_differs"] == {}


def test_estimation_does_not_cost_the_stabilisation():
    result = flypar.simulate("stabilise", noise=0.0)
    assert result.options.disturbance_observer
    assert result.summary["effector_error_mm"]["final"] < 1e-3
    assert np.abs(result.disturbance_estimated[-1]).max() < 1e-6


# -- each disturbance does what its docstring says ----------------------------------
def test_a_lagged_rotor_reaches_63_percent_of_a_step_after_one_time_constant():
    lag = RotorLag(0.02, 1e-3)
    lag.reset(np.zeros(8))
    command = np.full(8, 4.0)
    means = [lag.step(command) for _ in range(20)]
    assert lag.forces == pytest.approx(4.0 * (1.0 - math.exp(-1.0)), rel=1e-12)
    # the means over the ticks integrate the exact exponential: ∫₀^τ 4 (1 − e^(−t/τ)) dt
    assert sum(means)[0] * 1e-3 == pytest.approx(4.0 * 0.02 * math.exp(-1.0), rel=1e-10)


def test_the_plant_applies_the_lagged_forces(robot):
    hover = flypar.hover_equilibrium(robot, flypar.default_configuration()[list(flypar.Q_P)])
    lagging = flypar.load_robot(flypar.RobotParams(rotor_time_constant=0.02))
    plant = flypar.Plant(lagging)
    plant.reset(flypar.default_configuration())
    plant.step(hover.rotor_forces)  # the lag starts at the first command
    np.testing.assert_allclose(plant.applied_rotor_forces, hover.rotor_forces, rtol=1e-12)
    step = hover.rotor_forces + 1.0
    for _ in range(20):
        plant.step(step)
    np.testing.assert_allclose(
        plant.rotor_lag.forces, hover.rotor_forces + 1.0 - math.exp(-1.0), rtol=1e-12
    )
    np.testing.assert_allclose(plant.clipped_rotor_forces, step)


def test_a_tool_force_accelerates_the_robot_as_the_model_predicts(robot):
    """At hover, a world force F at the tool, whose position is q9[0:3], has the
    generalized force [F, 0, …, 0]: the robot starts with q̈9 = M⁻¹ [F; 0]."""
    q9 = flypar.default_configuration()
    hover = flypar.hover_equilibrium(robot, q9[list(flypar.Q_P)])
    force = np.array([0.3, 1.0, -0.5])
    dt = 1e-4
    plant = flypar.Plant(robot, dt=dt)
    plant.reset(hover.q9)
    plant.step(hover.rotor_forces)
    at_rest = plant.v9
    plant.reset(hover.q9)
    external = np.zeros((3, 3))
    external[0] = force
    plant.step(hover.rotor_forces, external_forces=external)
    predicted = np.linalg.solve(mass_matrix(robot, hover.q9), np.r_[force, np.zeros(6)])
    np.testing.assert_allclose((plant.v9 - at_rest) / dt, predicted, rtol=2e-3, atol=1e-4)


def test_a_tool_force_at_hover_deflects_the_chain_as_the_model_predicts(robot):
    """Estimation off: at steady state the chain loop's PD balances the unexplained
    acceleration b = M⁻¹ [F; 0], so e_p ≈ b_p / K_p on the two large components (y, φ;
    the z and q21 deflections are 50 times smaller and carry the couplings this first-order
    balance leaves out: the estimator's velocity bias, the attitude loop's own error).
    With the estimation on, e_p → 0 and b is estimated."""
    force = (0.0, 0.2, 0.0)
    push = flypar.Disturbances(tool_force=force)
    off = flypar.simulate(
        "stabilise", noise=0.0, duration=8.0, disturbances=push, disturbance_observer=False
    )
    q9 = off.q[-1]
    b = np.linalg.solve(mass_matrix(robot, q9), np.r_[force, np.zeros(6)])
    expected = b[list(flypar.Q_P)] / flypar.Gains().chain ** 2
    assert abs(expected[0]) > 0.02  # the deflection is real: 2.5 cm along y
    np.testing.assert_allclose(off.q_p_error[-1][[0, 2]], expected[[0, 2]], rtol=0.05)
    on = flypar.simulate("stabilise", noise=0.0, duration=8.0, disturbances=push)
    assert np.abs(on.q_p_error[-1]).max() < 1e-4
    q9 = on.q[-1]
    b = np.linalg.solve(mass_matrix(robot, q9), np.r_[force, np.zeros(6)])
    np.testing.assert_allclose(on.disturbance_estimated[-1][:3], b[:3], rtol=0.02, atol=1e-3)
    assert np.array_equal(on.external_forces[-2, 0], force)


def test_the_tool_force_steps_and_oscillates_as_asked():
    step = flypar.Disturbances(tool_force=(0.0, 1.0, 0.0), tool_force_start=5.0)
    assert not step.tool_force_at(4.999).any()
    assert step.tool_force_at(5.0)[1] == 1.0
    gust = flypar.Disturbances(
        tool_force=(0.0, 0.0, 2.0), tool_force_start=1.0, tool_force_period=0.4
    )
    assert gust.tool_force_at(1.1)[2] == pytest.approx(2.0)
    assert gust.tool_force_at(1.3)[2] == pytest.approx(-2.0)


def test_the_wind_is_coloured_noise_of_the_given_std_and_reproducible():
    wind = Wind(0.3, 0.5, 1e-3, seed=4, axes="xyz")
    samples = np.array([wind.step() for _ in range(200_000)])  # 200 s
    assert samples.std() == pytest.approx(0.3, rel=0.1)
    series = samples[:, 0, 1]
    lag = 500  # one correlation time
    correlation = np.corrcoef(series[:-lag], series[lag:])[0, 1]
    assert correlation == pytest.approx(math.exp(-1.0), abs=0.12)
    again = Wind(0.3, 0.5, 1e-3, seed=4, axes="xyz")
    assert np.array_equal(again.step(), samples[0])
    planar = Wind(0.3, 0.5, 1e-3, seed=4, axes="yz").step()
    assert planar[:, 0].tolist() == [0.0, 0.0] and np.array_equal(planar[:, 1:], samples[0, :, 1:])


def test_the_controller_sees_the_measurement_of_k_ticks_ago():
    class Counter:
        k = -1

        def measure(self, q9):
            self.k += 1
            return np.full(9, float(self.k))

    loop = _Loop(Counter(), None, None, flypar.Disturbances(measurement_delay=2), None)
    seen = [loop.measure(np.zeros(9))[1][0] for _ in range(6)]
    assert seen == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0]


# -- the disturbance estimator -------------------------------------------------------
def test_the_three_state_gain_solves_the_riccati_equation():
    dt, r, w, wb = 1e-3, 1e-3 / math.sqrt(3), 0.5, 2.0
    F = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    g = np.array([dt * dt / 2, dt, 0.0])
    Q = w**2 * np.outer(g, g)
    Q[2, 2] += wb**2 * dt
    P = np.eye(3)
    for _ in range(100_000):  # the plain Riccati recursion, to its fixed point
        K = P[:, 0] / (P[0, 0] + r * r)
        P = F @ (P - np.outer(K, P[0])) @ F.T + Q
    np.testing.assert_allclose(
        steady_state_gain_with_disturbance(dt, r, w, wb), P[:, 0] / (P[0, 0] + r * r), rtol=1e-8
    )
    # a disturbance that never changes leaves the two-state filter
    np.testing.assert_allclose(
        steady_state_gain_with_disturbance(dt, r, w, 1e-9)[:2],
        steady_state_gain(dt, r, w),
        rtol=1e-4,
    )


# -- the numbers of docs/robustness.md -----------------------------------------------
def test_a_heavier_tool_is_tracked_over_the_whole_square_with_the_estimation_only():
    on = run_case("tool_heavy")
    assert on["completed"] and on["rms_mm"] <= 2.0
    assert on["summary"]["plant_differs"] == {"effector_mass": [0.5, 0.6]}
    off = run_case("tool_heavy", disturbance_observer=False, duration=5.0)
    assert off["rms_mm"] > 50.0  # the paper's controller, 0.1 kg off: ~10 cm


@pytest.mark.parametrize(
    "name", ["tool_light", "drones_light", "drones_heavy", "offset_short", "offset_long"]
)
def test_parameter_errors_of_a_few_percent_stay_under_2_mm(name):
    row = run_case(name, duration=6.0)  # 3 s of square: the error acts from the start
    assert row["completed"] and row["rms_mm"] <= 2.0, row["rms_mm"]


def test_link_length_errors_stay_under_1_mm():
    for name in ("links_short", "links_long"):
        row = run_case(name, duration=6.0)
        assert row["completed"] and row["rms_mm"] <= 1.0, (name, row["rms_mm"])


def test_a_push_at_the_tool_is_rejected_within_2_s():
    row = run_case("push")  # the whole square: 10 s of it under the push
    assert row["completed"] and row["rms_mm"] <= 3.0
    assert row["recovery_s"] < 2.0
    off = run_case("push", disturbance_observer=False, duration=8.0)
    assert off["recovery_s"] == math.inf


def test_a_payload_picked_up_in_flight_is_carried():
    row = run_case("pickup")  # the whole square: 2 kg·m/s² from 6 s, 9 s of it in the window
    assert row["completed"] and row["rms_mm"] <= 3.0


@pytest.mark.parametrize("name", ["rotor_lag", "wind", "delay"])
def test_actuator_lag_wind_and_delay_complete(name):
    row = run_case(name, duration=7.0)
    assert row["completed"]
    if CASES[name].target_mm is not None:
        assert row["rms_mm"] <= CASES[name].target_mm, row["rms_mm"]


def test_recovery_time_measures_the_return_under_the_bound():
    class Run:
        t = np.arange(0.0, 3.0, 0.5)
        effector_error = np.array([0.0, 5e-3, 2e-3, 5e-4, 8e-4, 1e-4])

    assert recovery_time(Run, 0.5, 1e-3) == pytest.approx(1.0)


def test_a_mismatch_sweep_keeps_the_drawn_plants(tmp_path):
    result = sweep([1e-3], 2, mismatch=0.1, duration=4.5, out=tmp_path, progress=False)
    assert [r["status"] for r in result.runs] == ["ok", "ok"]
    row = next(r for r in read_runs(tmp_path / "runs.csv") if r["seed"] == 1)
    drawn = mismatched_params(flypar.RobotParams(), 0.1, seed=1)
    assert float(row["plant_effector_mass"]) == pytest.approx(drawn.effector_mass, rel=1e-12)
    assert 0.45 <= drawn.effector_mass <= 0.55 and drawn != flypar.RobotParams()
    assert (tmp_path / "mismatch.png").stat().st_size > 10_000
    assert mismatched_params(flypar.RobotParams(), 0.1, seed=1) == drawn  # seeded


# -- bad input ----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("fields", "name"),
    [
        ({"measurement_delay": -1}, "measurement_delay"),
        ({"measurement_delay": 1.5}, "measurement_delay"),
        ({"tool_force": (1.0, 2.0)}, "tool_force"),
        ({"tool_force": (1.0, float("nan"), 0.0)}, "tool_force"),
        ({"tool_force": "1,2,3"}, "tool_force"),
        ({"tool_force_period": 0.0}, "tool_force_period"),
        ({"wind_std": -0.3}, "wind_std"),
        ({"wind_correlation_time": 0.0}, "wind_correlation_time"),
        ({"wind_axes": "xw"}, "wind_axes"),
    ],
)
def test_bad_disturbances_are_named(fields, name):
    with pytest.raises(ParameterError) as info:
        flypar.Disturbances(**fields)
    assert info.value.field == name


def test_bad_mismatch_and_plant_params_are_named(tmp_path):
    for bad in (-0.1, 0.5, float("nan")):
        with pytest.raises(ParameterError, match="mismatch"):
            sweep([1e-3], 1, mismatch=bad, progress=False)
    with pytest.raises(ParameterError, match="plant_params"):
        flypar.simulate("stabilise", duration=0.01, plant_params=3.0)
    path = tmp_path / "plant.toml"
    path.write_text("effector_mass = -0.2\n")
    with pytest.raises(ParameterError, match="effector_mass"):
        flypar.simulate("stabilise", duration=0.01, plant_params=path)


@pytest.mark.parametrize(
    "flags",
    [
        ["--rotor-lag", "-0.02"],
        ["--tool-force", "1,2"],
        ["--tool-force", "1,x,2"],
        ["--delay", "-1"],
        ["--wind", "0.3"],
        ["--wind", "-1,0.5"],
        ["--wind-axes", "q"],
        ["--plant-params", "PLANT"],
    ],
)
def test_bad_disturbance_flags_get_the_usage_line(flags, tmp_path, capsys):
    plant = tmp_path / "plant.toml"
    plant.write_text("drone_mass = 0\n")
    flags = [str(plant) if f == "PLANT" else f for f in flags]
    out = tmp_path / "out"
    try:
        status = main(["square", "--duration", "0.01", "--out", str(out), *flags])
    except SystemExit as exc:  # argparse refuses the flag itself
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err
    assert "usage: flypar square" in err and "Traceback" not in err


def test_bad_mismatch_flag_gets_the_usage_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["sweep", "--mismatch", "0.5", "--out", str(tmp_path / "s")])
    assert info.value.code == 2
    assert "usage: flypar sweep" in capsys.readouterr().err


def test_a_run_that_diverges_under_a_disturbance_keeps_its_log():
    storm = flypar.Disturbances(wind_std=0.5, wind_axes="x")  # beyond the yaw authority
    with pytest.raises(DivergenceError) as info:
        flypar.simulate("square", disturbances=storm, duration=6.0)
    partial = info.value.result
    assert partial is not None and len(partial.t) > 100
    assert partial.summary["disturbances"] == {"wind_std": 0.5, "wind_axes": "x"}


def test_the_cli_flies_a_disturbed_plant(tmp_path, capsys):
    plant = tmp_path / "plant.toml"
    flypar.RobotParams(effector_mass=0.6).save(plant)
    out = tmp_path / "run"
    status = main(
        [
            "square",
            "--duration",
            "3.2",
            "--quiet",
            "--out",
            str(out),
            "--plant-params",
            str(plant),
            "--rotor-lag",
            "0.02",
            "--tool-force",
            "0,0.5,0",
            "--tool-force-start",
            "1",
            "--wind",
            "0.1,0.5",
            "--delay",
            "1",
        ]
    )
    assert status == 0, capsys.readouterr().err
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert summary["plant_differs"] == {"effector_mass": [0.5, 0.6]}
    assert summary["disturbances"]["tool_force"] == [0.0, 0.5, 0.0]
    assert summary["disturbance_observer"] is True
    log = np.load(out / "log.npz")
    assert log["external_forces"].shape == (3201, 3, 3)
    assert not np.array_equal(log["rotor_forces_applied"], log["rotor_forces"])


def test_errors_cross_process_pools():
    """A run that diverges in a worker process arrives whole (a pool needs to pickle it)."""
    import pickle

    storm = flypar.Disturbances(wind_std=0.5, wind_axes="x")
    with pytest.raises(DivergenceError) as info:
        flypar.simulate("square", disturbances=storm, duration=6.0)
    exc = info.value
    copy = pickle.loads(pickle.dumps(exc))
    assert (copy.time, copy.reason, str(copy)) == (exc.time, exc.reason, str(exc))
    assert np.array_equal(copy.result.q, exc.result.q)
    for error in (
        ParameterError("drone_mass", -1.0, "must be positive"),
        flypar.TrajectoryError("too fast", 1.0, 2.0),
        flypar.OutputError("out", "is a file"),
    ):
        copy = pickle.loads(pickle.dumps(error))
        assert type(copy) is type(error) and str(copy) == str(error)


def test_a_much_lighter_tool_does_not_make_the_pitch_oscillate():
    """A 0.3 kg tool (−40 %): fed back in the lateral loop, the tool's unexplained x
    acceleration (which follows θ̈ when the tool swings about the CoM) made the pitch
    oscillate and the square diverge at 6.6 s; the lateral loop keeps eq. (20)."""
    result = flypar.simulate("square", plant_params=flypar.RobotParams(effector_mass=0.3))
    assert result.summary["effector_error_mm"]["rms"] <= 2.0
    assert result.summary["lateral_x_mm"]["max"] < 3.0
