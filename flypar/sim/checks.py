"""Checks made before a closed-loop run, so that a run that cannot succeed never starts.

* :func:`check_flyable`: the rotors can lift the robot, and can hold the
  start pose (and every waypoint) in static hover within their limits.
* :func:`check_trajectory`: the desired q_p is in radians, starts where the
  robot is, keeps away from the Type-2 singularity, and keeps the drones'
  rotor discs apart.
* :func:`check_rolls`: the drones' rolls can produce the chain's motion (their
  centrifugal force, docs/agility.md).
* :func:`summary_window`: the interval the summary's errors are computed over,
  and the reason for it, stated in the summary.

Each raises a named error of :mod:`flypar.errors` whose message gives the value,
its unit and what would be acceptable.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..control.rolls import first_infeasible, reversals_of, slowest_needed, worst_reversal
from ..control.trajectory import Trajectory
from ..control.trajectory_template import evaluate_checked, moves
from ..errors import InputError, ParameterError, TrajectoryError
from ..robot.kinematics import SINGULARITY_THRESHOLD
from ..robot.model import Q_P
from ..robot.robot import Robot
from ..validation import degrees_mistake

#: Sampling period of the pre-run trajectory check (s).
CHECK_PERIOD = 0.01
#: How far (N) the crossing condition may miss zero at a crossing of the singularity.
CROSSING_TOLERANCE = 0.01
#: How far the first waypoint may sit from the start pose: (m, rad).
START_TOLERANCE = (0.05, 0.1)
#: Shortest summary window a run may have (s).
MIN_WINDOW = 0.1
#: Length of the window of a trajectory that does not move: its last second (s).
HOLD_WINDOW = 1.0
_NAMES = ("y", "z", "φ", "q21")


def check_flyable(robot: Robot, poses: np.ndarray) -> None:
    """Refuse a robot whose rotors cannot hold it up.

    Parameters
    ----------
    robot : Robot
    poses : (n, 4) array
        Chain poses q_p = [y, z, φ, q21] (m, rad) to hold in static hover: the
        start pose first, then the trajectory's waypoints.

    Raises
    ------
    ParameterError
        On ``rotor_force_max`` when the eight rotors at full force give less than
        the robot's weight, or when some rotor would need more (or less) than its
        limits to hold one of ``poses`` at rest; the message gives the needed
        and the available force.
    """
    from ..robot.equilibrium import hover_equilibrium

    p = robot.params
    weight = p.total_mass * p.gravity
    available = 8.0 * p.rotor_force_max
    if available < weight:
        raise ParameterError(
            "rotor_force_max",
            p.rotor_force_max,
            f"the 8 rotors give at most {available:.2f} N, less than the robot's weight "
            f"{weight:.2f} N ({p.total_mass:.3f} kg): it cannot fly",
        )
    low, high = p.rotor_force_min, p.rotor_force_max
    for k, q_p in enumerate(np.atleast_2d(poses)):
        forces = hover_equilibrium(robot, q_p).rotor_forces
        what = "the start pose" if k == 0 else f"waypoint {k - 1}"
        pose = ", ".join(f"{n} = {v:.4g}" for n, v in zip(_NAMES, q_p, strict=True))
        if forces.max() > high + 1e-9:
            raise ParameterError(
                "rotor_force_max",
                high,
                f"holding {what} ({pose}) at rest needs {forces.max():.2f} N on rotor "
                f"{int(forces.argmax()) + 1} (available: at most {high:.2f} N per rotor)",
            )
        if forces.min() < low - 1e-9:
            raise ParameterError(
                "rotor_force_min",
                low,
                f"holding {what} ({pose}) at rest needs {forces.min():.2f} N on rotor "
                f"{int(forces.argmin()) + 1} (available: at least {low:.2f} N per rotor)",
            )


def check_trajectory(
    robot: Robot,
    trajectory: Trajectory,
    duration: float,
    start_q_p: np.ndarray | None = None,
    threshold: float = SINGULARITY_THRESHOLD,
) -> None:
    """Refuse a desired trajectory that is unsafe or mistaken anywhere in [0, duration].

    * Its angles φ and q21 must lie in [−2π, 2π] at every waypoint (a value in
      degrees by mistake is refused, with its value in degrees suggested). Angles are
      unwrapped: q21 in (π, 2π) is the other assembly mode, the tool above the drones.
    * Where q21 crosses a multiple of π (the links aligned), the crossing condition
      ``uᵀ (M_p q̈_p + c_p) = 0`` must hold within :data:`CROSSING_TOLERANCE`
      (:mod:`flypar.robot.singularity`): the message says what the motion asks there.
    * With ``start_q_p`` (4,), the first waypoint must lie within
      :data:`START_TOLERANCE` of it: the robot starts at rest there.
    * Sampled every :data:`CHECK_PERIOD` s (and at every waypoint): ``|sin q21|``
      must stay above ``threshold`` (the Type-2 singularity, links aligned), and
      the drones' rotor discs (radius ``arm_length`` around each CoM, drones
      level) must not overlap: ``|G1 − G2| ≥ 2 L``.

    Raises
    ------
    TrajectoryError
        Naming the time, the offending value and its unit.
    """
    points, when, what = _key_points(trajectory, duration)
    for k, point in enumerate(points):
        for index in (2, 3):
            angle = float(point[index])
            mistake = degrees_mistake(angle)
            if mistake is not None:
                raise TrajectoryError(
                    f"{what} {k} has {_NAMES[index]} = {angle:g} rad, {mistake}",
                    float(when[k]),
                    angle,
                )
    if start_q_p is not None:
        delta = points[0] - start_q_p
        tol = np.array([START_TOLERANCE[0]] * 2 + [START_TOLERANCE[1]] * 2)
        far = np.flatnonzero(np.abs(delta) > tol)
        if far.size:
            i = int(far[0])
            unit = "m" if i < 2 else "rad"
            raise TrajectoryError(
                f"the first {what} has {_NAMES[i]} = {points[0, i]:.4g} {unit}, "
                f"{abs(delta[i]):.4g} {unit} from the start pose's {start_q_p[i]:.4g} {unit} "
                f"(at most {tol[i]:g} {unit}): a trajectory starts where the robot is",
                float(when[0]),
                float(points[0, i]),
            )
    planned = _check_crossings(robot, trajectory, duration)
    times = np.arange(0.0, duration + 0.5 * CHECK_PERIOD, CHECK_PERIOD)
    if moves(trajectory):
        times = np.union1d(times, when[when <= duration])
    clearance = 2.0 * robot.params.arm_length
    q9 = np.zeros(9)
    desired = trajectory.evaluate(times)[0]
    crossed = _crossed_band(times, np.abs(np.sin(desired[:, 3])) < threshold, planned)
    for t, q_p, through in zip(times, desired, crossed, strict=True):
        q9[list(Q_P)] = q_p
        margin = abs(np.sin(q9[6]))
        if margin < threshold and not through:
            raise TrajectoryError(
                f"desired q21 = {q9[6]:.4f} rad is within the singular band "
                f"(|sin q21| = {margin:.4f} < {threshold:g}: the links are nearly aligned) "
                "and does not cross it there",
                float(t),
                margin,
            )
        positions = robot.joint_positions(q9)
        distance = float(np.linalg.norm(positions["G1"] - positions["G2"]))
        if distance < clearance:
            raise TrajectoryError(
                f"the drones would be {distance:.3f} m apart, closer than their rotor discs "
                f"allow ({clearance:.3f} m = 2 × arm_length)",
                float(t),
                distance,
            )


def _crossed_band(times: np.ndarray, in_band: np.ndarray, crossings: list[float]) -> np.ndarray:
    """(N,) whether each sample lies in a stretch of the singular band that a crossing
    keeping the condition goes through (the samples of ``times`` in band between the ones
    out of band around it)."""
    through = np.zeros(len(times), dtype=bool)
    for t_c in crossings:
        k = int(np.searchsorted(times, t_c))
        low, high = k, k
        while low > 0 and in_band[low - 1]:
            low -= 1
        while high < len(times) and in_band[high]:
            high += 1
        through[low:high] = True
    return through


def _check_crossings(robot: Robot, trajectory, duration: float) -> list[float]:
    """Refuse a crossing of the Type-2 singularity whose condition does not hold; return the
    times (s) of those within [0, ``duration``] that hold."""
    from ..planning.crossing import crossings

    if not moves(trajectory):
        return []
    held = []
    for crossing in crossings(robot, trajectory):
        if crossing.time > duration:
            break
        c = crossing.condition
        if abs(c.force) > CROSSING_TOLERANCE:
            n = c.across
            raise TrajectoryError(
                "crossing the Type-2 singularity here (the links aligned) "
                f"needs {c.force:.2f} N along the bar's uncontrollable direction: the tool must "
                f"accelerate at {c.needed_acceleration:.2f} m/s² across the bar (along "
                f"(y, z) = ({n[0]:.2f}, {n[1]:.2f})), the plan gives "
                f"{c.tool_acceleration:.2f} (docs/reconfiguration.md; "
                "flypar.planning.tilted_flip satisfies it within the drones' limits)",
                crossing.time,
                c.force,
            )
        held.append(crossing.time)
    return held


def check_rolls(robot: Robot, trajectory, chain_forces=None) -> None:
    """Refuse a trajectory whose drones' rolls have no exact solution (docs/agility.md).

    Each roll must satisfy ``|F_i| sin(φ_i − α_i) = m_d d_i φ̇_i²`` (the drones' centrifugal
    force, :mod:`flypar.control.rolls`); through a turn of α_i that needs the reversal ratio
    ``8 m_d d_i α̈_i / |F_i| ≤ 1``. Above it no controller produces the chain's motion.

    Raises
    ------
    TrajectoryError
        At the first reversal above 1: its time, drone and ratio, the slowest timing of the
        same shapes that is feasible (for a :class:`~flypar.Trajectory`), and the planner.
    """
    if not moves(trajectory):
        return
    turns = reversals_of(robot, trajectory, chain_forces)
    turn = first_infeasible(turns)
    if turn is None:
        return
    worst = worst_reversal(turns)
    message = (
        f"the drones' rolls cannot produce this motion: drone "
        f"{turn.drone}'s roll reverses with 8 m_d d α̈ / |F| = {turn.ratio:.2f} > 1 (worst "
        f"{worst.ratio:.2f} at {worst.time:.3f} s): no roll balances the drone's centrifugal "
        "force there (docs/agility.md)"
    )
    if isinstance(trajectory, Trajectory):

        def retime(scale: float) -> Trajectory:
            return replace(trajectory, durations=trajectory.durations * scale)

        scale = slowest_needed(robot, retime, chain_forces=chain_forces)
        if scale is not None:
            edges = trajectory.durations * scale
            if np.allclose(edges, edges[0]):
                message += (
                    f"; with these chain shapes the fastest edge time is t_e = {edges[0]:.3f} s"
                )
            else:
                message += f"; with these chain shapes its edges must last {scale:.3f} × longer"
    message += (
        "; or let the planner choose the shapes: flypar square --plan (flypar.plan), and "
        "flypar plan --fastest for the shortest edge time they allow"
    )
    raise TrajectoryError(message, turn.time, turn.ratio)


#: Sampling period (s) of a trajectory without waypoints, for the checks at its key poses.
KEY_POSE_PERIOD = 0.1


def _key_points(trajectory, duration: float) -> tuple[np.ndarray, np.ndarray, str]:
    """The poses (n, 4) the checks hold a trajectory to, when it reaches them (n,) (s), and
    what they are called: a :class:`Trajectory`'s waypoints (or those of any trajectory with
    ``waypoints`` and ``waypoint_times``, its poses at rest), or any other's samples every
    :data:`KEY_POSE_PERIOD` s over [0, ``duration``]."""
    if isinstance(trajectory, Trajectory) or hasattr(trajectory, "waypoint_times"):
        return trajectory.waypoints, trajectory.waypoint_times, "waypoint"
    times = np.arange(0.0, duration + 0.5 * KEY_POSE_PERIOD, KEY_POSE_PERIOD)
    return evaluate_checked(trajectory, times)[0], times, "sample"


def key_poses(trajectory, duration: float) -> np.ndarray:
    """The poses (n, 4) at which the rotors must hold the robot up (:func:`check_flyable`):
    a :class:`Trajectory`'s waypoints, or any other's samples (:data:`KEY_POSE_PERIOD`)."""
    return _key_points(trajectory, duration)[0]


def summary_window(
    trajectory: Trajectory,
    duration: float,
    window: tuple[float, float] | None = None,
) -> tuple[tuple[float, float], str]:
    """The interval (s) the summary's errors are computed over, and why.

    A moving trajectory's window is its motion, from ``trajectory.start`` to
    ``trajectory.end`` (the square: 3 s to 3 + 4 t_e s); one that holds a pose
    uses the run's last :data:`HOLD_WINDOW` s. An explicit ``window`` wins. A
    window cut by the run's end is kept, and the reason says so; a run that ends
    before :data:`MIN_WINDOW` s of its window uses the whole run, and the reason
    says that plainly (never a one-sample window).

    Raises
    ------
    InputError
        If an explicit ``window`` is not two times ``0 ≤ start < end``.
    """
    if window is not None:
        start, end = (float(w) for w in window)
        if not (math.isfinite(start) and math.isfinite(end) and 0.0 <= start < end):
            raise InputError(f"window must be two times 0 ≤ start < end (s), got {window!r}")
        reason = "set by the caller"
        full = (start, end)
    elif moves(trajectory):
        full = (trajectory.start, trajectory.end)
        reason = "the trajectory's motion"
    elif duration <= HOLD_WINDOW:  # a hold shorter than its window: all of it
        return (0.0, duration), (
            f"the whole run (a hold's summary covers its last {HOLD_WINDOW:g} s; it is shorter)"
        )
    else:
        full = (duration - HOLD_WINDOW, duration)
        reason = f"the last {HOLD_WINDOW:g} s of a hold"
    start, end = full[0], min(full[1], duration)
    if end - start < MIN_WINDOW - 1e-9:
        return (0.0, duration), (
            f"the whole run: it ends at {duration:g} s, before {full[0]:g}–{full[1]:g} s "
            f"({reason}) has {MIN_WINDOW:g} s in it"
        )
    if end < full[1]:
        reason += f", cut at the run's end (it runs {full[0]:g}–{full[1]:g} s)"
    return (start, end), reason


#: Sampling period (s) of the clearance check along a planned motion.
CLEARANCE_PERIOD = 0.02


def planned_poses(trajectory: Trajectory, duration: float) -> list[tuple[float, np.ndarray, float]]:
    """(t, q_p (4,), normal force 0) along a trajectory, every :data:`CLEARANCE_PERIOD` s."""
    times = np.arange(0.0, duration + 0.5 * CLEARANCE_PERIOD, CLEARANCE_PERIOD)
    return [(float(t), trajectory(float(t))[0], 0.0) for t in times]


def check_clearance(robot: Robot, poses, walls, tool_force_normal=None) -> dict[str, float]:
    """Refuse a planned motion that brings a link, a drone or its rotor disc into a wall's solid.

    ``poses`` are (t, q_p (4,), F) triples: at each the drones sit at the rolls of
    the static hover that holds q_p while the tool pushes with F (N) along
    ``tool_force_normal`` (3,) (the wall pushing back); near the singular band (|sin q21|
    below twice its threshold), which only a planned crossing goes through and where no
    hover holds, level. Returns the
    smallest clearance (m) of each body over the motion.

    Raises
    ------
    TrajectoryError
        With the time, the body and its clearance (negative: how deep it would be).
    """
    from ..robot.equilibrium import hover_equilibrium
    from ..world.contact import robot_clearance

    smallest: dict[str, float] = {}
    for t, q_p, force in poses:
        push = None if tool_force_normal is None or force == 0.0 else force * tool_force_normal
        if abs(math.sin(q_p[3])) < 2.0 * SINGULARITY_THRESHOLD:  # crossing: no hover, level
            q9 = np.zeros(9)
            q9[list(Q_P)] = q_p
        else:
            q9 = hover_equilibrium(robot, q_p, tool_force=push).q9
        for body, clearance in robot_clearance(robot, q9, walls).items():
            smallest[body] = min(smallest.get(body, math.inf), clearance)
            if clearance < 0.0:
                raise TrajectoryError(
                    f"{_body_name(body)} would enter a wall's solid: clearance "
                    f"{clearance * 1e3:.1f} mm (the chain at y = {q_p[0]:.3f} m, z = "
                    f"{q_p[1]:.3f} m, φ = {math.degrees(q_p[2]):.1f}°, q21 = "
                    f"{math.degrees(q_p[3]):.1f}°)",
                    t,
                    clearance,
                )
    return smallest


def check_start_clear(robot: Robot, start_q9: np.ndarray, walls) -> None:
    """Refuse walls that the start pose already penetrates (the tool, or any other body)."""
    from ..world.contact import robot_clearance

    for k, wall in enumerate(walls):
        depth = wall.penetration(start_q9[:3])
        if depth >= 0.0:
            raise ParameterError(
                f"environment[{k}]",
                wall,
                f"the tool's start position {tuple(round(float(x), 4) for x in start_q9[:3])} m is "
                f"{depth * 1e3:.1f} mm behind the wall's face: the start pose penetrates it",
            )
    for body, clearance in robot_clearance(robot, start_q9, walls).items():
        if clearance < 0.0:
            raise ParameterError(
                "environment",
                walls,
                f"{_body_name(body)} starts {-clearance * 1e3:.1f} mm inside a wall's solid",
            )


def _body_name(body: str) -> str:
    what = body.replace("drone", "drone ").replace("link", "link ")
    return what + " (its rotor disc)" if body.startswith("drone") else what


def check_push(robot: Robot, task) -> dict[str, float]:
    """Refuse a push the robot cannot do: a force beyond its capability, or a collision.

    The capability (:func:`flypar.robot.capability.force_capability`) is taken at the
    start and at the end of the slide, along the force the tool applies while it
    slides: the normal force and the friction it drags, ``F (n + μ t)``; the
    clearance of the links and drones is checked along the whole plan. Returns
    the clearances (m).

    Raises
    ------
    ParameterError
        On ``force`` when it exceeds the capability (given in the message).
    TrajectoryError
        When a link, a drone or a rotor disc would enter the block.
    """
    from ..robot.capability import force_capability

    plan = task.plan
    poses = task.planned_poses(CLEARANCE_PERIOD)
    contact = [q for _, q, force in poses if force > 0.0]
    ends = [contact[0], contact[-1]]
    sliding = task.n_in + (task.wall.friction if plan.slide > 0 else 0.0) * task.tangent
    capability = min(force_capability(robot, q_p, sliding) for q_p in ends)
    capability /= float(np.linalg.norm(sliding))  # its normal part
    if plan.force > capability:
        raise ParameterError(
            "force",
            plan.force,
            f"the robot can push at most {capability:.3f} N along the wall's normal at the "
            f"contact pose (φ = {math.degrees(plan.phi):.0f}°, q21 = "
            f"{math.degrees(plan.q21):.0f}°) while it slides (friction "
            f"{task.wall.friction:g}), with its rotors within "
            f"[{robot.params.rotor_force_min:g}, {robot.params.rotor_force_max:g}] N",
        )
    return check_clearance(robot, poses, (task.wall,), tool_force_normal=task.wall.n)
