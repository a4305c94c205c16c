"""The shape of a controller of one's own: copy this file and fill in :meth:`step`.

Give an object of this shape to the run (``flypar.Vehicle(controller=MyController())``,
or ``simulate(..., controller=MyController())``) and the loop flies it instead of
flypar's cascade: each control period (1 ms) it gets the state estimate and the
reference, and returns the eight rotor forces. Everything else stays as it is: the
sensors, flypar's state estimator (which predicts with the model's response to your
rotor forces), the plant (compiled or Python), the log, the summary and the checks. A
controller of one's own runs in Python, so the loop runs at Python's speed around the
engine's compiled parts. docs/custom.md has an example (a PD on the drones' rolls);
:class:`flypar.CascadeController` is flypar's own controller.
"""

from __future__ import annotations

import numpy as np


class ControllerTemplate:
    """A controller the loop can fly: :meth:`reset` once, then :meth:`step` each period."""

    def reset(self) -> None:
        """Called once, before the run's first tick."""

    def step(
        self,
        t: float,
        q9: np.ndarray,
        v9: np.ndarray,
        reference: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> np.ndarray:
        """The rotor forces (8,) (N) of this control period.

        Parameters
        ----------
        t : float
            Time of the tick (s).
        q9, v9 : (9,) the estimated q9 = [x, y, z, ψ, θ, φ, q21, φ1, φ2] (m, rad) and its
            rate (m/s, rad/s): what the controller sees, never the plant's truth.
        reference : the desired q_p = [y, z, φ, q21] (m, rad), its rate and acceleration,
            each (4,).

        Returns
        -------
        (8,) rotor forces (N): drone 1's rotors 1–4, then drone 2's. The plant clips them
        to the rotor limits.
        """
        raise NotImplementedError("a controller returns the 8 rotor forces of each period")


__all__ = ["ControllerTemplate"]
