"""Pictures of the robot and of its runs (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .model import PHI1, PHI2

if TYPE_CHECKING:
    import matplotlib.axes

    from .model import Robot


def draw_chain(
    ax: matplotlib.axes.Axes,
    robot: Robot,
    q9: ArrayLike,
    *,
    color: str = "0.25",
    alpha: float = 1.0,
    label: str | None = None,
    thrust_scale: float | None = None,
    thrusts: ArrayLike | None = None,
) -> None:
    """Draw the robot at ``q9`` in the y–z plane on ``ax``.

    Links as lines, the tool as a dot, each drone as a bar of its rotor span
    (2L, along its y axis) through its CoM. With ``thrusts`` (2,) (N) and
    ``thrust_scale`` (m/N) the thrusts are drawn as arrows along the drones' z axes.
    """
    q9 = np.asarray(q9, dtype=float)
    pos = robot.joint_positions(q9)
    r1, r2, r3 = (pos[k][1:] for k in ("r1", "r2", "r3"))
    ax.plot(
        [r1[0], r3[0], r2[0]],
        [r1[1], r3[1], r2[1]],
        "-",
        color=color,
        lw=2.5,
        alpha=alpha,
        label=label,
        solid_capstyle="round",
    )
    ax.plot(*r3, "o", color="tab:orange", ms=8, alpha=alpha, zorder=3)
    ax.plot([r1[0], r2[0]], [r1[1], r2[1]], "o", color=color, ms=4, alpha=alpha)
    span = robot.params.arm_length
    for i, (key, roll) in enumerate((("G1", q9[PHI1]), ("G2", q9[PHI2]))):
        g = pos[key][1:]
        joint = r1 if i == 0 else r2
        axis_y = np.array([np.cos(roll), np.sin(roll)])
        axis_z = np.array([-np.sin(roll), np.cos(roll)])
        ax.plot([joint[0], g[0]], [joint[1], g[1]], "-", color=color, lw=1.0, alpha=alpha)
        bar = np.array([g - span * axis_y, g + span * axis_y])
        ax.plot(
            bar[:, 0], bar[:, 1], "-", color="tab:blue", lw=4, alpha=alpha, solid_capstyle="butt"
        )
        if thrusts is not None and thrust_scale:
            arrow = thrust_scale * float(np.asarray(thrusts)[i]) * axis_z
            ax.annotate(
                "",
                xy=g + arrow,
                xytext=g,
                arrowprops=dict(arrowstyle="->", color="tab:red", alpha=alpha),
            )
    ax.set_aspect("equal")
    ax.set_xlabel("y (m)")
    ax.set_ylabel("z (m)")


def pose_figure(robot: Robot, q9: ArrayLike, path: str | Path | None = None, title: str = ""):
    """A figure of the robot at ``q9`` in the y–z plane; saved as PNG when ``path`` is given."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5), layout="constrained")
    draw_chain(ax, robot, q9)
    pos = robot.joint_positions(q9)
    for key, text in (("r1", "①"), ("r2", "②"), ("r3", "③ tool")):
        ax.annotate(text, pos[key][1:], textcoords="offset points", xytext=(6, -12))
    ax.set_title(title or "flying parallel robot, y–z plane")
    ax.grid(True, alpha=0.3)
    ax.margins(0.15)
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig
