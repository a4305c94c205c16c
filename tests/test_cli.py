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
