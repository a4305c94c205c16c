"""A controller of one's own (:mod:`flypar.control.controller_template`'s shape) in the loop.

:class:`CustomController` gives such a controller the interface the loop drives
flypar's cascade through: it calls the controller's ``step`` each tick, and fills what
the log and the state estimator need from its rotor forces: the thrusts and torques
they make (the mixer) and the model's acceleration under them (eq. 15, from
Pinocchio's terms at the estimated state).
"""

from __future__ import annotations

import inspect

import numpy as np
from numpy.typing import ArrayLike

from ..errors import FlyparError, InputError, SimulationError
from ..robot.allocation import Mixer
from ..robot.dynamics import tick_terms
from ..robot.robot import Robot
from ..validation import as_vector
from .cascade import ControlOutput, model_acceleration


def is_custom(controller: object) -> bool:
    """Whether ``controller`` is a controller of one's own (not flypar's settings)."""
    return controller is not None and callable(getattr(controller, "step", None))


def _check_signature(controller: object) -> None:
    """Refuse, before the run, a ``step`` that cannot take ``(t, q9, v9, reference)``."""
    try:
        signature = inspect.signature(controller.step)
    except (TypeError, ValueError):  # a builtin without one: leave it to the first tick
        return
    try:
        signature.bind(0.0, np.zeros(9), np.zeros(9), (np.zeros(4),) * 3)
    except TypeError as exc:
        raise InputError(
            f"{type(controller).__name__}.step{signature} cannot be called as "
            f"step(t, q9, v9, reference) ({exc}): see flypar.control.controller_template"
        ) from None


class CustomController:
    """The loop's controller for ``controller`` (an object with ``step(t, q9, v9, reference)``).

    Parameters
    ----------
    robot : Robot
        The controller's model (for the mixer and the model's prediction).
    controller : object
        Of :class:`~flypar.control.controller_template.ControllerTemplate`'s shape.
    dt : float
        The control period (s): tick ``k`` is at ``k dt``.
    """

    def __init__(self, robot: Robot, controller: object, dt: float) -> None:
        if not is_custom(controller):
            raise InputError(
                "a controller of one's own needs a step(t, q9, v9, reference) method returning "
                f"8 rotor forces (see flypar.control.controller_template), got {controller!r}"
            )
        _check_signature(controller)
        self.robot, self.controller, self.dt = robot, controller, dt
        self.mixer = Mixer(robot.params)
        self.settings = None
        self._k = 0
        self._terms = None
        reset = getattr(controller, "reset", None)
        if callable(reset):
            reset()

    def step(
        self,
        q9: ArrayLike,
        v9: ArrayLike,
        q_p_desired: ArrayLike,
        qd_p_desired: ArrayLike,
        qdd_p_desired: ArrayLike,
        disturbance: ArrayLike | None = None,
        contact: object | None = None,
        tool_force: ArrayLike | None = None,
    ) -> ControlOutput:
        """One tick: the controller's rotor forces, their wrenches and the model's q̈9."""
        q9, v9 = as_vector(q9, 9, "q9"), as_vector(v9, 9, "v9")
        desired = (q_p_desired, qd_p_desired, qdd_p_desired)
        reference = tuple(np.array(x, dtype=float) for x in desired)
        t = self._k * self.dt
        self._k += 1
        try:
            forces = self.controller.step(t, q9.copy(), v9.copy(), reference)
            forces = as_vector(forces, 8, "the controller's rotor forces").copy()
        except InputError as exc:
            raise InputError(f"at t = {t:.3f} s: {exc}") from None
        except FlyparError:
            raise
        except Exception as exc:  # the user's code failed: say where, keep its traceback
            raise SimulationError(
                f"the controller of one's own ({type(self.controller).__name__}.step) raised "
                f"{type(exc).__name__}: {exc}",
                t,
            ) from exc
        self._terms = tick_terms(self.robot, q9, v9)
        self._tool_force = None if tool_force is None else as_vector(tool_force, 3, "tool_force")
        wrench = self.mixer.wrenches(forces)
        zeros = np.zeros(4)
        return ControlOutput(
            rotor_forces=forces,
            thrusts=wrench[:, 2].copy(),
            torques=wrench[:, 3:].ravel(),
            attitude_desired=zeros.copy(),
            attitude_rate_desired=zeros.copy(),
            attitude_acceleration_desired=zeros.copy(),
            u_p=zeros.copy(),
            u_a=zeros.copy(),
            chain_forces=zeros.copy(),
            com=np.zeros(2),
            predicted_acceleration=model_acceleration(
                self._terms, self.mixer, forces, self._tool_force
            ),
        )

    def predict(self, rotor_forces: ArrayLike) -> np.ndarray:
        """The model's q̈9 (9,) at the last tick's state under ``rotor_forces`` (8,) (N)."""
        rotor_forces = as_vector(rotor_forces, 8, "rotor_forces")
        return model_acceleration(self._terms, self.mixer, rotor_forces, self._tool_force)


__all__ = ["CustomController", "is_custom"]
