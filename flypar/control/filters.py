"""Discrete low-pass Butterworth filters and filtered differentiation (paper §5.1).

The filters are designed by the bilinear transform with pre-warping, as cascades
of second-order sections (plus one first-order section for odd orders), and run
on several channels at once.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def butterworth_sections(order: int, cutoff_hz: float, rate_hz: float) -> np.ndarray:
    """Sections (n, 5) ``[b0, b1, b2, a1, a2]`` of a low-pass Butterworth filter.

    ``y = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²) x`` per section; unit gain
    at DC, −3 dB at ``cutoff_hz``.
    """
    if int(order) != order or order < 1:
        raise InputError(f"filter order must be a positive integer, got {order!r}")
    if not 0.0 < cutoff_hz < rate_hz / 2.0:
        raise InputError(
            f"cut-off {cutoff_hz!r} Hz must lie between 0 and the Nyquist frequency "
            f"{rate_hz / 2} Hz"
        )
    K = np.tan(np.pi * cutoff_hz / rate_hz)
    sections = []
    for k in range(order // 2):
        Q = 1.0 / (2.0 * np.sin((2 * k + 1) * np.pi / (2 * order)))
        norm = 1.0 / (1.0 + K / Q + K * K)
        b0 = K * K * norm
        a1, a2 = 2.0 * (K * K - 1.0) * norm, (1.0 - K / Q + K * K) * norm
        sections.append([b0, 2.0 * b0, b0, a1, a2])
    if order % 2:
        b0 = K / (1.0 + K)
        sections.append([b0, b0, 0.0, (K - 1.0) / (K + 1.0), 0.0])
    return np.array(sections)


class LowPass:
    """A Butterworth low-pass filter on ``channels`` signals sampled at ``rate_hz``.

    Direct form II transposed; :meth:`reset` sets the steady state of a constant input.
    """

    def __init__(self, order: int, cutoff_hz: float, rate_hz: float, channels: int) -> None:
        self.order, self.cutoff_hz, self.rate_hz = order, cutoff_hz, rate_hz
        self.sections = butterworth_sections(order, cutoff_hz, rate_hz)
        self._state = np.zeros((len(self.sections), 2, channels))

    def reset(self, value: np.ndarray) -> None:
        """Start in the steady state of the constant input ``value`` (channels,)."""
        x = np.asarray(value, dtype=float)
        for i, (_, b1, b2, a1, a2) in enumerate(self.sections):
            # steady state of DF-II transposed with unit DC gain: y = x
            self._state[i, 1] = (b2 - a2) * x
            self._state[i, 0] = (b1 - a1) * x + self._state[i, 1]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = np.asarray(x, dtype=float)
        for i, (b0, b1, b2, a1, a2) in enumerate(self.sections):
            s = self._state[i]
            out = b0 * y + s[0]
            s[0] = b1 * y - a1 * out + s[1]
            s[1] = b2 * y - a2 * out
            y = out
        return y


class FilteredDerivative:
    """d/dt of a sampled signal: backward difference, then a Butterworth low-pass.

    ``second=True`` also gives the second derivative: the difference of the
    filtered first derivative, through a second filter of the same design.
    """

    def __init__(
        self, order: int, cutoff_hz: float, dt: float, channels: int, second: bool = False
    ) -> None:
        self.dt = dt
        self._first = LowPass(order, cutoff_hz, 1.0 / dt, channels)
        self._second = LowPass(order, cutoff_hz, 1.0 / dt, channels) if second else None
        self._previous: np.ndarray | None = None
        self._previous_rate = np.zeros(channels)

    def reset(self, value: np.ndarray, rate: np.ndarray | None = None) -> None:
        """Start from ``value`` moving at ``rate`` (zero by default), without transient."""
        self._previous = np.array(value, dtype=float)
        rate = np.zeros_like(self._previous) if rate is None else np.asarray(rate, float)
        self._first.reset(rate)
        self._previous_rate = rate.copy()
        if self._second is not None:
            self._second.reset(np.zeros_like(rate))

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(first derivative, second derivative or None) after sample ``x``."""
        x = np.asarray(x, dtype=float)
        if self._previous is None:
            self.reset(x)
        rate = self._first((x - self._previous) / self.dt)
        self._previous = x.copy()
        acceleration = None
        if self._second is not None:
            acceleration = self._second((rate - self._previous_rate) / self.dt)
        self._previous_rate = rate.copy()  # the caller may change what it is given
        return rate, acceleration
