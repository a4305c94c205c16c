"""The sweep's help, table and footer, and the disturbances a run reports."""

from __future__ import annotations

import json
import re
from dataclasses import asdict

import pytest

import flypar
from flypar.cli import main
from flypar.studies.sweep import mismatched_params, read_runs, run_one, sweep
from flypar.studies.sweep_tables import aggregate, markdown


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
