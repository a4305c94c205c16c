"""The replay page: written beside every run, self-contained, drawn by a real browser."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

import flypar
from flypar.cli import main
from flypar.viz.replay import FPS, html_page, load_run, record, write_replay

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def run():
    return flypar.simulate("stabilise", duration=1.0)


def test_the_page_is_self_contained(run, tmp_path):
    path = write_replay(run, tmp_path / "replay.html")
    page = path.read_text()
    assert page.count("<script") == 2  # the viewer inlined, then the commands
    assert "<script src" not in page and "<link" not in page
    commands = record(run)
    types = [c["type"] for c in commands]
    assert types.count("set_animation") == 1
    clips = next(c for c in commands if c["type"] == "set_animation")["animations"]
    # every moving node has one key per frame: 30 per second of simulated time
    keys = clips[0]["clip"]["tracks"][0]["keys"]
    assert len(keys) == int(round(run.t[-1] * FPS)) + 1
    meshes = [c for c in commands if c["type"] == "set_object" and "drone" in c["path"]]
    assert meshes and all("resources" in json.dumps(c) or "data" in json.dumps(c) for c in meshes)


def test_every_run_writes_its_page_unless_asked_not_to(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["stabilise", "--duration", "0.5", "--quiet", "--out", str(out)]) == 0
    assert (out / "replay.html").stat().st_size > 500_000
    bare = tmp_path / "bare"
    assert (
        main(["stabilise", "--duration", "0.5", "--quiet", "--no-replay", "--out", str(bare)]) == 0
    )
    assert not (bare / "replay.html").exists()
    assert main(["replay", str(bare)]) == 0
    assert (bare / "replay.html").is_file()
    assert "open it in a browser" in capsys.readouterr().out


def test_a_run_folder_reads_back_with_its_robot_and_walls(tmp_path):
    result = flypar.simulate(
        "stabilise",
        duration=0.3,
        params=flypar.RobotParams(effector_mass=0.6),
        environment=[flypar.Wall(point=(0.0, 2.0, 0.0), normal=(0.0, -1.0, 0.0), top=1.0)],
    )
    result.save(tmp_path, figures=False, replay=False)
    back = load_run(tmp_path)
    assert back.params == result.params
    assert back.options.environment == result.options.environment
    assert np.array_equal(back.q, result.q)


def test_a_folder_without_a_log_is_refused(tmp_path, capsys):
    with pytest.raises(flypar.InputError, match="no log.npz"):
        load_run(tmp_path)
    assert main(["replay", str(tmp_path)]) == 2
    assert "usage: flypar replay" in capsys.readouterr().err


def _chromium(args: list[str], timeout: float = 90.0) -> subprocess.CompletedProcess:
    command = [
        CHROMIUM,
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--host-resolver-rules=MAP * ~NOTFOUND",  # never the network
        "--window-size=800,600",
        "--virtual-time-budget=5000",
        *args,
    ]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout, check=False)


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium: `make test` installs Debian's package")
def test_a_real_browser_draws_the_robot_without_a_javascript_error(run, tmp_path):
    import matplotlib.image

    page = write_replay(run, tmp_path / "replay.html").read_text()
    # the same page, camera and grid included, with nothing drawn in the scene
    empty = html_page([c for c in record(run) if c["type"] != "set_object"])
    # a copy of each page that shows its JavaScript errors in the title
    watch = (
        "<script>window.addEventListener('error', e => { document.title = "
        "'JS ERROR: ' + e.message; });"
        "const logged = console.error; console.error = (...a) => { document.title = "
        "'JS ERROR: ' + a.join(' '); logged(...a); };</script>"
    )
    shots = {}
    for name, html in (("robot", page), ("empty", empty)):
        path = tmp_path / f"{name}.html"
        path.write_text(html.replace("<head>", "<head>" + watch, 1))
        dom = _chromium(["--dump-dom", path.as_uri()])
        assert dom.returncode == 0, dom.stderr[-2000:]
        assert "<title>flypar replay</title>" in dom.stdout, "a JavaScript error, or no page"
        shot = tmp_path / f"{name}.png"
        done = _chromium([f"--screenshot={shot}", path.as_uri()])
        assert done.returncode == 0 and shot.is_file(), done.stderr[-2000:]
        shots[name] = matplotlib.image.imread(shot)[..., :3]
    difference = np.abs(shots["robot"] - shots["empty"]).max(axis=2)
    height, width = difference.shape
    middle = difference[height // 4 : 3 * height // 4, width // 4 : 3 * width // 4]
    # the robot is drawn where the camera looks: the middle of the view
    assert np.count_nonzero(middle > 0.1) > 2000
