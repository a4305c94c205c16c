"""Reliability: bad input, unsafe trajectories, divergence, determinism, robustness sweeps."""

from __future__ import annotations

import json
import socket

import numpy as np
import pytest

import flypar
from flypar import InputError, ParameterError, RobotParams
from flypar.cli import main
from flypar.control.cascade import CascadeController, Gains
from flypar.control.trajectory import Trajectory
from flypar.errors import DivergenceError, TrajectoryError
from flypar.robot import dynamics as dyn
from flypar.robot.allocation import rotor_forces_to_wrenches, wrenches_to_rotor_forces
from flypar.studies.sweep import sweep

START = flypar.default_configuration()


@pytest.fixture(scope="module")
def robot_r():
    return flypar.load_robot()


# -- parameters -------------------------------------------------------------
BAD_TOML = {
    "syntax": ("link_length = = 0.6\n", "file", "not valid TOML"),
    "unknown key": ("arm_lenght = 0.25\n", "arm_lenght", "unknown key"),
    "wrong type": ('drone_mass = "heavy"\n', "drone_mass", "must be a number"),
    "impossible value": ("joint_offset = 0.3\n", "joint_offset", "arm_length"),
    "negative mass": ("link_mass = -0.25\n", "link_mass", "positive"),
}


@pytest.mark.parametrize("case", sorted(BAD_TOML))
def test_bad_params_file_through_the_api(tmp_path, case):
    text, field, reason = BAD_TOML[case]
    path = tmp_path / "robot.toml"
    path.write_text(text)
    with pytest.raises(ParameterError, match=reason) as info:
        flypar.simulate("square", params=path, duration=0.01)
    assert info.value.field == field


@pytest.mark.parametrize("case", sorted(BAD_TOML) + ["missing file"])
def test_bad_params_file_through_the_cli(tmp_path, capsys, case):
    path = tmp_path / "robot.toml"
    if case != "missing file":
        path.write_text(BAD_TOML[case][0])
    code = main(["square", "--params", str(path), "--duration", "0.01", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("usage: flypar")
    field = "file" if case == "missing file" else BAD_TOML[case][1]
    assert repr(field) in err and "Traceback" not in err


# -- arrays -----------------------------------------------------------------
def _public_calls(robot):
    controller = CascadeController(robot)
    plant = flypar.Plant(robot)
    z4 = np.zeros(4)
    return {
        "to_pinocchio": lambda x: robot.to_pinocchio(x),
        "velocity_map": lambda x: robot.velocity_map(x),
        "joint_positions": lambda x: robot.joint_positions(x),
        "drone_jacobian": lambda x: robot.drone_jacobian(x),
        "chain_jacobian": lambda x: robot.chain_jacobian(x),
        "mass_matrix": lambda x: robot.mass_matrix(x),
        "nonlinear_effects": lambda x: robot.nonlinear_effects(x, np.zeros(9)),
        "full_dynamics": lambda x: robot.full_dynamics(START, x),
        "passive_chain_model": lambda x: robot.passive_chain_model(x, np.zeros(9)),
        "center_of_mass": lambda x: dyn.center_of_mass(robot, x),
        "singularity_margin": lambda x: robot.singularity_margin(x),
        "plant.reset": lambda x: plant.reset(x),
        "controller.step": lambda x: controller.step(x, np.zeros(9), z4, z4, z4),
    }


@pytest.mark.parametrize(
    "name",
    [
        "to_pinocchio",
        "velocity_map",
        "joint_positions",
        "drone_jacobian",
        "chain_jacobian",
        "mass_matrix",
        "nonlinear_effects",
        "full_dynamics",
        "passive_chain_model",
        "center_of_mass",
        "singularity_margin",
        "plant.reset",
        "controller.step",
    ],
)
@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (np.zeros(7), r"must have shape \(9,\), got shape \(7,\)"),
        (np.zeros((9, 1)), r"must have shape \(9,\)"),
        (np.array([0, 0, 1.5, 0, 0, 1, np.nan, 0, 0]), r"\[6\] is nan"),
        (np.array([0, 0, 1.5, 0, 0, 1, 1, np.inf, 0]), r"\[7\] is inf"),
    ],
)
def test_bad_arrays_get_a_named_error(robot_r, name, bad, message):
    call = _public_calls(robot_r)[name]
    with pytest.raises(InputError, match=message):
        call(bad)


def test_bad_arrays_in_allocation_and_plant(robot_r):
    p = robot_r.params
    with pytest.raises(InputError, match=r"rotor_forces must have shape \(8,\)"):
        rotor_forces_to_wrenches(p, np.zeros(6))
    with pytest.raises(InputError, match=r"torques\[2\] is nan"):
        wrenches_to_rotor_forces(p, [1.0, 1.0], [0, 0, np.nan, 0, 0, 0])
    with pytest.raises(InputError, match=r"q_p must have shape \(4,\)"):
        flypar.hover_equilibrium(robot_r, np.zeros(3))
    with pytest.raises(InputError, match=r"rotor_forces\[0\] is inf"):
        flypar.Plant(robot_r).step([np.inf] + [0.0] * 7)


# -- unsafe trajectories -------------------------------------------------------
def _through(q_p_end, t_e=1.0):
    q_p0 = START[[1, 2, 5, 6]]
    return Trajectory(np.array([q_p0, q_p_end, q_p0]), np.array([t_e, t_e]), start=0.5)


def test_trajectory_through_the_singularity_is_refused_before_the_run(robot_r):
    trajectory = _through([0.0, 1.5, np.radians(0.5), np.radians(179.0)])  # links aligned
    with pytest.raises(TrajectoryError, match=r"q21 = .* singular band") as info:
        flypar.simulate("square", trajectory=trajectory, duration=3.0, robot=robot_r)
    assert 0.5 < info.value.time < 1.5 and info.value.value < 0.05
    assert f"t = {info.value.time:.3f} s" in str(info.value)


def test_trajectory_with_colliding_drones_is_refused(robot_r):
    trajectory = _through([0.0, 1.5, np.radians(85.0), np.radians(8.0)])
    with pytest.raises(TrajectoryError, match=r"drones would be 0\.\d+ m apart") as info:
        flypar.simulate("square", trajectory=trajectory, duration=3.0, robot=robot_r)
    assert info.value.value < 2 * robot_r.params.arm_length


# -- the command line ---------------------------------------------------------
@pytest.mark.parametrize(
    "argv",
    [
        ["square", "--te", "fast"],
        ["square", "--te", "-3"],
        ["square", "--noise", "-1e-3"],
        ["square", "--seed", "one"],
        ["stabilise", "--duration", "0"],
        ["square", "--wobble"],
        ["sweep", "--seeds", "0"],
        ["sweep", "--noise", "1e-3,loud"],
        ["fly"],
        [],
    ],
)
def test_bad_flags_give_the_usage_and_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "usage: flypar" in err and "Traceback" not in err


# -- divergence ------------------------------------------------------------------
def test_divergence_stops_the_run_and_keeps_the_log(robot_r, tmp_path):
    with pytest.raises(DivergenceError) as info:
        flypar.simulate("stabilise", gains=Gains(chain=30.0, roll=2.0), robot=robot_r)
    error = info.value
    assert error.reason in {"singularity", "tracking_error", "nan"}
    partial = error.result
    assert 0.1 < partial.t[-1] < 6.0 and error.time == pytest.approx(partial.t[-1] + 1e-3)
    assert partial.summary["diverged"]["reason"] == error.reason
    assert np.all(np.isfinite(partial.q)) and len(partial.q) == len(partial.t)
    paths = partial.save(tmp_path)
    assert json.loads(paths["summary"].read_text())["diverged"]["time_s"] == error.time


def test_divergence_through_the_cli_writes_the_partial_log(tmp_path, capsys):
    out = tmp_path / "run"
    unstable = ["--gain", "chain=30", "--gain", "roll=2"]  # an attitude loop too slow
    assert main(["stabilise", *unstable, "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "diverged" in err and "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["diverged"]["time_s"] > 0
    assert np.load(out / "log.npz")["q"].shape[0] == int(round(summary["diverged"]["time_s"] * 1e3))


def test_tracking_error_bound(robot_r):
    with pytest.raises(DivergenceError, match="effector error .* exceeds the bound 0.005 m"):
        flypar.simulate("stabilise", divergence_bound=0.005, robot=robot_r)


# -- determinism -----------------------------------------------------------------
def test_same_seed_same_log_and_different_seeds_differ(robot_r):
    a = flypar.simulate("square", duration=0.4, seed=7, robot=robot_r)
    b = flypar.simulate("square", duration=0.4, seed=7, robot=robot_r)
    c = flypar.simulate("square", duration=0.4, seed=8, robot=robot_r)
    for name, column in a.arrays().items():
        assert np.array_equal(column, b.arrays()[name]), name
    assert not np.array_equal(a.q_measured, c.q_measured)
    assert not np.array_equal(a.q, c.q)


# -- sweeps ----------------------------------------------------------------------
def test_small_sweep_locally(tmp_path):
    result = sweep([1e-3, 1e-2], 2, duration=0.2, workers=2, out=tmp_path, progress=False)
    assert not result.interrupted and len(result.runs) == 4
    assert [row["noise"] for row in result.table] == [1e-3, 1e-2]
    assert all(row["success_rate"] == 1.0 for row in result.table)
    for name in ("runs.csv", "sweep.csv", "sweep.md", "sweep.png"):
        assert (tmp_path / name).is_file()
    assert "| 0.001 | 2/2 |" in (tmp_path / "sweep.md").read_text()
    # each run is the simulation itself
    summary = flypar.simulate("square", noise=1e-2, seed=1, duration=0.2).summary
    run = next(r for r in result.runs if r["noise"] == 1e-2 and r["seed"] == 1)
    assert run["effector_rms_mm"] == summary["effector_error_mm"]["rms"]


def _loopback_available() -> bool:
    try:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
        return True
    except OSError:
        return False


@pytest.mark.skipif(not _loopback_available(), reason="no loopback socket can be opened")
def test_small_sweep_on_a_loopback_dask_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        result = sweep(
            [1e-3, 1e-2],
            2,
            duration=0.2,
            scheduler=cluster.scheduler_address,
            out=tmp_path,
            progress=False,
        )
    assert len(result.runs) == 4 and all(r["status"] == "ok" for r in result.runs)
    local = sweep([1e-3], [0], duration=0.2, workers=1, progress=False)
    dask_run = next(r for r in result.runs if r["noise"] == 1e-3 and r["seed"] == 0)
    assert dask_run["effector_rms_mm"] == local.runs[0]["effector_rms_mm"]


def test_an_interrupted_sweep_keeps_what_it_finished(tmp_path, monkeypatch):
    import flypar.studies.sweep as sweep_module

    real = sweep_module.as_completed

    def interrupted_after_one(futures):
        iterator = real(futures)
        yield next(iterator)
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_module, "as_completed", interrupted_after_one)
    result = sweep([1e-3], 3, duration=0.05, workers=1, out=tmp_path, progress=False)
    assert result.interrupted and len(result.runs) == 1
    assert len((tmp_path / "runs.csv").read_text().strip().splitlines()) == 2  # header + 1
    assert result.table[0]["runs"] == 1


def test_sweep_rejects_bad_input():
    with pytest.raises(InputError, match="noise"):
        sweep([-1.0], 1, progress=False)
    with pytest.raises(InputError, match="seed"):
        sweep([1e-3], [], progress=False)


def test_robot_params_round_trip_through_a_sweep(tmp_path):
    params = RobotParams(link_mass=0.3)
    result = sweep([1e-3], [0], duration=0.05, params=params, workers=1, progress=False)
    assert result.runs[0]["status"] == "ok"


def test_a_nan_in_the_plant_stops_the_run_with_the_log_up_to_it(robot_r, monkeypatch):
    from flypar.world.plant import Plant

    real_advance = Plant._advance
    calls = {"n": 0}

    def advance_then_nan(self, h, wrenches, external):
        calls["n"] += 1
        if calls["n"] == 250:
            self._v = self._v * np.nan  # a state gone bad, as a singular solve would leave it
            self._q = self._q * np.nan
            raise flypar.SimulationError("the plant's state became NaN or infinite", self.time)
        real_advance(self, h, wrenches, external)

    monkeypatch.setattr(Plant, "_advance", advance_then_nan)  # the reference's plant
    with pytest.raises(DivergenceError, match="NaN") as info:
        flypar.simulate("stabilise", duration=1.0, robot=robot_r, engine="python")
    partial = info.value.result
    assert info.value.reason == "nan" and info.value.time == pytest.approx(0.25)
    assert len(partial.t) == 250 and partial.t[-1] == pytest.approx(0.249)
    assert np.all(np.isfinite(partial.q)) and np.all(partial.rotor_forces[-1] > 0)


# -- where results go, and a loop of one's own ----------------------------------------
def test_save_refuses_a_folder_that_holds_another_run_unless_overwrite(robot_r, tmp_path):
    first = flypar.simulate("stabilise", duration=0.05, robot=robot_r)
    second = flypar.simulate("stabilise", duration=0.1, robot=robot_r)
    first.save(tmp_path, replay=False)
    figures = sorted(p.name for p in tmp_path.glob("fig*.png"))
    with pytest.raises(flypar.OutputError, match="already holds another run"):
        second.save(tmp_path, replay=False)
    assert sorted(p.name for p in tmp_path.glob("fig*.png")) == figures  # nothing touched
    assert json.loads((tmp_path / "summary.json").read_text())["duration_s"] == 0.05
    second.save(tmp_path, replay=False, overwrite=True)
    assert json.loads((tmp_path / "summary.json").read_text())["duration_s"] == 0.1
    with pytest.raises(flypar.OutputError, match="not a folder"):
        first.save(tmp_path / "summary.json")


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_a_loop_built_in_public_steps_as_simulate_runs(robot_r, engine):
    loop = flypar.build_loop("square", duration=0.05, robot=robot_r, engine=engine)
    assert isinstance(loop, flypar.SimulationLoop) and loop.k == 0 and not loop.done
    while not loop.done:
        assert loop.step() is None
    assert loop.k == 51
    stepped = loop.result()
    whole = flypar.simulate("square", duration=0.05, robot=robot_r, engine=engine)
    for name, column in whole.arrays().items():
        assert np.array_equal(column, stepped.arrays()[name]), name
    with pytest.raises(flypar.SimulationError, match="the run has ended .* no step after it"):
        loop.step()
    assert loop.k == 51
    chunked = flypar.build_loop("square", duration=0.05, robot=robot_r, engine=engine)
    assert chunked.run(20) is None and chunked.k == 20 and not chunked.done
    assert chunked.run(1000) is None and chunked.k == 51 and chunked.done  # stops at the end
    for name, column in whole.arrays().items():
        assert np.array_equal(column, chunked.result().arrays()[name]), name
    for bad in (0, -3, 2.5, True):
        with pytest.raises(InputError, match="positive number of control periods"):
            flypar.build_loop("stabilise", duration=0.01, robot=robot_r).run(bad)


def test_a_failed_loop_refuses_another_step(robot_r):
    loop = flypar.build_loop("stabilise", divergence_bound=0.005, robot=robot_r)
    failure = None
    while not loop.done:
        failure = loop.step()
    assert failure is not None and failure[2] == "tracking_error"
    with pytest.raises(flypar.SimulationError, match="the run has failed"):
        loop.step()
    with pytest.raises(DivergenceError):
        loop.result()


#: Rotors lagging 50 ms that the controller is not told of (docs/robustness.md).
UNTOLD_LAG = flypar.RobotParams(rotor_time_constant=0.05)


def test_a_square_the_rotors_cannot_fly_says_which_rotor_gave_out(robot_r):
    """Rotors lagging 50 ms, untold: the cascade asks for more than the rotors have, then
    diverges (at 0.6 s)."""
    with pytest.raises(DivergenceError, match="the rotor limits gave out") as info:
        flypar.simulate("square", robot=robot_r, plant_params=UNTOLD_LAG)
    cause = info.value.result.summary["diverged"]["cause"]
    assert cause["cause"] == "rotor_limits" and 0.0 <= cause["start_s"] < info.value.time < 1.0
    worst = cause["worst"]
    assert worst["rotor"] == flypar.sim.rotor_name(worst["index"])
    assert worst["limit_N"] in (0.0, 12.0) and abs(worst["commanded_N"] - worst["limit_N"]) > 10
    assert worst["rotor"] in str(info.value) and f"{worst['commanded_N']:.1f} N" in str(info.value)


def test_a_square_too_fast_for_the_rolls_is_refused_before_it_flies(robot_r):
    """t_e = 1.0 s: no roll of drone 1 balances its centrifugal force at 3.31 s (ratio 1.93;
    docs/agility.md), which no controller flies; the paper's shapes allow t_e = 1.307 s."""
    with pytest.raises(TrajectoryError, match="drones' rolls cannot produce") as info:
        flypar.simulate("square", t_e=1.0, robot=robot_r)
    message = str(info.value)
    assert info.value.time == pytest.approx(3.314, abs=2e-3)
    assert info.value.value == pytest.approx(1.93, abs=0.01)
    assert "drone 1's roll reverses" in message and "t_e = 1.307 s" in message
    assert "--plan" in message


def test_a_square_that_flies_at_its_limits_reports_its_worst_rotor(robot_r):
    paper = flypar.ControllerSettings(attitude_feedforward="measured")  # eq. (25)'s rolls
    result = flypar.simulate("square", t_e=1.35, robot=robot_r, controller=paper)
    sat = result.summary["saturation"]
    assert sat["ticks_in_window"] > 0
    worst = sat["worst"]
    k = int(round(worst["time_s"] / 1e-3))
    assert result.rotor_forces_commanded[k, worst["index"]] == worst["commanded_N"]
    assert abs(worst["commanded_N"] - worst["limit_N"]) == pytest.approx(sat["worst_excess_N"])
    line = f"worst: {worst['rotor']} asked {worst['commanded_N']:.3f} N at {worst['time_s']:.3f} s"
    assert line in flypar.sim.summary_table(result.summary)


def test_a_square_driven_into_the_singular_band_says_so(robot_r):
    with pytest.raises(DivergenceError, match="singular band") as info:  # at 11.7 s
        flypar.simulate(
            "square", robot=robot_r, plant_params=flypar.RobotParams(rotor_time_constant=0.03)
        )
    cause = info.value.result.summary["diverged"]["cause"]
    assert 0.05 <= cause["margin"] < 0.052 and cause["cause"] == "rotor_limits"
