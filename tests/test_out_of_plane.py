"""Out of the plane: the lateral loop with the disturbance estimation, and a day in the lab.

The configuration docs/robustness.md ("Out of the plane") measures,
:func:`flypar.out_of_plane_settings`: the attitude's feedforward from the models
(``attitude_feedforward="reference"``), the CoM's unexplained x acceleration cancelled
(``lateral_disturbance``), the lateral loop at 4 rad/s and the estimator's x, ψ and θ
disturbance rates at 0.1. The square: t_e = 3 s, noise ±1e-3,
seed 0, effector RMS over the square.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import flypar
from flypar import ControllerSettings, Disturbances, RobotParams
from flypar.cli import main
from flypar.studies.robustness import recovery_time
from flypar.studies.sweep import Conditions, mismatched_params

OUT_OF_PLANE = flypar.out_of_plane_settings()
X_STEP = Disturbances(tool_force=(0.5, 0.0, 0.0), tool_force_start=5.0)
#: The paper's cascade: eq. (25)'s rolls and their filtered derivatives (§5.1), which the
#: runs recorded before the exact rolls (docs/agility.md) were flown with.
PAPER = flypar.ControllerSettings(attitude_feedforward="measured")


def test_a_steady_x_force_is_cancelled():
    """0.5 N along x at the tool from 5 s: the paper's lateral loop leaves 27 mm of drift
    and never comes back under 1 mm; cancelled, 2.2 mm RMS, back within 0.8 s."""
    paper = flypar.simulate("square", disturbances=X_STEP, controller=PAPER)
    assert paper.summary["effector_error_mm"]["rms"] > 20.0
    assert recovery_time(paper, 5.0, 1e-3) == np.inf
    result = flypar.simulate("square", disturbances=X_STEP, **OUT_OF_PLANE)
    assert result.summary["effector_error_mm"]["rms"] <= 2.3
    assert recovery_time(result, 5.0, 1e-3) <= 0.8
    assert abs(result.q[-1, 0]) < 1e-3  # the tool back at x = 0, not the CoM


def test_the_out_of_plane_configuration_keeps_the_nominal_square():
    assert flypar.simulate("square", **OUT_OF_PLANE).summary["effector_error_mm"]["rms"] <= 0.6


def test_a_3d_wind_is_rejected_better_but_not_to_2mm():
    """3-D wind of 0.1 N std (1 s) on each drone: 7.9 mm with the paper's lateral loop,
    3.7 mm with the estimation; what is left is the lateral loop's bandwidth under the
    pitch loop (docs/robustness.md)."""
    wind = Disturbances(wind_std=0.1, wind_correlation_time=1.0, wind_axes="xyz")
    paper = flypar.simulate("square", disturbances=wind).summary["effector_error_mm"]["rms"]
    ours = flypar.simulate("square", disturbances=wind, **OUT_OF_PLANE)
    rms = ours.summary["effector_error_mm"]["rms"]
    assert paper > 7.0 and rms <= 4.0
    assert ours.summary["lateral_x_mm"]["rms"] > 0.8 * rms  # nearly all of it along x


def test_a_stronger_3d_wind_asks_for_more_yaw_than_the_rotors_have():
    """0.2 N std (0.5 s): the drones' x forces make a yaw moment beyond the drag moments'.
    Clipped rotor by rotor, the rolls lose their torques and the run diverges, its summary
    recording the yaw it was short of; with the yaw giving way first it completes."""
    wind = Disturbances(wind_std=0.2, wind_correlation_time=0.5, wind_axes="xyz")
    clipped = dict(
        OUT_OF_PLANE, controller=replace(OUT_OF_PLANE["controller"], yaw_gives_way=False)
    )
    with pytest.raises(flypar.DivergenceError) as info:
        flypar.simulate("square", disturbances=wind, **clipped)
    assert 2.0 < info.value.time < 3.0
    assert info.value.result.summary["yaw_authority"]["ticks"] > 0
    result = flypar.simulate("square", disturbances=wind, **OUT_OF_PLANE)
    assert result.summary["effector_error_mm"]["rms"] <= 10.0


def lab_days(n: int, **options) -> np.ndarray:
    """The effector RMS (mm; NaN: diverged) of ``n`` lab days: each draws (seeded) its
    plant ±10 %, rotors lagging 20–50 ms known to ±20 %, 3-D wind 0–0.1 N, 0–3 ticks of
    delay, noise ±1e-3 to ±3e-3 (the sweep's draws)."""
    conditions = Conditions(
        rotor_lag=(0.02, 0.05),
        lag_error=0.2,
        wind=(0.0, 0.1),
        wind_axes="xyz",
        delay=(0, 3),
        noise=(1e-3, 3e-3),
    )
    rms = []
    for seed in range(n):
        d = conditions.draw(seed)
        plant = mismatched_params(RobotParams(), 0.1, seed=seed)
        disturbances = Disturbances(
            wind_std=d["wind"], wind_axes="xyz", measurement_delay=d["delay"]
        )
        try:
            result = flypar.simulate(
                "square",
                params=RobotParams(rotor_time_constant=d["model_lag"]),
                plant_params=replace(plant, rotor_time_constant=d["rotor_lag"]),
                disturbances=disturbances,
                noise=d["noise"],
                seed=seed,
                **options,
            )
            rms.append(result.summary["effector_error_mm"]["rms"])
        except flypar.DivergenceError:
            rms.append(np.nan)
    return np.array(rms)


def test_twenty_lab_days():
    """The paper's controller: 18/20, 7.1 mm on average; out of the plane as above: 20/20,
    4.0 mm (the target of 3 mm is not reached: the drift under x wind)."""
    paper = lab_days(20, controller=PAPER)
    assert np.isnan(paper).sum() == 2 and np.nanmean(paper) > 6.0
    ours = lab_days(20, **OUT_OF_PLANE)
    assert np.all(np.isfinite(ours))
    assert np.mean(ours) <= 4.0


def test_the_settings_are_what_they_say():
    settings = flypar.out_of_plane_settings()
    controller, estimator = settings["controller"], settings["estimator"]
    assert controller.lateral_disturbance and controller.attitude_feedforward == "reference"
    assert controller.gains == flypar.Gains(lateral=4.0)
    rates = np.array(estimator.disturbance_noise)
    assert np.all(rates[[0, 3, 4]] == 0.1)
    assert np.all(
        rates[[1, 2, 5, 6, 7, 8]]
        == np.array(flypar.EstimatorSettings().disturbance_noise)[[1, 2, 5, 6, 7, 8]]
    )
    own = flypar.Gains(lateral=3.0, roll=17.0)
    assert flypar.out_of_plane_settings(own)["controller"].gains == own
    mine = ControllerSettings(keep_torques=True, gains=own)
    combined = flypar.out_of_plane_settings(controller=mine)["controller"]
    assert combined.keep_torques and combined.gains == own and combined.yaw_gives_way


def test_the_cli_flies_out_of_the_plane(tmp_path, capsys):
    """``--out-of-plane`` on a run and on a sweep: the x force of the test above."""
    import json

    status = main(
        ["square", "--out-of-plane", "--tool-force", "0.5,0,0", "--tool-force-start", "5",
         "--quiet", "--out", str(tmp_path / "run")]
    )  # fmt: skip
    assert status == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["controller_differs"]["lateral_disturbance"] is True
    assert summary["controller_differs"]["gains.lateral"] == 4.0
    assert "controller: " in capsys.readouterr().out
    reference = flypar.simulate("square", disturbances=X_STEP, **OUT_OF_PLANE)
    rms = reference.summary["effector_error_mm"]["rms"]
    assert summary["effector_error_mm"]["rms"] == pytest.approx(rms, rel=1e-12)
    status = main(
        ["sweep", "--out-of-plane", "--seeds", "2", "--duration", "3.5", "--workers", "1",
         "--out", str(tmp_path / "sweep")]
    )  # fmt: skip
    assert status == 0
    assert json.loads((tmp_path / "sweep" / "sweep.json").read_text())["out_of_plane"] is True
    capsys.readouterr()
