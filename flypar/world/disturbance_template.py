"""The shape of a disturbance of one's own: copy this file and fill in :meth:`forces`.

Give an object of this shape to the world (``flypar.World(forces=MyGust())``, or
``simulate(..., forces=MyGust())``; a plain function ``f(t, q9, v9)`` works too): each
control period the loop asks it for the forces on the robot at the plant's true state,
and the plant applies them, held over the period, on top of the
:class:`flypar.Disturbances` (rotor lag, tool force, wind, delay). The log's
``external_forces`` column holds their sum. A disturbance of the state runs in Python,
so the loop runs at Python's speed around the engine's compiled parts.
"""

from __future__ import annotations

import numpy as np


class DisturbanceTemplate:
    """World forces on the robot as a function of time and of its state."""

    def forces(self, t: float, q9: np.ndarray, v9: np.ndarray) -> np.ndarray:
        """The forces (3, 3) (N, world frame) for the period from ``t`` (s).

        Rows: on the tool, on drone 1's CoM, on drone 2's CoM. ``q9``, ``v9`` (9,) are the
        plant's true state (m, rad; m/s, rad/s).
        """
        raise NotImplementedError("a disturbance gives the (3, 3) forces of each period")


__all__ = ["DisturbanceTemplate"]
