"""Payload-aware planning: the chain's shapes along a tool path (the paper's future work).

The tool's path is given: its positions (y, z) at the waypoints, the square's corners or
one's own, reached at rest. The chain's shape there, (φ, q21), is free, and the planner
chooses it (the first waypoint's stays the start pose's). Between two waypoints every
coordinate follows the same degree-9 rest-to-rest profile (:class:`flypar.Trajectory`), and
by default the shape also moves mid-edge (:class:`~.trajectory.ShapedTrajectory`'s bumps).

A candidate is judged by what it asks of the drones, :class:`~.inverse.Demand`: Pinocchio's
inverse dynamics along the motion with the drones' exact rolls. The constraints, each with
a margin (:class:`PlanLimits`):

* every rotor force within [rotor_force_min, rotor_force_max];
* every roll reversal's ratio ``8 m_d d α̈ / |F|`` below 1 (:mod:`flypar.control.rolls`),
  held by SLSQP in a form smooth in the shapes (:meth:`_Problem.reversal_margins`);
* the drones' rotor discs apart, ``|G1 − G2| ≥ 2 L``;
* q21 out of the singular band, and in the tool-below mode (0 < q21 < π);
* each drone's tilt |φ_i| below ``tilt_max``;
* the drones and the tool clear of the walls.

The objective is the peak rotor force (``"peak"``), or the smallest margin to the rotor
limits (``"margin"``), over the motion. SciPy's SLSQP solves it, the peak as an epigraph
variable. :func:`fastest` finds the shortest equal edge time with feasible shapes by
bisection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize

from ..control.rolls import (
    reversals_of,
    roll_reversals,
    slowest_needed,
    smooth_reversal_ratio,
    worst_reversal,
)
from ..control.trajectory import SQUARE_START, Trajectory, square
from ..errors import InputError, ParameterError, TrajectoryError
from ..robot.kinematics import SINGULARITY_THRESHOLD
from ..robot.model import default_configuration
from ..robot.robot import Robot, load_robot
from ..validation import degrees_mistake
from ..world.contact import Wall
from .inverse import PLAN_PERIOD, Demand, DemandEvaluator
from .trajectory import ShapedTrajectory

#: The planner's objectives.
OBJECTIVES = ("peak", "margin")
#: How far (rad) the planner moves a waypoint's φ or q21 from its first guess, and the
#: largest bump (rad) it adds mid-edge: the region of shapes it searches.
SHAPE_RANGE = math.radians(30.0)
#: Samples per edge of the planner's inverse dynamics (the run checks the plan's rolls
#: again every 2 ms before it flies).
SAMPLES_PER_EDGE = 100
#: How many times the search for rolls that exist restarts Nelder–Mead from its result.
NELDER_MEAD_RESTARTS = 4
BUMP_RANGE = 0.5
#: The roll rate (rad/s) over which a sample counts as near a turn of α in the planner's
#: smooth form of the reversal condition (:meth:`_Problem.reversal_margins`).
TURN_RATE = 1.0
#: How much tighter (–) that smooth form holds the limit than the turns' ratio, for the
#: turns between samples.
TURN_SLACK = 0.02


@dataclass(frozen=True)
class PlanLimits:
    """The constraints' margins and the drones' tilt limit."""

    rotor_margin: float = 0.5
    """Kept off each rotor limit (N): the feedback's share."""
    reversal_margin: float = 0.1
    """Kept below a reversal ratio of 1 (–)."""
    clearance: float = 0.05
    """Kept between the rotor discs, and between a wall and the drones or the tool (m)."""
    singular_margin: float = 0.15
    """Kept above the singular band's |sin q21| (–)."""
    tilt_max: float = 45.0
    """Largest drone roll (deg)."""

    def __post_init__(self) -> None:
        for name in ("rotor_margin", "reversal_margin", "clearance", "singular_margin"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ParameterError(name, value, "must be a non-negative number")
        if not (0.0 < self.tilt_max < 90.0):
            raise ParameterError("tilt_max", self.tilt_max, "must lie in (0, 90) deg")
        if self.reversal_margin >= 1.0:
            raise ParameterError("reversal_margin", self.reversal_margin, "must be below 1")


@dataclass(frozen=True)
class Plan:
    """A planned chain motion and what it asks of the drones.

    Attributes
    ----------
    trajectory : Trajectory
        The motion to fly (``simulate(trajectory=plan.trajectory)``).
    demand, initial : Demand
        The open-loop inverse along the plan, and along the shapes it started from (the
        paper's, for the square).
    objective : str
    feasible : bool
        Whether every constraint holds (with its margin).
    violation : str
        The worst violated constraint (empty when feasible).
    """

    trajectory: Trajectory
    demand: Demand
    initial: Demand
    objective: str
    limits: PlanLimits
    feasible: bool
    violation: str = ""
    iterations: int = 0
    params: dict = field(default_factory=dict)

    @property
    def shapes(self) -> np.ndarray:
        """(n, 2) the chain's (φ, q21) at each waypoint (deg)."""
        return np.degrees(self.trajectory.waypoints[:, 2:])

    @property
    def peak_rotor_force(self) -> float:
        """The largest rotor force (N) of the open-loop inverse along the plan."""
        return float(self.demand.rotor_forces.max())

    def summary(self) -> dict:
        """The plan's numbers, by name (shapes in deg, forces in N)."""
        out = {
            "objective": self.objective,
            "feasible": self.feasible,
            "edge_times_s": self.trajectory.durations.round(4).tolist(),
            "shapes_deg": self.shapes.round(3).tolist(),
            "peak_rotor_force_N": round(self.peak_rotor_force, 4),
            "initial_peak_rotor_force_N": round(float(self.initial.rotor_forces.max()), 4),
            "lowest_rotor_force_N": round(float(self.demand.rotor_forces.min()), 4),
            "worst_reversal_ratio": self.params.get("worst_ratio"),
            "closest_drones_m": round(float(self.demand.drone_distance.min()), 4),
            "largest_tilt_deg": round(float(np.degrees(np.abs(self.demand.rolls.roll).max())), 3),
        }
        if self.violation:
            out["violation"] = self.violation
        return out


def square_path(robot: Robot | None = None) -> np.ndarray:
    """The default square's waypoints (5, 4) from the start pose, the paper's shapes (rad)."""
    robot = load_robot() if robot is None else robot
    q_p = default_configuration()[[1, 2, 5, 6]]
    return square(q_p).waypoints


class _Problem:
    """One planning problem: the candidate's trajectory, its demand and its constraints."""

    def __init__(self, robot, waypoints, durations, start, limits, walls, evaluator, dt, shaped):
        self.robot, self.limits, self.walls, self.dt = robot, limits, walls, dt
        self.shaped = shaped
        self.waypoints = np.array(waypoints, dtype=float)
        self.durations, self.start = np.asarray(durations, dtype=float), start
        self.evaluate = evaluator
        self.free = len(self.waypoints) - 1  # every waypoint's shape but the first
        p = robot.params
        self.low, self.high = p.rotor_force_min, p.rotor_force_max
        self._cache: dict[bytes, tuple[Trajectory, Demand, list]] = {}

    def trajectory(self, x: np.ndarray) -> ShapedTrajectory:
        """The candidate of ``x``: the shapes at waypoints 1 … n − 1 (φ, then q21), then
        each edge's bumps (with ``bumps``)."""
        w = self.waypoints.copy()
        w[1:, 2], w[1:, 3] = x[: self.free], x[self.free : 2 * self.free]
        bumps = np.zeros((self.free, 2, 2))
        if self.shaped:
            bumps = np.asarray(x[2 * self.free : 6 * self.free]).reshape(self.free, 2, 2)
        return ShapedTrajectory(w, self.durations, self.start, bumps)

    @property
    def size(self) -> int:
        """How many shape variables a candidate has."""
        return (6 if self.shaped else 2) * self.free

    def worst_ratio(self, x: np.ndarray) -> float:
        """The candidate's worst reversal ratio, from eq. (25)'s rolls alone (cheap)."""
        turns = reversals_of(self.robot, self.trajectory(x), self.evaluate.chain_forces, self.dt)
        return max((turn.ratio for turn in turns), default=0.0)

    def demand(self, x: np.ndarray):
        """(trajectory, :class:`Demand`, reversals) of the candidate ``x``, kept for reuse."""
        key = np.asarray(x[: self.size]).tobytes()
        if key not in self._cache:
            trajectory = self.trajectory(x)
            demand = self.evaluate(trajectory, dt=self.dt)
            turns = roll_reversals(self.robot, demand.rolls)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = (trajectory, demand, turns)
        return self._cache[key]

    def constraints(self, x: np.ndarray) -> np.ndarray:
        """Every constraint (≥ 0 when it holds, scaled to O(1))."""
        _, d, _ = self.demand(x)
        lim = self.limits
        f = d.rotor_forces
        parts = [
            (f.min(axis=1) - self.low - lim.rotor_margin) / 5.0,
            (self.high - lim.rotor_margin - f.max(axis=1)) / 5.0,
            self.reversal_margins(d),  # the turns' ratios, smoothly (violation() checks them)
            (d.drone_distance - 2.0 * self.robot.params.arm_length - lim.clearance) * 10.0,
            math.radians(lim.tilt_max) - np.abs(d.rolls.roll).max(axis=1),
            np.abs(np.sin(d.q9[:, 6])) - SINGULARITY_THRESHOLD - lim.singular_margin,
        ]
        if self.walls:
            parts.append(self._wall_clearance(d) * 10.0)
        return np.concatenate([np.ravel(p) for p in parts])

    def reversal_margins(self, d: Demand) -> np.ndarray:
        """(N, 2) the reversal condition in a form smooth in the shapes, ≥ 0 when it holds.

        The turns' ratio jumps where a new turn of α appears, which gradients do not
        survive. Every sample's ``8 m_d d_i α̈_i / |F_i|`` is held below the limit
        instead, less ``(α̇_i / TURN_RATE)²``: at a turn (α̇ = 0) that is the turn's ratio,
        a sample away from any turn is left free, and a turn appearing moves it smoothly.
        """
        limit = 1.0 - self.limits.reversal_margin - TURN_SLACK
        return limit - smooth_reversal_ratio(self.robot, d.rolls, TURN_RATE)

    def _wall_clearance(self, d: Demand) -> np.ndarray:
        """The signed distance (m) of the tool and the drones' discs from each wall, less
        the clearance, every 5th sample."""
        out = []
        arm = self.robot.params.arm_length
        for q9 in d.q9[::5]:
            points = self.robot.joint_positions(q9)
            for wall in self.walls:
                n, p0 = np.asarray(wall.normal), np.asarray(wall.point)
                gap = [-(np.asarray(points[name]) - p0) @ n for name in ("r3", "G1", "G2")]
                out.append(gap[0] - self.limits.clearance)
                out.extend(g - arm - self.limits.clearance for g in gap[1:])
        return np.array(out)

    def violation(self, x: np.ndarray) -> str:
        """The worst violated constraint, in words (empty when every one holds)."""
        _, d, turns = self.demand(x)
        lim, t = self.limits, d.t
        f = d.rotor_forces
        candidates = []
        k, r = np.unravel_index(np.argmax(f), f.shape)
        excess = f[k, r] - (self.high - lim.rotor_margin)
        candidates.append(
            (excess / 5.0, f"rotor {r % 4 + 1} of drone {r // 4 + 1} needs {f[k, r]:.2f} N at "
             f"t = {t[k]:.2f} s, {excess:.2f} N above {self.high - lim.rotor_margin:.2f} N "
             f"(the {self.high:g} N limit less the {lim.rotor_margin:g} N margin)")
        )  # fmt: skip
        k, r = np.unravel_index(np.argmin(f), f.shape)
        short = self.low + lim.rotor_margin - f[k, r]
        candidates.append(
            (short / 5.0, f"rotor {r % 4 + 1} of drone {r // 4 + 1} needs {f[k, r]:.2f} N at "
             f"t = {t[k]:.2f} s, {short:.2f} N below {self.low + lim.rotor_margin:.2f} N")
        )  # fmt: skip
        limit = 1.0 - lim.reversal_margin
        for turn in turns:
            over = turn.ratio - limit
            words = (
                f"drone {turn.drone}'s roll reverses at t = {turn.time:.2f} s with a ratio "
                f"8 m_d d α̈ / |F| = {turn.ratio:.2f}, {over:.2f} above {limit:.2f}"
            )
            candidates.append((over, words))
        k = int(np.argmin(d.drone_distance))
        need = 2.0 * self.robot.params.arm_length + lim.clearance
        short = need - d.drone_distance[k]
        words = (
            f"the drones come {d.drone_distance[k]:.3f} m apart at t = {t[k]:.2f} s, "
            f"{short:.3f} m closer than {need:.3f} m"
        )
        candidates.append((short * 10.0, words))
        tilt = np.abs(d.rolls.roll).max(axis=1)
        k = int(np.argmax(tilt))
        over = math.degrees(tilt[k]) - lim.tilt_max
        candidates.append(
            (math.radians(over), f"a drone tilts {math.degrees(tilt[k]):.1f}° at t = {t[k]:.2f} s, "
             f"{over:.1f}° beyond {lim.tilt_max:g}°")
        )  # fmt: skip
        score, words = max(candidates, key=lambda c: c[0])
        return words if score > 1e-6 else ""

    def bounds(self) -> list[tuple[float, float]]:
        """Each waypoint's φ and q21 within :data:`SHAPE_RANGE` of the first guess, q21 out
        of the singular band in the tool-below mode (at the waypoints; between them
        :meth:`constraints` holds it), bumps within ±:data:`BUMP_RANGE`."""
        q = math.asin(min(1.0, SINGULARITY_THRESHOLD + self.limits.singular_margin))
        phi, q21 = self.waypoints[1:, 2], self.waypoints[1:, 3]
        corners = [(p - SHAPE_RANGE, p + SHAPE_RANGE) for p in phi]
        corners += [(max(q, v - SHAPE_RANGE), min(math.pi - q, v + SHAPE_RANGE)) for v in q21]
        return corners + [(-BUMP_RANGE, BUMP_RANGE)] * (self.size - 2 * self.free)


def plan(
    waypoints: ArrayLike | None = None,
    *,
    robot: Robot | None = None,
    t_e: float = 3.0,
    durations: ArrayLike | None = None,
    start: float = SQUARE_START,
    objective: str = "peak",
    limits: PlanLimits | None = None,
    walls: Wall | list[Wall] | tuple[Wall, ...] | None = None,
    dt: float | None = None,
    shaped: bool = True,
    polish: bool = True,
    max_iterations: int = 40,
    engine: str | None = None,
) -> Plan:
    """Choose the chain's shapes (φ, q21) at each waypoint of a tool path.

    Parameters
    ----------
    waypoints : (n, 2) or (n, 4) array, optional
        The tool's (y, z) (m) at each waypoint, optionally with a first guess of the shape
        (φ, q21) (rad); default: the square's corners with the paper's shapes. The first
        must be the start pose (:func:`flypar.default_configuration`): its shape is kept.
    robot : Robot, optional
        The robot (its tool's mass included); default: docs/model.md's.
    t_e, durations : the time of every edge (s), or of each one ((n − 1,)).
    start : when the motion starts (s).
    objective : {"peak", "margin"}
        Minimise the peak rotor force, or maximise the smallest margin to the rotor limits.
    limits : PlanLimits, optional
    walls : Wall or sequence of Wall, optional
        Kept clear by the tool and the drones' rotor discs.
    dt : the inverse dynamics' sampling period (s); default: the shortest edge over
        :data:`SAMPLES_PER_EDGE`, at most :data:`~.inverse.PLAN_PERIOD`.
    shaped : also shape each edge's middle (:class:`~.trajectory.ShapedTrajectory`'s
        bumps, the default); False: the shapes at the waypoints alone (a few times
        faster to plan, a higher peak).
    polish : when the first guess's rolls do not exist and the planner has first found
        shapes whose rolls do, go on to the objective from there (False: return those
        shapes; :func:`fastest` asks only whether a timing flies).

    Returns
    -------
    Plan

    Raises
    ------
    TrajectoryError
        No shapes fly the path within the limits: the message names the worst constraint,
        where along the path and by how much (for a reversal, the fastest timing that
        these edge times would need, :func:`fastest`).
    """
    robot = load_robot() if robot is None else robot
    limits = PlanLimits() if limits is None else limits
    if objective not in OBJECTIVES:
        raise ParameterError("objective", objective, f"must be one of {OBJECTIVES}")
    problem = _problem(robot, waypoints, t_e, durations, start, limits, walls, dt, engine, shaped)
    x0 = np.concatenate([problem.waypoints[1:, 2], problem.waypoints[1:, 3]])
    x0 = np.concatenate([x0, np.zeros(problem.size - len(x0))])
    x0 = np.clip(x0, *np.array(problem.bounds()).T)
    x, iterations = x0, 0
    if problem.worst_ratio(x0) > 1.0 - limits.reversal_margin:  # first, rolls that exist
        x, iterations = _feasible_rolls(problem, x0, max_iterations)
    if iterations == 0 or (polish and not problem.violation(x)):  # then the objective
        start_x = x
        x, more = _solve(problem, start_x, objective, max_iterations)
        iterations += more
        if problem.violation(x) and not problem.violation(start_x):  # SLSQP left the set
            x = start_x
    trajectory, demand, turns = problem.demand(x)
    violation = problem.violation(x)
    worst = worst_reversal(turns)
    result = Plan(
        trajectory,
        demand,
        problem.demand(x0)[1],
        objective,
        limits,
        not violation,
        violation,
        iterations,
        {"worst_ratio": None if worst is None else round(worst.ratio, 4)},
    )
    if violation:
        message = f"no chain shapes fly this path within the limits: {violation}"
        if "reverses" in violation:  # a timing too fast: the slowest these shapes need
            message += _timing_hint(problem, trajectory, limits)
        raise TrajectoryError(message, float(_time_of(violation, start)), 0.0)
    return result


def _timing_hint(problem: _Problem, trajectory: ShapedTrajectory, limits: PlanLimits) -> str:
    """The edge times from which the planner's best shapes keep every reversal ratio within
    the limit (:func:`~flypar.control.rolls.slowest_needed`), in words."""

    def retime(scale: float) -> ShapedTrajectory:
        return replace(trajectory, durations=trajectory.durations * scale)

    scale = slowest_needed(
        problem.robot, retime, 1.0 - limits.reversal_margin, problem.evaluate.chain_forces
    )
    if scale is None:
        return ""
    edges = trajectory.durations * scale
    timing = f"t_e = {edges[0]:.3f} s" if np.allclose(edges, edges[0]) else f"{scale:.3f}× longer"
    return (
        f"; these shapes fly it from {timing} on; flypar plan --fastest (flypar.planning."
        "fastest) searches the shortest edge time with the shapes planned anew"
    )


def _time_of(words: str, default: float) -> float:
    """The time ``t = … s`` a violation's words name."""
    marker = words.find("t = ")
    if marker < 0:
        return default
    return float(words[marker + 4 :].split(" ")[0])


def _problem(robot, waypoints, t_e, durations, start, limits, walls, dt, engine, shaped):
    """Check the inputs and build the :class:`_Problem`."""
    base = square_path(robot)
    if waypoints is None:
        w = base.copy()
    else:
        given = np.asarray(waypoints, dtype=float)
        w = np.atleast_2d(given)
        if w.ndim != 2 or w.shape[1] not in (2, 4) or len(w) < 2:
            raise InputError(
                f"waypoints must be (n, 2) tool positions (y, z) in m, or (n, 4) with shapes, "
                f"n ≥ 2; got shape {given.shape}"
            )
        if not np.all(np.isfinite(w)):
            k, i = np.argwhere(~np.isfinite(w))[0]
            raise InputError(f"waypoint {k} has a value that is not finite: column {i} = {w[k, i]}")
        if w.shape[1] == 2:  # the start pose's shape as the first guess everywhere
            w = np.column_stack([w, np.tile(base[0, 2:], (len(w), 1))])
        if np.abs(w[0, :2] - base[0, :2]).max() > 0.05:
            raise InputError(
                f"the first waypoint (y, z) = ({w[0, 0]:.3f}, {w[0, 1]:.3f}) m must be the start "
                f"pose's tool ({base[0, 0]:.3f}, {base[0, 1]:.3f}) m"
            )
        w[0, 2:] = base[0, 2:]
    _check_shapes(w)
    if durations is None:
        if not (isinstance(t_e, (int, float)) and math.isfinite(t_e) and t_e > 0):
            raise InputError(f"edge time t_e must be a positive number of seconds, got {t_e!r}")
        durations = np.full(len(w) - 1, float(t_e))
    durations = np.asarray(durations, dtype=float)
    if durations.shape != (len(w) - 1,) or not np.all(durations > 0):
        raise InputError(f"durations must be {len(w) - 1} positive edge times (s)")
    walls = () if walls is None else ((walls,) if isinstance(walls, Wall) else tuple(walls))
    p = robot.params
    if p.rotor_force_max - p.rotor_force_min <= 2.0 * limits.rotor_margin:
        raise ParameterError(
            "rotor_margin",
            limits.rotor_margin,
            f"leaves no force within the rotors' [{p.rotor_force_min:g}, "
            f"{p.rotor_force_max:g}] N once kept off both limits",
        )
    evaluator = DemandEvaluator(robot, engine)
    if dt is None:
        dt = min(PLAN_PERIOD, float(durations.min()) / SAMPLES_PER_EDGE)
    return _Problem(robot, w, durations, float(start), limits, walls, evaluator, dt, shaped)


def _check_shapes(w: np.ndarray) -> None:
    """Refuse first-guess shapes (rad) that are degrees by mistake, or outside the
    tool-below mode the planner searches (0 < q21 < π, out of the singular band)."""
    for k, (phi, q21) in enumerate(w[:, 2:]):
        for name, angle in (("φ", phi), ("q21", q21)):
            mistake = degrees_mistake(angle)
            if mistake is not None:
                raise InputError(f"waypoint {k} has {name} = {angle:g} rad, {mistake}")
        if not (math.sin(q21) > SINGULARITY_THRESHOLD and 0.0 < q21 < math.pi):
            raise InputError(
                f"waypoint {k} has q21 = {q21:.4g} rad: the planner searches shapes with the tool "
                f"below the drones, 0 < q21 < π and |sin q21| > {SINGULARITY_THRESHOLD:g}"
            )


def _feasible_rolls(problem: _Problem, x0: np.ndarray, max_iterations: int):
    """Shapes near ``x0`` whose worst reversal ratio (eq. 25's rolls only, cheap) is below
    the plan's limit, by Nelder–Mead (the ratio jumps where a turn appears, which SLSQP's
    gradients do not survive), restarted from its own result while that helps: a start
    from which the rolls exist. Returns them and the iterations."""
    target = 1.0 - problem.limits.reversal_margin - 0.05

    def cost(x):
        return max(problem.worst_ratio(x), target)

    x, best, iterations = x0, cost(x0), 0
    for _ in range(NELDER_MEAD_RESTARTS):
        solution = optimize.minimize(
            cost,
            x,
            method="Nelder-Mead",
            bounds=problem.bounds(),
            options={"maxfev": 40 * max_iterations, "xatol": 1e-4, "fatol": 1e-4},
        )
        iterations += int(solution.nit)
        if solution.fun >= best - 1e-4:  # no progress
            break
        x, best = solution.x, float(solution.fun)
        if best <= target:
            break
    return x, iterations


def _solve(problem: _Problem, x0: np.ndarray, objective: str, max_iterations: int):
    """SLSQP from ``x0``; returns the shapes and the iterations used."""
    _, d0, _ = problem.demand(x0)
    f0 = d0.rotor_forces
    if objective == "peak":  # minimise s with every rotor force ≤ s
        s0 = float(f0.max())

        def cost(z):
            return z[-1]

        def epigraph(z):
            return (z[-1] - problem.demand(z[:-1])[1].rotor_forces.max(axis=1)) / 5.0
    else:  # maximise m with every rotor force within the limits by m
        s0 = float(np.minimum(f0 - problem.low, problem.high - f0).min())

        def cost(z):
            return -z[-1]

        def epigraph(z):
            f = problem.demand(z[:-1])[1].rotor_forces
            return (np.minimum(f - problem.low, problem.high - f).min(axis=1) - z[-1]) / 5.0

    z0 = np.append(x0, s0)
    constraints = [
        {"type": "ineq", "fun": lambda z: problem.constraints(z[:-1])},
        {"type": "ineq", "fun": epigraph},
    ]
    bounds = problem.bounds() + [(None, None)]
    solution = optimize.minimize(
        cost,
        z0,
        method="SLSQP",
        bounds=bounds,
        constraints=constraints,
        options={"maxiter": max_iterations, "ftol": 1e-6},
    )
    return solution.x[:-1], int(solution.nit)


def fastest(
    waypoints: ArrayLike | None = None,
    *,
    robot: Robot | None = None,
    low: float = 0.8,
    high: float = 3.0,
    tolerance: float = 0.01,
    **options,
) -> Plan:
    """The plan with the shortest equal edge time t_e in [``low``, ``high``] (s) whose shapes
    keep every constraint, by bisection on t_e (each step a :func:`plan`); its
    ``trajectory.durations`` give that t_e.

    Raises
    ------
    TrajectoryError
        Not even ``high`` is feasible.
    """
    robot = load_robot() if robot is None else robot
    options.setdefault("polish", False)
    best = plan(waypoints, robot=robot, t_e=high, **options)  # raises if not even high flies
    while high - low > tolerance:
        middle = 0.5 * (low + high)
        try:
            best = plan(waypoints, robot=robot, t_e=middle, **options)
            high = middle
        except TrajectoryError:
            low = middle
    return best


__all__ = ["OBJECTIVES", "Plan", "PlanLimits", "fastest", "plan", "square_path"]
