"""The flypar command: the main job's files, and bad input as usage + exit status 2."""

from __future__ import annotations

import pytest

from flypar.cli import main


def test_model_command_writes_the_picture(tmp_path, capsys):
    assert main(["model", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "nv = 15" in out and "default pose" in out
    picture = tmp_path / "default_pose.png"
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_params_file_exits_2_with_usage(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("link_length = -1\n")
    assert main(["model", "--params", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: flypar") and "'link_length' = -1" in err


def test_unknown_command_exits_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(["fly-to-the-moon"])
    assert info.value.code == 2
    assert "usage: flypar" in capsys.readouterr().err


def test_an_abbreviated_flag_is_refused_not_guessed(capsys):
    """``sweep --seed 3`` once ran as ``--seeds 3``: argparse's prefix matching is off."""
    with pytest.raises(SystemExit) as info:
        main(["sweep", "--seed", "3"])
    assert info.value.code == 2
    assert "unrecognized arguments: --seed" in capsys.readouterr().err


def test_files_are_written_into_folders_that_do_not_exist_yet(tmp_path):
    path = tmp_path / "new" / "folder" / "robot.xml"
    assert main(["mjcf", "--boxes", "--out", str(path)]) == 0
    assert path.read_text().startswith("<mujoco")


def test_load_robot_reads_a_params_file_and_names_a_missing_one(tmp_path):
    import flypar

    params = tmp_path / "robot.toml"
    params.write_text("effector_mass = 0.3\n")
    assert flypar.load_robot(params).params.effector_mass == 0.3
    assert flypar.load_robot(str(params)).params.effector_mass == 0.3
    with pytest.raises(flypar.ParameterError, match="cannot be read"):
        flypar.load_robot(tmp_path / "missing.toml")


def test_an_output_path_that_cannot_be_written_exits_2_with_usage(tmp_path, capsys):
    folder = tmp_path / "a folder"
    folder.mkdir()
    assert main(["urdf", "--out", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: flypar urdf") and "Is a directory" in err


def test_replay_names_a_missing_folder_and_a_broken_summary(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "nothing")]) == 2
    assert "is not a folder" in capsys.readouterr().err
    run = tmp_path / "run"
    assert main(["stabilise", "--duration", "0.05", "--out", str(run), "--no-replay"]) == 0
    assert "a hold's summary covers its last 1 s" in capsys.readouterr().out
    (run / "summary.json").write_text("{ not json")
    assert main(["replay", str(run)]) == 2
    assert "is not a run's summary (not JSON" in capsys.readouterr().err


def test_serving_stops_meshcats_server_when_it_ends(monkeypatch, capsys):
    """SIGTERM reaches flypar alone: the server Meshcat started must not outlive it."""
    import time
    import types

    import flypar.viz.replay
    from flypar.cli import _serve

    class Server:
        terminated = False

        def poll(self):
            return 0 if self.terminated else None

        def terminate(self):
            self.terminated = True

        def wait(self, timeout):
            return 0

    server = Server()
    viewer = types.SimpleNamespace(url=lambda: "http://127.0.0.1:7000/static/", window=None)
    viewer.window = types.SimpleNamespace(server_proc=server)
    monkeypatch.setattr(flypar.viz.replay, "serve", lambda run: viewer)

    def interrupted(seconds):
        raise KeyboardInterrupt  # what the SIGTERM handler raises, as Ctrl-C does

    monkeypatch.setattr(time, "sleep", interrupted)
    _serve(run=None)
    assert server.terminated and "stopped" in capsys.readouterr().out
