"""The cascade of paper §4: statics, filters, trajectories, estimator, and the closed loop."""

from __future__ import annotations

import numpy as np
import pytest

import flypar
from flypar import InputError, ParameterError, hover_equilibrium
from flypar.control.cascade import CascadeController, ControllerSettings, Gains, pd_gains
from flypar.control.estimator import StateEstimator, steady_state_gain
from flypar.control.filters import FilteredDerivative, LowPass, butterworth_sections
from flypar.control.trajectory import SQUARE_CORNERS_DEG, smooth_step, square
from flypar.world.sensors import Sensors, SensorSettings

START = flypar.default_configuration()
Q_P0 = START[[1, 2, 5, 6]]


@pytest.fixture(scope="module")
def robot_c():
    return flypar.load_robot()


# -- statics ----------------------------------------------------------------
def test_controller_at_hover_gives_the_static_wrenches(robot_c):
    hover = hover_equilibrium(robot_c, Q_P0)
    controller = CascadeController(robot_c)
    out = controller.step(hover.q9, np.zeros(9), Q_P0, np.zeros(4), np.zeros(4))
    np.testing.assert_allclose(out.attitude_desired[2:], hover.rolls, atol=1e-12)
    np.testing.assert_allclose(out.thrusts, hover.thrusts, atol=1e-10)
    np.testing.assert_allclose(out.torques, hover.torques, atol=1e-10)
    np.testing.assert_allclose(out.rotor_forces, hover.rotor_forces, atol=1e-10)
    np.testing.assert_allclose(out.predicted_acceleration, 0.0, atol=1e-10)


def test_desired_rolls_point_the_thrust_along_the_force(robot_c):
    """Eq. (25) corrected: the thrust is positive and along f_ui (the printed form flips it)."""
    controller = CascadeController(robot_c)
    q9 = START.copy()
    out = controller.step(q9, np.zeros(9), Q_P0, np.zeros(4), np.zeros(4))
    assert np.all(out.thrusts > 0)
    for i in range(2):
        f_u = out.chain_forces[2 * i : 2 * i + 2]
        roll = out.attitude_desired[2 + i]
        axis = np.array([-np.sin(roll), np.cos(roll)])
        np.testing.assert_allclose(axis * np.linalg.norm(f_u), f_u, atol=1e-12)
        printed = np.arctan2(f_u[0], -f_u[1])  # the paper's eq. (25)
        assert abs(abs(printed - roll) - np.pi) < 1e-12


def test_gains_from_natural_pulsations():
    assert pd_gains(3.0) == (9.0, 6.0)
    kp, kd = Gains().attitude()
    np.testing.assert_array_equal(kp, [49.0, 49.0, 400.0, 400.0])
    np.testing.assert_array_equal(kd, [14.0, 14.0, 40.0, 40.0])
    with pytest.raises(ParameterError, match="roll"):
        Gains(roll=-1.0)


def test_controller_rejects_bad_input(robot_c):
    controller = CascadeController(robot_c)
    with pytest.raises(InputError, match=r"q9\[2\] is nan"):
        controller.step(
            [0, 0, np.nan, 0, 0, 1, 1, 0, 0], np.zeros(9), Q_P0, np.zeros(4), np.zeros(4)
        )
    with pytest.raises(InputError, match="q_p_desired"):
        controller.step(START, np.zeros(9), np.zeros(3), np.zeros(4), np.zeros(4))


# -- filters, trajectory, sensors, estimator --------------------------------
@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_butterworth_gain(order):
    sections = butterworth_sections(order, 10.0, 1000.0)

    def gain(f):
        z = np.exp(2j * np.pi * f / 1000.0)
        return abs(
            np.prod(
                [
                    (b0 + b1 / z + b2 / z**2) / (1 + a1 / z + a2 / z**2)
                    for b0, b1, b2, a1, a2 in sections
                ]
            )
        )

    assert gain(1e-6) == pytest.approx(1.0, abs=1e-9)
    assert gain(10.0) == pytest.approx(1 / np.sqrt(2), abs=1e-9)
    assert gain(100.0) < (10.0 / 100.0) ** order * 1.5  # roll-off of order × 20 dB/decade


def test_lowpass_reset_is_steady_and_derivative_of_a_ramp():
    lp = LowPass(2, 5.0, 1000.0, 2)
    lp.reset(np.array([3.0, -1.0]))
    np.testing.assert_allclose(lp(np.array([3.0, -1.0])), [3.0, -1.0], atol=1e-12)
    d = FilteredDerivative(2, 5.0, 1e-3, 1, second=True)
    d.reset(np.zeros(1), np.array([2.0]))
    for k in range(1, 3000):
        rate, acc = d(np.array([2.0 * k * 1e-3]))
    assert rate[0] == pytest.approx(2.0, abs=1e-9) and acc[0] == pytest.approx(0.0, abs=1e-6)


def test_square_trajectory():
    trajectory = square(Q_P0, 3.0)
    assert (trajectory.start, trajectory.end) == (3.0, 15.0)
    corners = np.array(SQUARE_CORNERS_DEG)
    for k, t in enumerate((3.0, 6.0, 9.0, 12.0, 15.0)):
        q, qd, qdd = trajectory(t)
        np.testing.assert_allclose(q[:2], Q_P0[:2] + corners[k, :2], atol=1e-12)
        np.testing.assert_allclose(np.degrees(q[2:]), corners[k, 2:], atol=1e-10)
        np.testing.assert_allclose(qd, 0.0, atol=1e-12)
        np.testing.assert_allclose(qdd, 0.0, atol=1e-12)
    np.testing.assert_array_equal(trajectory(0.0)[0], Q_P0)
    # derivatives 1 to 4 of the profile vanish at both ends: s ≈ τ⁵ near 0
    tau = 1e-3
    assert smooth_step(tau)[0] == pytest.approx(126 * tau**5, rel=1e-2)
    assert smooth_step(1 - tau)[0] + smooth_step(tau)[0] == pytest.approx(1.0, abs=1e-12)
    # velocity from the trajectory equals the numerical derivative of its position
    t, eps = 7.3, 1e-6
    numeric = (trajectory(t + eps)[0] - trajectory(t - eps)[0]) / (2 * eps)
    np.testing.assert_allclose(trajectory(t)[1], numeric, atol=1e-7)


def test_sensor_noise_and_quantisation_are_seeded():
    q9 = START + 0.0123
    a = Sensors(SensorSettings(noise=1e-3, seed=4)).measure(q9)
    b = Sensors(SensorSettings(noise=1e-3, seed=4)).measure(q9)
    c = Sensors(SensorSettings(noise=1e-3, seed=5)).measure(q9)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0
    assert np.abs(a - q9).max() <= 1e-3 + np.pi / 2**14 * 3
    exact = Sensors(SensorSettings(noise=0.0, encoder_counts=None)).measure(q9)
    np.testing.assert_array_equal(exact, q9)
    step = 2 * np.pi / 2**14
    quantised = Sensors(SensorSettings(noise=0.0)).measure(q9)
    assert quantised[6] / step == pytest.approx(round(quantised[6] / step), abs=1e-9)
    with pytest.raises(InputError, match="noise"):
        SensorSettings(noise=-1.0)


@pytest.mark.parametrize(
    ("sigma_m", "sigma_w"), [(1e-3 / np.sqrt(3), 2.0), (1e-2, 0.5), (1e-5, 5.0)]
)
def test_kalman_gain_is_the_riccati_steady_state(sigma_m, sigma_w):
    """The closed-form α-β gains equal the discrete Riccati iteration's fixed point."""
    dt = 1e-3
    F = np.array([[1.0, dt], [0.0, 1.0]])
    G = np.array([dt * dt / 2, dt])
    Q, R = sigma_w**2 * np.outer(G, G), sigma_m**2
    P = np.eye(2)
    for _ in range(200_000):
        prior = F @ P @ F.T + Q
        gain = prior[:, 0] / (prior[0, 0] + R)
        P = prior - np.outer(gain, prior[0])
    np.testing.assert_allclose(steady_state_gain(dt, sigma_m, sigma_w), gain, rtol=1e-6)


def test_estimator_beats_the_raw_measurement():
    rng = np.random.default_rng(1)
    settings = SensorSettings(noise=1e-2, encoder_counts=None)
    estimator = StateEstimator(settings, 1e-3)
    t = np.arange(0, 3, 1e-3)
    q = np.outer(np.sin(2 * t), np.ones(9))
    a = np.outer(-4 * np.sin(2 * t), np.ones(9))
    estimator.reset(q[0], np.full(9, 2.0))  # from the true state: this checks the tracking
    estimates, rates = [], []
    for k in range(len(t)):
        z = q[k] + rng.uniform(-1e-2, 1e-2, 9)
        qe, ve = estimator.update(z, a[k - 1] if k else np.zeros(9))
        estimates.append(qe)
        rates.append(ve)
    late = slice(1000, None)
    error = np.array(estimates)[late] - q[late]
    assert np.sqrt(np.mean(error**2)) < 0.3 * 1e-2 / np.sqrt(3)
    rate_error = np.array(rates)[late] - np.outer(2 * np.cos(2 * t), np.ones(9))[late]
    assert np.sqrt(np.mean(rate_error**2)) < 0.05


# -- closed loop --------------------------------------------------------------
def test_stabilisation_without_noise(robot_c):
    """The paper's §5.2 with its cascade; flypar's default (the exact rolls, which at rest
    are eq. (25)'s and give the roll loop no feedforward) converges a little slower from
    level drones: 1.4 µm left after 6 s."""
    default = flypar.simulate("stabilise", noise=0.0, robot=robot_c).summary
    assert 1e-6 < default["effector_error_mm"]["final"] < 2e-3
    paper = flypar.ControllerSettings(attitude_feedforward="measured")
    result = flypar.simulate("stabilise", noise=0.0, robot=robot_c, controller=paper)
    s = result.summary
    assert result.t[-1] == pytest.approx(6.0)
    assert s["effector_error_mm"]["final"] < 1e-3
    assert s["phi_error_mrad"]["final"] < 1e-3 and s["q21_error_mrad"]["final"] < 1e-3
    hover = hover_equilibrium(robot_c, Q_P0)
    np.testing.assert_allclose(result.q[-1, 7:], hover.rolls, atol=1e-6)
    # the start is unstable: the chain first falls away, then is driven back
    assert np.abs(result.q_p_error[:1000, 3]).max() > 0.01
    # brief clipping at the start from level drones, reported, then none
    assert 0 < s["saturation"]["ticks"] < 100 and s["saturation"]["last_time_s"] < 0.1


def test_stabilisation_with_noise(robot_c):
    """The paper's controller holds to 0.2 mm; the disturbance estimation, which lets
    measurement noise into its estimate of b, costs some of that (docs/robustness.md)."""
    paper = flypar.simulate(
        "stabilise", noise=1e-3, seed=0, robot=robot_c, disturbance_observer=False
    ).summary
    assert paper["window_s"] == [5.0, 6.0]
    assert paper["effector_error_mm"]["rms"] <= 0.2
    assert paper["lateral_x_mm"]["max"] < 1.0
    s = flypar.simulate("stabilise", noise=1e-3, seed=0, robot=robot_c).summary
    assert s["effector_error_mm"]["rms"] <= 0.6
    assert s["lateral_x_mm"]["max"] < 1.0


def test_square_full_length(robot_c):
    result = flypar.simulate("square", t_e=3.0, noise=1e-3, seed=0, robot=robot_c)
    s = result.summary
    assert s["window_s"] == [3.0, 15.0] and result.t[-1] == pytest.approx(16.0)
    assert s["effector_error_mm"]["rms"] <= 6.0
    assert s["effector_error_mm"]["max"] <= 10.0
    assert s["phi_error_mrad"]["rms"] <= 4.0 and s["q21_error_mrad"]["rms"] <= 4.0
    lo, hi = s["rotor_force_range_N"]
    assert 0.0 <= lo and hi <= 12.0 and s["saturation"]["ticks_in_window"] == 0
    # it really went round the square
    assert np.ptp(result.q[:, 1]) > 0.39 and np.ptp(result.q[:, 2]) > 0.39


def test_square_with_large_noise_does_not_diverge(robot_c):
    s = flypar.simulate("square", noise=1e-2, seed=0, robot=robot_c).summary
    assert s["effector_error_mm"]["rms"] <= 8.0
    assert s["duration_s"] == pytest.approx(16.0)


def test_cli_writes_every_file(tmp_path, capsys):
    from flypar.cli import main

    out = tmp_path / "run"
    assert main(["square", "--duration", "0.2", "--out", str(out), "--quiet"]) == 0
    names = {p.name for p in out.iterdir()}
    assert names == {
        "summary.json",
        "log.npz",
        "fig5_rolls.png",
        "fig6_chain_errors.png",
        "fig7_path.png",
        "fig8_error_vs_rate.png",
        "replay.html",
    }
    printed = capsys.readouterr().out
    assert "effector position (mm)" in printed and "commanded rotor forces" in printed
    log = np.load(out / "log.npz")
    assert log["q"].shape == (201, 9) and log["rotor_forces"].shape == (201, 8)
    assert main(["stabilize", "--duration", "0.1", "--out", str(tmp_path / "s"), "--quiet"]) == 0
    assert (tmp_path / "s" / "fig6_chain_errors.png").is_file()


def test_controller_settings_are_overridable(robot_c):
    settings = ControllerSettings(gains=Gains(chain=2.0), perturbation_compensation=False)
    controller = CascadeController(robot_c, settings)
    assert controller._kp_p == 4.0 and not controller.settings.perturbation_compensation
