"""What decides: the trajectory, the state estimate and the cascade of paper §4.

``trajectory`` (the desired q_p) and ``interaction`` (the push's task) give the
references; ``filters`` and ``estimator`` turn measurements into (q9, v9) and the
unexplained acceleration; ``cascade`` (eq. 19–29, force/position control) computes the
rotor forces.
"""

from .cascade import (
    CascadeController,
    ContactReference,
    ControllerSettings,
    ControlOutput,
    Gains,
    InteractionSettings,
)
from .presets import out_of_plane_settings

__all__ = [
    "CascadeController",
    "ContactReference",
    "ControlOutput",
    "ControllerSettings",
    "Gains",
    "InteractionSettings",
    "out_of_plane_settings",
]
