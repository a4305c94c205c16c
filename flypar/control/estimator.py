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
"""

from __future__ import annotations

from dataclasses import dataclass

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


@dataclass(frozen=True)
class EstimatorSettings:
    """Tuning of :class:`StateEstimator`."""

    process_noise: tuple[float, ...] = PROCESS_NOISE
    """Std of the unmodelled acceleration per coordinate of q9 (m/s², rad/s²)."""
    disturbance_estimation: bool = True
    """Estimate the acceleration the model does not explain (a third filter state)."""
    disturbance_noise: tuple[float, ...] = DISTURBANCE_NOISE
    """Std of the rate of change of that acceleration per coordinate (m/s³, rad/s³): the
    higher, the faster the estimate follows a change (and the noisier it is)."""

    def __post_init__(self) -> None:
        for name in ("process_noise", "disturbance_noise"):
            value = getattr(self, name)
            w = np.asarray(value, dtype=float)
            if w.shape != (9,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
                raise InputError(f"{name} must be 9 positive numbers, got {value!r}")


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


class StateEstimator:
    """Estimates (q9, v9) from measurements and the model's predicted accelerations."""

    def __init__(
        self,
        sensor: SensorSettings,
        dt: float,
        settings: EstimatorSettings | None = None,
    ) -> None:
        self.settings = EstimatorSettings() if settings is None else settings
        self.dt = dt
        std = np.full(9, sensor.noise / np.sqrt(3.0))
        if sensor.encoder_counts is not None:
            step = 2.0 * np.pi / sensor.encoder_counts
            for k in (Q21, PHI1, PHI2):
                std[k] = np.hypot(std[k], step / np.sqrt(12.0))
        self.measurement_std = std
        s = self.settings
        self.disturbance_gain: np.ndarray | None = None
        if s.disturbance_estimation:  # the three-state filter, (q, q̇, b)
            gains = np.array(
                [
                    steady_state_gain_with_disturbance(
                        dt, std[k], s.process_noise[k], s.disturbance_noise[k]
                    )
                    for k in range(9)
                ]
            )
            self.disturbance_gain = gains[:, 2]
        else:  # the two-state filter, (q, q̇)
            gains = np.array([steady_state_gain(dt, std[k], s.process_noise[k]) for k in range(9)])
        self.position_gain, self.velocity_gain = gains[:, 0], gains[:, 1]
        self.q = np.zeros(9)
        self.v = np.zeros(9)
        self.b = np.zeros(9)
        """The estimated unexplained acceleration (9,) (m/s², rad/s²); zeros when off."""
        self.predicted: np.ndarray | None = None
        """The model's q̈9 for the command in force until the next measurement (set by the loop)."""
        self._started = False

    def reset(self, q9: np.ndarray, v9: np.ndarray | None = None) -> None:
        """Start from ``q9`` (9,), at rest unless ``v9`` is given."""
        self.q = np.array(q9, dtype=float)
        self.v = np.zeros(9) if v9 is None else np.array(v9, dtype=float)
        self.b = np.zeros(9)
        self._started = True

    def update(
        self, measured_q9: np.ndarray, acceleration: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Fuse one measurement; ``acceleration`` (9,) is the model's q̈9 since the last one."""
        if not self._started:
            self.reset(measured_q9)
            return self.q.copy(), self.v.copy()
        dt = self.dt
        a = np.zeros(9) if acceleration is None else acceleration
        if self.disturbance_gain is not None:
            a = a + self.b
        q_prior = self.q + dt * self.v + 0.5 * dt * dt * a
        v_prior = self.v + dt * a
        innovation = measured_q9 - q_prior
        self.q = q_prior + self.position_gain * innovation
        self.v = v_prior + self.velocity_gain * innovation
        if self.disturbance_gain is not None:
            self.b = self.b + self.disturbance_gain * innovation
        return self.q.copy(), self.v.copy()
