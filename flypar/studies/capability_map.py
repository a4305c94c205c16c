"""Capability maps: the largest push of :func:`~flypar.robot.capability.force_capability`
over the chain's shapes (φ, q21), and its figure (``flypar capability``)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterError, SingularityError
from ..robot.capability import MAP_RANGE_DEG, check_angle_deg, force_capability
from ..robot.robot import Robot
from ..viz.plots import pyplot

#: The four directions of :func:`capability_map`: name → (y, z).
DIRECTIONS = {"+y": (1.0, 0.0), "-y": (-1.0, 0.0), "+z": (0.0, 1.0), "-z": (0.0, -1.0)}


def capability_map(
    robot: Robot,
    phi: ArrayLike,
    q21: ArrayLike,
    directions: dict[str, tuple[float, float]] | None = None,
) -> dict[str, np.ndarray]:
    """:func:`force_capability` over a grid of the chain's shapes, for each direction.

    The statics do not depend on where the tool is (gravity is uniform, the thrusts
    move with the drones): only the shape (φ, q21) matters, so the map is over it.
    Returns ``{name: (len(q21), len(phi)) array}`` in N for ``phi`` and ``q21`` (rad),
    NaN where the shape cannot be held at rest even without a force, or is singular;
    default directions: :data:`DIRECTIONS`.
    """
    directions = directions or DIRECTIONS
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    q21 = np.atleast_1d(np.asarray(q21, dtype=float))
    maps = {name: np.full((len(q21), len(phi)), math.nan) for name in directions}
    for i, b in enumerate(q21):
        for j, a in enumerate(phi):
            for name, u in directions.items():
                try:
                    maps[name][i, j] = force_capability(robot, [0.0, 1.5, a, b], u)
                except (ParameterError, SingularityError):
                    break  # the shape itself: the same for every direction
    return maps


def _map_axis(value: float, step: float) -> np.ndarray:
    """The grid (deg) of one angle of the map: :data:`MAP_RANGE_DEG` by ``step``, widened by
    whole steps until it holds ``value``."""
    lo, hi = MAP_RANGE_DEG
    below = math.ceil((lo - value) / step - 1e-9) if value < lo else 0
    above = math.ceil((value - hi) / step - 1e-9) if value > hi else 0
    return np.arange(lo - below * step, hi + above * step + 1e-9, step)


def capability_figure(robot: Robot, phi_deg: float, q21_deg: float, path=None, step: float = 10.0):
    """Heat maps of the largest push along ±y and ±z over the chain's shapes (φ, q21), the
    pose (``phi_deg``, ``q21_deg``) marked, and its capability in every direction.

    The map spans :data:`MAP_RANGE_DEG` in both angles, widened to hold the pose.

    Raises
    ------
    ParameterError
        If an angle is outside :data:`ANGLE_RANGE_DEG` or q21 is in the singular band
        (:func:`check_angle_deg`), or the pose cannot be held at rest.
    """
    phi_deg = check_angle_deg("phi_deg", phi_deg)
    q21_deg = check_angle_deg("q21_deg", q21_deg, singular_band=True)
    angles = np.radians(np.arange(0.0, 360.0, 5.0))  # the pose's reach first: it may not hover
    q_p = [0.0, 1.5, math.radians(phi_deg), math.radians(q21_deg)]
    reach = [force_capability(robot, q_p, (math.cos(a), math.sin(a))) for a in angles]
    if path is not None:  # written to a file: Agg, unless a notebook shows it inline
        plt = pyplot()
    else:
        import matplotlib.pyplot as plt

    phi = _map_axis(phi_deg, step)
    q21 = _map_axis(q21_deg, step)
    maps = capability_map(robot, np.radians(phi), np.radians(q21))
    fig = plt.figure(figsize=(13, 6.5), layout="constrained")
    grid = fig.add_gridspec(2, 3, width_ratios=(1, 1, 1.1))
    top = max(float(np.nanmax(m)) for m in maps.values() if np.isfinite(m).any())
    for k, (name, values) in enumerate(maps.items()):
        ax = fig.add_subplot(grid[k // 2, k % 2])
        image = ax.pcolormesh(
            phi, q21, values, shading="nearest", vmin=0.0, vmax=top, cmap="viridis"
        )
        ax.plot(phi_deg, q21_deg, "r*", ms=12)
        ax.set_title(f"largest push along {name} (N)", fontsize=10)
        ax.set_xlabel("φ (deg)")
        ax.set_ylabel("q21 (deg)")
    fig.colorbar(image, ax=fig.axes, shrink=0.8, label="N (blank: the shape cannot hover)")
    polar = fig.add_subplot(grid[:, 2], projection="polar")
    polar.plot(np.append(angles, angles[0]), np.append(reach, reach[0]), "-", color="tab:blue")
    polar.set_title(
        f"at φ = {phi_deg:g}°, q21 = {q21_deg:g}° (★): largest push (N) per direction\n"
        "(angle from +y towards +z)",
        fontsize=10,
    )
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path
    return fig


__all__ = ["DIRECTIONS", "capability_figure", "capability_map"]
