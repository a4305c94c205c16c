"""A new user's first day: the model and the results are never silently wrong or lost,
a run is checked before it starts, and the documented snippets run as written."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import flypar
from flypar import (
    InputError,
    ModelMismatchError,
    OutputError,
    ParameterError,
    RobotParams,
    SchedulerError,
    TrajectoryError,
)
from flypar.cli import _join_negative_values, main
from flypar.robot.urdf import DEFAULT_URDF, urdf_string
from flypar.studies.sweep import sweep

ROOT = Path(__file__).resolve().parent.parent
START_Q_P = flypar.default_configuration()[list(flypar.Q_P)]


@pytest.fixture(scope="module")
def robot_d():
    return flypar.load_robot()


@pytest.fixture
def no_simulation(monkeypatch):
    """Make any simulation step fail loudly: a refusal must come before the run."""
    import flypar.sim

    class NoPlant:
        def __init__(self, *args, **kwargs):
            raise AssertionError("the run started: the refusal came too late")

    monkeypatch.setattr(flypar.sim.parts, "Plant", NoPlant)


def _link_length(robot: flypar.Robot) -> float:
    q9 = flypar.default_configuration()
    positions = robot.joint_positions(q9)
    return float(np.linalg.norm(positions["r1"] - positions["r3"]))


# -- the model is that of its parameters ---------------------------------------------
def test_a_rewritten_packaged_urdf_cannot_change_the_default_robot(tmp_path, monkeypatch, capsys):
    short = tmp_path / "short.toml"
    short.write_text("link_length = 0.1\n")
    before = DEFAULT_URDF.read_text()
    # `flypar urdf --params short.toml` without --out is refused and leaves the file alone
    assert main(["urdf", "--params", str(short)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: flypar urdf") and "--out" in err
    assert DEFAULT_URDF.read_text() == before
    # even if the packaged file held another robot, load_robot() builds the defaults' model
    corrupted = tmp_path / "flying_parallel_robot.urdf"
    corrupted.write_text(urdf_string(RobotParams(link_length=0.1)))
    import flypar.robot.urdf

    monkeypatch.setattr(flypar.robot.urdf, "DEFAULT_URDF", corrupted)
    robot = flypar.load_robot()
    assert _link_length(robot) == pytest.approx(0.6, abs=1e-12)
    assert robot.params.link_length == 0.6


def test_a_urdf_file_of_other_parameters_is_refused(tmp_path):
    path = tmp_path / "short.urdf"
    path.write_text(urdf_string(RobotParams(link_length=0.1)))
    with pytest.raises(ModelMismatchError, match="short.urdf is not the robot"):
        flypar.load_robot(RobotParams(), urdf=path)
    robot = flypar.load_robot(RobotParams(link_length=0.1), urdf=path)
    assert _link_length(robot) == pytest.approx(0.1, abs=1e-12)
    heavy = tmp_path / "heavy.urdf"
    heavy.write_text(urdf_string(RobotParams(effector_mass=0.6)))
    with pytest.raises(ModelMismatchError, match="mass"):
        flypar.load_robot(RobotParams(), urdf=heavy)


def test_the_urdf_command_writes_other_parameters_only_with_out(tmp_path):
    short = tmp_path / "short.toml"
    short.write_text("link_length = 0.1\n")
    out = tmp_path / "short.urdf"
    assert main(["urdf", "--params", str(short), "--out", str(out)]) == 0
    assert out.read_text() == urdf_string(RobotParams(link_length=0.1))


# -- results are never lost ------------------------------------------------------------
def test_out_pointing_at_a_file_is_refused_at_once(tmp_path, capsys, no_simulation):
    target = tmp_path / "a_file"
    target.write_text("")
    started = time.perf_counter()
    assert main(["square", "--out", str(target), "--quiet"]) == 2
    assert time.perf_counter() - started < 1.5
    err = capsys.readouterr().err
    assert err.startswith("usage: flypar square") and "is not a folder" in err


def test_a_folder_holding_a_run_is_refused_unless_overwrite(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["square", "--duration", "0.05", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    first = (out / "summary.json").read_text()
    # a second run (here one that would diverge at once) never replaces the first
    assert main([*argv[:-1], "--gain", "chain=40", "--quiet"]) == 2
    assert "already holds another run" in capsys.readouterr().err
    assert (out / "summary.json").read_text() == first
    assert main([*argv, "--overwrite", "--seed", "3"]) == 0
    assert json.loads((out / "summary.json").read_text())["seed"] == 3


def test_an_unreachable_scheduler_is_refused_before_the_sweep(tmp_path, capsys):
    import socket

    with socket.socket() as s:  # a port on which nothing listens
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    started = time.perf_counter()
    with pytest.raises(SchedulerError, match="no Dask scheduler answers"):
        sweep([1e-3], 1, scheduler=f"tcp://127.0.0.1:{port}", out=tmp_path / "s", progress=False)
    assert time.perf_counter() - started < 3.0
    assert not (tmp_path / "s").exists()
    argv = ["sweep", "--seeds", "1", "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "s")]) == 2
    assert capsys.readouterr().err.startswith("usage: flypar sweep")


def test_a_closed_pipe_ends_the_command_quietly(tmp_path):
    out = tmp_path / "piped"
    command = f"{sys.executable} -m flypar.cli square --duration 0.05 --out {out} | head -c 10"
    done = subprocess.run(command, shell=True, capture_output=True, text=True, timeout=120)
    assert "Traceback" not in done.stderr and "BrokenPipe" not in done.stderr, done.stderr
    assert (out / "summary.json").is_file() and (out / "log.npz").is_file()


def test_a_sweep_never_wipes_runs_csv_and_resumes(tmp_path, capsys):
    out = tmp_path / "sweep"
    first = sweep([1e-3], 2, duration=0.05, workers=1, out=out, progress=False)
    assert len(first.runs) == 2
    with pytest.raises(OutputError, match="already holds another run"):
        sweep([1e-3], 2, duration=0.05, workers=1, out=out, progress=False)
    with pytest.raises(OutputError, match="other options .*duration"):
        sweep([1e-3], 3, duration=0.06, workers=1, out=out, resume=True, progress=False)
    argv = ["sweep", "--noise", "1e-3", "--seeds", "3", "--duration", "0.05", "--out", str(out)]
    assert main([*argv, "--resume", "--workers", "1", "--quiet"]) == 0
    assert "resumed: 2 runs were already" in capsys.readouterr().out
    with (out / "runs.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert sorted(int(r["seed"]) for r in rows) == [0, 1, 2]
    assert all(float(r["duration_s"]) == pytest.approx(0.05) for r in rows)
    assert all(float(r["wall_s"]) > 0 for r in rows)
    # the resumed run is the same as a fresh one
    fresh = sweep([1e-3], [2], duration=0.05, workers=1, progress=False).runs[0]
    resumed = next(r for r in rows if r["seed"] == "2")
    assert float(resumed["effector_rms_mm"]) == fresh["effector_rms_mm"]


# -- a run is checked before it starts ----------------------------------------------------
def test_rotors_that_cannot_lift_the_robot_are_refused(tmp_path, no_simulation):
    with pytest.raises(ParameterError, match=r"at most 32.00 N, less than .* weight 38.79 N"):
        flypar.simulate("square", params=RobotParams(rotor_force_max=4.0))
    with pytest.raises(ParameterError, match=r"start pose .* needs 6.9\d N .* at most 5.50 N"):
        flypar.simulate("stabilise", params=RobotParams(rotor_force_max=5.5))


def test_the_hover_check_agrees_with_the_equilibrium(robot_d):
    forces = flypar.hover_equilibrium(robot_d, START_Q_P).rotor_forces
    just_enough = RobotParams(rotor_force_max=float(forces.max()) + 1e-6)
    flypar.sim.checks.check_flyable(flypar.load_robot(just_enough), START_Q_P[None, :])
    too_little = RobotParams(rotor_force_max=float(forces.max()) - 1e-3)
    with pytest.raises(ParameterError):
        flypar.sim.checks.check_flyable(flypar.load_robot(too_little), START_Q_P[None, :])


def test_flags_that_do_not_apply_are_refused(capsys):
    with pytest.raises(SystemExit) as info:
        main(["stabilise", "--te", "99"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: flypar stabilise") and "--te" in err
    with pytest.raises(SystemExit):
        main(["stabilise", "--help"])
    assert not re.search(r"--te\b", capsys.readouterr().out)


def test_a_run_shorter_than_its_window_says_which_window_it_used(robot_d):
    summary = flypar.simulate("square", duration=3.0, robot=robot_d).summary
    assert summary["window_s"] == [0.0, 3.0]
    assert "whole run" in summary["window_reason"] and "3–15 s" in summary["window_reason"]
    cut = flypar.simulate("square", duration=3.5, robot=robot_d).summary
    assert cut["window_s"] == [3.0, 3.5] and "cut at the run's end" in cut["window_reason"]
    table = flypar.sim.summary_table(cut)
    assert table.splitlines()[0].startswith("square (window 3–3.5 s: the trajectory's motion")


def test_a_custom_trajectory_sets_its_own_window(robot_d):
    target = START_Q_P + [0.05, 0.0, 0.0, 0.0]
    trajectory = flypar.Trajectory([START_Q_P, target], [1.0], start=2.0)
    result = flypar.simulate("stabilise", trajectory=trajectory, robot=robot_d)
    assert result.summary["window_s"] == [2.0, 3.0]
    assert result.summary["window_reason"] == "the trajectory's motion"
    assert result.t[-1] == pytest.approx(4.0)  # its end + 1 s
    assert result.summary["effector_error_mm"]["max"] < 5.0
    explicit = flypar.simulate(
        "stabilise", trajectory=trajectory, window=(0.5, 1.0), duration=1.0, robot=robot_d
    )
    assert explicit.summary["window_s"] == [0.5, 1.0]


@pytest.mark.parametrize(
    "waypoints, match",
    [
        ([[0.0, 1.5, 60.0, 60.0], [0.1, 1.5, 60.0, 60.0]], r"φ = 60 rad.*1.047 rad = 60°"),
        ([[0.0, 1.5, 1.047, 1.047], [0.0, 1.5, 1.047, 100.0]], r"q21 = 100 rad"),
        ([[0.3, 1.5, 1.047, 1.047], [0.3, 1.6, 1.047, 1.047]], r"first waypoint has y = 0.3 m"),
        ([[0.0, 1.5, 1.5, 1.047], [0.0, 1.5, 1.5, 1.047]], r"first waypoint has φ = 1.5 rad"),
    ],
)
def test_mistaken_trajectories_are_refused_with_value_and_unit(waypoints, match, no_simulation):
    trajectory = flypar.Trajectory(np.array(waypoints), [2.0])
    with pytest.raises(TrajectoryError, match=match):
        flypar.simulate("square", trajectory=trajectory)


def test_noise_out_of_range_is_refused(capsys, no_simulation):
    with pytest.raises(InputError, match="not a measurement noise"):
        flypar.simulate("square", noise=2.0)
    with pytest.raises(InputError, match="not a measurement noise"):
        sweep([1e-3, 2.0], 1, progress=False)
    for argv, message in (
        (["square", "--noise", "-1e-3"], "'-1e-3' must be a non-negative number"),
        (["sweep", "--noise", "1e-3,,2"], "empty entry"),
        (["sweep", "--noise", "1e-3,2"], "'2' is not a measurement noise"),
    ):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
        err = capsys.readouterr().err
        assert f"usage: flypar {argv[0]}" in err and message in err, err


def test_negative_values_reach_their_flag():
    assert _join_negative_values(["square", "--noise", "-1e-3", "--seed", "-2"]) == [
        "square",
        "--noise=-1e-3",
        "--seed=-2",
    ]
    assert _join_negative_values(["--noise=1e-3", "-h"]) == ["--noise=1e-3", "-h"]


def test_a_typo_in_a_toml_key_gets_a_suggestion(tmp_path, capsys):
    path = tmp_path / "typo.toml"
    path.write_text("link_lenght = 0.5\n")
    with pytest.raises(ParameterError, match="did you mean 'link_length'"):
        RobotParams.load(path)
    assert main(["square", "--params", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: flypar square") and "did you mean 'link_length'" in err
    gains = tmp_path / "gains.toml"
    gains.write_text("chian = 4.0\n")
    with pytest.raises(ParameterError, match="did you mean 'chain'"):
        flypar.Gains.load(gains)


# -- the user's own gains, trajectories and robots ---------------------------------------
def test_the_option_types_are_exported():
    for name in (
        "Gains",
        "ControllerSettings",
        "SensorSettings",
        "EstimatorSettings",
        "SimulationOptions",
        "Trajectory",
        "square",
        "hold",
        "ModelMismatchError",
        "OutputError",
        "SchedulerError",
    ):
        assert name in flypar.__all__ and hasattr(flypar, name), name


def test_templates_hold_every_field_with_its_unit(tmp_path, capsys):
    assert main(["params", "--template"]) == 0
    text = capsys.readouterr().out
    for f in RobotParams.__dataclass_fields__:
        assert re.search(rf"^{f} = ", text, re.M), f
    assert "# l, length of each passive link (m)." in text
    path = tmp_path / "robot.toml"
    path.write_text(text)
    assert RobotParams.load(path) == RobotParams()
    assert main(["gains", "--template"]) == 0
    text = capsys.readouterr().out
    assert "(rad/s)" in text
    path = tmp_path / "gains.toml"
    path.write_text(text.replace("chain = 3.0", "chain = 4.0"))
    assert flypar.Gains.load(path) == flypar.Gains(chain=4.0)
    # --template prints the defaults, so it does not combine with a file of one's own
    assert main(["params", "--template", "--params", str(tmp_path / "robot.toml")]) == 2
    assert main(["gains", "--template", "--gain", "chain=4"]) == 2
    assert "--template prints the defaults" in capsys.readouterr().err


def test_gains_from_toml_and_flags_reach_the_controller(tmp_path, monkeypatch):
    import flypar.sim

    seen = {}

    def fake_simulate(scenario, **kwargs):
        seen.update(kwargs)
        raise InputError("stop here")

    monkeypatch.setattr(flypar.sim, "simulate", fake_simulate)
    path = tmp_path / "gains.toml"
    path.write_text("chain = 4.0\nroll = 25.0\n")
    argv = ["square", "--gains", str(path), "--gain", "roll=30", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    assert seen["gains"] == flypar.Gains(chain=4.0, roll=30.0)


def test_version_and_progress_bar():
    done = subprocess.run(
        [sys.executable, "-m", "flypar.cli", "--version"], capture_output=True, text=True
    )
    assert done.stdout.strip() == f"flypar {flypar.__version__}"
    from flypar.cli import _progress, build_parser

    args = build_parser().parse_args(["square"])
    assert _progress(args) is False  # pytest's stderr is not a terminal


def test_summary_says_commanded_rotor_forces(robot_d):
    summary = flypar.simulate("square", duration=0.05, robot=robot_d).summary
    assert "commanded rotor forces" in flypar.sim.summary_table(summary)


# -- figures -------------------------------------------------------------------------------
def test_figures_in_every_format_and_dpi(tmp_path, robot_d):
    result = flypar.simulate("square", duration=3.3, robot=robot_d)
    paths = result.save(tmp_path, formats=("png", "pdf", "svg"), dpi=50)
    for name in ("fig5_rolls", "fig6_chain_errors", "fig7_path", "fig8_error_vs_rate"):
        for fmt in ("png", "pdf", "svg"):
            assert (tmp_path / f"{name}.{fmt}").stat().st_size > 1000, (name, fmt)
    assert paths["fig7_path"] == tmp_path / "fig7_path.png"
    import matplotlib.image

    assert matplotlib.image.imread(tmp_path / "fig5_rolls.png").shape[1] == 7 * 50


def test_fig7_magnifies_the_error_and_fig8_names_it(robot_d):
    from flypar.viz.plots import OBTAINED, figure_error_vs_rate, figure_path

    result = flypar.simulate("square", duration=4.0, robot=robot_d)
    fig = figure_path(result, robot_d)
    zoom = fig.axes[1]
    labels = [line.get_label() for line in zoom.get_lines()]
    magnified = next(label for label in labels if label.startswith("error × "))
    factor = float(magnified.split("× ")[1])
    window = (result.t >= 3.0) & (result.t <= 4.0)
    peak = np.abs(result.q[window, 1:3] - result.q_p_desired[window, :2]).max()
    assert 0.03 <= factor * peak <= 0.08
    obtained = next(line for line in fig.axes[0].get_lines() if line.get_label() == "obtained")
    assert obtained.get_color() == OBTAINED
    fig8 = figure_error_vs_rate(result)
    texts = [t.get_text() for ax in fig8.axes for t in ax.get_legend().get_texts()]
    assert "effector error" in texts and "dφ1/dt" in texts


def test_sweep_figure_marks_a_noise_level_without_success():
    from flypar.studies.sweep_tables import aggregate, markdown, sweep_figure

    runs = [
        {"noise": 1e-3, "seed": 0, "status": "ok", "effector_rms_mm": 0.5,
         "effector_max_mm": 1.0, "rotor_force_min_N": 2.0, "rotor_force_max_N": 8.0,
         "saturation_ticks": 1, "window": "3–15 s: the trajectory's motion"},
        {"noise": 5e-2, "seed": 0, "status": "diverged", "effector_rms_mm": 9.0,
         "effector_max_mm": 90.0, "rotor_force_min_N": 0.0, "rotor_force_max_N": 12.0,
         "saturation_ticks": 50, "window": ""},
    ]  # fmt: skip
    table = aggregate(runs)
    texts = [t.get_text() for t in sweep_figure(table).axes[0].texts]
    assert any("noise 0.05: no successful run (0/1)" in t for t in texts)
    md = markdown(table, runs)
    assert "| 0.05 | 0/1 | no successful run |" in md and "3–15 s" in md


# -- the documentation's snippets run as written -------------------------------------------
def _python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), re.S)


@pytest.mark.parametrize(
    "doc",
    [
        "README.md",
        "docs/custom.md",
        "docs/robustness.md",
        "docs/interaction.md",
        "docs/engine.md",
        "docs/autopilot.md",
    ],
)
def test_documented_snippets_run(doc, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    blocks = _python_blocks(ROOT / doc)
    assert blocks, f"{doc} has no Python snippet"
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, doc, "exec"), namespace)  # noqa: S102
    if doc == "README.md":  # the summary it shows is what `make run` prints today
        shown = (
            re.search(
                r"Its summary, as `make run` prints it.*?```\n(.*?)```",
                (ROOT / doc).read_text(),
                re.S,
            )
            .group(1)
            .splitlines()
        )
        printed = flypar.sim.summary_table(namespace["result"].summary).splitlines()
        assert shown[:-1] == printed[:-1] and shown[-1].startswith("wall time")


def test_no_document_cites_a_file_it_does_not_hold():
    for path in [ROOT / "README.md", *(ROOT / "docs").glob("*.md"), *ROOT.glob("flypar/*.py")]:
        assert "robot.md" not in path.read_text(), path
