"""The Dryden turbulence: its spectra, its sampling at the control period, its drag, its runs."""

from __future__ import annotations

import numpy as np
import pytest

import flypar
from flypar.errors import ParameterError
from flypar.world import DrydenTurbulence
from flypar.world.disturbances import DroneWind, Wind, drone_wind, external_forces
from flypar.world.turbulence import dryden_autocorrelation, dryden_scales, dryden_spectrum

#: The gusts of the statistical tests: V = 5 m/s along (0.6, 0.8, 0), h = 5 m, σ_w = 1 m/s,
#: so L_u = L_v = 36.6 m, L_w = 5 m, σ_u = σ_v = 1.94 m/s.
MEAN_WIND, ALTITUDE, SIGMA_W = (3.0, 4.0, 0.0), 5.0, 1.0


def _gusts(dt: float, n: int, seed: int) -> tuple[DrydenTurbulence, np.ndarray]:
    """``n`` periods of gust (n, 3) in the turbulence axes (u, v, w) (m/s), and their model."""
    air = DrydenTurbulence(MEAN_WIND, SIGMA_W, ALTITUDE, 0.05, dt, seed)
    velocity = np.empty((n, 3))
    for k in range(n):
        air.step()
        velocity[k] = air.air_velocity
    return air, (velocity - air.mean_wind) @ air.axes.T


def _welch(x: np.ndarray, dt: float, m: int) -> tuple[np.ndarray, int]:
    """One-sided PSD ((m/s)²/Hz) at the ``m // 2 + 1`` bins of ``x``: Hann, no overlap."""
    window = np.hanning(m + 1)[:-1]  # periodic
    segments = x[: len(x) // m * m].reshape(-1, m)
    segments = segments - segments.mean(axis=1, keepdims=True)
    spectra = np.abs(np.fft.rfft(segments * window, axis=1)) ** 2
    return 2.0 * dt * spectra.mean(axis=0) / np.sum(window**2), len(segments)


def _sampled_spectrum(f, dt, sigma, length, airspeed, longitudinal) -> np.ndarray:
    """The one-sided PSD per Hz of the samples at ``dt``: 2π Φ(2π f), aliased (Σ over k fs)."""
    k = np.arange(-300, 301)[:, None]
    shifted = np.abs(f[None, :] + k / dt)
    phi = dryden_spectrum(2.0 * np.pi * shifted, sigma, length, airspeed, longitudinal)
    return 2.0 * np.pi * phi.sum(axis=0)


def _band_errors(estimate, target, bands, segments, window_size) -> np.ndarray:
    """Per band, (mean of estimate/target − 1) in standard errors of that mean.

    Each bin's estimate is a mean of ``segments`` independent periodograms (relative
    variance 1/segments); neighbouring bins of a Hann window correlate by
    ρ_l = |Σ w² e^(−2πi l n/M)|² / (Σ w²)² (4/9 at one bin, 1/36 at two).
    """
    window = np.hanning(window_size + 1)[:-1]
    n = np.arange(window_size)
    rho = [
        abs(np.sum(window**2 * np.exp(-2j * np.pi * lag * n / window_size))) ** 2
        / np.sum(window**2) ** 2
        for lag in range(3)
    ]
    errors = []
    for bins in bands:
        lags = np.abs(bins[:, None] - bins[None, :])
        correlation = np.where(lags < 3, np.array(rho)[np.minimum(lags, 2)], 0.0)
        standard_error = np.sqrt(correlation.sum() / segments) / len(bins)
        errors.append((np.mean(estimate[bins] / target[bins]) - 1.0) / standard_error)
    return np.array(errors)


@pytest.fixture(scope="module")
def long_gusts():
    """2¹⁸ samples at 50 ms (3.6 h), 64 segments of 204.8 s for the Welch estimate."""
    return _gusts(0.05, 2**18, seed=1)


def test_the_low_altitude_scales_are_mil_f_8785c():
    lengths, intensities = dryden_scales(10.0, 1.0)  # 32.8 ft
    # h / (0.177 + 0.000823 h)^1.2 = 32.81 ft / 0.1485 = 221.0 ft; 0.204^-0.4 = 1.889
    assert lengths == pytest.approx([67.35, 67.35, 10.0], rel=1e-3)
    assert intensities == pytest.approx([1.889, 1.889, 1.0], rel=1e-3)


def test_the_spectra_integrate_to_the_variance():
    """∫₀^∞ Φ dω = σ²: the one-sided normalisation (ω from 0 to ∞, rad/s)."""
    x = (np.arange(100_000) + 0.5) / 100_000  # midpoints; ω = (V/L) tan(πx/2): (0, 1) → (0, ∞)
    for longitudinal in (True, False):
        omega = 5.0 / 36.6 * np.tan(0.5 * np.pi * x)
        jacobian = 5.0 / 36.6 * 0.5 * np.pi / np.cos(0.5 * np.pi * x) ** 2
        phi = dryden_spectrum(omega, 2.0, 36.6, 5.0, longitudinal)
        assert np.mean(phi * jacobian) == pytest.approx(4.0, rel=1e-6)


def test_the_axes_follow_the_mean_wind():
    air = DrydenTurbulence(MEAN_WIND, SIGMA_W, ALTITUDE, 0.05, 1e-3, seed=0)
    assert air.axes == pytest.approx(np.array([[0.6, 0.8, 0.0], [-0.8, 0.6, 0.0], [0, 0, 1]]))
    assert air.airspeed == 5.0
    calm = DrydenTurbulence((0.0, 0.0, 0.0), SIGMA_W, ALTITUDE, 0.05, 1e-3, seed=0)
    assert calm.airspeed == 1.0 and calm.axes == pytest.approx(np.eye(3))  # the floor


def test_the_sampled_autocovariance_is_dryden_s_at_the_control_period():
    """The discrete model at 1 ms reproduces R(τ) of the continuous one at every lag."""
    air = DrydenTurbulence(MEAN_WIND, SIGMA_W, ALTITUDE, 0.05, 1e-3, seed=0)
    for lag in (0, 1, 10, 100, 1000, 10_000):
        exact = [
            dryden_autocorrelation(lag * 1e-3, s, length, air.airspeed, component == 0)
            for component, (s, length) in enumerate(zip(air.intensities, air.lengths, strict=True))
        ]
        assert air.autocovariance(lag) == pytest.approx(exact, rel=1e-9, abs=1e-12), lag


def test_the_increments_at_one_millisecond_have_dryden_s_variance():
    """10⁵ periods at 1 kHz: E (g_{k+1} − g_k)² = 2 (R(0) − R(dt)), within 4 standard errors.

    The increments decorrelate within a few ticks, so the standard error of their mean
    square is 0.45 % (from their autocovariance 2R(k) − R(k−1) − R(k+1)); σ 20 % off
    moves the expectation by 44 %, L 20 % off by 17 %: both ≥ 35 standard errors.
    """
    dt = 1e-3
    air, gust = _gusts(dt, 100_000, seed=2)
    increments = np.diff(gust, axis=0)
    lags = np.arange(-2000, 2001)
    for c, (sigma, length) in enumerate(zip(air.intensities, air.lengths, strict=True)):

        def r(lag, sigma=sigma, length=length, c=c):
            return dryden_autocorrelation(lag * dt, sigma, length, air.airspeed, c == 0)

        expected = 2.0 * (r(0) - r(1))
        correlation = 2.0 * r(lags) - r(lags - 1) - r(lags + 1)
        error = np.sqrt(2.0 / len(increments) * np.sum(correlation**2))
        measured = np.mean(increments[:, c] ** 2)
        assert abs(measured - expected) < 4.0 * error, (c, measured, expected, error)
        assert error < 0.005 * expected
        wrong_sigma = 2.0 * (r(0, 1.2 * sigma) - r(1, 1.2 * sigma))
        wrong_length = 2.0 * (r(0, sigma, 1.2 * length) - r(1, sigma, 1.2 * length))
        assert abs(measured - wrong_sigma) > 20.0 * error
        assert abs(measured - wrong_length) > 20.0 * error


def test_the_spectra_are_dryden_s(long_gusts):
    """Welch (64 Hann segments of 204.8 s) against Φ_u, Φ_v, Φ_w in octave bands of 0.02–10 Hz.

    Each band's mean ratio estimate/Φ lies within 4 standard errors of 1 (0.5–8 %, from
    the estimator's χ² statistics); with σ or L 20 % off, some band is ≥ 4 away.
    """
    dt, size = 0.05, 4096
    air, gust = long_gusts
    f = np.fft.rfftfreq(size, dt)
    bands = [np.arange(2**m, 2 ** (m + 1)) for m in range(2, 11)]  # bins 4..2047
    for c in range(3):
        estimate, segments = _welch(gust[:, c], dt, size)
        assert segments == 64
        sigma, length, longitudinal = air.intensities[c], air.lengths[c], c == 0
        target = _sampled_spectrum(f, dt, sigma, length, air.airspeed, longitudinal)
        errors = _band_errors(estimate, target, bands, segments, size)
        assert np.all(np.abs(errors) < 4.0), (c, errors.round(2))
        for wrong_sigma, wrong_length in ((1.2 * sigma, length), (sigma, 1.2 * length)):
            wrong = _sampled_spectrum(f, dt, wrong_sigma, wrong_length, air.airspeed, longitudinal)
            assert np.abs(_band_errors(estimate, wrong, bands, segments, size)).max() > 4.0


def test_the_variance_is_sigma_squared(long_gusts):
    """The mean square of each component against σ², within 4 standard errors.

    The standard error of the mean square of N samples of a Gaussian process is
    √(2/N Σ_k (1 − |k|/N) R(k dt)²): 3.3 % for u, 2.6 % for v, 1.0 % for w here, so a
    σ 20 % off (44 % in σ²) lies ≥ 13 standard errors away.
    """
    dt = 0.05
    air, gust = long_gusts
    n = len(gust)
    lags = np.arange(-(n - 1), n)
    for c, (sigma, length) in enumerate(zip(air.intensities, air.lengths, strict=True)):
        covariance = dryden_autocorrelation(lags * dt, sigma, length, air.airspeed, c == 0)
        error = np.sqrt(2.0 / n * np.sum((1.0 - np.abs(lags) / n) * covariance**2))
        assert error < 0.034 * sigma**2
        assert np.mean(gust[:, c] ** 2) == pytest.approx(sigma**2, abs=4.0 * error)


def test_the_drag_of_a_steady_wind():
    """3 m/s along x, C_dA 0.05 m²: ½ · 1.225 · 0.05 · 3 · 3 = 0.2756 N on each drone."""
    still = flypar.Disturbances(mean_wind=(3.0, 0.0, 0.0))
    forces = external_forces(still, 0.0, drone_wind(still, 1e-3, seed=0))
    expected = np.array([[0.0, 0.0, 0.0], [0.275625, 0.0, 0.0], [0.275625, 0.0, 0.0]])
    assert np.allclose(forces, expected, rtol=1e-12, atol=0.0)


def test_wind_and_turbulence_add():
    both = flypar.Disturbances(wind_std=0.2, mean_wind=(0.0, 2.0, 0.0), gust_intensity=0.5)
    wind = drone_wind(both, 1e-3, seed=7)
    assert isinstance(wind, DroneWind) and wind.turbulence is not None
    alone_wind = Wind(0.2, 0.5, 1e-3, 7, "yz")
    alone_air = DrydenTurbulence((0.0, 2.0, 0.0), 0.5, 10.0, 0.05, 1e-3, 7)
    for _ in range(5):
        expected = alone_wind.step() + alone_air.step()
        assert np.array_equal(external_forces(both, 0.0, wind)[1:], expected)
    assert np.array_equal(wind.turbulence.air_velocity, alone_air.air_velocity)


def test_the_same_seed_gives_the_same_gusts():
    def forces(seed):
        air = DrydenTurbulence(MEAN_WIND, SIGMA_W, ALTITUDE, 0.05, 1e-3, seed)
        return np.array([air.step() for _ in range(200)])

    first, again, other = forces(3), forces(3), forces(4)
    assert np.array_equal(first, again)
    assert np.abs(first - other).max() > 0.01  # N: other gusts
    assert np.array_equal(first[:, 0], first[:, 1])  # both drones in the same gust


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_the_measurement_noise_is_unchanged_by_turbulence(engine):
    calm = flypar.simulate("stabilise", duration=0.2, encoder_counts=None, engine=engine)
    gusty = flypar.simulate(
        "stabilise",
        duration=0.2,
        encoder_counts=None,
        engine=engine,
        disturbances=flypar.Disturbances(mean_wind=(0.0, 3.0, 0.0), gust_intensity=1.0),
    )
    assert np.abs(gusty.q - calm.q).max() > 1e-6  # the gusts moved the robot
    noise_calm, noise_gusty = calm.q_measured - calm.q, gusty.q_measured - gusty.q
    assert np.abs(noise_calm).max() > 5e-4  # the noise is there (±1e-3)
    assert np.allclose(noise_gusty, noise_calm, rtol=0.0, atol=1e-12)


def test_both_engines_run_the_same_gusts():
    gusts = flypar.Disturbances(mean_wind=(0.0, 3.0, 0.0), gust_intensity=1.0, wind_std=0.1)
    python = flypar.simulate("stabilise", duration=1.0, disturbances=gusts, engine="python")
    compiled = flypar.simulate("stabilise", duration=1.0, disturbances=gusts, engine="compiled")
    assert np.array_equal(python.external_forces, compiled.external_forces)
    assert np.allclose(python.q, compiled.q, rtol=0.0, atol=1e-9)
    drones = python.external_forces[:, 1:]
    assert np.all(python.external_forces[:, 0] == 0.0)  # nothing at the tool
    assert np.linalg.norm(drones, axis=-1).min() > 0.05  # N: 3 m/s of wind and gusts
    assert np.abs(np.diff(drones, axis=0)).max() > 0.0  # they vary
    assert python.summary["disturbances"] == {
        "wind_std": 0.1,
        "mean_wind": [0.0, 3.0, 0.0],
        "gust_intensity": 1.0,
    }


def test_inert_settings_are_left_out_of_the_summary():
    still = flypar.Disturbances(turbulence_altitude=50.0, drag_area=0.1)
    assert not still.external and not still.any and still.differences() == {}
    steady = flypar.Disturbances(mean_wind=(1, 0, 0), turbulence_altitude=50.0, drag_area=0.1)
    assert steady.external and steady.mean_wind == (1.0, 0.0, 0.0)
    assert steady.differences() == {"mean_wind": [1.0, 0.0, 0.0], "drag_area": 0.1}
    gusts = flypar.Disturbances(gust_intensity=0.5, turbulence_altitude=50.0)
    assert gusts.external
    assert gusts.differences() == {"gust_intensity": 0.5, "turbulence_altitude": 50.0}


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("mean_wind", (1.0, 2.0)),
        ("mean_wind", (float("nan"), 0.0, 0.0)),
        ("mean_wind", (float("inf"), 0.0, 0.0)),
        ("mean_wind", "xyz"),
        ("gust_intensity", -0.1),
        ("gust_intensity", float("inf")),
        ("turbulence_altitude", 0.0),
        ("turbulence_altitude", -5.0),
        ("turbulence_altitude", 400.0),
        ("drag_area", 0.0),
        ("drag_area", -0.05),
        ("drag_area", float("nan")),
    ],
)
def test_bad_settings_are_refused_by_name(field, value):
    with pytest.raises(ParameterError, match=field) as caught:
        flypar.Disturbances(**{field: value})
    assert caught.value.field == field


def test_the_cli_flags_reach_the_summary(tmp_path):
    import json

    from flypar.cli import main

    argv = ["stabilise", "--duration", "1", "--quiet", "--no-replay", "--format", "png"]
    air = ["--mean-wind", "3,0,0", "--gusts", "1,20", "--drag-area", "0.08"]
    assert main([*argv, *air, "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["disturbances"] == {
        "mean_wind": [3.0, 0.0, 0.0],
        "gust_intensity": 1.0,
        "turbulence_altitude": 20.0,
        "drag_area": 0.08,
    }


@pytest.mark.parametrize(
    "flag", [["--mean-wind", "1,2"], ["--gusts", "-1"], ["--gusts", "1,0"], ["--drag-area", "0"]]
)
def test_bad_cli_values_exit_2_with_the_usage(flag, tmp_path, capsys):
    from flypar.cli import main

    with pytest.raises(SystemExit) as caught:
        main(["stabilise", "--duration", "1", *flag, "--out", str(tmp_path / "run")])
    assert caught.value.code == 2
    assert "usage:" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_a_sweep_blows_the_same_air_on_every_run(tmp_path, capsys):
    """``flypar sweep --mean-wind --gusts``: every run's disturbances carry them, and the
    sweep's options keep them (so that ``--resume`` checks them)."""
    import json

    from flypar.cli import main

    out = tmp_path / "sweep"
    status = main(
        ["sweep", "--seeds", "2", "--duration", "3.2", "--workers", "1", "--mean-wind",
         "3,0,0", "--gusts", "0.5", "--out", str(out)]
    )  # fmt: skip
    assert status == 0
    config = json.loads((out / "sweep.json").read_text())
    assert config["disturbances"]["mean_wind"] == [3.0, 0.0, 0.0]
    assert config["disturbances"]["gust_intensity"] == 0.5
    capsys.readouterr()
