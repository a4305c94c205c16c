"""The sweep's help, table and footer, the conditions it draws per run, and the
disturbances a run reports."""

from __future__ import annotations

import json
import re
from dataclasses import asdict

import pytest

import flypar
from flypar.cli import main
from flypar.errors import InputError, OutputError, ParameterError
from flypar.studies.sweep import Conditions, mismatched_params, read_runs, run_one, sweep
from flypar.studies.sweep_tables import (
    aggregate,
    conditions_markdown,
    conditions_table,
    markdown,
)


def _help(capsys, command: str) -> str:
    with pytest.raises(SystemExit):
        main([command, "--help"])
    return " ".join(capsys.readouterr().out.split())  # argparse's line breaks undone


def test_the_mismatch_help_says_plants_are_drawn_around_the_plant_params(capsys):
    text = _help(capsys, "sweep")
    mismatch = text[text.rindex("--mismatch X") : text.rindex("--seeds N")]  # not the usage
    assert "of the plant's (--plant-params; default the controller's, --params)" in mismatch


def test_a_mismatch_run_draws_its_plant_around_the_plant_params():
    plant = flypar.RobotParams(effector_mass=0.8, drone_mass=1.2)
    row = run_one(1e-3, 3, duration=0.01, plant_params=asdict(plant), mismatch=0.1)
    drawn = mismatched_params(plant, 0.1, seed=3)
    assert row["plant_effector_mass"] == pytest.approx(drawn.effector_mass, rel=1e-12)
    assert 0.72 <= row["plant_effector_mass"] <= 0.88  # around 0.8 kg, not the model's 0.5


def _row(seed, status, rms, forces, ticks, window, message="", duration=15.0):
    return {
        "noise": 1e-2,
        "seed": seed,
        "status": status,
        "effector_rms_mm": rms,
        "effector_max_mm": 2 * rms,
        "rotor_force_min_N": forces[0],
        "rotor_force_max_N": forces[1],
        "saturation_ticks": ticks,
        "window": window,
        "message": message,
        "duration_s": duration,
    }


MOTION = "3–15 s: the trajectory's motion"
STOPPED = "0–1.14 s: the whole run: it stopped at 1.14 s"


def test_clipped_ticks_and_forces_are_over_the_same_successful_runs():
    runs = [
        _row(0, "ok", 1.0, (2.0, 8.0), 3, MOTION),
        _row(1, "ok", 2.0, (1.5, 9.0), 4, MOTION),
        _row(2, "diverged", 900.0, (-40.0, 60.0), 500, STOPPED, "t = 1.1410 s: …", 1.14),
    ]
    (row,) = aggregate(runs)
    assert (row["succeeded"], row["runs"]) == (2, 3)
    assert (row["rotor_force_min_N"], row["rotor_force_max_N"]) == (1.5, 9.0)
    assert row["saturation_ticks"] == 7  # not 507: the diverged run is left out of both
    md = markdown([row], runs)
    assert "| 0.01 | 2/3 | 1.500 ± 0.707 | 3.000 ± 1.414 | 1.50 – 9.00 | 7 |" in md
    assert "Over the successful runs: clipped ticks over the whole run" in md
    failed = aggregate([runs[2]])
    assert failed[0]["saturation_ticks"] == 0
    assert "| 0.01 | 0/1 | no successful run | — | — | — |" in markdown(failed, [runs[2]])


def test_the_footer_gives_the_successful_runs_window_once_and_when_runs_diverged():
    runs = [
        _row(0, "ok", 1.0, (2.0, 8.0), 3, MOTION),
        _row(1, "diverged", 900.0, (-40.0, 60.0), 500, STOPPED, "t = 1.1410 s: it diverged", 1.14),
        _row(4, "error", float("nan"), (float("nan"),) * 2, 0, "", "parameter …"),
    ]
    footer = markdown(aggregate(runs), runs).split("\n\n", 1)[1].splitlines()
    assert footer == [
        "Over the successful runs: clipped ticks over the whole run, errors and commanded "
        "rotor forces over the window 3–15 s: the trajectory's motion.",
        "1 of 3 runs diverged: noise 0.01 seed 1 at t = 1.141 s.",
        "1 of 3 runs failed with an error: noise 0.01 seed 4.",
    ]


def test_a_sweep_with_a_diverged_run_prints_one_window(tmp_path, capsys):
    """Noise ±0.1 diverges within half a second; ±1e-3 completes the 1 s run."""
    out = tmp_path / "sweep"
    argv = ["sweep", "--noise", "1e-3,0.1", "--seeds", "1", "--duration", "1", "--workers", "1"]
    assert main([*argv, "--quiet", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    runs = {r["noise"]: r for r in read_runs(out / "runs.csv")}
    assert (runs[1e-3]["status"], runs[0.1]["status"]) == ("ok", "diverged")
    when = float(re.match(r"t = ([0-9.]+) s: ", runs[0.1]["message"]).group(1))
    assert 0.0 < when < 1.0
    footer = printed.split("\n\n", 1)[1].splitlines()
    assert footer[0] == (
        "Over the successful runs: clipped ticks over the whole run, errors and commanded "
        f"rotor forces over the window {runs[1e-3]['window']}."
    )
    assert runs[1e-3]["window"].startswith("0–1 s: the whole run")
    assert footer[1] == f"1 of 2 runs diverged: noise 0.1 seed 0 at t = {when:g} s."
    assert runs[0.1]["window"] not in printed  # the diverged run's own, cut window
    assert printed.count("window") == 1
    assert (out / "sweep.md").read_text() in printed


def test_a_square_too_fast_for_its_rolls_is_refused_before_any_run(tmp_path, capsys):
    """As ``flypar square --te 1.0`` is: no run of the sweep could fly it."""
    out = tmp_path / "sweep"
    argv = ["sweep", "--seeds", "2", "--te", "1.0", "--workers", "1", "--quiet"]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "usage: flypar sweep" in err and "the fastest edge time is t_e = 1.3" in err
    assert not (out / "runs.csv").exists()


def test_a_sweep_whose_every_run_failed_still_draws_its_figure(tmp_path):
    """All levels failed: the figure marks them rather than fail on its log scale."""
    from flypar.studies.sweep_tables import sweep_figure

    table = [{"noise": n, "succeeded": 0, "runs": 2} for n in (1e-3, 1e-2)]
    figure = sweep_figure(table)
    assert figure.axes[0].get_yscale() == "linear"
    assert len(figure.axes[0].texts) == 2  # one mark per failed level
    figure.savefig(tmp_path / "sweep.png")


# -- the disturbances a run reports ------------------------------------------------------
def test_wind_settings_without_wind_are_not_a_disturbance():
    calm = flypar.Disturbances(wind_axes="xyz", wind_correlation_time=2.0)
    assert calm.differences() == {} and not calm.any
    idle = flypar.Disturbances(tool_force_start=5.0, tool_force_period=1.0)
    assert idle.differences() == {} and not idle.any
    windy = flypar.Disturbances(wind_std=0.2, wind_axes="xyz")
    assert windy.differences() == {"wind_std": 0.2, "wind_axes": "xyz"} and windy.any
    push = flypar.Disturbances(tool_force=(0.0, 1.0, 0.0), tool_force_start=5.0)
    assert push.differences() == {"tool_force": [0.0, 1.0, 0.0], "tool_force_start": 5.0}


def test_wind_axes_without_wind_is_not_reported_by_the_command(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["stabilise", "--duration", "0.05", "--quiet", "--no-replay", "--format", "png"]
    assert main([*argv, "--wind-axes", "xyz", "--out", str(out)]) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    assert "disturbances" not in printed
    assert json.loads((out / "summary.json").read_text())["disturbances"] == {}


def test_a_sweep_with_wind_axes_only_records_no_disturbance(tmp_path):
    out = tmp_path / "sweep"
    sweep(
        [1e-3],
        1,
        duration=0.02,
        workers=1,
        disturbances=flypar.Disturbances(wind_axes="x"),
        out=out,
        progress=False,
    )
    assert json.loads((out / "sweep.json").read_text())["disturbances"] is None


# -- conditions drawn per run ------------------------------------------------------------
LAB_DAY = Conditions(
    rotor_lag=(0.02, 0.05),
    lag_error=0.2,
    wind=(0.0, 0.1),
    wind_time=0.5,
    wind_axes="xyz",
    delay=(0, 3),
    noise=(1e-3, 3e-3),
)


def test_conditions_are_drawn_within_their_ranges_and_seeded():
    draws = [LAB_DAY.draw(seed) for seed in range(8)]
    for d in draws:
        assert 0.02 <= d["rotor_lag"] <= 0.05
        assert 0.8 * d["rotor_lag"] <= d["model_lag"] <= 1.2 * d["rotor_lag"]
        assert 0.0 <= d["wind"] <= 0.1
        assert d["delay"] in (0, 1, 2, 3) and isinstance(d["delay"], int)
        assert 1e-3 <= d["noise"] <= 3e-3
    assert draws[0] == pytest.approx(  # the stream's own: fixed for a seed
        {
            "rotor_lag": 0.03737103229016395,
            "model_lag": 0.039797094978064655,
            "wind": 0.0037017195424686403,
            "delay": 0,
            "noise": 0.0013181535021020386,
        },
        rel=1e-12,
    )
    assert LAB_DAY.draw(0) == draws[0]  # same seed, same draws
    assert all(draws[1][k] != draws[0][k] for k in ("rotor_lag", "model_lag", "wind", "noise"))
    assert len({d["delay"] for d in draws}) > 1  # another seed, others
    # each condition on a stream of its own: drawing the wind alone gives the same wind
    assert Conditions(wind=(0.0, 0.1)).draw(5) == {"wind": draws[5]["wind"]}
    fixed = Conditions(rotor_lag=0.03, delay=2).draw(5)
    assert fixed == {"rotor_lag": 0.03, "model_lag": 0.03, "delay": 2}  # known exactly


def test_conditions_leave_the_noise_stream_alone():
    plain = run_one(2e-3, 4, duration=0.05)
    fixed = run_one(None, 4, duration=0.05, conditions=asdict(Conditions(noise=2e-3, delay=0)))
    assert fixed["effector_rms_mm"] == plain["effector_rms_mm"] > 0.0
    assert (fixed["noise"], fixed["delay_ticks"], fixed["wind_std_N"]) == (2e-3, 0, 0.0)


def test_a_mismatch_run_draws_its_plant_then_sets_its_lag():
    lag = Conditions(rotor_lag=(0.02, 0.05))
    row = run_one(1e-3, 3, duration=0.01, mismatch=0.1, conditions=asdict(lag))
    drawn = mismatched_params(flypar.RobotParams(), 0.1, seed=3)
    assert row["plant_effector_mass"] == pytest.approx(drawn.effector_mass, rel=1e-12)
    assert row["plant_rotor_lag_s"] == row["model_rotor_lag_s"] == lag.draw(3)["rotor_lag"]
    assert 0.02 <= row["plant_rotor_lag_s"] <= 0.05
    # the mismatch leaves the lag alone: seed 16's plant is the one docs/robustness.md names
    lagging = mismatched_params(flypar.RobotParams(rotor_time_constant=0.02), 0.1, seed=16)
    assert lagging.rotor_time_constant == 0.02
    assert lagging.joint_offset / 0.2 - 1.0 == pytest.approx(-0.0983, abs=1e-4)
    assert lagging.link_length / 0.6 - 1.0 == pytest.approx(0.0769, abs=1e-4)


def test_a_sweep_with_drawn_conditions_keeps_them_in_runs_csv_and_resumes(tmp_path, capsys):
    out = tmp_path / "lab"
    argv = ["sweep", "--seeds", "2", "--duration", "0.5", "--workers", "2", "--quiet"]
    argv += ["--rotor-lag", "0.02,0.05", "--lag-error", "0.2", "--wind", "0,0.1"]
    argv += ["--wind-axes", "xyz", "--delay", "0,3", "--noise-range", "1e-3,3e-3"]
    assert main([*argv, "--out", str(out)]) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    runs = {r["seed"]: r for r in read_runs(out / "runs.csv")}
    assert sorted(runs) == [0, 1]
    for seed, row in runs.items():
        d = LAB_DAY.draw(seed)
        assert row["status"] == "ok" and row["duration_s"] == pytest.approx(0.5)
        assert row["plant_rotor_lag_s"] == d["rotor_lag"]
        assert row["model_rotor_lag_s"] == d["model_lag"]
        assert (row["wind_std_N"], row["delay_ticks"], row["noise"]) == (
            d["wind"],
            d["delay"],
            d["noise"],
        )
    assert runs[1]["delay_ticks"] == 2 and runs[1]["wind_std_N"] == pytest.approx(0.0898, abs=1e-4)
    rms = [runs[s]["effector_rms_mm"] for s in (0, 1)]
    worst = max((0, 1), key=lambda s: runs[s]["effector_rms_mm"])
    assert f"| drawn | 2/2 | {sum(rms) / 2:.3f} ± " in printed
    assert f"| {max(rms):.3f} (seed {worst}) |" in printed
    assert "| 1 | 0.00281 | 38.5 | 37.8 | 0.0898 | 2 | ok |" in printed
    assert "plant rotor lag U(20, 50) ms" in printed and "along xyz" in printed
    assert (out / "conditions.png").stat().st_size > 10_000
    assert not (out / "sweep.png").exists()  # no noise grid to plot against
    table = (out / "sweep.csv").read_text().splitlines()
    assert table[1].startswith("drawn,2,2,1.0,")
    # the Python API asks the same sweep: resumed, only seed 2 runs
    again = sweep(
        None, 3, duration=0.5, workers=1, conditions=LAB_DAY, out=out, resume=True, progress=False
    )
    assert (again.skipped, len(again.runs), again.table[0]["runs"]) == (2, 3, 3)
    assert again.runs[2]["plant_rotor_lag_s"] == LAB_DAY.draw(2)["rotor_lag"]
    with pytest.raises(OutputError, match=r"other options \(conditions\)"):
        sweep(None, 3, duration=0.5, conditions=Conditions(noise=1e-3), out=out, resume=True)


def test_the_table_of_drawn_conditions_gives_the_worst_run_and_when_one_diverged():
    runs = [
        _row(0, "ok", 1.0, (2.0, 8.0), 3, MOTION) | {"plant_rotor_lag_s": 0.031},
        _row(1, "ok", 2.5, (1.5, 9.0), 4, MOTION) | {"plant_rotor_lag_s": 0.045},
        _row(2, "diverged", 900.0, (-40.0, 60.0), 500, STOPPED, "t = 1.1410 s: …", 1.14)
        | {"plant_rotor_lag_s": 0.049},
    ]
    (row,) = conditions_table(runs, noise_drawn=True)
    assert (row["noise"], row["succeeded"], row["runs"]) == ("drawn", 2, 3)
    assert (row["effector_rms_mm_worst"], row["worst_rms_seed"]) == (2.5, 1)
    assert (row["effector_max_mm_worst"], row["worst_max_seed"]) == (5.0, 1)
    md = conditions_markdown([row], runs, "plant rotor lag U(30, 50) ms", ["plant_rotor_lag_s"])
    assert "| drawn | 2/3 | 1.750 ± 1.061 | 2.500 (seed 1) | 3.500 ± 2.121 | 5.000 (seed 1) " in md
    assert "| 1 | 0.01 | 45 | ok | 2.500 | 5.000 | 4 |" in md
    assert "| 2 | 0.01 | 49 | diverged at t = 1.141 s | — | — | — |" in md
    assert "1 of 3 runs diverged: noise 0.01 seed 2 at t = 1.141 s." in md
    by_level = conditions_table(runs, noise_drawn=False)
    assert [r["noise"] for r in by_level] == [1e-2]


@pytest.mark.parametrize(
    ("fields", "name"),
    [
        ({"rotor_lag": (0.05, 0.02)}, "rotor_lag"),
        ({"rotor_lag": -0.01}, "rotor_lag"),
        ({"rotor_lag": "0.02"}, "rotor_lag"),
        ({"wind": (-0.1, 0.1)}, "wind"),
        ({"wind": (0.2, 0.1)}, "wind"),
        ({"delay": 1.5}, "delay"),
        ({"delay": (0, 2.5)}, "delay"),
        ({"delay": (3, 1)}, "delay"),
        ({"rotor_lag": 0.02, "lag_error": 1.0}, "lag_error"),
        ({"rotor_lag": 0.02, "lag_error": -0.1}, "lag_error"),
        ({"lag_error": 0.2}, "lag_error"),  # relative to a lag not drawn
        ({"noise": (1e-3, 0.2)}, "noise"),
        ({"wind_time": 0.0}, "wind_time"),
        ({"wind_axes": "xw"}, "wind_axes"),
    ],
)
def test_bad_conditions_are_named(fields, name):
    with pytest.raises(ParameterError) as info:
        Conditions(**fields)
    assert info.value.field == name


def test_a_sweep_refuses_conditions_that_another_option_sets():
    with pytest.raises(InputError, match="noise levels, or conditions"):
        sweep(None, 1, progress=False)
    with pytest.raises(InputError, match="noise levels or conditions.noise"):
        sweep([1e-3], 1, conditions=Conditions(noise=1e-3), progress=False)
    with pytest.raises(InputError, match="noise levels or conditions.noise"):
        sweep(None, 1, conditions=Conditions(wind=0.1), progress=False)
    windy = flypar.Disturbances(wind_std=0.2)
    with pytest.raises(InputError, match="conditions.wind draws what disturbances.wind_std = 0.2"):
        sweep([1e-3], 1, conditions=Conditions(wind=0.1), disturbances=windy, progress=False)
    with pytest.raises(InputError, match="must be a flypar.studies.sweep.Conditions"):
        sweep([1e-3], 1, conditions={"wind": 0.1}, progress=False)


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--rotor-lag", "0.05,0.02"], "its low end 0.05 is above its high end 0.02"),
        (["--rotor-lag", "-0.01"], "must be >= 0 (s)"),
        (["--wind", "0.2,0.1"], "its low end 0.2 is above its high end 0.1"),
        (["--delay", "1.5"], "not LO,HI or one value (whole numbers of ticks)"),
        (["--delay", "0,1,2"], "not LO,HI or one value"),
        (["--lag-error", "1"], "must be a fraction in [0, 1)"),
        (["--noise-range", "0.2"], "must be >= 0 and <= 0.1"),
        (["--noise", "1e-3", "--noise-range", "1e-3"], "not allowed with argument --noise"),
    ],
)
def test_bad_condition_flags_get_the_usage_line(flags, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["sweep", "--seeds", "1", "--out", str(tmp_path / "s"), *flags])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: flypar sweep") and f"argument {flags[-2]}" in err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "s").exists()


def test_a_lag_error_without_a_lag_is_refused_and_square_keeps_its_rotor_lag(tmp_path, capsys):
    assert main(["sweep", "--lag-error", "0.2", "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: flypar sweep") and "'lag_error' = 0.2" in err
    out = tmp_path / "square"
    argv = ["square", "--rotor-lag", "0.02", "--duration", "0.05", "--quiet", "--no-replay"]
    assert main([*argv, "--format", "png", "--out", str(out)]) == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["params"]["rotor_time_constant"] == 0.02
