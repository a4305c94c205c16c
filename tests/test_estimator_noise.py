"""The disturbance estimation's tuning follows the sensors' noise (flypar/control/estimator.py).

Above the design noise (±1e-3) each disturbance rate is lowered until the noise of the
estimate that the robot feels (through the roll loop's band) is what it is at the design
noise; at or below it the gains are the ones tuned there, bit for bit. The numbers are
those of docs/robustness.md ("What it costs").
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import flypar
from flypar.control.estimator import (
    DISTURBANCE_NOISE,
    PROCESS_NOISE,
    EstimatorSettings,
    StateEstimator,
    felt_disturbance_noise,
    measurement_std,
    noise_scaled_disturbance_noise,
    steady_state_gain_with_disturbance,
)
from flypar.engine import CompiledEstimator
from flypar.errors import InputError
from flypar.robot.model import Y
from flypar.world.sensors import SensorSettings

DT = 1e-3
#: The three-state gains of the default sensor (±1e-3, 2^14 counts), as tuned before the
#: tuning followed the noise: (position, velocity, disturbance) per coordinate of q9.
GAINS_AT_DESIGN = (
    (0.014814098195405512, 0.11054912309258952, 0.16309512362031095),
    (0.08462016371233325, 3.7402866037040057, 78.60543171398369),
    (0.08462016371233325, 3.7402866037040057, 78.60543171398369),
    (0.02643565548793833, 0.3541182900680104, 0.16213030963341912),
    (0.02643565548793833, 0.3541182900680104, 0.16213030963341912),
    (0.08130028008632612, 3.44645125031226, 5.249856340645109),
    (0.08061288076733408, 3.3871774605817353, 5.157856112254567),
    (0.13759708340928473, 10.179786665921014, 149.8636749356452),
    (0.13759708340928473, 10.179786665921014, 149.8636749356452),
)


def _gains(estimator) -> np.ndarray:
    return np.column_stack(
        [estimator.position_gain, estimator.velocity_gain, estimator.disturbance_gain]
    )


# -- the tuning -----------------------------------------------------------------------
def test_the_gains_at_the_design_noise_and_without_noise_are_unchanged():
    at_design = StateEstimator(SensorSettings(), DT)
    np.testing.assert_allclose(_gains(at_design), GAINS_AT_DESIGN, rtol=1e-13, atol=0.0)
    assert np.array_equal(at_design.disturbance_noise, DISTURBANCE_NOISE)
    fixed = EstimatorSettings(design_noise=None)  # the rates tuned at ±1e-3 at every noise
    for sensor in (
        SensorSettings(),
        SensorSettings(noise=0.0, encoder_counts=None),
        SensorSettings(noise=0.0),
        SensorSettings(noise=5e-4),
        SensorSettings(noise=1e-3, encoder_counts=None),
    ):
        quieter = StateEstimator(sensor, DT)
        assert np.array_equal(_gains(quieter), _gains(StateEstimator(sensor, DT, fixed)))
        assert np.array_equal(quieter.disturbance_noise, DISTURBANCE_NOISE)


def test_noisier_sensors_get_lower_rates_that_hold_the_felt_noise():
    design = measurement_std(SensorSettings())
    noisy = StateEstimator(SensorSettings(noise=2e-2), DT)
    std = noisy.measurement_std
    for k in range(9):
        held = felt_disturbance_noise(DT, std[k], PROCESS_NOISE[k], noisy.disturbance_noise[k])
        there = felt_disturbance_noise(DT, design[k], PROCESS_NOISE[k], DISTURBANCE_NOISE[k])
        assert held == pytest.approx(there, rel=1e-9), k
    # with the rates tuned at ±1e-3 the felt noise on y would be 5.5 times that
    fixed = felt_disturbance_noise(DT, std[Y], PROCESS_NOISE[Y], DISTURBANCE_NOISE[Y])
    assert fixed / felt_disturbance_noise(DT, design[Y], PROCESS_NOISE[Y], 1.5) > 5.0
    ratio = noisy.disturbance_noise / np.array(DISTURBANCE_NOISE)
    assert ratio[Y] == pytest.approx(0.0776, abs=5e-4)
    assert np.all(ratio < 0.33)
    # the lower the rate, the slower the b filter: on y its slowest pole, 16 rad/s, becomes 5.8
    K = steady_state_gain_with_disturbance(DT, std[Y], PROCESS_NOISE[Y], noisy.disturbance_noise[Y])
    assert noisy.disturbance_gain[Y] == K[2]
    F = np.array([[1.0, DT, DT * DT / 2], [0.0, 1.0, DT], [0.0, 0.0, 1.0]])
    poles = np.linalg.eigvals(F - np.outer(K, F[0]))
    assert np.abs(np.log(poles.astype(complex))).min() / DT == pytest.approx(5.8, abs=0.1)
    # the rates fall monotonically with the noise, and the compiled engine gets the same gains
    noises = (2e-3, 1e-2, 4e-2, 0.1)
    rates = [StateEstimator(SensorSettings(noise=n), DT).disturbance_noise[Y] for n in noises]
    assert rates == sorted(rates, reverse=True) and rates[0] < DISTURBANCE_NOISE[Y]
    compiled = CompiledEstimator(SensorSettings(noise=2e-2), DT)
    assert np.array_equal(_gains(compiled), _gains(noisy))


def test_the_felt_noise_is_the_filters_noise_through_the_roll_band():
    """An independent check of the Lyapunov solution: the filter's error recursion driven
    by white noise, its b part through two first-order stages at 20 rad/s."""
    sm, sw, sb = 2e-2 / math.sqrt(3.0), PROCESS_NOISE[Y], 0.3
    K = steady_state_gain_with_disturbance(DT, sm, sw, sb)
    F = np.array([[1.0, DT, DT * DT / 2], [0.0, 1.0, DT], [0.0, 0.0, 1.0]])
    A = F - np.outer(K, F[0])
    pole = math.exp(-20.0 * DT)
    rng = np.random.default_rng(1)
    e, y1, y2, out = np.zeros(3), 0.0, 0.0, []
    for nu in rng.standard_normal(300_000) * sm:
        y2 = pole * y2 + (1.0 - pole) * y1
        y1 = pole * y1 + (1.0 - pole) * e[2]
        e = A @ e - K * nu
        out.append(y2)
    simulated = np.std(out[10_000:])
    assert felt_disturbance_noise(DT, sm, sw, sb) == pytest.approx(simulated, rel=0.05)


def test_the_rate_is_the_root_and_is_left_alone_when_not_noisier():
    assert noise_scaled_disturbance_noise(DT, 1e-4, 5e-4, 0.5, 1.5) == 1.5
    rate = noise_scaled_disturbance_noise(DT, 5e-3, 5e-4, 0.5, 1.5)
    felt = felt_disturbance_noise(DT, 5e-3, 0.5, rate)
    assert felt == pytest.approx(felt_disturbance_noise(DT, 5e-4, 0.5, 1.5), rel=1e-10)
    assert felt_disturbance_noise(DT, 5e-3, 0.5, 1.01 * rate) > felt


@pytest.mark.parametrize(
    ("fields", "name"),
    [
        ({"design_noise": 0.0}, "design_noise"),
        ({"design_noise": float("nan")}, "design_noise"),
        ({"design_noise": "1e-3"}, "design_noise"),
        ({"response_bandwidth": -20.0}, "response_bandwidth"),
        ({"response_bandwidth": None}, "response_bandwidth"),
        ({"response_bandwidth": True}, "response_bandwidth"),
    ],
)
def test_bad_tuning_is_named(fields, name):
    with pytest.raises(InputError, match=name):
        EstimatorSettings(**fields)


# -- the square at noisy sensors ------------------------------------------------------
def _rms(noise: float, seed: int = 0, **options) -> float:
    """The effector RMS (mm) over the square; ``inf`` for a run that diverges."""
    try:
        result = flypar.simulate("square", noise=noise, seed=seed, **options)
    except flypar.DivergenceError:
        return math.inf
    return result.summary["effector_error_mm"]["rms"]


@pytest.mark.parametrize(
    ("noise", "seed", "fixed_rates"),
    [(2e-2, 0, 46.0), (2e-2, 1, math.inf), (4e-2, 0, math.inf)],
)
def test_the_estimation_costs_little_at_noisy_sensors(noise, seed, fixed_rates):
    """The square at ±2e-2 and ±4e-2 with the paper's cascade: with the rates tuned at ±1e-3
    it tracked to 46 mm or diverged (seed 1 at 0.53 s, ±4e-2 at 0.44 s) where the paper's
    controller tracks to 3–9 mm; with the rates following the noise it tracks as well as
    without estimation."""
    paper = flypar.ControllerSettings(attitude_feedforward="measured")
    off = _rms(noise, seed, disturbance_observer=False, controller=paper)
    on = _rms(noise, seed, controller=paper)
    assert math.isfinite(off) and on <= 1.5 * off, (on, off)
    before = _rms(noise, seed, estimator=EstimatorSettings(design_noise=None), controller=paper)
    assert before > 10.0 * off and before == pytest.approx(fixed_rates, rel=0.01)


def test_the_estimation_still_helps_a_wrong_model_at_noisy_sensors():
    """A 0.6 kg tool (the model's: 0.5 kg) at ±1e-2: the estimate is slower, not absent."""
    heavy = flypar.RobotParams(effector_mass=0.6)
    on = _rms(1e-2, plant_params=heavy, duration=6.0)
    off = _rms(1e-2, plant_params=heavy, duration=6.0, disturbance_observer=False)
    assert on < 3.5 and off > 100.0, (on, off)  # measured: 2.8 and 166 mm
