"""Sensors as a lab has them: a motion capture at its own rate and latency, encoders every tick."""

from __future__ import annotations

import numpy as np
import pytest

import flypar
from flypar.control.estimator import StateEstimator
from flypar.errors import InputError
from flypar.world.sensors import MOCAP_COORDINATES, SensorSettings, mocap_schedule

LAGGING = flypar.RobotParams(rotor_time_constant=0.03)
LAB = SensorSettings(mocap_rate=120.0, mocap_latency=0.008)


def test_the_schedule_takes_and_receives_the_samples_on_the_ticks():
    """At 120 Hz sample m is taken at tick ⌊m · 8.33⌋ and, 8 ms late, received 8 ticks later;
    an estimator every 4 ticks gets the newest sample received since its last update."""
    taken, fresh = mocap_schedule(120.0, 0.008, 1e-3, 100, period=4)
    assert list(taken[:5]) == [0, 8, 16, 25, 33]
    assert fresh[0] == 0  # the run starts with the capture streaming, at rest
    assert list(np.flatnonzero(fresh >= 0)[:6]) == [0, 16, 24, 36, 44, 52]
    assert list(fresh[[16, 24, 36, 44]]) == [1, 2, 3, 4]
    assert np.all(fresh[np.arange(101) % 4 != 0] == -1)  # only the estimator's ticks


def test_the_estimator_predicts_what_is_not_new_and_takes_the_age_into_account():
    """A coordinate with nothing new is predicted only; a sample ``age`` seconds old of a
    coordinate moving at constant speed is where the estimate was then: no correction."""
    sensors = SensorSettings(noise=1e-3, encoder_counts=None, mocap_rate=100.0)
    e = StateEstimator(sensors, 1e-3, flypar.EstimatorSettings(disturbance_estimation=False))
    e.reset(np.zeros(9), np.ones(9))
    fresh = np.zeros(9, dtype=bool)
    q, v = e.update(np.full(9, 5.0), np.zeros(9), fresh, np.zeros(9))
    np.testing.assert_allclose(q, np.full(9, 1e-3))  # 1 ms at 1 m/s, the measurement unused
    np.testing.assert_allclose(v, np.ones(9))
    age = np.full(9, 0.008)
    q, v = e.update(np.full(9, 2e-3 - 0.008), np.zeros(9), ~fresh, age)
    np.testing.assert_allclose(q, np.full(9, 2e-3), atol=1e-15)
    # the motion capture's coordinates have gains of its 10 ms, q21 of the 1 ms tick
    fast = StateEstimator(SensorSettings(noise=1e-3, encoder_counts=None), 1e-3)
    slow = StateEstimator(sensors, 1e-3)
    assert slow.position_gain[0] > fast.position_gain[0]
    assert slow.position_gain[6] == fast.position_gain[6]


def test_bad_motion_capture_settings_are_refused():
    with pytest.raises(InputError, match="mocap_latency must be a non-negative"):
        SensorSettings(mocap_rate=120.0, mocap_latency=-0.005)
    with pytest.raises(InputError, match="give mocap_rate with it"):
        SensorSettings(mocap_latency=0.005)
    with pytest.raises(InputError, match="milliseconds given for seconds"):
        SensorSettings(mocap_rate=120.0, mocap_latency=8.0)
    with pytest.raises(InputError, match="mocap_rate must be"):
        SensorSettings(mocap_rate=5000.0)
    with pytest.raises(InputError, match="not both"):
        flypar.simulate(
            "stabilise",
            duration=0.01,
            sensors=LAB,
            disturbances=flypar.Disturbances(measurement_delay=2),
        )


def test_the_cli_takes_the_motion_capture(tmp_path, capsys):
    from flypar.cli import main

    with pytest.raises(SystemExit) as info:
        main(["stabilise", "--mocap-rate", "120", "--mocap-latency", "-0.008"])
    assert info.value.code == 2
    assert main(["stabilise", "--mocap-latency", "0.008", "--out", str(tmp_path / "x")]) == 2
    assert "give --mocap-rate with it" in capsys.readouterr().err
    out = tmp_path / "lab"
    assert main(["stabilise", "--mocap-rate", "120", "--mocap-latency", "0.008",
                 "--duration", "0.2", "--out", str(out), "--quiet"]) == 0  # fmt: skip
    with np.load(out / "log.npz") as log:
        held = log["q_measured"][1:8, list(MOCAP_COORDINATES)]  # the first sample, held
        assert np.all(held == log["q_measured"][0, list(MOCAP_COORDINATES)])


@pytest.mark.parametrize("offboard", [None, flypar.Offboard(outer_rate=250.0)])
def test_the_kernel_fuses_the_motion_capture_as_the_reference(offboard):
    runs = [
        flypar.simulate(
            "square", duration=0.6, params=LAGGING, sensors=LAB, offboard=offboard, engine=e
        )
        for e in ("python", "compiled")
    ]
    python, compiled = runs
    for name in ("q", "q_measured", "q_estimated", "v_estimated", "rotor_forces_commanded"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(python, name), atol=1e-9)


def test_the_square_with_a_lab_motion_capture_on_autopilots():
    """Motion capture at 120 Hz, 8 ms late, encoders every millisecond, torque setpoints at
    250 Hz, rotors 30 ms known: ≤ 2.5 mm."""
    result = flypar.simulate(
        "square", params=LAGGING, sensors=LAB, offboard=flypar.Offboard(outer_rate=250.0)
    )
    assert result.summary["effector_error_mm"]["rms"] <= 2.5


def test_the_offboard_controller_takes_timestamped_measurements():
    """``measured_at`` stamps each coordinate: NaN is nothing new (predicted only), a time
    before ``t`` a sample that old; a time after ``t`` is refused."""
    start = flypar.default_configuration()
    controller = flypar.offboard_controller(
        sensors=LAB, trajectory=flypar.hold(start[[1, 2, 5, 6]]), engine="python"
    )
    controller.update(0.0, start)
    stamps = np.full(9, np.nan)
    stamps[6] = 0.004  # only q21 (the encoders) is new
    moved = start + 0.01
    controller.update(0.004, moved, measured_at=stamps)
    q = controller.estimator.q
    assert q[0] == pytest.approx(start[0], abs=1e-6)  # x: predicted, the 1 cm unused
    assert q[6] > start[6] + 1e-3  # q21: corrected towards the 1 cm
    stamps[6] = 0.009
    with pytest.raises(flypar.ParameterError, match="at or before t"):
        controller.update(0.008, moved, measured_at=stamps)


def test_the_gyros_measure_the_rolls_pitch_and_yaw_rates():
    """Level drones: each gyro's (p, q, r) are its roll rate, the pitch rate and the yaw rate;
    the estimate moves towards them by the gain, against the estimate as it was ``age`` ago."""
    from flypar.control.offboard import gyro_rates
    from flypar.engine import CompiledEstimator

    readings = np.array([[0.3, 0.1, -0.2], [-0.4, 0.3, 0.0]])
    rates = gyro_rates(np.zeros(9), readings)
    np.testing.assert_allclose(rates[[7, 8, 4, 3]], [0.3, -0.4, 0.2, -0.1], atol=1e-15)
    assert np.isnan(rates[[0, 1, 2, 5, 6]]).all()
    gain = np.full(9, 0.5)
    for estimator in (StateEstimator(LAB, 4e-3), CompiledEstimator(LAB, 4e-3)):
        estimator.reset(np.zeros(9), np.ones(9))
        estimator.update(np.zeros(9), np.full(9, 2.0), np.zeros(9, dtype=bool))
        v = estimator.fuse_rates(rates, gain, age=0.002, bias_gain=0.25)
        then = 1.0 + 4e-3 * 2.0 - 0.002 * 2.0  # the estimate 2 ms before this update
        assert v[7] == pytest.approx(1.008 + 0.5 * (0.3 - then))
        assert v[0] == pytest.approx(1.008)  # no gyro measures x
        assert estimator.rate_bias[7] == pytest.approx(0.25 * (0.3 - then))
        assert estimator.rate_bias[0] == 0.0


def test_a_biased_gyro_is_taken_less_its_bias():
    """Gyros biased by 0.01 rad/s on every axis: the estimate of their bias (0.1 s) keeps
    the square at 100 Hz within 2 mm (measured 1.42; 7.3 without the estimate)."""
    biased = flypar.AutopilotSettings(gyro_bias=(0.01, -0.01, 0.005))
    offboard = flypar.Offboard(outer_rate=100.0, autopilot=biased)
    result = flypar.simulate("square", params=LAGGING, offboard=offboard)
    assert result.summary["effector_error_mm"]["rms"] <= 2.0


def test_the_push_keeps_the_motion_capture_beside_its_force_sensor_flags(tmp_path):
    """--mocap-rate and --no-force-sensor together: one SensorSettings carries both."""
    import json

    from flypar.cli import main

    out = tmp_path / "push"
    assert main(["push", "--no-force-sensor", "--mocap-rate", "120", "--duration", "0.2",
                 "--out", str(out), "--quiet"]) == 0  # fmt: skip
    with np.load(out / "log.npz") as log:  # the capture's coordinates hold between samples
        held = log["q_measured"][1:8, list(MOCAP_COORDINATES)]
        assert np.all(held == log["q_measured"][0, list(MOCAP_COORDINATES)])
    assert json.loads((out / "summary.json").read_text())["force_sensor"] is False
