"""A plan on disk: its trajectory (waypoints, edge times, bumps) and its numbers, as JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from .planner import Plan
from .trajectory import ShapedTrajectory

#: The format's version, written in each file.
PLAN_FORMAT = 1


def save_plan(plan: Plan, path: str | Path) -> Path:
    """Write ``plan`` to ``path`` (JSON): what :func:`load_plan` reads back, and its summary."""
    trajectory = plan.trajectory
    data = {
        "format": PLAN_FORMAT,
        "start_s": trajectory.start,
        "waypoints": trajectory.waypoints.tolist(),
        "durations_s": trajectory.durations.tolist(),
        "bumps_rad": np.asarray(getattr(trajectory, "bumps", np.zeros((0, 2, 2)))).tolist(),
        "summary": plan.summary(),
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


def load_plan(path: str | Path) -> ShapedTrajectory:
    """The trajectory of a plan written by :func:`save_plan` (``flypar plan``)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        return ShapedTrajectory(
            np.array(data["waypoints"], dtype=float),
            np.array(data["durations_s"], dtype=float),
            float(data["start_s"]),
            np.array(data["bumps_rad"], dtype=float).reshape(-1, 2, 2),
        )
    except FileNotFoundError:
        raise InputError(f"no plan at {path} (write one with `flypar plan`)") from None
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path} is not a plan written by `flypar plan`: {exc}") from None


__all__ = ["PLAN_FORMAT", "load_plan", "save_plan"]
