"""Controller and estimator settings that go together, named for what they are for."""

from __future__ import annotations

from dataclasses import replace

from ..robot.model import PSI, THETA, X
from .cascade import ControllerSettings, Gains
from .estimator import EstimatorSettings

#: The estimator's disturbance rate (m/s³, rad/s³) on x, ψ and θ out of the plane.
OUT_OF_PLANE_RATE = 0.1
#: ωn (rad/s) of the lateral loop out of the plane (the paper's: 2).
OUT_OF_PLANE_LATERAL = 4.0


def out_of_plane_settings(
    gains: Gains | None = None,
    perturbation_compensation: bool = True,
    controller: ControllerSettings | None = None,
    estimator: EstimatorSettings | None = None,
) -> dict:
    """``controller`` and ``estimator`` settings that cancel forces out of the robot's plane.

    The lateral loop cancels the CoM's unexplained x acceleration
    (``lateral_disturbance``), the attitude's feedforward comes from the models
    (``attitude_feedforward="reference"``, which lets the lateral loop run at
    :data:`OUT_OF_PLANE_LATERAL` under the pitch loop's 7 rad/s), and the estimator's
    disturbance rates on x, ψ and θ are raised to :data:`OUT_OF_PLANE_RATE` (from 0.003);
    a drone short of yaw moment gives up yaw first (``yaw_gives_way``), not its roll.
    docs/robustness.md ("Out of the plane") measures it: a 0.5 N x force at the tool to
    2.2 mm RMS instead of 27 mm, the nominal square at 0.39 mm.

    Parameters
    ----------
    gains : Gains, optional
        The loops' gains (default: the paper's, the lateral loop at 4 rad/s).
    perturbation_compensation : bool
        Eq. (29) on or off (without ``controller``).
    controller, estimator : optional
        Settings of one's own to start from: the out-of-plane fields are set on them (the
        controller's gains are kept unless ``gains`` is given).

    Returns
    -------
    dict
        ``{"controller": ControllerSettings, "estimator": EstimatorSettings}``, to pass
        as :func:`flypar.simulate`'s keywords: ``simulate("square", **out_of_plane_settings())``.
    """
    base = EstimatorSettings() if estimator is None else estimator
    rates = list(base.disturbance_noise)
    for k in (X, PSI, THETA):
        rates[k] = max(rates[k], OUT_OF_PLANE_RATE)
    if controller is None:
        controller = ControllerSettings(perturbation_compensation=perturbation_compensation)
        gains = Gains(lateral=OUT_OF_PLANE_LATERAL) if gains is None else gains
    controller = replace(
        controller,
        gains=controller.gains if gains is None else gains,
        attitude_feedforward="reference",
        lateral_disturbance=True,
        yaw_gives_way=True,
    )
    return {"controller": controller, "estimator": replace(base, disturbance_noise=tuple(rates))}
