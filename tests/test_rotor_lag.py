"""Rotors that lag: the robot's time constant, the plants' lag, the controller that leads it.

The square's numbers (t_e = 3 s, noise ±1e-3, seed 0, effector RMS over the square) are
those docs/control.md ("Rotors that lag") reports, on both engines.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import flypar
from flypar import ControllerSettings, RobotParams
from flypar.cli import main
from flypar.control.cascade import RotorLagModel
from flypar.errors import ParameterError
from flypar.robot.allocation import Mixer
from flypar.studies.robustness import recovery_time


def lagging(time_constant: float, **fields) -> RobotParams:
    return RobotParams(rotor_time_constant=time_constant, **fields)


def square_rms(**options) -> float:
    """The square's effector RMS (mm); a divergence fails the test with its message."""
    return flypar.simulate("square", **options).summary["effector_error_mm"]["rms"]


# -- the lag itself -------------------------------------------------------------------
@pytest.mark.parametrize("plant", ["pinocchio", "mujoco"])
def test_a_lagged_rotor_reaches_63_percent_after_one_time_constant(plant):
    """A step of the command, held: after T = 50 ms (50 periods) the rotors have covered
    1 − e⁻¹ of it, in flypar's plant and in MuJoCo's."""
    robot = flypar.load_robot(lagging(0.05))
    if plant == "mujoco":
        pytest.importorskip("mujoco")
        from flypar.world.mujoco_plant import MujocoPlant

        simulator = MujocoPlant(robot)
    else:
        simulator = flypar.Plant(robot)
    simulator.reset(flypar.default_configuration())
    before, after = np.full(8, 4.0), np.full(8, 6.0)
    simulator.step(before)  # the lag starts at the first command
    for _ in range(50):
        simulator.step(after)
    reached = (simulator.rotor_lag.forces - before) / (after - before)
    np.testing.assert_allclose(reached, 1.0 - math.exp(-1.0), rtol=1e-12)


def test_the_lead_makes_the_modelled_rotors_reach_a_step_in_the_response_time():
    """With T = 50 ms and τ_r = 10 ms, the modelled forces cover 1 − e⁻¹ of a step of the
    needed forces after 10 periods (exactly, discretely: 1 − a_r^n)."""
    settings = ControllerSettings(rotor_response_time=0.01)
    lag = RotorLagModel.of(0.05, settings)
    mixer = Mixer(RobotParams())
    start, needed = np.full(8, 4.0), np.full(8, 5.0)
    lag.applied(lag.command(start, mixer))
    for _ in range(10):
        lag.applied(mixer.clip(lag.command(needed, mixer))[0])
    lag.command(needed, mixer)  # the next period starts where the last one ended
    np.testing.assert_allclose(lag.forces - start, 1.0 - math.exp(-1.0), rtol=1e-12)
    assert lag.lead == pytest.approx((1 - math.exp(-0.1)) / (1 - math.exp(-0.02)), rel=1e-14)


def test_a_command_against_a_limit_winds_nothing_up():
    """Needed forces beyond 12 N for 0.2 s: the modelled forces stay within the limits and,
    once the need falls back, they follow it at once (no stored excess to unwind)."""
    lag = RotorLagModel.of(0.05, ControllerSettings())
    mixer = Mixer(RobotParams())
    for _ in range(200):
        lag.applied(mixer.clip(lag.command(np.full(8, 30.0), mixer))[0])
    assert lag._next.max() <= 12.0
    command = lag.command(np.full(8, 5.0), mixer)
    assert np.all(command < 5.0)  # it leads down from where the rotors are, 12 N
    assert np.all(lag.forces <= 12.0)


def test_no_lag_is_the_paper_controller():
    """A robot whose rotors do not lag has no lag model and the paper's roll gains; one
    whose rotors lag 30 ms, led to 10 ms (k = 2.90), rolls at 20 / k^(1/3) = 14.0 rad/s."""
    controller = flypar.CascadeController(flypar.load_robot())
    assert controller.rotor_lag is None
    assert controller._kp_a[2] == 20.0**2
    lagged = flypar.CascadeController(flypar.load_robot(lagging(0.03)))
    lead = (1.0 - math.exp(-0.1)) / (1.0 - math.exp(-1.0 / 30.0))
    assert lagged.rotor_lag.lead == pytest.approx(lead, rel=1e-14)
    assert lagged._kp_a[2] == pytest.approx((20.0 / lead ** (1.0 / 3.0)) ** 2, rel=1e-14)
    assert math.sqrt(lagged._kp_a[2]) == pytest.approx(14.02, abs=0.01)


# -- bad input --------------------------------------------------------------------------
@pytest.mark.parametrize("value", [-0.01, float("nan"), float("inf"), "0.02", 30.0, 0.6])
def test_a_bad_time_constant_is_named(value):
    with pytest.raises(ParameterError, match="rotor_time_constant"):
        RobotParams(rotor_time_constant=value)


def test_a_bad_response_time_is_named():
    with pytest.raises(ParameterError, match="rotor_response_time"):
        ControllerSettings(rotor_response_time=-0.005)


@pytest.mark.parametrize("flag", ["--rotor-lag", "--plant-rotor-lag"])
@pytest.mark.parametrize("value", ["-0.03", "nan"])
def test_the_cli_refuses_a_bad_lag_with_its_usage(flag, value, capsys, tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["square", flag, value, "--out", str(tmp_path / "out")])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "usage:" in err and flag in err


# -- the square, both engines -------------------------------------------------------------
@pytest.mark.parametrize(
    ("model", "plant", "target_mm"),
    [(0.03, 0.03, 1.5), (0.05, 0.05, 3.0), (0.08, 0.08, 6.0), (0.05, 0.04, 4.0), (0.05, 0.06, 4.0)],
    ids=["known-30ms", "known-50ms", "known-80ms", "model-50-plant-40", "model-50-plant-60"],
)
def test_the_square_with_lagging_rotors(model, plant, target_mm):
    rms = square_rms(params=lagging(model), plant_params=lagging(plant))
    assert rms <= target_mm
    # the paper's controller, not told, diverges at these lags, and says how to tell it
    if plant >= 0.03:
        paper = flypar.ControllerSettings(attitude_feedforward="measured")
        with pytest.raises(flypar.DivergenceError, match=f"--rotor-lag {plant:g}") as info:
            flypar.simulate("square", plant_params=lagging(plant), duration=8.0, controller=paper)
        cause = info.value.result.summary["diverged"]["cause"]
        assert cause["untold_lag_s"] == [0.0, plant]


def test_the_python_engine_flies_the_50ms_square_as_the_kernel():
    """The reference over the square's first two edges (9 s) meets the target as the kernel
    does. (Their last-bit differences, which the encoders' quantisation lets grow after
    ~1.5 s, part them by a fraction of a per cent; test_engine holds them equal before.)"""
    options = {"params": lagging(0.05), "duration": 9.0}
    compiled = flypar.simulate("square", **options)
    reference = flypar.simulate("square", engine="python", **options)
    rms = [r.summary["effector_error_mm"]["rms"] for r in (compiled, reference)]
    assert max(rms) <= 3.0
    assert rms[1] == pytest.approx(rms[0], rel=1e-2)


def test_a_lab_day_with_a_known_lag():
    """Noise ±3e-3, rotors 30 ms (known), in-plane wind 0.3 N, a tool 10 % heavier than
    the model's, 2 ticks of delay: the whole square, ≤ 4 mm."""
    rms = square_rms(
        params=lagging(0.03),
        plant_params=lagging(0.03, effector_mass=0.55),
        disturbances=flypar.Disturbances(wind_std=0.3, measurement_delay=2),
        noise=3e-3,
    )
    assert rms <= 4.0


def test_a_known_lag_leaves_a_push_recovered():
    """1 N along +y at the tool from 5 s on 50 ms rotors: back under 1 mm within 2 s."""
    result = flypar.simulate(
        "square",
        params=lagging(0.05),
        disturbances=flypar.Disturbances(tool_force=(0.0, 1.0, 0.0), tool_force_start=5.0),
    )
    assert recovery_time(result, 5.0, 1e-3) <= 2.0


# -- the rolls' feedforward from the reference ------------------------------------------
ROBUST = ControllerSettings(attitude_feedforward="reference", gains=flypar.Gains(roll=17.0))


def test_a_lag_not_told_flies_with_the_reference_feedforward():
    """Model 0, plant 30 ms: the paper's controller diverges (above); with the rolls'
    feedforward taken from the reference and the rolls at 17 rad/s it completes ≤ 4 mm,
    and the nominal square stays ≤ 0.6 mm."""
    assert square_rms(controller=ROBUST, plant_params=lagging(0.03)) <= 4.0
    assert square_rms(controller=ROBUST) <= 0.6


def test_a_2N_step_with_the_reference_feedforward():
    """2 N along +y at the tool from 5 s: ≤ 6 mm RMS (the paper's feedforward: 29 mm)."""
    result = flypar.simulate(
        "square",
        controller=ControllerSettings(attitude_feedforward="reference"),
        disturbances=flypar.Disturbances(tool_force=(0.0, 2.0, 0.0), tool_force_start=5.0),
    )
    assert result.summary["effector_error_mm"]["rms"] <= 6.0
    assert recovery_time(result, 5.0, 1e-3) <= 2.5


def test_the_reference_feedforward_is_refused_misspelt():
    with pytest.raises(ParameterError, match="attitude_feedforward"):
        ControllerSettings(attitude_feedforward="referance")
    with pytest.raises(ParameterError, match="reference_cutoff_hz"):
        ControllerSettings(attitude_feedforward="reference", reference_cutoff_hz=0.0)


# -- the yaw gives way ------------------------------------------------------------------
def test_the_yaw_gives_way_and_nothing_else():
    """Forces whose yaw share breaks a limit: the yaw is scaled to the largest share that
    fits; each drone's thrust, τx and τy are kept exactly; forces that fit are unchanged;
    a drone whose thrust and roll alone break a limit gets no yaw at all."""
    params = RobotParams()
    mixer = Mixer(params)
    L, c = params.arm_length, params.yaw_moment_coefficient
    thrusts, torques = np.array([40.0, 20.0]), np.array([0.3, -0.2, 0.4, 0.1, 0.0, -0.05])
    forces = mixer.rotor_forces(thrusts, torques)
    given = mixer.yaw_gives_way(forces)
    for rows in (slice(0, 4), slice(4, 8)):
        f, g = forces[rows], given[rows]
        assert g.sum() == pytest.approx(f.sum(), rel=1e-14)  # thrust
        assert L * (g[1] - g[3]) == pytest.approx(L * (f[1] - f[3]), abs=1e-14)  # τx
        assert L * (g[2] - g[0]) == pytest.approx(L * (f[2] - f[0]), abs=1e-14)  # τy
        assert g.min() >= 0.0 - 1e-12 and g.max() <= 12.0 + 1e-12
    # drone 1 (40 N, 0.4 N·m of yaw) hits 12 N: its yaw is cut to what fits, exactly
    yaw = c * (given[0] - given[1] + given[2] - given[3])
    assert 0.0 < yaw < 0.4 and given[:4].max() == pytest.approx(12.0, abs=1e-12)
    np.testing.assert_array_equal(given[4:], forces[4:])  # drone 2 fits: unchanged
    over = mixer.rotor_forces(np.array([50.0, 20.0]), torques)  # 12.5 N a rotor: no fit
    cut = mixer.yaw_gives_way(over)
    assert c * (cut[0] - cut[1] + cut[2] - cut[3]) == pytest.approx(0.0, abs=1e-12)
