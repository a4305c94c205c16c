"""Controller and estimator settings that go together, named for what they are for."""

from __future__ import annotations

from dataclasses import replace

from ..robot.model import PSI, THETA, X, Y, Z
from .cascade import ControllerSettings, Gains
from .estimator import EstimatorSettings

#: The estimator's disturbance rate (m/s³, rad/s³) on x, ψ and θ out of the plane.
OUT_OF_PLANE_RATE = 0.1
#: ωn (rad/s) of the lateral loop out of the plane (the paper's: 2).
OUT_OF_PLANE_LATERAL = 4.0
#: The estimator's disturbance rate (m/s³) on the chain's y and z through a reconfiguration
#: (the default: 1.5): a quarter, so that the rotor commands' noise fits the flip's margin.
RECONFIGURATION_RATE = 0.375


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


def reconfiguration_estimator(estimator: EstimatorSettings | None = None) -> EstimatorSettings:
    """The estimator of a run through the Type-2 singularity: the disturbance rates on the
    chain's y and z lowered to :data:`RECONFIGURATION_RATE` (from 1.5 m/s³).

    The flip's plan keeps 2.3 N between its rotor forces and their limits. The noise of the
    disturbance estimate is cancelled by the cascade and reaches the rotor commands through
    the rolls (eq. 22, 25, 29): at the default rates it is 0.42 N std on each rotor, and
    its tails cross the limits on a few ticks of some runs; at a quarter of the rate,
    0.15 N, 15 times within the margin. The estimate then follows a step of the
    unexplained acceleration in 98 ms instead of 58 (63 %). docs/reconfiguration.md
    measures it: the flip, a heavier tool and the ceiling push keep at least 1.2 N from
    the rotor limits for seeds 0–4 (the flip 1.1 N over seeds 5–24), and track as well or
    better.

    ``estimator``: settings of one's own to start from; a rate already lower is kept.
    """
    base = EstimatorSettings() if estimator is None else estimator
    rates = list(base.disturbance_noise)
    for k in (Y, Z):
        rates[k] = min(rates[k], RECONFIGURATION_RATE)
    return replace(base, disturbance_noise=tuple(rates))
