"""Crossing the Type-2 singularity along a trajectory: where it crosses, what the crossing
condition asks there, and a flip to the other assembly mode that satisfies it.

The two assembly modes are the two signs of ``det J_p = −l² sin q21``: the tool below the
drones (0 < q21 < π, the paper's) and above them (π < q21 < 2π). Angles are unwrapped along
a trajectory, so going from one to the other crosses q21 = π, where the links are aligned.
There the condition of :mod:`flypar.robot.singularity`, ``uᵀ (M_p q̈_p + c_p) = 0``, must
hold exactly, or the joint forces of eq. (7) grow like ``1 / |t − t_c|``.

For a flip with the bar horizontal at the crossing the condition asks the tool to fall
freely there (``z̈ = −g`` when φ̈ = q̈21 = 0, docs/reconfiguration.md). Two flips keep it:

* :func:`flip_trajectory` moves the chain's shape along the degree-9 profile, so that the
  links align mid-edge, and lifts the tool there: bounded joint forces, but the drones
  fall freely with the tool at the crossing, beyond their rotors;
* :func:`swing_flip` swings the V through the crossing while the drones sink, with
  shapes searched (:func:`search_swing_flip`) so that the drones can fly it: its open-loop
  inverse keeps the rotors within 0–12 N and the rolls exist.

In both the drones' height (or the tool's) gets a bump centred on the crossing whose
height Pinocchio's M_p, c_p and J_p there fix: the condition is affine in it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..control.rolls import smooth_reversal_ratio
from ..control.trajectory import SQUARE_START, Trajectory, smooth_step
from ..control.trajectory_template import TrajectoryTemplate, evaluate_checked, moves
from ..errors import FlyparError, InputError
from ..robot.model import default_configuration
from ..robot.robot import Robot, load_robot
from ..robot.singularity import CrossingCondition, crossing_condition
from ..validation import as_vector
from .trajectory import BUMP_DERIVATIVES

#: Sampling period (s) of the search for crossings.
CROSSING_PERIOD = 0.01


@dataclass(frozen=True)
class Crossing:
    """One crossing of q21 through a multiple of π at ``time`` (s), and its condition."""

    time: float
    condition: CrossingCondition


def crossing_times(trajectory, period: float = CROSSING_PERIOD) -> list[float]:
    """The times (s) at which ``trajectory``'s q21 crosses a multiple of π (sin q21 changes
    sign), found on a grid of ``period`` and refined by bisection to 1e-10 s."""
    if not moves(trajectory):
        return []
    t = np.arange(trajectory.start, trajectory.end + 0.5 * period, period)

    def sine(times):
        return np.sin(evaluate_checked(trajectory, np.atleast_1d(times))[0][:, 3])

    s = sine(t)
    times = []
    for k in np.flatnonzero(s == 0.0):
        times.append(float(t[k]))
    for k in np.flatnonzero(s[:-1] * s[1:] < 0.0):
        low, high = float(t[k]), float(t[k + 1])
        sign_low = np.sign(s[k])
        while high - low > 1e-10:
            middle = 0.5 * (low + high)
            if np.sign(sine(middle)[0]) == sign_low:
                low = middle
            else:
                high = middle
        times.append(0.5 * (low + high))
    return sorted(times)


def crossings(robot: Robot, trajectory, period: float = CROSSING_PERIOD) -> list[Crossing]:
    """Every :class:`Crossing` of ``trajectory``, in time order, with its condition
    computed from Pinocchio's terms at the crossing."""
    times = crossing_times(trajectory, period)
    return [Crossing(time, _condition_at(robot, trajectory, time)) for time in times]


@dataclass(frozen=True)
class FlipTrajectory(Trajectory):
    """:class:`~flypar.Trajectory` with the tool lifted mid-edge: on edge k, the bump
    ``lifts[k] β_1`` on z (β_1 = 1024 τ⁵ (1 − τ)⁵, 1 at its centre) over the ``lift_time``
    (s) centred on the edge's middle, zero with four derivatives at its ends."""

    lifts: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lift_time: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        lifts = np.atleast_1d(np.asarray(self.lifts, dtype=float))
        if lifts.size == 0:
            lifts = np.zeros(len(self.durations))
        if lifts.shape != (len(self.durations),) or not np.all(np.isfinite(lifts)):
            raise InputError(f"lifts must be {len(self.durations)} finite heights (m)")
        if not (0.0 < self.lift_time <= float(self.durations.min())):
            raise InputError(
                f"lift_time must lie in (0, {float(self.durations.min()):g}] s (an edge), "
                f"got {self.lift_time!r}"
            )
        object.__setattr__(self, "lifts", lifts)

    def evaluate(self, t):
        """q_p^d, q̇_p^d, q̈_p^d at each time of ``t`` (N,), each (N, 4)."""
        position, rate, acceleration = super().evaluate(t)
        if not self.moves or not np.any(self.lifts):
            return position, rate, acceleration
        t = np.atleast_1d(np.asarray(t, dtype=float))
        middles = self.waypoint_times[:-1] + 0.5 * self.durations
        for lift, middle in zip(self.lifts, middles, strict=True):
            b = lift * _centred_bump(0, t, middle, self.lift_time)
            position[:, 1] += b[0]
            rate[:, 1] += b[1]
            acceleration[:, 1] += b[2]
        return position, rate, acceleration


def mirrored(q_p: np.ndarray) -> np.ndarray:
    """The chain pose (4,) of the other assembly mode with the same tool position and the
    links mirrored about the horizontal: φ → −φ, q21 → 2π − q21."""
    q = np.array(q_p, dtype=float)
    q[2], q[3] = -q[2], 2.0 * math.pi - q[3]
    return q


def flip_trajectory(
    robot: Robot | None = None,
    q_p: np.ndarray | None = None,
    duration: float = 2.5,
    start: float = SQUARE_START,
    lift_time: float = 1.1,
) -> FlipTrajectory:
    """From the pose ``q_p`` (default: the start pose) to its :func:`mirrored` pose in
    ``duration`` (s) from ``start`` (s), the tool lifted over ``lift_time`` (s) about the
    crossing so that the crossing condition holds there exactly.

    The shape follows the degree-9 profile, so the links align mid-edge (q21 = π, φ = 0:
    the bar horizontal). The condition is affine in the lift's height: it is solved from
    two evaluations of Pinocchio's terms at the crossing.

    Its joint forces stay bounded, but the drones cannot fly it: at the crossing φ̈ = 0, so
    their joints fall with the tool at −g, and its open-loop inverse asks rotor forces far
    beyond 0–12 N (docs/reconfiguration.md, "A flip the drones can fly").
    """
    robot = load_robot() if robot is None else robot
    q_p = default_configuration()[[1, 2, 5, 6]] if q_p is None else as_vector(q_p, 4, "q_p")
    for name, value in (("duration", duration), ("lift_time", lift_time)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise InputError(f"{name} must be a positive number of seconds, got {value!r}")
    if not (0.0 < q_p[3] < math.pi):
        raise InputError(
            f"a flip starts with the tool below the drones (0 < q21 < π), got q21 = {q_p[3]:g} rad"
        )
    waypoints = np.array([q_p, mirrored(q_p)])

    def build(lift: float) -> FlipTrajectory:
        return FlipTrajectory(waypoints, np.array([duration]), start, np.array([lift]), lift_time)

    return build(_solve_lift(robot, build, start + 0.5 * duration))


@dataclass(frozen=True)
class SwingParams:
    """The shape of a :class:`SwingFlip` (lengths in m, angles in rad, times in s)."""

    duration: float = 1.8934
    """The flip's length."""
    descent: float = -1.5774
    """How far the drones' height changes over the flip (degree-9 profile)."""
    swing: tuple[float, float, float] = (0.18437, -0.21999, -0.41155)
    """Bumps on φ: β_1 and β_2 over the flip, and β_1 over ``swing_width``, all centred."""
    swing_width: float = 1.7411
    lift_width: float = 1.8934
    """The width of the drones' height bump the crossing condition fixes."""


#: The swing flip :func:`search_swing_flip` found from the start pose: open loop its rotor
#: forces stay within 0–12 N, every roll reversal below 0.9, every roll within 27°.
SWING_FLIP = SwingParams()


class _Flip(TrajectoryTemplate):
    """A flip of ``params.duration`` (s) from ``start``: it always moves."""

    @property
    def end(self) -> float:
        return self.start + self.params.duration

    @property
    def moves(self) -> bool:
        return True


@dataclass(frozen=True)
class SwingFlip(_Flip):
    """A symmetric V swung from ``q_p`` (φ = (π − q21)/2) to its mirror (φ → −φ) in
    ``params.duration`` from ``start``, the drones' joints at a common height
    ``h(t) = h_0 + descent s(τ) + lift β_1`` and ``z = h − l sin φ``, ``q21 = π − 2φ``."""

    q_p: np.ndarray
    params: SwingParams
    link_length: float
    start: float = SQUARE_START
    lift: float = 0.0

    @property
    def crossing_time(self) -> float:
        """When the links align (s): φ = 0."""
        return float(crossing_times(self)[0])

    def evaluate(self, t):
        """q_p^d, q̇_p^d, q̈_p^d at each time of ``t`` (N,), each (N, 4)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p, l = self.params, self.link_length
        T = p.duration
        s, ds, dds = smooth_step(np.clip((t - self.start) / T, 0.0, 1.0))
        phi0 = float(self.q_p[2])
        phi = np.array([phi0 - 2.0 * phi0 * s, -2.0 * phi0 * ds / T, -2.0 * phi0 * dds / T**2])
        h0 = float(self.q_p[1]) + l * math.sin(phi0)
        h = np.array([h0 + p.descent * s, p.descent * ds / T, p.descent * dds / T**2])
        middle = self.start + 0.5 * T
        for k, (amplitude, width) in enumerate(zip(p.swing, (T, T, p.swing_width), strict=True)):
            phi += amplitude * _centred_bump(1 if k == 1 else 0, t, middle, min(width, T))
        h += self.lift * _centred_bump(0, t, middle, min(p.lift_width, T))
        out = np.zeros((3, len(t), 4))
        out[0, :, 0] = self.q_p[0]
        out[:, :, 2] = phi
        out[0, :, 3], out[1:, :, 3] = math.pi - 2.0 * phi[0], -2.0 * phi[1:]
        c, si = np.cos(phi[0]), np.sin(phi[0])
        out[0, :, 1] = h[0] - l * si
        out[1, :, 1] = h[1] - l * c * phi[1]
        out[2, :, 1] = h[2] - l * (c * phi[2] - si * phi[1] ** 2)
        return out[0], out[1], out[2]


@dataclass(frozen=True)
class TiltedParams:
    """The shape of a :class:`TiltedFlip` (lengths in m, angles in rad, times in s).

    Over the flip τ = (t − start)/T runs from 0 to 1, s(τ) is the degree-9 rest-to-rest
    profile and β_1, β_2 the planner's bumps on τ (zero with four derivatives at the ends).
    """

    duration: float = 5.9999
    """T, the flip's length."""
    tilt: float = math.radians(75.0)
    """φ_c, link 1's angle when the links align: the bar's tilt from the horizontal."""
    q21_bumps: tuple[float, float] = (-0.0035185, -0.28194)
    """a_1, a_2: ``q21 = q21_0 + (2π − 2 q21_0) s + a_1 β_1 + a_2 β_2``."""
    phi_bumps: tuple[float, float] = (0.22030, 2.2430e-06)
    """c_2, c_3: ``φ = φ_0 (1 − 2 s) + B β_1 + c_2 β_2 + c_3 β_1`` over ``phi_width``
    centred on the flip; B is solved so that φ = φ_c at the crossing."""
    phi_width: float = 0.11406
    tool_shift: tuple[float, float] = (0.0, 0.010329)
    """(Δy, Δz): the tool's change of position over the flip (profile s)."""
    y_bumps: tuple[float, float] = (0.0070787, 0.0042726)
    z_bumps: tuple[float, float] = (-0.00075195, -0.0050111)
    """e_1, e_2 and f_1, f_2: β_1, β_2 on the tool's y and z."""
    lift_width: float = 3.9431
    """w_L: the width of the bump across the bar, centred on the crossing, whose height the
    crossing condition fixes."""

    def __post_init__(self) -> None:
        for name in ("duration", "phi_width", "lift_width"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise InputError(f"TiltedParams.{name} must be a positive time (s), got {value!r}")
        if not (-math.pi / 2 < self.tilt < math.pi / 2):
            raise InputError(f"TiltedParams.tilt must lie in (−π/2, π/2) rad, got {self.tilt!r}")


#: The tilted flip the search found from the start pose (Nelder–Mead on the margin to the
#: rotor limits, tilts of 45–80° tried, T = 6 s): open loop (exact rolls) its rotor forces
#: stay within 2.31–9.52 N, its reversals below 0.63, its rolls within 20°, the drones
#: 0.69 m apart across (their discs never stacked), everything above 0.92 m.
TILTED_FLIP = TiltedParams()


@dataclass(frozen=True)
class TiltedFlip(_Flip):
    """From ``q_p`` to its mirror (φ → −φ, q21 → 2π − q21) in ``params.duration`` from
    ``start``, crossing with the bar tilted by ``params.tilt``: there gravity's component
    across the bar is g cos φ_c, not g, and the joints carry the rest, so the drones keep
    thrust (docs/reconfiguration.md). ``tilt_bump`` (B) and ``lift`` (L, along the across
    vector ``n_c = (−sin φ_c, cos φ_c)``) are solved by :func:`tilted_flip`."""

    q_p: np.ndarray
    params: TiltedParams
    start: float = SQUARE_START
    tilt_bump: float = 0.0
    lift: float = 0.0
    crossing: float = math.nan
    """t_c (s), where q21 = π (q21 alone fixes it)."""

    @property
    def crossing_time(self) -> float:
        return self.crossing

    def evaluate(self, t):
        """q_p^d, q̇_p^d, q̈_p^d at each time of ``t`` (N,), each (N, 4)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p, (y0, z0, phi0, q0) = self.params, self.q_p
        T = p.duration
        middle = self.start + 0.5 * T
        profile = np.array(smooth_step(np.clip((t - self.start) / T, 0.0, 1.0)))
        profile[1:] /= np.array([T, T**2])[:, None]
        b1, b2 = (_centred_bump(k, t, middle, T) for k in (0, 1))
        out = np.zeros((3, len(t), 4))
        out[:, :, 3] = (2.0 * math.pi - 2.0 * q0) * profile + p.q21_bumps[0] * b1
        out[:, :, 3] += p.q21_bumps[1] * b2
        out[:, :, 2] = -2.0 * phi0 * profile + (self.tilt_bump * b1 + p.phi_bumps[0] * b2)
        out[:, :, 2] += p.phi_bumps[1] * _centred_bump(0, t, middle, min(p.phi_width, T))
        for k, (shift, (first, second)) in enumerate(
            zip(p.tool_shift, (p.y_bumps, p.z_bumps), strict=True)
        ):
            out[:, :, k] = shift * profile + first * b1 + second * b2
        if self.lift and math.isfinite(self.crossing):
            across = (-math.sin(p.tilt), math.cos(p.tilt))
            lift = self.lift * _centred_bump(0, t, self.crossing, p.lift_width)
            out[:, :, 0] += across[0] * lift
            out[:, :, 1] += across[1] * lift
        out[0] += np.array([y0, z0, phi0, q0])
        return out[0], out[1], out[2]


def tilted_flip(
    robot: Robot | None = None,
    params: TiltedParams = TILTED_FLIP,
    q_p: np.ndarray | None = None,
    start: float = SQUARE_START,
) -> TiltedFlip:
    """The :class:`TiltedFlip` of ``params`` from ``q_p`` (default: the start pose, tool
    below the drones): φ's bump B solved so that the bar is tilted by ``params.tilt`` when
    the links align, then the lift across the bar so that the crossing condition holds
    there (both are affine: Pinocchio's M_p, c_p and J_p at the crossing fix the lift)."""
    robot = load_robot() if robot is None else robot
    q_p = default_configuration()[[1, 2, 5, 6]] if q_p is None else as_vector(q_p, 4, "q_p")
    if not (0.0 < q_p[3] < math.pi):
        raise InputError(
            f"a flip starts with the tool below the drones (0 < q21 < π), got q21 = {q_p[3]:g} rad"
        )
    flip = TiltedFlip(q_p, params, start)
    times = crossing_times(flip)
    if len(times) != 1:
        raise InputError(f"the flip of {params} crosses the singularity {len(times)} times")
    t_c = times[0]
    if params.lift_width > 2.0 * min(t_c - flip.start, flip.end - t_c) + 1e-9:
        raise InputError(
            f"the lift's width {params.lift_width:g} s reaches beyond the flip about its "
            f"crossing at {t_c:.3f} s"
        )
    b1 = float(_centred_bump(0, np.array([t_c]), flip.start + 0.5 * params.duration,
                             params.duration)[0, 0])  # fmt: skip
    phi = float(flip.evaluate([t_c])[0][0, 2])
    flip = replace(flip, tilt_bump=(params.tilt - phi) / b1, crossing=t_c)
    return replace(flip, lift=_solve_lift(robot, lambda lift: replace(flip, lift=lift), t_c))


@dataclass(frozen=True)
class FlipMargins:
    """How far a flip's open-loop inverse (exact rolls) keeps from the drones' limits.

    Attributes: ``rotor`` the smallest distance (N) of any rotor force to 0 or 12 N;
    ``reversal`` the largest smooth reversal ratio (:mod:`flypar.control.rolls`, feasible
    below 1); ``roll`` the largest |roll| (rad); ``across`` the smallest horizontal distance
    (m) between the drones' CoMs (their discs stack below 2 L); ``height`` the lowest point
    (m) of the tool and the drones' CoMs; ``converged`` whether the rolls exist."""

    rotor: float
    reversal: float
    roll: float
    across: float
    height: float
    converged: bool


def flip_margins(robot: Robot, flip, dt: float = 4e-3, evaluator=None) -> FlipMargins:
    """The :class:`FlipMargins` of ``flip``, sampled every ``dt`` (s) off its crossing."""
    from .inverse import DemandEvaluator

    evaluator = DemandEvaluator(robot) if evaluator is None else evaluator
    d = evaluator(flip, t=np.arange(flip.start, flip.end, dt) + 0.37 * dt)
    p = robot.params
    f = d.rotor_forces
    drones = [np.array([robot.joint_positions(q)[k] for q in d.q9[::5]]) for k in ("G1", "G2")]
    return FlipMargins(
        rotor=float(min(f.min() - p.rotor_force_min, p.rotor_force_max - f.max())),
        reversal=float(smooth_reversal_ratio(robot, d.rolls, 1.0).max()),
        roll=float(np.abs(d.rolls.roll).max()),
        across=float(np.abs(drones[0][:, 1] - drones[1][:, 1]).min()),
        height=float(min(d.q9[:, 2].min(), drones[0][:, 2].min(), drones[1][:, 2].min())),
        converged=bool(d.rolls.converged),
    )


#: What :func:`search_tilted_flip` asks of a flip besides its rotor margin: the smooth
#: reversal ratio, the rolls (rad), the drones' distance across (m), the lowest point (m).
FLIP_LIMITS = {"reversal": 0.85, "roll": math.radians(40.0), "across": 0.55, "height": 0.5}


def search_tilted_flip(
    robot: Robot | None = None,
    start: TiltedParams = TILTED_FLIP,
    max_evaluations: int = 1500,
    target: float = 3.5,
    longest: float = 6.0,
) -> tuple[TiltedFlip, FlipMargins]:
    """Nelder–Mead on a :class:`TiltedParams` from ``start`` (its tilt kept) for the widest
    rotor margin up to ``target`` (N), within :data:`FLIP_LIMITS` (penalties) and at most
    ``longest`` (s) long; returns the best flip and its margins. :data:`TILTED_FLIP` is
    where it ends from its own 4 s, 75° predecessor (the margin grows with the flip's
    length up to the bound: docs/reconfiguration.md)."""
    from scipy import optimize

    from .inverse import DemandEvaluator

    robot = load_robot() if robot is None else robot
    evaluator = DemandEvaluator(robot)
    best: list = [math.inf, None, None]

    def params_of(x: np.ndarray) -> TiltedParams:
        return TiltedParams(float(x[0]), start.tilt, (x[1], x[2]), (x[3], x[4]), float(x[5]),
                            (0.0, x[6]), (x[7], x[8]), (x[9], x[10]), float(x[11]))  # fmt: skip

    def cost(x: np.ndarray) -> float:
        if not (0.5 < x[0] <= longest and 0.05 < x[5] <= x[0] and 0.05 < x[11] <= x[0]):
            return 1e3
        try:
            flip = tilted_flip(robot, params_of(x), start=1.0)
            m = flip_margins(robot, flip, evaluator=evaluator)
        except FlyparError:
            return 1e3
        lim = FLIP_LIMITS
        penalty = (
            5.0 * max(m.reversal - lim["reversal"], 0.0)
            + 5.0 * max(m.roll - lim["roll"], 0.0)
            + 10.0 * max(lim["across"] - m.across, 0.0)
            + 10.0 * max(lim["height"] - m.height, 0.0)
            + (0.0 if m.converged else 5.0)
        )
        value = -min(m.rotor, target) + 5.0 * penalty
        if value < best[0]:
            best[:] = [value, x.copy(), m]
        return value

    p = start
    x0 = np.array([p.duration, *p.q21_bumps, *p.phi_bumps, p.phi_width, p.tool_shift[1],
                   *p.y_bumps, *p.z_bumps, p.lift_width])  # fmt: skip
    options = {"maxfev": max_evaluations, "adaptive": True, "fatol": 1e-6}
    optimize.minimize(cost, x0, method="Nelder-Mead", options=options)
    if best[1] is None:
        raise InputError(f"no flip near {start} could be built")
    return tilted_flip(robot, params_of(best[1])), best[2]


@dataclass(frozen=True)
class FlipManoeuvre(TrajectoryTemplate):
    """``flip`` to the other assembly mode, a hold of ``hold_time`` (s) there, and back along
    the flip reversed in time (the crossing condition and the rolls' condition are even in
    the velocities, so the return keeps both), then a hold at the start pose.

    Its ``waypoints`` (3, 4) are the poses at rest: the start, the other mode's, the start.
    """

    flip: object
    """A flip from rest to rest (:class:`TiltedFlip`, :class:`SwingFlip`)."""
    hold_time: float = 2.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.hold_time) and self.hold_time >= 0.0):
            raise InputError(
                f"hold_time must be a non-negative number of seconds, got {self.hold_time!r}"
            )

    @property
    def start(self) -> float:
        return self.flip.start

    @property
    def return_start(self) -> float:
        """When the return starts (s)."""
        return self.flip.end + self.hold_time

    @property
    def end(self) -> float:
        return self.return_start + (self.flip.end - self.flip.start)

    @property
    def moves(self) -> bool:
        return True

    @property
    def waypoint_times(self) -> np.ndarray:
        return np.array([self.start, self.flip.end, self.end])

    @property
    def waypoints(self) -> np.ndarray:
        return self.evaluate(self.waypoint_times)[0]

    def evaluate(self, t):
        """q_p^d, q̇_p^d, q̈_p^d at each time of ``t`` (N,), each (N, 4)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        back = t >= self.return_start
        tau = np.where(back, self.flip.start + self.end - t, t)  # the return: the flip reversed
        position, rate, acceleration = self.flip.evaluate(tau)
        rate[back] *= -1.0
        return position, rate, acceleration


@dataclass(frozen=True)
class TrajectorySequence(TrajectoryTemplate):
    """Trajectories one after the other, each from rest to rest: ``parts[k]`` gives the
    reference over [its start, the next one's start), the last one to the end and beyond,
    the first one before its start. Its ``waypoints`` are the parts' poses at rest."""

    parts: tuple

    def __post_init__(self) -> None:
        if not self.parts:
            raise InputError("a trajectory sequence needs at least one part")
        for first, second in zip(self.parts[:-1], self.parts[1:], strict=True):
            if second.start < first.end - 1e-9:
                raise InputError(
                    f"the parts of a sequence must not overlap: one ends at {first.end:g} s, "
                    f"the next starts at {second.start:g} s"
                )

    @property
    def start(self) -> float:
        return self.parts[0].start

    @property
    def end(self) -> float:
        return self.parts[-1].end

    @property
    def moves(self) -> bool:
        return True

    @property
    def waypoint_times(self) -> np.ndarray:
        return np.array([p.start for p in self.parts] + [self.end])

    @property
    def waypoints(self) -> np.ndarray:
        return self.evaluate(self.waypoint_times)[0]

    def evaluate(self, t):
        """q_p^d, q̇_p^d, q̈_p^d at each time of ``t`` (N,), each (N, 4)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        starts = np.array([p.start for p in self.parts])
        which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.parts) - 1)
        out = np.zeros((3, len(t), 4))
        for k, part in enumerate(self.parts):
            rows = which == k
            if rows.any():
                out[:, rows] = part.evaluate(t[rows])
        return out[0], out[1], out[2]


def build_flip(
    robot: Robot | None, params, q_p: np.ndarray | None = None, start: float = SQUARE_START
):
    """The flip of ``params``: a :class:`TiltedFlip` of :class:`TiltedParams`, a
    :class:`SwingFlip` of :class:`SwingParams`."""
    if isinstance(params, TiltedParams):
        return tilted_flip(robot, params, q_p, start)
    if isinstance(params, SwingParams):
        return swing_flip(robot, params, q_p, start)
    raise InputError(
        f"a flip's shape is a TiltedParams or a SwingParams, got {type(params).__name__}"
    )


def flip_then(
    robot: Robot,
    start_q_p: np.ndarray,
    target_q_p: np.ndarray,
    start: float,
    duration: float,
    params=None,
    lower: float = 0.65,
    lower_time: float = 2.5,
) -> TrajectorySequence:
    """From ``start_q_p`` (tool below the drones) to ``target_q_p`` in the other mode within
    ``duration`` (s) from ``start`` (s), the ceiling push's reconfiguration: down by
    ``lower`` (m) in ``lower_time`` (s), so that the flip swings the links clear of a
    ceiling over the start pose; the flip of ``params`` (default :data:`TILTED_FLIP`:
    :func:`build_flip`); then one rest-to-rest edge to the target in the time left."""
    params = TILTED_FLIP if params is None else params
    low = np.array(start_q_p, dtype=float) - np.array([0.0, lower, 0.0, 0.0])
    down = Trajectory(np.array([start_q_p, low]), np.array([lower_time]), start)
    flip = build_flip(robot, params, low, start + lower_time)
    left = duration - lower_time - (flip.end - flip.start)
    if not left > 0.0:
        raise InputError(
            f"the reconfiguration's {duration:g} s leave no time after the descent's "
            f"{lower_time:g} s and the flip's {flip.end - flip.start:g} s: give a longer "
            "PushPlan.reconfigure_time"
        )
    end_pose = flip.evaluate([flip.end])[0][0]
    move = Trajectory(np.array([end_pose, target_q_p]), np.array([left]), flip.end)
    return TrajectorySequence((down, flip, move))


def _centred_bump(which: int, t: np.ndarray, middle: float, width: float) -> np.ndarray:
    """(3, N): BUMPS[which] over ``width`` (s) centred on ``middle``, and its two time
    derivatives; zero outside."""
    u = (t - middle) / width + 0.5
    inside = (u > 0.0) & (u < 1.0)
    b, db, ddb = BUMP_DERIVATIVES[which]
    return np.array([b(u), db(u) / width, ddb(u) / width**2]) * inside


def swing_flip(
    robot: Robot | None = None,
    params: SwingParams = SWING_FLIP,
    q_p: np.ndarray | None = None,
    start: float = SQUARE_START,
) -> SwingFlip:
    """The :class:`SwingFlip` of ``params`` from ``q_p`` (default: the start pose, a
    symmetric V), its drones' height bump solved so that the crossing condition holds."""
    robot = load_robot() if robot is None else robot
    q_p = default_configuration()[[1, 2, 5, 6]] if q_p is None else as_vector(q_p, 4, "q_p")
    if abs(q_p[2] - 0.5 * (math.pi - q_p[3])) > 1e-9 or not (0.0 < q_p[3] < math.pi):
        raise InputError(
            f"a swing flip starts from a symmetric V with the tool below the drones, "
            f"φ = (π − q21)/2, 0 < q21 < π; got φ = {q_p[2]:.4g}, q21 = {q_p[3]:.4g} rad"
        )
    if not (0.0 < params.duration and 0.0 < params.swing_width and 0.0 < params.lift_width):
        raise InputError(f"a swing flip's duration and widths must be positive, got {params}")
    flip = SwingFlip(q_p, params, robot.params.link_length, start)
    times = crossing_times(flip)
    if len(times) != 1:
        raise InputError(f"the swing of {params} crosses the singularity {len(times)} times")
    return replace(flip, lift=_solve_lift(robot, lambda lift: replace(flip, lift=lift), times[0]))


def swing_violation(
    robot: Robot, flip: SwingFlip, dt: float = 4e-3, evaluator=None, rotor_margin: float = 0.0
) -> float:
    """How far (≥ 0, 0 when it flies) ``flip``'s open-loop inverse (exact rolls) is from the
    drones' limits: rotor forces beyond [0, 12] N narrowed by ``rotor_margin`` (N) on each
    side (per 5 N), the smooth reversal condition of :mod:`.planner` above 0.88, rolls beyond
    45° (per 45°), drones closer than 0.6 m (per 0.1 m). ``evaluator``: a
    :class:`~.inverse.DemandEvaluator` of ``robot`` to reuse."""
    from .inverse import DemandEvaluator

    t = np.arange(flip.start, flip.end, dt) + 0.37 * dt  # off the crossing's own instant
    evaluator = DemandEvaluator(robot) if evaluator is None else evaluator
    d = evaluator(flip, t=t)
    f, r = d.rotor_forces, d.rolls
    ratio = smooth_reversal_ratio(robot, r, 1.0).max()
    p = robot.params
    low, high = p.rotor_force_min + rotor_margin, p.rotor_force_max - rotor_margin
    excess = max(f.max() - high, low - f.min(), 0.0)
    tilt = max(math.degrees(float(np.abs(r.roll).max())) - 45.0, 0.0)
    return (
        excess / 5.0
        + max(ratio - 0.88, 0.0)
        + tilt / 45.0
        + 10.0 * max(0.6 - float(d.drone_distance.min()), 0.0)
    )


def search_swing_flip(
    robot: Robot | None = None,
    start: SwingParams = SWING_FLIP,
    max_evaluations: int = 1500,
    rotor_margin: float = 0.0,
) -> tuple[SwingFlip, float]:
    """Nelder–Mead on a :class:`SwingParams` from ``start`` against :func:`swing_violation`
    (with ``rotor_margin``, N); returns the best flip and its violation (0: it flies)."""
    from scipy import optimize

    from .inverse import DemandEvaluator

    robot = load_robot() if robot is None else robot
    evaluator = DemandEvaluator(robot)  # one for every evaluation

    def flip_of(x: np.ndarray) -> SwingFlip:
        T = max(float(x[0]), 0.5)
        params = SwingParams(T, float(x[1]), tuple(map(float, x[2:5])), max(x[5], 0.05),
                             max(x[6], 0.05))  # fmt: skip
        return swing_flip(robot, params)

    def cost(x: np.ndarray) -> float:
        try:
            return swing_violation(
                robot, flip_of(x), evaluator=evaluator, rotor_margin=rotor_margin
            )
        except FlyparError:
            return 1e3

    x0 = np.array([start.duration, start.descent, *start.swing, start.swing_width,
                   start.lift_width])  # fmt: skip
    best = optimize.minimize(cost, x0, method="Nelder-Mead",
                             options={"maxfev": max_evaluations, "fatol": 1e-7})  # fmt: skip
    return flip_of(best.x), float(best.fun)


def _condition_at(robot: Robot, trajectory, time: float) -> CrossingCondition:
    """The crossing condition of ``trajectory`` at its crossing ``time`` (s), q21 taken at
    the multiple of π it crosses (the links exactly aligned)."""
    q_p, qd_p, qdd_p = (a[0] for a in trajectory.evaluate(np.array([time])))
    q_p[3] = math.pi * round(q_p[3] / math.pi)
    return crossing_condition(robot, q_p, qd_p, qdd_p)


def _solve_lift(robot: Robot, build, time: float) -> float:
    """The lift for which ``build(lift)``'s crossing condition holds at ``time`` (s): the
    residual is affine in it, so two evaluations of Pinocchio's terms fix it."""
    r0, r1 = (_condition_at(robot, build(lift), time).force for lift in (0.0, 1.0))
    return -r0 / (r1 - r0)


__all__ = [
    "CROSSING_PERIOD",
    "SWING_FLIP",
    "Crossing",
    "FlipManoeuvre",
    "FLIP_LIMITS",
    "FlipMargins",
    "FlipTrajectory",
    "TILTED_FLIP",
    "TiltedFlip",
    "TiltedParams",
    "TrajectorySequence",
    "build_flip",
    "flip_margins",
    "search_tilted_flip",
    "tilted_flip",
    "flip_then",
    "SwingFlip",
    "SwingParams",
    "search_swing_flip",
    "swing_flip",
    "swing_violation",
    "crossing_times",
    "crossings",
    "flip_trajectory",
    "mirrored",
]
