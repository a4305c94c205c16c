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
from ..robot.model import PHI, PHI1, PHI2, PSI, Q21, THETA, X, Y, Z

#: Default encoder resolution (counts per turn).
ENCODER_COUNTS = 2**14
#: Highest motion-capture rate (Hz): the control rate.
MOCAP_RATE_MAX = 1000.0
#: Longest motion-capture latency accepted (s).
MOCAP_LATENCY_MAX = 0.1
#: The coordinates of q9 the motion capture measures (all but q21: the encoders').
MOCAP_COORDINATES = (X, Y, Z, PSI, THETA, PHI, PHI1, PHI2)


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
    mocap_rate: float | None = None
    """Rate (Hz) of a motion capture that measures the tool's, the links' and the drones'
    poses (every coordinate of q9 but q21, which the joint encoders measure every control
    period); ``None``: every coordinate is measured every control period (the default)."""
    mocap_latency: float = 0.0
    """Age (s) of a motion-capture sample when the estimator receives it (the capture's
    processing and its link), with ``mocap_rate``."""

    def __post_init__(self) -> None:
        if self.mocap_rate is not None and (
            isinstance(self.mocap_rate, bool)
            or not isinstance(self.mocap_rate, (int, float))
            or not (np.isfinite(self.mocap_rate) and 0.0 < self.mocap_rate <= MOCAP_RATE_MAX)
        ):
            raise InputError(
                f"mocap_rate must be a rate in (0, {MOCAP_RATE_MAX:g}] Hz or None, "
                f"got {self.mocap_rate!r}"
            )
        if (
            isinstance(self.mocap_latency, bool)
            or not isinstance(self.mocap_latency, (int, float))
            or not (np.isfinite(self.mocap_latency) and 0.0 <= self.mocap_latency)
        ):
            raise InputError(
                f"mocap_latency must be a non-negative time (s), got {self.mocap_latency!r}"
            )
        if self.mocap_latency > MOCAP_LATENCY_MAX:
            raise InputError(
                f"mocap_latency = {self.mocap_latency:g} s: at most {MOCAP_LATENCY_MAX:g} s "
                "(milliseconds given for seconds?)"
            )
        if self.mocap_latency > 0.0 and self.mocap_rate is None:
            raise InputError("mocap_latency is the motion capture's: give mocap_rate with it")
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
        self._mocap_rng = np.random.default_rng([settings.seed, 0x4D4F4341])

    def mocap_sample(self, q9_true: np.ndarray) -> np.ndarray:
        """One motion-capture sample (9,) of the pose ``q9_true`` (9,): uniform noise on every
        coordinate (its q21 is not used), from the capture's own seeded stream."""
        q9 = np.array(q9_true, dtype=float)
        if self.settings.noise > 0.0:
            q9 += self._mocap_rng.uniform(-self.settings.noise, self.settings.noise, 9)
        return q9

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


def mocap_schedule(
    rate: float, latency: float, dt: float, n: int, period: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """When a motion capture's samples are taken and when the estimator gets them.

    Sample ``m`` is taken at tick ``⌊m / (rate dt)⌋`` (the control period's grid) and
    received ``⌈latency / dt⌉`` ticks later. Returns ``(taken, fresh)``: the tick each sample
    is taken at (M,), and for each of the run's ``n + 1`` ticks the newest sample received
    since the estimator's last update (every ``period`` ticks), or −1 where none is new.
    The run starts with the capture streaming and the robot at rest: at tick 0 the first
    sample is at hand whatever the latency.
    """
    delay = int(np.ceil(latency / dt - 1e-9))
    count = int(np.floor(n * dt * rate + 1e-9)) + 1
    taken = np.floor(np.arange(count) / (rate * dt) + 1e-9).astype(np.int64)
    received = taken + delay
    fresh = np.full(n + 1, -1, dtype=np.int64)
    fresh[0] = last = 0
    for k in range(period, n + 1, period):
        newest = int(np.searchsorted(received, k, side="right")) - 1
        if newest > last:
            fresh[k] = last = newest
    return taken, fresh
