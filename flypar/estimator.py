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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .model import PHI1, PHI2, Q21
from .sensors import SensorSettings

#: Default process noise (m/s² or rad/s²) per coordinate of q9.
PROCESS_NOISE = (0.05, 0.5, 0.5, 0.2, 0.2, 2.0, 2.0, 5.0, 5.0)


@dataclass(frozen=True)
class EstimatorSettings:
    """Tuning of :class:`StateEstimator`."""

    process_noise: tuple[float, ...] = PROCESS_NOISE
    """Std of the unmodelled acceleration per coordinate of q9 (m/s², rad/s²)."""

    def __post_init__(self) -> None:
        w = np.asarray(self.process_noise, dtype=float)
        if w.shape != (9,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise InputError(
                f"process_noise must be 9 positive numbers, got {self.process_noise!r}"
            )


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
        gains = np.array(
            [steady_state_gain(dt, std[k], self.settings.process_noise[k]) for k in range(9)]
        )
        self.position_gain, self.velocity_gain = gains[:, 0], gains[:, 1]
        self.q = np.zeros(9)
        self.v = np.zeros(9)
        self.predicted: np.ndarray | None = None
        """The model's q̈9 for the command in force until the next measurement (set by the loop)."""
        self._started = False

    def reset(self, q9: np.ndarray, v9: np.ndarray | None = None) -> None:
        """Start from ``q9`` (9,), at rest unless ``v9`` is given."""
        self.q = np.array(q9, dtype=float)
        self.v = np.zeros(9) if v9 is None else np.array(v9, dtype=float)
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
        q_prior = self.q + dt * self.v + 0.5 * dt * dt * a
        v_prior = self.v + dt * a
        innovation = measured_q9 - q_prior
        self.q = q_prior + self.position_gain * innovation
        self.v = v_prior + self.velocity_gain * innovation
        return self.q.copy(), self.v.copy()
