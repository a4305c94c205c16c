"""Pictures of the robot and of its runs (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..control.trajectory_template import moves
from ..robot.model import PHI1, PHI2, THETA

if TYPE_CHECKING:
    import matplotlib.axes

    from ..robot.robot import Robot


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


# -- figures of a closed-loop run (paper §5) -----------------------------------
def pyplot():
    """matplotlib.pyplot, on the Agg backend unless a notebook's inline backend is on
    (which is kept: figures written to files then still show in the notebook)."""
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _figure(**kwargs):
    return pyplot().subplots(layout="constrained", **kwargs)


def figure_rolls(result):
    """Fig. 5: desired and actual drone rolls (deg) against time."""
    fig, ax = _figure(figsize=(7, 3.5))
    t = result.t
    for i, color in ((0, "tab:blue"), (1, "tab:green")):
        ax.plot(
            t,
            np.degrees(result.roll_desired[:, i]),
            "--",
            color=color,
            lw=1.2,
            label=f"φ{i + 1} desired",
        )
        ax.plot(t, np.degrees(result.q[:, PHI1 + i]), "-", color=color, lw=1.0, label=f"φ{i + 1}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("drone roll (deg)")
    ax.set_title("drone rolls: desired and obtained (cf. paper Fig. 5)")
    ax.legend(ncol=2, fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def _corner_times(result) -> np.ndarray:
    """Times (s) of the trajectory's waypoints (the square's start and corners), in the run."""
    if not _moves(result):
        return np.zeros(0)
    trajectory = result.trajectory  # one of one's own may have no waypoints: its motion's ends
    times = getattr(trajectory, "waypoint_times", np.array([trajectory.start, trajectory.end]))
    return times[times <= result.t[-1] + 1e-9]


def _moves(result) -> bool:
    """Whether the run followed a trajectory with edges (not a hold)."""
    return result.trajectory is not None and moves(result.trajectory)


def _mark_corners(ax, result, labels: bool = False) -> None:
    """Vertical lines at the trajectory's start and corners (labelled on ``ax`` if asked)."""
    times = _corner_times(result)
    for k, tc in enumerate(times):
        ax.axvline(tc, color="0.5", lw=0.8, ls=":", zorder=0)
        if labels:
            text = "start" if k == 0 else ("end" if k == len(times) - 1 else f"corner {k}")
            ax.annotate(
                text,
                (tc, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(2, -2),
                textcoords="offset points",
                fontsize=7,
                color="0.35",
                va="top",
            )


def figure_chain_errors(result):
    """Fig. 6: errors of q_p = [y, z, φ, q21] against time (mm and mrad).

    Dotted lines mark the start of the trajectory (the square) and its corners.
    """
    fig, (top, bottom) = _figure(nrows=2, figsize=(7, 5), sharex=True)
    t, e = result.t, result.q_p_error
    top.plot(t, 1e3 * e[:, 0], label="y")
    top.plot(t, 1e3 * e[:, 1], label="z")
    top.set_ylabel("position error (mm)")
    bottom.plot(t, 1e3 * e[:, 2], label="φ")
    bottom.plot(t, 1e3 * e[:, 3], label="q21")
    bottom.set_ylabel("angle error (mrad)")
    bottom.set_xlabel("t (s)")
    top.set_title("passive chain errors (cf. paper Fig. 6)")
    for ax in (top, bottom):
        _mark_corners(ax, result, labels=ax is top)
        ax.legend(fontsize=8, loc="lower right")
        ax.grid(alpha=0.3)
    return fig


#: Colour of the obtained path (distinct from the drones' blue and the desired red).
OBTAINED = "black"
MAGNIFIED = "tab:purple"
#: Largest drawn size (m) of the magnified error in Fig. 7.
MAGNIFIED_SIZE = 0.08


def figure_path(result, robot=None, magnification: float | None = None):
    """Fig. 7: desired and obtained effector path in the y–z plane, the chain at the corners.

    A millimetre error is invisible on a 0.4 m square, so the error is also drawn
    magnified: ``desired + magnification × (obtained − desired)``, by default the
    largest of 1, 2, 5, 10, 20, … that draws the largest error within
    :data:`MAGNIFIED_SIZE` on the figure.
    """
    from ..robot.robot import load_robot

    robot = robot or load_robot(result.params)
    fig, (ax, zoom) = _figure(ncols=2, figsize=(11, 4.6), width_ratios=(1.6, 1.0))
    desired = result.q_p_desired[:, :2]
    obtained = result.q[:, 1:3]
    moving = _window_mask(result)
    for axis in (ax, zoom):
        axis.plot(*desired.T, "--", color="tab:red", lw=1.5, label="desired")
        axis.plot(*obtained.T, "-", color=OBTAINED, lw=1.0, label="obtained")
    error = obtained - desired
    peak = float(np.abs(error[moving]).max()) if moving.any() else 0.0
    if magnification is None and peak > 0:
        steps = [m * 10.0**k for k in range(6) for m in (1.0, 2.0, 5.0)]
        magnification = max([m for m in steps if m * peak <= MAGNIFIED_SIZE], default=1.0)
    if magnification and magnification > 1:
        shown = desired + magnification * error
        zoom.plot(
            *shown[moving].T, "-", color=MAGNIFIED, lw=1.0, label=f"error × {magnification:g}"
        )
    for k, tc in enumerate(_corner_times(result)[:-1]):
        i = min(int(np.searchsorted(result.t, tc)), len(result.t) - 1)
        label = "robot at the corners" if k == 0 else None
        draw_chain(ax, robot, result.q[i], alpha=0.6, label=label)
    ax.set_title("effector path and the robot, y–z plane (cf. paper Fig. 7)", fontsize=10)
    zoom.set_title(f"the tool's path (largest y or z error {1e3 * peak:.2f} mm)", fontsize=10)
    zoom.set_aspect("equal", adjustable="datalim")  # the box keeps its room: titles inside
    zoom.margins(0.08)
    zoom.set_xlabel("y (m)")
    for axis in (ax, zoom):
        axis.legend(loc="lower right", fontsize=8)
        axis.grid(alpha=0.3)
    return fig


def _window_mask(result) -> np.ndarray:
    (start, end), _ = result.window()
    return (result.t >= start - 1e-9) & (result.t <= end + 1e-9)


def figure_error_vs_rate(result):
    """Fig. 8: effector tracking error (top) and drone roll rates (bottom) along the window."""
    fig, (top, bottom) = _figure(nrows=2, figsize=(7, 4.5), sharex=True)
    w = _window_mask(result)
    t = result.t[w]
    top.plot(t, 1e3 * result.effector_error[w], color="tab:red", label="effector error")
    top.set_ylabel("effector error (mm)")
    top.set_ylim(bottom=0.0)
    bottom.plot(t, result.drone_rates[w, 0], color="tab:blue", lw=0.8, label="dφ1/dt")
    bottom.plot(t, result.drone_rates[w, 1], color="tab:green", lw=0.8, label="dφ2/dt")
    bottom.axhline(0.0, color="0.4", lw=0.6)
    bottom.set_ylabel("drone roll rate (rad/s)")
    bottom.set_xlabel("t (s)")
    top.set_title("tracking error and drone angular velocity (cf. paper Fig. 8)")
    for ax in (top, bottom):
        _mark_corners(ax, result)
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    return fig


# -- figures of the push scenario ---------------------------------------------
def draw_wall(ax, wall, y_range: tuple[float, float], z_range: tuple[float, float]) -> None:
    """Shade a wall's solid (its block when it has a top) in the y–z plane of ``ax``."""
    from matplotlib.patches import Polygon

    n = np.array(wall.n[1:])
    p0 = np.array(wall.point[1:])
    t = np.array([-n[1], n[0]])
    big = 10.0 * (abs(y_range[1] - y_range[0]) + abs(z_range[1] - z_range[0]) + 1.0)
    corners = [p0 - big * t, p0 + big * t, p0 + big * t - big * n, p0 - big * t - big * n]
    if wall.top is not None:
        corners = [np.array([c[0], min(c[1], wall.top)]) for c in corners]
    ax.add_patch(Polygon(corners, closed=True, color="0.8", zorder=0, label="wall (solid)"))
    ax.set_xlim(*y_range)
    ax.set_ylim(*z_range)


def _push_wall(result):
    return result.options.environment[0]


def figure_push_path(result, robot=None):
    """The push: the tool's path and the robot at each phase, the block, and a zoom on the slide."""
    from ..robot.robot import load_robot

    robot = robot or load_robot(result.params)
    wall = _push_wall(result)
    phases = result.phases or {}
    fig, (ax, zoom) = _figure(ncols=2, figsize=(11, 5), width_ratios=(1.3, 1.0))
    facing_up_or_down = abs(wall.n[2]) > abs(wall.n[1])  # a ceiling (or a floor)
    if facing_up_or_down:  # the robot below (or above) it, the slide along y
        y, z = result.q[:, 1], result.q[:, 2]
        z_face = float(wall.point[2])
        z_range = (min(z.min(), z_face) - 0.8, max(z.max(), z_face) + 0.4)
        draw_wall(ax, wall, (y.min() - 0.9, y.max() + 0.9), z_range)
    else:
        draw_wall(ax, wall, (-0.6, 1.0), (0.9, 2.6))
    labels: list[tuple[np.ndarray, list[str]]] = []  # a tool position, the phases there
    for name in ("reconfigure", "approach", "press", "hold", "withdraw"):
        if name in phases:
            i = min(int(np.searchsorted(result.t, phases[name])), len(result.t) - 1)
            draw_chain(ax, robot, result.q[i], alpha=0.55)
            tool = result.q[i, 1:3]
            same = [names for p, names in labels if np.linalg.norm(tool - p) < 0.1]
            if same:  # phases that start at one pose: one label, a name per line
                same[0].append(name)
            else:
                labels.append((tool, [name]))
    for k, (tool, names) in enumerate(labels):
        # below the labels of the poses before it that lie near: the slide's two ends
        below = sum(len(n) for p, n in labels[:k] if np.linalg.norm(tool - p) < 0.35)
        ax.annotate(
            "\n".join(names),
            tool,
            textcoords="offset points",
            xytext=(-40, -14 - 9 * below),
            va="top",
            fontsize=7,
            bbox={"fc": "white", "alpha": 0.7, "lw": 0, "pad": 1},
        )
    ax.plot(*result.q[:, 1:3].T, "-", color=OBTAINED, lw=1.0, label="tool")
    ax.set_aspect("equal")
    ax.set_title("the push: the robot at the start of each phase", fontsize=10)
    ax.set_xlabel("y (m)")
    ax.set_ylabel("z (m)")
    contact = result.force_desired > 0
    along, along_name = (0, "y") if facing_up_or_down else (1, "z")  # along the face: q_p's
    if contact.any():
        depth = 1e3 * (np.asarray(wall.point) - result.q[:, :3]) @ wall.n  # mm behind the face
        zoom.axvspan(0.0, 5.0, color="0.8", zorder=0, label="wall (solid)")
        zoom.plot(
            depth[contact],
            result.q[contact, 1 + along],
            "-",
            color=OBTAINED,
            lw=1.0,
            label="tool, in force/position control",
        )
        zoom.plot(
            np.zeros(contact.sum()),
            result.q_p_desired[contact, along],
            "--",
            color="tab:red",
            lw=1.2,
            label=f"desired {along_name} on the face",
        )
        zoom.set_xlim(-12.0, 5.0)
    else:  # a run cut before the approach ends: say so rather than draw empty axes
        zoom.text(0.5, 0.5, "no contact in this run", ha="center", transform=zoom.transAxes)
    zoom.set_xlabel("penetration into the face (mm)")
    zoom.set_ylabel(f"{along_name} (m)")
    zoom.set_title("in contact: the tool against the face", fontsize=10)
    for axis in (ax, zoom):
        if axis.get_legend_handles_labels()[0]:
            axis.legend(loc="lower left", fontsize=8)
        axis.grid(alpha=0.3)
    return fig


def figure_push_force(result):
    """The normal force against its desired profile, the force the controller saw, the phases."""
    wall = _push_wall(result)
    fig, ax = _figure(figsize=(9, 4))
    normal = result.contact_force @ wall.n
    ax.plot(
        result.t, result.force_measured, "-", color="0.7", lw=0.6, label="seen by the controller"
    )
    ax.plot(result.t, normal, "-", color=OBTAINED, lw=1.2, label="applied (plant)")
    ax.plot(result.t, result.force_desired, "--", color="tab:red", lw=1.2, label="desired")
    for name, start in (result.phases or {}).items():
        if name not in ("reconfigure",):
            ax.axvline(start, color="0.6", lw=0.6, ls=":")
            ax.annotate(name, (start, ax.get_ylim()[1]), fontsize=7, rotation=90, va="top")
    touch = np.flatnonzero(result.force_desired > 0)
    if touch.size:
        ax.set_xlim(result.t[touch[0]] - 1.0, result.t[touch[-1]] + 1.5)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("normal force on the wall (N)")
    ax.set_title("the push's normal force", fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def figure_rotor_forces(result):
    """The eight commanded rotor forces against time, with the rotor limits."""
    fig, (ax1, ax2) = _figure(nrows=2, figsize=(9, 5.5), sharex=True)
    p = result.params
    for ax, drone, rows in ((ax1, 1, slice(0, 4)), (ax2, 2, slice(4, 8))):
        for k, force in enumerate(result.rotor_forces_commanded[:, rows].T):
            ax.plot(result.t, force, lw=0.7, label=f"rotor {k + 1}")
        for limit in (p.rotor_force_min, p.rotor_force_max):
            ax.axhline(limit, color="tab:red", lw=0.8, ls="--")
        ax.set_ylabel(f"drone {drone} (N)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncols=4)
    ax2.set_xlabel("t (s)")
    ax1.set_title("commanded rotor forces and their limits", fontsize=10)
    return fig


def _rpy_of_quaternions(quaternions: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (n, 3) (rad) of unit quaternions (n, 4) (w, x, y, z), R = Rz Ry Rx."""
    w, x, y, z = quaternions.T
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=1)


def figure_autopilot(result):
    """The autopilot mode: each drone's attitude setpoint against the attitude it achieved
    (roll and pitch, deg), and its autopilot's roll-rate setpoint against its filtered gyro."""
    fig, axes = _figure(nrows=3, figsize=(9, 7), sharex=True)
    t, log = result.t, result.autopilot
    level = (result.summary or {}).get("autopilot", {}) or {}
    for i, color in ((0, "tab:blue"), (1, "tab:green")):
        rpy = _rpy_of_quaternions(log["setpoint_attitude"][:, i])
        achieved = result.q[:, [PHI1 + i, THETA]]
        for ax, sp, got, name in (
            (axes[0], rpy[:, 0], achieved[:, 0], "roll"),
            (axes[1], rpy[:, 1], achieved[:, 1], "pitch"),
        ):
            ax.plot(t, np.degrees(sp), "--", color=color, lw=1.1, label=f"drone {i + 1} setpoint")
            ax.plot(t, np.degrees(got), "-", color=color, lw=0.9, label=f"drone {i + 1} {name}")
            ax.set_ylabel(f"{name} (deg)")
        axes[2].plot(
            t, log["autopilot_rate_setpoint"][:, i, 0], "--", color=color, lw=1.0,
            label=f"drone {i + 1} roll-rate setpoint",
        )  # fmt: skip
        axes[2].plot(
            t, log["autopilot_rates"][:, i, 0], "-", color=color, lw=0.7,
            label=f"drone {i + 1} gyro (filtered)",
        )  # fmt: skip
    axes[2].set_ylabel("roll rate (rad/s)")
    axes[2].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncols=2, loc="upper right")
    what = level.get("setpoints", "")
    rate = level.get("outer_rate_hz")
    title = "the drones' attitude: setpoint and achieved"
    if rate is not None:
        title += f" ({what} setpoints at {rate:g} Hz)"
    axes[0].set_title(title, fontsize=10)
    return fig


#: How many robot snapshots the flip's strip draws over each crossing's swing.
FLIP_SNAPSHOTS = 9
#: Horizontal step (m) between two snapshots of the strip.
FLIP_STRIP_STEP = 1.5


def figure_flip(result, robot=None):
    """A run through the Type-2 singularity: the robot as flown, a strip of snapshots in the
    y–z plane over the first crossing's swing (each shifted along y); the plan's joint-force
    norm |w| = |J_p⁻ᵀ (M_p q̈_p^d + c_p)| (eq. 7, bounded where the crossing condition holds)
    with the crossings marked; and the effector error, the ±0.1 s about each crossing shaded."""
    from ..robot.robot import load_robot
    from ..robot.singularity import plan_joint_forces

    robot = robot or load_robot(result.params)
    crossed = (result.summary or {}).get("crossings") or {"times_s": [], "window_s": 0.0}
    times, width = crossed["times_s"], crossed["window_s"]
    fig = pyplot().figure(layout="constrained", figsize=(11, 7.5))
    strip, forces, errors = fig.subplots(3, 1, height_ratios=(1.5, 1.0, 1.0))
    trajectory = result.trajectory
    start = trajectory.start  # the swing: as long after the first crossing as before it
    end = min(2.0 * times[0] - start, result.t[-1]) if times else result.t[-1]
    for k, t in enumerate(np.linspace(start, end, FLIP_SNAPSHOTS)):
        i = min(int(np.searchsorted(result.t, t)), len(result.t) - 1)
        q9 = result.q[i].copy()
        q9[1] += k * FLIP_STRIP_STEP  # the strip: each snapshot beside the last
        draw_chain(strip, robot, q9, alpha=0.85)
        strip.annotate(f"{result.t[i]:.2f} s", (q9[1], q9[2] - 0.35), ha="center", fontsize=8)
    strip.axhline(0.0, color="0.5", lw=0.8)
    strip.set_title(
        "the flip as flown: snapshots along the swing, y–z plane (shifted along y)", fontsize=10
    )
    strip.set_xlabel("y (m, each snapshot shifted)")
    t = np.arange(trajectory.start, min(trajectory.end, result.t[-1]), 5e-3) + 1.7e-4
    w = np.linalg.norm(plan_joint_forces(robot, trajectory, t), axis=1)
    forces.plot(t, w, color="tab:green", lw=1.2, label="|w| of the plan (eq. 7)")
    forces.set_ylabel("|w| (N)")
    forces.set_title(
        "the drones' forces on the chain along the plan, bounded through each crossing",
        fontsize=10,
    )
    moving = result.t >= trajectory.start  # from the flip's start: not the start's settling
    errors.plot(result.t[moving], 1e3 * result.effector_error[moving], color=OBTAINED, lw=1.0)
    if moving.any() and result.effector_error[moving].max() > 0.0:
        errors.set_ylim(0.0, 1.25e3 * result.effector_error[moving].max())
    errors.set_title("the effector error from the flip's start (the crossings shaded)", fontsize=10)
    errors.set_ylabel("effector error (mm)")
    errors.set_xlabel("t (s)")
    for k, tc in enumerate(times):
        for axis in (forces, errors):
            axis.axvline(tc, color="tab:red", lw=0.8, ls="--",
                         label="q21 = π" if (k == 0 and axis is forces) else None)  # fmt: skip
        errors.axvspan(tc - width, tc + width, color="tab:red", alpha=0.12)
    for axis in (forces, errors):
        axis.grid(alpha=0.3)
    forces.sharex(errors)
    forces.legend(loc="upper right", fontsize=8)
    return fig


def result_figures(
    result, out: str | Path, formats: tuple[str, ...] = ("png",), dpi: int = 120
) -> dict[str, Path]:
    """Write the run's figures to ``out``, one file per format; return their paths by name.

    A name maps to the first format's file; the others are named ``NAME.FORMAT``.
    """
    import matplotlib.pyplot as plt

    out = Path(out)
    makers = {"fig5_rolls": figure_rolls, "fig6_chain_errors": figure_chain_errors}
    if result.phases is not None:  # the push
        makers |= {
            "push1_path": figure_push_path,
            "push2_force": figure_push_force,
            "push3_rotor_forces": figure_rotor_forces,
        }
    elif _moves(result):
        makers |= {"fig7_path": figure_path, "fig8_error_vs_rate": figure_error_vs_rate}
        if (result.summary or {}).get("crossings"):
            makers["fig10_flip"] = figure_flip
    if result.autopilot is not None:
        makers["fig9_autopilot"] = figure_autopilot
    paths = {}
    diverged = (result.summary or {}).get("diverged")
    for name, make in makers.items():
        fig = make(result)
        if diverged:  # a partial run says so on every figure
            fig.suptitle(
                f"the run diverged at t = {diverged['time_s']:.3f} s: the log up to it",
                color="tab:red",
                fontsize=10,
            )
        for k, fmt in enumerate(formats):
            path = out / f"{name}.{fmt}"
            fig.savefig(path, dpi=dpi)
            paths[name if k == 0 else f"{name}.{fmt}"] = path
        plt.close(fig)
    return paths


def figure_plan(plan, low: float = 0.0, high: float = 12.0):
    """A plan's rotor margin along the path: the smallest distance (N) of any rotor force to
    the limits [``low``, ``high``], for the shapes it started from and the planned ones
    (:class:`flypar.planning.Plan`), with the chain's shapes below."""
    fig, (top, bottom) = _figure(nrows=2, figsize=(7, 5), sharex=True)
    for demand, label, style in ((plan.initial, "first guess (the paper's)", "--"),
                                 (plan.demand, "planned", "-")):  # fmt: skip
        top.plot(demand.t, demand.rotor_margin(low, high), style, lw=1.2, label=label)
    top.axhline(plan.limits.rotor_margin, color="tab:red", lw=0.8, label="the plan's margin")
    top.set_ylabel("rotor margin (N)")
    top.set_title(
        f"peak rotor force {plan.initial.rotor_forces.max():.2f} → {plan.peak_rotor_force:.2f} N"
    )
    top.legend(fontsize=8)
    top.grid(alpha=0.3)
    q = plan.demand.q9
    for index, name, color in ((5, "φ", "tab:blue"), (6, "q21", "tab:orange")):
        bottom.plot(plan.demand.t, np.degrees(q[:, index]), color=color, label=f"{name} planned")
        bottom.plot(plan.initial.t, np.degrees(plan.initial.q9[:, index]), "--", color=color,
                    lw=0.8, label=f"{name} first guess")  # fmt: skip
    bottom.set_xlabel("t (s)")
    bottom.set_ylabel("chain shape (deg)")
    bottom.legend(ncol=2, fontsize=8)
    bottom.grid(alpha=0.3)
    return fig
