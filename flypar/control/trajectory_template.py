"""The shape of a desired trajectory of one's own: copy this file and fill in :meth:`evaluate`.

Give an object of this shape to the run (``flypar.Follow(MyTrajectory())``, or
``simulate(..., trajectory=MyTrajectory())``): the loop asks it for the reference of
every tick, and the checks before the run sample it (the singular band, the drones'
clearance, the rotor limits at rest). :class:`flypar.Trajectory` (rest-to-rest edges
through waypoints) is flypar's own, of the same shape. Its references are evaluated once
before the run, so the compiled loop still runs in the kernel.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


class TrajectoryTemplate:
    """A desired q_p(t) = [y, z, φ, q21] (m, rad) with its first two derivatives.

    Attributes
    ----------
    start, end : float
        When its motion starts and ends (s): the summary's window. ``end == start``: a
        hold. At ``t = 0`` it must be at the robot's start pose
        (:func:`flypar.default_configuration`), at rest.
    """

    start: float = 0.0
    end: float = 0.0

    @property
    def moves(self) -> bool:
        """Whether it moves (``end > start``); a hold does not."""
        return self.end > self.start

    def evaluate(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_p^d, q̇_p^d, q̈_p^d at each time of ``t`` (N,) (s), each (N, 4)."""
        raise NotImplementedError("a trajectory gives q_p, its rate and acceleration")

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_p^d, q̇_p^d, q̈_p^d at time ``t`` (s), each (4,)."""
        position, rate, acceleration = self.evaluate([t])
        return position[0], rate[0], acceleration[0]


def moves(trajectory) -> bool:
    """Whether a trajectory of this shape moves: its ``moves``, or ``end > start``."""
    flag = getattr(trajectory, "moves", None)
    return bool(trajectory.end > trajectory.start) if flag is None else bool(flag)


def evaluate_checked(trajectory, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``trajectory.evaluate(times)``, refused unless it is three finite (N, 4) arrays.

    Raises
    ------
    InputError
        Naming what ``evaluate`` gave, or the first time (s) and quantity not finite.
    """
    from ..errors import InputError

    times = np.asarray(times, dtype=float)
    name = type(trajectory).__name__
    try:
        arrays = tuple(np.asarray(a, dtype=float) for a in trajectory.evaluate(times))
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}.evaluate(times) must give q_p, q̇_p, q̈_p: {exc}") from None
    shapes = [a.shape for a in arrays]
    if len(arrays) != 3 or any(shape != (len(times), 4) for shape in shapes):
        raise InputError(
            f"{name}.evaluate(times) must give (q_p, q̇_p, q̈_p), each ({len(times)}, 4) "
            f"for {len(times)} times, got shapes {shapes}"
        )
    for what, array in zip(("q_p", "q̇_p", "q̈_p"), arrays, strict=True):
        bad = np.flatnonzero(~np.isfinite(array).all(axis=1))
        if bad.size:
            raise InputError(
                f"{name}.evaluate gives a {what} that is not finite at t = {times[bad[0]]:g} s: "
                f"{array[bad[0]]}"
            )
    return arrays


__all__ = ["TrajectoryTemplate", "evaluate_checked", "moves"]
