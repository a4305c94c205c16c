"""Desired trajectories of the passive chain q_p^d = [y, z, φ, q21] (paper §5.3).

Each edge is a rest-to-rest polynomial of degree 9, so that the position and its
first four derivatives are continuous everywhere (zero at both ends of an edge).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..validation import as_vector
from .trajectory_template import TrajectoryTemplate

#: The default square (docs/model.md): corners (Δy, Δz, φ, q21) relative to the start
#: position, angles in deg.
SQUARE_CORNERS_DEG = (
    (0.0, 0.0, 60.0, 60.0),
    (0.4, 0.0, 50.0, 70.0),
    (0.4, 0.4, 65.0, 55.0),
    (0.0, 0.4, 70.0, 65.0),
    (0.0, 0.0, 60.0, 60.0),
)
#: When the square starts (s): after the stabilisation from level drones.
SQUARE_START = 3.0


def smooth_step(tau: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s(τ), s'(τ), s''(τ) of the degree-9 rest-to-rest profile on τ ∈ [0, 1].

    ``s = 126τ⁵ − 420τ⁶ + 540τ⁷ − 315τ⁸ + 70τ⁹``: s(0) = 0, s(1) = 1, and its
    derivatives 1 to 4 vanish at both ends.
    """
    t = np.clip(tau, 0.0, 1.0)
    s = t**5 * (126.0 + t * (-420.0 + t * (540.0 + t * (-315.0 + 70.0 * t))))
    ds = t**4 * (630.0 + t * (-2520.0 + t * (3780.0 + t * (-2520.0 + 630.0 * t))))
    dds = t**3 * (2520.0 + t * (-12600.0 + t * (22680.0 + t * (-17640.0 + 5040.0 * t))))
    return s, ds, dds


@dataclass(frozen=True)
class Trajectory(TrajectoryTemplate):
    """Piecewise rest-to-rest motion through ``waypoints`` (n, 4), one edge per ``durations``.

    Before ``start`` and after the last edge the first/last waypoint is held.
    """

    waypoints: np.ndarray
    durations: np.ndarray
    start: float = 0.0

    def __post_init__(self) -> None:
        w = np.atleast_2d(np.asarray(self.waypoints, dtype=float))
        d = np.atleast_1d(np.asarray(self.durations, dtype=float))
        if w.ndim != 2 or w.shape[1] != 4 or len(d) != len(w) - 1:
            raise InputError(
                f"waypoints must be (n, 4) and durations (n − 1,), got {w.shape} and {d.shape}"
            )
        if np.any(~(d > 0)) or not np.all(np.isfinite(w)) or not np.all(np.isfinite(d)):
            raise InputError("edge durations must be positive and waypoints finite")
        object.__setattr__(self, "waypoints", w)
        object.__setattr__(self, "durations", d)
        # when each waypoint is reached (s), computed once: __call__ runs every tick
        object.__setattr__(self, "_times", self.start + np.concatenate([[0.0], np.cumsum(d)]))

    @property
    def moves(self) -> bool:
        """Whether the trajectory has an edge (a hold has none)."""
        return len(self.durations) > 0

    @property
    def waypoint_times(self) -> np.ndarray:
        """(n,) time (s) at which each waypoint is reached: ``start``, then each edge's end."""
        return self._times.copy()

    @property
    def end(self) -> float:
        """Time the last edge ends (s)."""
        return self.start + float(self.durations.sum())

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_p^d, q̇_p^d, q̈_p^d at time ``t`` (s), each (4,)."""
        position, rate, acceleration = self.evaluate(t)
        return position[0], rate[0], acceleration[0]

    def evaluate(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_p^d, q̇_p^d, q̈_p^d at each time of ``t`` (N,), each (N, 4).

        Before ``start`` and from the end on: the first/last waypoint at rest.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n = len(t)
        if not self.moves:
            return np.tile(self.waypoints[0], (n, 1)), np.zeros((n, 4)), np.zeros((n, 4))
        k = np.clip(np.searchsorted(self._times, t, side="right") - 1, 0, len(self.durations) - 1)
        T = self.durations[k][:, None]
        s, ds, dds = smooth_step((t[:, None] - self._times[k][:, None]) / T)
        delta = self.waypoints[k + 1] - self.waypoints[k]
        position = self.waypoints[k] + s * delta
        rate, acceleration = ds / T * delta, dds / T**2 * delta
        before, after = t <= self.start, t >= self.end
        position[before], position[after] = self.waypoints[0], self.waypoints[-1]
        rate[before | after] = acceleration[before | after] = 0.0
        return position, rate, acceleration

    def sample(self, t: ArrayLike) -> np.ndarray:
        """q_p^d at each time of ``t`` (N,): (N, 4)."""
        return np.array([self(float(tk))[0] for tk in np.atleast_1d(t)])


def hold(q_p: ArrayLike) -> Trajectory:
    """Hold ``q_p`` (4,) for ever: the stabilisation scenario's reference."""
    return Trajectory(as_vector(q_p, 4, "q_p")[None, :], np.zeros(0))


def square(start_q_p: ArrayLike, edge_time: float = 3.0, start: float = SQUARE_START) -> Trajectory:
    """The default square from ``start_q_p`` (the first corner), ``edge_time`` (s) per edge."""
    q_p = as_vector(start_q_p, 4, "start_q_p")
    if not (np.isfinite(edge_time) and edge_time > 0):
        raise InputError(f"edge time t_e must be a positive number of seconds, got {edge_time!r}")
    corners = np.array(SQUARE_CORNERS_DEG)
    waypoints = np.column_stack(
        [q_p[0] + corners[:, 0], q_p[1] + corners[:, 1], np.radians(corners[:, 2:])]
    )
    return Trajectory(waypoints, np.full(4, float(edge_time)), start)
