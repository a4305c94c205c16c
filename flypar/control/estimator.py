"""State estimation from the measured q9 (paper §5.1: velocities are never read from the plant).

Each of the nine coordinates is tracked by a steady-state Kalman filter on the
double integrator ``q̈ = a + w``, where ``a`` is the acceleration the dynamic
model predicts for the command sent at the previous tick (the controller knows
M, c and J at its estimate, and the rotor forces it asked for, clipped to the
limits), and ``w`` a white acceleration noise of standard deviation
``process_noise`` that stands for everything the model does not know. The
measurement noise is that of the sensor: a uniform noise of half-width n has
standard deviation n/√3, and an encoder step s adds s/√12.

This is filtered differentiation with the model in the loop: the filter's gains
follow from the noise levels (the higher the noise, the lower its bandwidth),
and the model's prediction removes the lag a plain low-pass differentiator would
add to the fast loops.

Disturbance estimation (on by default): each filter gets a third state, the
acceleration ``b`` the model does not explain, a random walk of rate std
``disturbance_noise``: ``q̈ = a + b + w``, ``ḃ = w_b``. Its estimate corrects
the prediction (so a wrong model, a payload or a push do not bias the
velocities) and the controller cancels it (:meth:`CascadeController.step`);
``M b`` is the generalized force (N, N·m) the model does not explain. Off, the
filter is the two-state one above, bit for bit.

The disturbance's tuning follows the sensors' noise. Because the cascade cancels
the estimate, the estimate's error is an acceleration the robot really gets
(the estimation error does not depend on the commands: ``q̈ = a + b`` with ``a``
the model's response to the command for ``u − b̂`` gives ``q̈ = u + (b − b̂)``).
The robot follows a commanded acceleration up to its fastest loop, the drone
rolls (``response_bandwidth``, 20 rad/s): the chain accelerates by tilting the
thrusts. The noise of ``b̂`` *it feels* is that noise through ``(ω_r/(s + ω_r))²``
(:func:`felt_disturbance_noise`). With fixed rates, the filter's own bandwidth
falls as the measurement noise grows (on y and z 44 rad/s at ±1e-3, 16 rad/s at
±2e-2), from above the rolls' band into it, and the felt noise grows 5.5 times
(its total only 1.7 times): the drones roll with it (3.7 rad/s against 0.5 without
the estimation), the rotor commands reach their limits, and the square tracks to
46 mm (3.2 without), or diverges at ±4e-2. So ``disturbance_noise`` is the tuning at
``design_noise`` (±1e-3, the default sensor); above it each coordinate's rate is
lowered until the felt noise is what it is there
(:func:`noise_scaled_disturbance_noise`): the estimation's price on the robot
stays the one it has at the design noise, and the estimate becomes slower (a
constant model error is still estimated; a step is followed later). At or below
``design_noise`` the rates, and the gains, are ``disturbance_noise``'s, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InputError
from ..robot.model import PHI1, PHI2, Q21
from ..world.sensors import SensorSettings

#: Default process noise (m/s² or rad/s²) per coordinate of q9.
PROCESS_NOISE = (0.05, 0.5, 0.5, 0.2, 0.2, 2.0, 2.0, 5.0, 5.0)
#: Default rate noise of the disturbance acceleration (m/s³ or rad/s³) per coordinate of q9.
DISTURBANCE_NOISE = (0.003, 1.5, 1.5, 0.003, 0.003, 0.1, 0.1, 3.0, 3.0)
#: Smallest measurement std (m or rad) the three-state gains are computed with (noise-free sensors).
MEASUREMENT_STD_FLOOR = 1e-9
#: Sensor noise half-width (m or rad) ``DISTURBANCE_NOISE`` is tuned for (the default sensor's).
DESIGN_NOISE = 1e-3
#: Bandwidth (rad/s) up to which the robot follows a commanded acceleration: the drone rolls'
#: natural pulsation (``Gains.roll``), through which the chain's accelerations are produced.
RESPONSE_BANDWIDTH = 20.0


@dataclass(frozen=True)
class EstimatorSettings:
    """Tuning of :class:`StateEstimator`."""

    process_noise: tuple[float, ...] = PROCESS_NOISE
    """Std of the unmodelled acceleration per coordinate of q9 (m/s², rad/s²)."""
    disturbance_estimation: bool = True
    """Estimate the acceleration the model does not explain (a third filter state)."""
    disturbance_noise: tuple[float, ...] = DISTURBANCE_NOISE
    """Std of the rate of change of that acceleration per coordinate (m/s³, rad/s³) at
    ``design_noise``: the higher, the faster the estimate follows a change (and the noisier
    it is). Noisier sensors get lower rates (:func:`noise_scaled_disturbance_noise`)."""
    design_noise: float | None = DESIGN_NOISE
    """Sensor noise half-width (m or rad) ``disturbance_noise`` is tuned for. Above it, each
    rate is lowered so that the noise of the estimate the robot feels stays what it is at
    ``design_noise``; at or below it the rates are ``disturbance_noise``. ``None``: the rates
    are ``disturbance_noise`` at every noise (the tuning before it followed the noise)."""
    response_bandwidth: float = RESPONSE_BANDWIDTH
    """Bandwidth (rad/s) up to which the robot follows a commanded acceleration (the roll
    loop's ωn): the band in which the estimate's noise is weighed."""

    def __post_init__(self) -> None:
        for name in ("process_noise", "disturbance_noise"):
            value = getattr(self, name)
            w = np.asarray(value, dtype=float)
            if w.shape != (9,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
                raise InputError(f"{name} must be 9 positive numbers, got {value!r}")
        for name in ("design_noise", "response_bandwidth"):
            value = getattr(self, name)
            if value is None and name == "design_noise":
                continue
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not (np.isfinite(value) and value > 0)
            ):
                raise InputError(f"{name} must be a positive number, got {value!r}")


def measurement_std(sensor: SensorSettings) -> np.ndarray:
    """Std (9,) of each coordinate's measurement (m or rad): the uniform noise of half-width
    n has std n/√3, and a joint encoder's step s adds s/√12."""
    std = np.full(9, sensor.noise / np.sqrt(3.0))
    if sensor.encoder_counts is not None:
        step = 2.0 * np.pi / sensor.encoder_counts
        # the drones' rolls are φ plus an encoder's angle, unless the motion capture has them
        for k in (Q21,) if sensor.mocap_rate is not None else (Q21, PHI1, PHI2):
            std[k] = np.hypot(std[k], step / np.sqrt(12.0))
    return std


def rate_gain(dt: float, measurement_std: float, process_std: float) -> float:
    """Steady-state gain (–) of a rate measurement of std ``measurement_std`` (rad/s) fused
    every ``dt`` (s) into a rate that the model predicts with a white acceleration error of
    std ``process_std`` (rad/s²): the scalar Kalman filter of a random walk, with
    ``λ = σ_w dt / σ_m``, ``κ = (−λ² + λ √(λ² + 4)) / 2``."""
    lam = process_std * dt / max(measurement_std, MEASUREMENT_STD_FLOOR)
    return float(0.5 * (-lam * lam + lam * np.sqrt(lam * lam + 4.0)))


def sample_periods(sensor: SensorSettings, dt: float) -> np.ndarray:
    """Each coordinate's measurement period (9,) (s): ``dt``, or for the coordinates of a
    motion capture (every one but q21) its period ``1 / mocap_rate`` when that is longer."""
    periods = np.full(9, float(dt))
    if sensor.mocap_rate is not None:
        periods[:] = max(float(dt), 1.0 / sensor.mocap_rate)
        periods[Q21] = dt
    return periods


def steady_state_gain(dt: float, measurement_std: float, process_std: float) -> np.ndarray:
    """Kalman gain (2,) of the double integrator with white acceleration noise, at steady state.

    The piecewise-constant white-acceleration model has the closed-form steady
    state of the α-β filter (Kalata, 1984): with the tracking index
    ``λ = σ_w dt² / σ_m`` and ``s = (4 + λ − √(8λ + λ²)) / 4``, the gains are
    ``α = 1 − s²`` on the position and ``β / dt = 2 (1 − s)² / dt`` on the velocity.
    """
    lam = process_std * dt * dt / max(measurement_std, 1e-12)
    s = (4.0 + lam - np.sqrt(8.0 * lam + lam * lam)) / 4.0
    return np.array([1.0 - s * s, 2.0 * (1.0 - s) ** 2 / dt])


def steady_state_gain_with_disturbance(
    dt: float, measurement_std: float, process_std: float, disturbance_std: float
) -> np.ndarray:
    """Kalman gain (3,) on (q, q̇, b) of ``q̈ = a + b + w``, ``ḃ = w_b``, at steady state.

    ``w`` is a white acceleration of std ``process_std`` held over each period and
    ``b`` a random walk whose rate has std ``disturbance_std``. The prior covariance
    solves the discrete Riccati equation, by the structure-preserving doubling
    algorithm (quadratic convergence; the gain of the update from the prior).
    """
    F = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    g = np.array([0.5 * dt * dt, dt, 0.0])
    Q = process_std**2 * np.outer(g, g)
    Q[2, 2] += disturbance_std**2 * dt
    r = max(measurement_std, MEASUREMENT_STD_FLOOR) ** 2
    A, G, X = F.T, np.zeros((3, 3)), Q
    G[0, 0] = 1.0 / r
    identity = np.eye(3)
    for _ in range(100):
        W = np.linalg.solve(identity + G @ X, identity)
        A, G, X_next = A @ W @ A, G + A @ W @ G @ A.T, X + A.T @ X @ W @ A
        converged = np.abs(X_next - X).max() <= 1e-14 * np.abs(X_next).max()
        X = 0.5 * (X_next + X_next.T)
        if converged:
            break
    return X[:, 0] / (X[0, 0] + r)


def felt_disturbance_noise(
    dt: float,
    measurement_std: float,
    process_std: float,
    disturbance_std: float,
    bandwidth: float = RESPONSE_BANDWIDTH,
) -> float:
    """Std of the measurement noise in ``b̂`` (m/s² or rad/s²) as the robot feels it.

    The three-state filter's error ``e`` (q, q̇, b) obeys ``e⁺ₖ₊₁ = (I − K H) F e⁺ₖ − K νₖ₊₁``
    with ``ν`` the measurement noise (std ``measurement_std``); its ``b`` part, cancelled by
    the cascade, is an acceleration the robot gets, which it follows through the rolls:
    that part through ``(ω_r/(s + ω_r))²`` (``ω_r = bandwidth``, two first-order stages of
    pole ``exp(−ω_r dt)``). The stationary variance solves the discrete Lyapunov equation
    of those five states.
    """
    K = steady_state_gain_with_disturbance(dt, measurement_std, process_std, disturbance_std)
    F = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    pole = np.exp(-bandwidth * dt)
    Phi = np.zeros((5, 5))
    Phi[:3, :3] = F - np.outer(K, F[0])  # (I − K H) F
    Phi[3, 2], Phi[3, 3] = 1.0 - pole, pole  # the first stage, fed by b's error
    Phi[4, 3], Phi[4, 4] = 1.0 - pole, pole
    G = np.zeros(5)
    G[:3] = -K
    noise = max(measurement_std, MEASUREMENT_STD_FLOOR) ** 2 * np.outer(G, G)
    P = np.linalg.solve(np.eye(25) - np.kron(Phi, Phi), noise.ravel())
    return float(np.sqrt(P[24]))


@lru_cache(maxsize=1024)  # a sweep builds one estimator per run, most with the same noise
def noise_scaled_disturbance_noise(
    dt: float,
    measurement_std: float,
    design_std: float,
    process_std: float,
    disturbance_std: float,
    bandwidth: float = RESPONSE_BANDWIDTH,
) -> float:
    """The disturbance rate std for a measurement std ``measurement_std``: ``disturbance_std``
    (tuned at the measurement std ``design_std``) when the measurements are not noisier,
    else the lower rate whose felt noise (:func:`felt_disturbance_noise`) is that of
    ``disturbance_std`` at ``design_std``.

    The felt noise grows with the rate; the root is found on log(rate) by regula falsi
    (Illinois), to 1e-12 in log(felt) (a few iterations: it is nearly a power law).
    """
    if measurement_std <= design_std:
        return disturbance_std
    target = np.log(felt_disturbance_noise(dt, design_std, process_std, disturbance_std, bandwidth))

    def excess(log_rate: float) -> float:
        felt = felt_disturbance_noise(dt, measurement_std, process_std, np.exp(log_rate), bandwidth)
        return float(np.log(felt) - target)

    hi = np.log(disturbance_std)
    f_hi = excess(hi)
    if f_hi <= 0.0:  # not noisier as the robot feels it (cannot happen for a noisier sensor)
        return disturbance_std
    lo, f_lo = hi, f_hi
    while f_lo > 0.0:  # bracket the root from below, a decade at a time
        hi, f_hi = lo, f_lo
        lo = lo - np.log(10.0)
        f_lo = excess(lo)
    x, side = lo, 0
    for _ in range(100):  # regula falsi, Illinois: the end kept twice is halved
        x = lo - f_lo * (hi - lo) / (f_hi - f_lo)
        if not lo < x < hi:
            x = 0.5 * (lo + hi)
        f_x = excess(x)
        if abs(f_x) <= 1e-12 or hi - lo <= 1e-12:
            break
        if f_x > 0.0:
            hi, f_hi = x, f_x
            f_lo = 0.5 * f_lo if side == 1 else f_lo
            side = 1
        else:
            lo, f_lo = x, f_x
            f_hi = 0.5 * f_hi if side == -1 else f_hi
            side = -1
    return float(np.exp(x))


class StateEstimator:
    """Estimates (q9, v9) from measurements and the model's predicted accelerations.

    ``std_floor`` (m or rad): the gains are those of sensors no better than it (``None``:
    down to the noise-free floors); the offboard computer's estimator has one
    (:data:`flypar.control.offboard.OFFBOARD_STD_FLOOR`).
    """

    def __init__(
        self,
        sensor: SensorSettings,
        dt: float,
        settings: EstimatorSettings | None = None,
        std_floor: float | None = None,
    ) -> None:
        self.settings = EstimatorSettings() if settings is None else settings
        self.dt = dt
        self.measurement_std = std = measurement_std(sensor)
        if std_floor is not None:  # the gains of a sensor no better than std_floor
            self.measurement_std = std = np.maximum(std, std_floor)
        self.sample_periods = periods = sample_periods(sensor, dt)
        """(9,) each coordinate's measurement period (s): ``dt``, or the motion capture's."""
        s = self.settings
        self.disturbance_gain: np.ndarray | None = None
        self.disturbance_noise: np.ndarray | None = None
        """The disturbance rate std (9,) the gains are computed with (``None`` when off):
        ``settings.disturbance_noise``, lowered for sensors noisier than ``design_noise``."""
        if s.disturbance_estimation:  # the three-state filter, (q, q̇, b)
            rates = np.array(s.disturbance_noise, dtype=float)
            if s.design_noise is not None:
                design = measurement_std(SensorSettings(noise=s.design_noise))
                rates = np.array(
                    [
                        noise_scaled_disturbance_noise(
                            periods[k],
                            std[k],
                            design[k],
                            s.process_noise[k],
                            s.disturbance_noise[k],
                            s.response_bandwidth,
                        )
                        for k in range(9)
                    ]
                )
            self.disturbance_noise = rates
            gains = np.array(
                [
                    steady_state_gain_with_disturbance(
                        periods[k], std[k], s.process_noise[k], rates[k]
                    )
                    for k in range(9)
                ]
            )
            self.disturbance_gain = gains[:, 2]
        else:  # the two-state filter, (q, q̇)
            gains = np.array(
                [steady_state_gain(periods[k], std[k], s.process_noise[k]) for k in range(9)]
            )
        self.position_gain, self.velocity_gain = gains[:, 0], gains[:, 1]
        self.q = np.zeros(9)
        self.v = np.zeros(9)
        self.b = np.zeros(9)
        """The estimated unexplained acceleration (9,) (m/s², rad/s²); zeros when off."""
        self.predicted: np.ndarray | None = None
        """The model's q̈9 for the command in force until the next measurement (set by the loop)."""
        self.last_acceleration = np.zeros(9)
        self.rate_bias = np.zeros(9)
        """(9,) the estimated bias of the measured rates (:meth:`fuse_rates`) (rad/s)."""
        """(9,) the acceleration (the model's and b) the last update predicted with."""
        self._started = False

    def fuse_rates(
        self, rates: np.ndarray, gain: np.ndarray, age: float = 0.0, bias_gain: float = 0.0
    ) -> np.ndarray:
        """Correct the estimated rates (9,) towards measured ones ``rates`` (9,) (rad/s; NaN
        where nothing measures them) by ``gain`` (9,) (:func:`rate_gain`): the drones' gyros
        between two motion-capture samples. ``age`` (s): how old the rates are, compared with
        the estimate as it was then, ``q̇ − age q̈``. The measured rates are taken less their
        estimated bias :attr:`rate_bias`, which follows the innovation by ``bias_gain`` per
        call (the positions' updates make it observable). Returns the rates estimated."""
        measured = np.isfinite(rates)
        then = self.v - age * self.last_acceleration
        innovation = np.where(measured, np.where(measured, rates, 0.0) - self.rate_bias - then, 0.0)
        self.v = self.v + gain * innovation
        self.rate_bias = self.rate_bias + bias_gain * innovation
        return self.v.copy()

    def reset(self, q9: np.ndarray, v9: np.ndarray | None = None) -> None:
        """Start from ``q9`` (9,), at rest unless ``v9`` is given."""
        self.q = np.array(q9, dtype=float)
        self.v = np.zeros(9) if v9 is None else np.array(v9, dtype=float)
        self.b = np.zeros(9)
        self.rate_bias = np.zeros(9)
        self._started = True

    def update(
        self,
        measured_q9: np.ndarray,
        acceleration: np.ndarray | None = None,
        fresh: np.ndarray | None = None,
        age: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Fuse one measurement; ``acceleration`` (9,) is the model's q̈9 since the last one.

        ``fresh`` (9,) bool says which coordinates the measurement carries anew (``None``:
        all); the others are predicted only. ``age`` (9,) (s) is how old each fresh one is
        (a motion capture's latency): it is compared with the prediction taken that far back,
        ``q − age q̇ + age² q̈ / 2``, and the correction applied now (``None``: 0).
        """
        if not self._started:
            self.reset(measured_q9)
            return self.q.copy(), self.v.copy()
        dt = self.dt
        a = np.zeros(9) if acceleration is None else acceleration
        if self.disturbance_gain is not None:
            a = a + self.b
        self.last_acceleration = a
        q_prior = self.q + dt * self.v + 0.5 * dt * dt * a
        v_prior = self.v + dt * a
        if age is None:
            innovation = measured_q9 - q_prior
        else:  # the prior as it was when the measurement was taken
            innovation = measured_q9 - (q_prior - age * v_prior + 0.5 * age * age * a)
        if fresh is not None:
            innovation = np.where(fresh, innovation, 0.0)
        self.q = q_prior + self.position_gain * innovation
        self.v = v_prior + self.velocity_gain * innovation
        if self.disturbance_gain is not None:
            self.b = self.b + self.disturbance_gain * innovation
        return self.q.copy(), self.v.copy()
