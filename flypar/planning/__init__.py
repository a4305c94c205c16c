"""Planning the chain's motion before a run: what a reference asks of the drones
(:mod:`.inverse`), the shapes that keep it within their limits (:mod:`.planner`, the paper's
future work on payload-aware trajectories), plans on disk (:mod:`.io`), and crossings of
the Type-2 singularity (:mod:`.crossing`)."""

from .crossing import (
    SWING_FLIP,
    TILTED_FLIP,
    FlipManoeuvre,
    SwingParams,
    TiltedParams,
    swing_flip,
    tilted_flip,
)
from .inverse import PLAN_PERIOD, Demand, DemandEvaluator
from .io import load_plan, save_plan
from .planner import OBJECTIVES, Plan, PlanLimits, fastest, plan, square_path
from .trajectory import ShapedTrajectory

__all__ = [
    "OBJECTIVES",
    "PLAN_PERIOD",
    "SWING_FLIP",
    "TILTED_FLIP",
    "FlipManoeuvre",
    "SwingParams",
    "TiltedParams",
    "swing_flip",
    "tilted_flip",
    "Demand",
    "DemandEvaluator",
    "Plan",
    "PlanLimits",
    "ShapedTrajectory",
    "fastest",
    "load_plan",
    "plan",
    "save_plan",
    "square_path",
]
