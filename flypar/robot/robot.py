"""The robot: its Pinocchio model with the paper's kinematics and dynamics as methods.

:class:`Robot` is the :class:`~flypar.robot.model.RobotModel` that
:func:`load_robot` builds, with the functions of :mod:`flypar.robot.kinematics`
(eq. 1–2) and :mod:`flypar.robot.dynamics` (eq. 6–18) as methods.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import ModelMismatchError, ResourceError
from . import dynamics as _dynamics
from . import kinematics as _kinematics
from .dynamics import FullDynamics
from .model import RobotModel, model_difference
from .params import RobotParams, resolve_params
from .urdf import urdf_string


class Robot(RobotModel):
    """The flying parallel robot loaded into Pinocchio, with its loop-closure constraint.

    Build it with :func:`load_robot`. Methods take the paper's coordinates ``q9``
    (9,) and ``v9 = dq9/dt`` (9,); see :class:`~flypar.robot.model.RobotModel` for
    its attributes.
    """

    # -- kinematics (paper §2), see flypar.robot.kinematics ------------------------
    def joint_positions(self, q9: ArrayLike) -> dict[str, np.ndarray]:
        """World positions (m) of joints ①, ②, ③ and the drones' CoMs: keys r1, r2, r3, G1, G2."""
        return _kinematics.joint_positions(self, q9)

    def drone_jacobian(self, q9: ArrayLike) -> np.ndarray:
        """J (12, 9) of eq. (1): v9 → the drones' body twists at G1, G2 (linear first)."""
        return _kinematics.drone_jacobian(self, q9)

    def chain_jacobian(self, q9: ArrayLike) -> np.ndarray:
        """J_p (4, 4) of eq. (2): dq_p/dt → planar velocities of joints ① and ②.

        Eq. (2) lives in the vertical plane: off the plane it is evaluated at
        the projection x = ψ = θ = 0.
        """
        return _kinematics.chain_jacobian(self, q9)

    def singularity_margin(self, q9: ArrayLike) -> float:
        """|sin q21|: 0 at the Type-2 singularity (links aligned), 1 farthest from it."""
        return _kinematics.singularity_margin(q9)

    def check_singularity(self, q9: ArrayLike, threshold: float | None = None) -> None:
        """Raise :class:`~flypar.errors.SingularityError` if |sin q21| < ``threshold``."""
        _kinematics.check_singularity(q9, threshold)

    # -- dynamics (paper §3), see flypar.robot.dynamics ---------------------------
    def mass_matrix(self, q9: ArrayLike) -> np.ndarray:
        """M (9, 9) of eq. (14) in the paper's coordinates."""
        return _dynamics.mass_matrix(self, q9)

    def nonlinear_effects(self, q9: ArrayLike, v9: ArrayLike) -> np.ndarray:
        """c (9,) of eq. (14): gravity, Coriolis and centrifugal effects."""
        return _dynamics.nonlinear_effects(self, q9, v9)

    def full_dynamics(self, q9: ArrayLike, v9: ArrayLike) -> FullDynamics:
        """M, c, J, J_τ, J_f, M_inv,a, A_τ of eq. (14)–(17), as a :class:`FullDynamics`."""
        return _dynamics.full_dynamics(self, q9, v9)

    def chain_dynamics(self, q9: ArrayLike, v9: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """M_p (4, 4), c_p (4,) of eq. (6): the planar chain alone, at the plane's projection."""
        return _dynamics.chain_dynamics(self, q9, v9)

    def passive_chain_model(self, q9: ArrayLike, v9: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """M_t (4, 4), c_t (4,) of eq. (11), evaluated at the projection x = ψ = θ = 0."""
        return _dynamics.passive_chain_model(self, q9, v9)


def load_robot(
    params: RobotParams | str | Path | None = None, urdf: str | Path | None = None
) -> Robot:
    """Load the robot into Pinocchio and build its loop-closure constraint.

    Parameters
    ----------
    params : RobotParams or path, optional
        Robot parameters, or a TOML file of them (:meth:`RobotParams.load`); the
        project's defaults (docs/model.md) when ``None``.
        The model is always that of ``params``: it is built from the URDF text
        generated from them (:func:`flypar.robot.urdf.urdf_string`), never from a file
        that may have been regenerated with other parameters.
    urdf : path, optional
        Read this URDF file instead. It must describe the robot of ``params``:
        its masses, inertias and joint and frame placements are checked against
        the model generated from ``params``.

    Returns
    -------
    Robot

    Raises
    ------
    ResourceError
        If ``urdf`` does not exist.
    ModelMismatchError
        If the file ``urdf`` is not the robot of ``params`` (names the first difference).
    """
    params = resolve_params(params)  # a TOML file path too, as simulate(params=...) takes
    text = urdf_string(params)
    expected = pin.buildModelFromXML(text)
    if urdf is None:
        return Robot(params, expected, None)
    path = Path(urdf)
    if not path.is_file():
        raise ResourceError(f"URDF file {path} does not exist")
    model = pin.buildModelFromUrdf(str(path))
    difference = model_difference(model, expected)
    if difference is not None:
        raise ModelMismatchError(
            f"{path} is not the robot of the given parameters: {difference}; regenerate it "
            "with `flypar urdf --params FILE --out FILE`, or load the robot without a file"
        )
    return Robot(params, model, path)


__all__ = ["Robot", "load_robot"]
