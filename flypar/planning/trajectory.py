"""The planner's trajectories: :class:`flypar.Trajectory` with the chain's shape free within
each edge.

Each edge keeps the rest-to-rest profile s(τ) of :class:`~flypar.Trajectory` for every
coordinate, and adds to the shape (φ, q21) two bumps, ``c_1 β_1(τ) + c_2 β_2(τ)``::

    β_1 = 1024 τ⁵ (1 − τ)⁵                 (symmetric, 1 at mid-edge)
    β_2 = k τ⁵ (1 − τ)⁵ (1 − 2τ)           (antisymmetric, k so that its peak is 1)

Both vanish at the edge's ends with their first four derivatives, so the motion stays
rest-to-rest at every waypoint and four times continuously differentiable (the exact
rolls need the chain's reference up to its 4th derivative). The planner moves the shape
mid-edge where the tool accelerates: there the joint forces turn, and the shape can turn
them back (docs/agility.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import Polynomial
from numpy.typing import ArrayLike

from ..control.trajectory import Trajectory
from ..errors import InputError

_T = Polynomial([0.0, 1.0])
_BASE = _T**5 * (1.0 - _T) ** 5
#: The two bumps β_1, β_2 of an edge (on τ ∈ [0, 1]), each with its peak |β| = 1.
BUMPS = (1024.0 * _BASE, _BASE * (1.0 - 2.0 * _T))
BUMPS = (BUMPS[0], BUMPS[1] / np.abs(BUMPS[1](np.linspace(0.0, 1.0, 2001))).max())
#: Each bump with its first two derivatives (on τ).
BUMP_DERIVATIVES = tuple((b, b.deriv(1), b.deriv(2)) for b in BUMPS)


@dataclass(frozen=True)
class ShapedTrajectory(Trajectory):
    """:class:`~flypar.Trajectory` through ``waypoints`` with the shape bumps ``bumps``
    (n − 1, 2, 2): per edge, per bump (β_1, β_2), the amplitudes (rad) on (φ, q21)."""

    bumps: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))

    def __post_init__(self) -> None:
        super().__post_init__()
        b = np.asarray(self.bumps, dtype=float)
        edges = len(self.durations)
        if b.size == 0:
            b = np.zeros((edges, 2, 2))
        if b.shape != (edges, 2, 2) or not np.all(np.isfinite(b)):
            raise InputError(
                f"bumps must be ({edges}, 2, 2) finite amplitudes (rad), got {b.shape}"
            )
        object.__setattr__(self, "bumps", b)

    def evaluate(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_p^d, q̇_p^d, q̈_p^d at each time of ``t`` (N,), each (N, 4)."""
        position, rate, acceleration = super().evaluate(t)
        if not self.moves or not np.any(self.bumps):
            return position, rate, acceleration
        t = np.atleast_1d(np.asarray(t, dtype=float))
        times = self.waypoint_times
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(self.durations) - 1)
        T = self.durations[k]
        tau = np.clip((t - times[k]) / T, 0.0, 1.0)
        inside = ((t > self.start) & (t < self.end))[:, None]
        for j, (b, db, ddb) in enumerate(BUMP_DERIVATIVES):
            c = self.bumps[k, j] * inside  # (N, 2): on φ and q21
            position[:, 2:] += c * b(tau)[:, None]
            rate[:, 2:] += c * (db(tau) / T)[:, None]
            acceleration[:, 2:] += c * (ddb(tau) / T**2)[:, None]
        return position, rate, acceleration


__all__ = ["BUMPS", "BUMP_DERIVATIVES", "ShapedTrajectory"]
