"""Measurement model (paper §5.1): noisy pose, quantised encoders.

The full q9 is measured: the three joint angles (① φ1 − φ, ③ q21, ② φ2 − φ − q21)
by encoders of ``encoder_counts`` counts per turn, then every coordinate gets a
uniform noise in ``[−noise, noise]`` (m or rad), drawn from a generator seeded
with ``seed``. With ``noise = 0`` and ``encoder_counts = None`` the measurement is
exact. Velocities are never measured: :mod:`flypar.control.estimator` estimates them.

In runs with walls, a force sensor at the tool (``force_sensor``, on by default)
measures the force the environment applies to the tool (world frame) with a
uniform noise of half-width ``force_noise`` (N) on each axis, drawn from its own
seeded stream (so the pose noise is the same with or without it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..robot.model import PHI, PHI1, PHI2, Q21

#: Default encoder resolution (counts per turn).
ENCODER_COUNTS = 2**14


@dataclass(frozen=True)
class SensorSettings:
    """How q9 is measured and v9 estimated."""

    noise: float = 1e-3
    """Half-width of the uniform noise on every coordinate (m or rad)."""
    encoder_counts: int | None = ENCODER_COUNTS
    """Counts per turn of the joint encoders; ``None`` for no quantisation."""
    seed: int = 0
    """Seed of the noise generator: the same seed gives the same noise."""
    force_sensor: bool = True
    """Whether a force sensor at the tool measures the contact force (runs with walls);
    without it the controller estimates that force from its disturbance estimate."""
    force_noise: float = 0.05
    """Half-width of the uniform noise of the force sensor on each axis (N)."""

    def __post_init__(self) -> None:
        if not isinstance(self.force_sensor, bool):
            raise InputError(f"force_sensor must be True or False, got {self.force_sensor!r}")
        if not (
            isinstance(self.force_noise, (int, float))
            and np.isfinite(self.force_noise)
            and self.force_noise >= 0.0
        ):
            raise InputError(
                f"force_noise must be a non-negative number (N), got {self.force_noise!r}"
            )
        if not (np.isfinite(self.noise) and self.noise >= 0.0):
            raise InputError(f"noise must be a non-negative number (m or rad), got {self.noise!r}")
        if self.encoder_counts is not None and (
            int(self.encoder_counts) != self.encoder_counts or self.encoder_counts < 4
        ):
            raise InputError(
                f"encoder_counts must be an integer >= 4 or None, got {self.encoder_counts!r}"
            )


class Sensors:
    """Measures the plant's q9, tick by tick (one seeded noise generator per instance)."""

    def __init__(self, settings: SensorSettings) -> None:
        self.settings = settings
        self._rng = np.random.default_rng(settings.seed)
        self._force_rng = np.random.default_rng([settings.seed, 0x464F5243])

    def measure_force(self, force_true: np.ndarray) -> np.ndarray:
        """One reading (3,) of the force sensor at the tool (N, world frame)."""
        noise = self.settings.force_noise
        if noise == 0.0:
            return np.array(force_true, dtype=float)
        return force_true + self._force_rng.uniform(-noise, noise, 3)

    def measure(self, q9_true: np.ndarray) -> np.ndarray:
        """One measurement of q9 (9,): quantised joint angles, then uniform noise."""
        s = self.settings
        q9 = np.array(q9_true, dtype=float)
        if s.encoder_counts is not None:
            step = 2.0 * np.pi / s.encoder_counts
            joint1, joint3 = q9[PHI1] - q9[PHI], q9[Q21]
            joint2 = q9[PHI2] - q9[PHI] - q9[Q21]
            joint1, joint3, joint2 = (np.round(a / step) * step for a in (joint1, joint3, joint2))
            q9[Q21] = joint3
            q9[PHI1] = q9[PHI] + joint1
            q9[PHI2] = q9[PHI] + joint3 + joint2
        if s.noise > 0.0:
            q9 += self._rng.uniform(-s.noise, s.noise, 9)
        return q9
