"""Each benchmark script runs on a tiny count (so that it cannot rot); no timing is asserted."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))

import control_tick  # noqa: E402
import plant_accuracy  # noqa: E402
import plant_step  # noqa: E402
import scenario  # noqa: E402
import stepping  # noqa: E402


def test_control_tick(tmp_path):
    figures = control_tick.run(ticks=20, out=tmp_path, quiet=True)
    stages = figures["engines"]["python"]["stages"]
    assert figures["ticks"] == 20 and set(stages) >= {"chain loop", "filters"}
    saved = json.loads((tmp_path / "control_tick.json").read_text())
    assert saved["machine"]["pinocchio"] and saved["floor_us"] > 0
    for engine in ("compiled", "python"):
        assert saved["engines"][engine]["median_us"] > 0
    assert saved["engines"]["compiled"]["in_kernel"]["median_us"] > 0


def test_plant_step(tmp_path):
    figures = plant_step.run(steps=5, accuracy_duration=0.005, out=tmp_path, quiet=True)
    assert len(figures["schemes"]) == 12
    saved = json.loads((tmp_path / "plant_step.json").read_text())
    for engine in ("compiled", "python"):
        assert saved["engines"][engine]["median_us_per_ms"] > 0


def test_plant_accuracy_prints_a_table(capsys):
    rows = plant_accuracy.run(0.003, substeps=(1,), schemes=("rk4", "euler"))
    assert [r["scheme"] for r in rows] == ["rk4", "euler"]
    assert "| rk4 | 1 |" in capsys.readouterr().out


@pytest.mark.parametrize("with_profile", [False, True])
def test_scenario(tmp_path, with_profile):
    figures = scenario.run(duration=0.02, out=tmp_path, quiet=True, with_profile=with_profile)
    assert figures["simulated_s"] == pytest.approx(0.02)
    assert ("profile" in figures) == with_profile
    saved = json.loads((tmp_path / "scenario.json").read_text())
    for engine in ("compiled", "python"):
        assert saved["engines"][engine]["real_time_factor"] > 0


def test_stepping(tmp_path):
    figures = stepping.run(duration=0.05, repeats=1, robots=(2,), out=tmp_path, quiet=True)
    saved = json.loads((tmp_path / "stepping.json").read_text())
    assert saved["loop_step_ticks_per_s"] > 0 and saved["env_ticks_per_s"]["hold_10"] > 0
    assert figures["vector_speedup"]["2_robots"] > 0


def test_disturbance_designs_integral_cascade_flies(monkeypatch):
    import disturbance_designs

    import flypar
    import flypar.sim

    options = {"duration": 0.05, "disturbance_observer": False, "engine": "python"}
    plain = flypar.simulate("square", **options)
    integral = disturbance_designs.IntegralCascade
    monkeypatch.setattr(flypar.sim.parts, "CascadeController", integral)
    result = flypar.simulate("square", **options)
    assert len(result.t) == 51 and result.summary["effector_error_mm"]["max"] < 5.0
    assert not np.array_equal(result.rotor_forces_commanded, plain.rotor_forces_commanded)
