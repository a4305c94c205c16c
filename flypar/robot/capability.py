"""How hard the robot can push: the statics of a tool force within the rotor limits.

At a static pose of the chain q_p = [y, z, φ, q21], a force ``F u`` that the tool
applies to the environment (the environment pushes back with ``−F u``) changes
what the drones must do to hold the pose: the chain's joint forces become
``c_t − J_p⁻ᵀ [−F u, 0, 0]`` (eq. 7, 11 at rest), which fixes each drone's roll and
thrust, and the torques balance the rest of the generalized gravity and the
force's ``[−F u; 0]`` on q9 (:func:`flypar.hover_equilibrium` with ``tool_force``).
All of it comes from the Pinocchio model. The capability along ``u`` is the
largest F for which every rotor force of that hover stays within its limits.

Out of the plane (:func:`out_of_plane_authority`) the robot holds a force along world x
only by pitching both thrusts with the shared θ, and a yaw moment only with the drones'
moments in the chain's plane (mostly the rotors' drag moments): both are small
linear programs over the rotor forces, solved exactly by enumerating their vertices.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import FlyparError, ParameterError
from ..validation import as_vector
from .allocation import Mixer
from .coordinates import PSI, THETA, X
from .dynamics import FullDynamics, full_dynamics
from .equilibrium import HoverEquilibrium, hover_equilibrium
from .kinematics import SINGULARITY_THRESHOLD
from .params import RobotParams
from .robot import Robot

#: Step (N) of the search for the first force beyond the limits.
SCAN_STEP = 1.0
#: Largest force searched (N); beyond it the capability is reported as this bound.
SCAN_LIMIT = 200.0
#: Width (N) of the final bracket of the capability.
TOLERANCE = 1e-9
#: The range (deg) of a pose's angles φ and q21 given in degrees (the command, the figure).
ANGLE_RANGE_DEG = (-180.0, 180.0)
#: The span (deg) of each angle of :func:`capability_figure`'s map, widened to hold its pose.
MAP_RANGE_DEG = (10.0, 170.0)


def check_angle_deg(name: str, value: float, *, singular_band: bool = False) -> float:
    """``value`` (deg) if it is an angle in :data:`ANGLE_RANGE_DEG`; with ``singular_band``
    (for q21) also outside the Type-2 singular band ``|sin q21| <``
    :data:`~flypar.robot.kinematics.SINGULARITY_THRESHOLD` (the links aligned).

    Raises
    ------
    ParameterError
        On ``name``, with the value and the range or the band.
    """
    lo, hi = ANGLE_RANGE_DEG
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ParameterError(name, value, "must be a number (deg)")
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ParameterError(
            name, value, f"must be in [{lo:g}, {hi:g}] (the angles are in degrees)"
        )
    margin = abs(math.sin(math.radians(value)))
    if singular_band and margin < SINGULARITY_THRESHOLD:
        raise ParameterError(
            name,
            value,
            f"must be out of the singular band |sin q21| < {SINGULARITY_THRESHOLD:g} (the links "
            f"aligned; here |sin q21| = {margin:.4f})",
        )
    return float(value)


def rotor_margin(robot: Robot, q_p: np.ndarray, direction: np.ndarray, force: float) -> float:
    """Smallest distance (N) of the 8 rotor forces to their limits when the tool pushes with
    ``force`` along ``direction`` (3,) at ``q_p``: negative when a rotor is beyond a limit."""
    p = robot.params
    rotors = hover_equilibrium(robot, q_p, tool_force=-force * direction).rotor_forces
    return float(min(rotors.min() - p.rotor_force_min, p.rotor_force_max - rotors.max()))


def force_capability(robot: Robot, q_p: ArrayLike, direction: ArrayLike) -> float:
    """The largest force (N) the tool can apply along ``direction`` at the static pose ``q_p``.

    Parameters
    ----------
    robot : Robot
    q_p : (4,) the chain's pose [y, z, φ, q21] (m, rad); the drones at the rolls the
        statics require.
    direction : (2,) in the (y, z) plane, or (3,) with x = 0: where the tool pushes
        (normalised here).

    Returns
    -------
    float
        The capability F_max ≥ 0 (N): for every F in [0, F_max] each rotor's force
        of the static hover lies within [rotor_force_min, rotor_force_max]
        (found to :data:`TOLERANCE`; :data:`SCAN_LIMIT` if it is larger).

    Raises
    ------
    ParameterError
        If the direction is zero or leaves the robot's plane, or the pose cannot be
        held at rest within the rotor limits even without a force.
    SingularityError
        At a Type-2 singularity (links aligned).
    """
    q_p = as_vector(q_p, 4, "q_p")
    u = np.asarray(direction, dtype=float)
    if u.shape == (2,):
        u = np.array([0.0, u[0], u[1]])
    if u.shape != (3,) or not np.all(np.isfinite(u)):
        raise ParameterError("direction", direction, "must be 2 (y, z) or 3 finite numbers")
    length = float(np.linalg.norm(u))
    if length < 1e-12 or abs(u[0]) > 1e-9 * length:
        raise ParameterError(
            "direction", direction, "must be a non-zero vector in the robot's plane (x = 0)"
        )
    u = u / length
    low = rotor_margin(robot, q_p, u, 0.0)
    _check_hover(q_p, low)
    return _largest_feasible(lambda force: rotor_margin(robot, q_p, u, force), low)


def _check_hover(q_p: np.ndarray, margin: float) -> None:
    """Refuse a pose whose hover puts a rotor ``−margin`` (N) beyond its limits."""
    if margin < 0.0:
        raise ParameterError(
            "q_p",
            tuple(float(x) for x in q_p),
            f"the pose cannot be held at rest within the rotor limits (a rotor is "
            f"{-margin:.3g} N beyond them)",
        )


def _largest_feasible(margin: Callable[[float], float], at_zero: float) -> float:
    """The largest F (N) up to which ``margin`` (N) stays ≥ 0: a scan in :data:`SCAN_STEP`
    steps for the first F beyond, then Illinois' regula falsi on that step to
    :data:`TOLERANCE`; :data:`SCAN_LIMIT` if none up to it. ``at_zero`` = ``margin(0)`` ≥ 0."""
    a, fa = 0.0, at_zero
    b = None
    force = SCAN_STEP
    while force <= SCAN_LIMIT:
        value = margin(force)
        if value < 0.0:
            b, fb = force, value
            break
        a, fa = force, value
        force += SCAN_STEP
    if b is None:
        return SCAN_LIMIT
    side = 0  # Illinois' regula falsi, keeping the bracket [a (feasible), b (not)]
    while b - a > TOLERANCE:
        x = (a * fb - b * fa) / (fb - fa)
        if not a < x < b:
            x = 0.5 * (a + b)
        fx = margin(x)
        if fx >= 0.0:
            a, fa = x, fx
            if side == -1:
                fb *= 0.5
            side = -1
        else:
            b, fb = x, fx
            if side == 1:
                fa *= 0.5
            side = 1
        if fa == 0.0:
            break
    return a


# -- out of the plane --------------------------------------------------------------------
def yaw_moment_range(params: RobotParams, thrusts: ArrayLike, torques: ArrayLike) -> np.ndarray:
    """Each drone's body yaw moment range (N·m) within the rotor limits at the given thrust
    and roll and pitch torques: the mixer of :mod:`~flypar.robot.allocation` solved for τz.

    With ``a = f_z / 4``, ``r = |τx| / (2L)``, ``s = |τy| / (2L)`` and ``u = τz / (4 c)`` the
    rotors are ``f1, f3 = a + u ∓ τy / (2L)`` and ``f2, f4 = a − u ± τx / (2L)``, so within
    [f_min, f_max] ``u`` lies in ``[max(f_min − a + s, a + r − f_max), min(f_max − a − s,
    a − r − f_min)]``.

    Parameters
    ----------
    params : RobotParams
    thrusts : (..., 2) f1z, f2z (N).
    torques : (..., 6) τ = [τ1x, τ1y, τ1z, τ2x, τ2y, τ2z] (N·m).

    Returns
    -------
    numpy.ndarray
        (..., 2, 2): per drone [τz_min, τz_max] (N·m); τz_min > τz_max where no τz fits
        (the thrust and the roll and pitch torques alone break a limit).
    """
    f = np.asarray(thrusts, dtype=float)
    tau = np.asarray(torques, dtype=float)
    tau = tau.reshape(*tau.shape[:-1], 2, 3)
    lo, hi = params.rotor_force_min, params.rotor_force_max
    arm, c = params.arm_length, params.yaw_moment_coefficient
    a = f / 4.0
    r = np.abs(tau[..., 0]) / (2.0 * arm)
    s = np.abs(tau[..., 1]) / (2.0 * arm)
    low = np.maximum(lo - a + s, a + r - hi)
    high = np.minimum(hi - a - s, a - r - lo)
    return 4.0 * c * np.stack([low, high], axis=-1)


def _maximize(objective: np.ndarray, G: np.ndarray, h: np.ndarray) -> tuple[float, np.ndarray]:
    """max ``objective · z`` subject to ``G z <= h`` (z of a few entries), exactly: the best of
    the vertices (each where k of the constraints hold with equality, k = len(z)).

    The feasible set must be bounded and not empty (the callers' are).
    """
    k = G.shape[1]
    scale = np.abs(G).max(axis=0)  # columns of one size: the determinant test is fair
    Gs = G / scale
    rows = np.array(list(itertools.combinations(range(len(G)), k)))
    A, b = Gs[rows], h[rows]
    regular = np.abs(np.linalg.det(A)) > 1e-10
    zs = np.linalg.solve(A[regular], b[regular][..., None])[..., 0]
    feasible = (zs @ Gs.T <= h + 1e-9 * (1.0 + np.abs(h).max())).all(axis=1)
    if not feasible.any():
        raise FlyparError("the linear program has no vertex: its constraints do not meet")
    zs = zs[feasible] / scale
    best = int(np.argmax(zs @ objective))
    return float(zs[best] @ objective), zs[best]


def _torque_family(
    robot: Robot, full: FullDynamics, thrusts: np.ndarray, rhs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The rotor forces ``r0 + B z`` (8,) of every torque τ with ``J_τᵀ τ = rhs`` (9,) at the
    thrusts (2,) (N): ``z`` weighs τ's redundancy (the null space of J_τᵀ, moments in the
    drones' planes that cancel), at the pose of ``full``."""
    J = full.J_tau.T
    tau, *_ = np.linalg.lstsq(J, rhs, rcond=None)
    residual = float(np.abs(J @ tau - rhs).max())
    if residual > 1e-9 * (1.0 + np.abs(rhs).max()):
        raise FlyparError(f"no static equilibrium: residual {residual:.3g} (N, N·m)")
    mixer = Mixer(robot.params)
    null = _null_space(J)
    B = np.column_stack([mixer.rotor_forces(np.zeros(2), col) for col in null.T])
    return mixer.rotor_forces(thrusts, tau), B


def _null_space(A: np.ndarray) -> np.ndarray:
    """An orthonormal basis (columns) of the null space of ``A``."""
    _, values, vt = np.linalg.svd(A)
    rank = int(np.count_nonzero(values > 1e-9 * max(float(values.max(initial=0.0)), 1.0)))
    return vt[rank:].T


def _yaw_extremes(
    robot: Robot, full: FullDynamics, hover: HoverEquilibrium, movable: tuple[int, ...]
) -> tuple[float, float]:
    """The least and the most moment (N·m) about world z that the rotors can add to the
    hover ``hover``'s (its thrusts kept), changing only the torques ``movable`` (indices of
    τ) and no other row of eq. (14), the pitch about y among them: a linear program."""
    p = robot.params
    J = full.J_tau.T[:, list(movable)]
    W = _null_space(np.delete(J, PSI, axis=0))
    if W.shape[1] == 0:
        return 0.0, 0.0
    C = np.zeros((6, W.shape[1]))
    C[list(movable)] = W
    mixer = Mixer(p)
    B = np.column_stack([mixer.rotor_forces(np.zeros(2), col) for col in C.T])
    r0 = hover.rotor_forces
    G = np.vstack([B, -B])
    h = np.concatenate([p.rotor_force_max - r0, r0 - p.rotor_force_min])
    yaw = J[PSI] @ W
    return -_maximize(-yaw, G, h)[0], _maximize(yaw, G, h)[0]


def _best_margin(params: RobotParams, r0: np.ndarray, B: np.ndarray) -> float:
    """The largest over z of the rotor forces' ``r0 + B z`` (8,) smallest distance to their
    limits (N): negative when no z fits them all."""
    lo, hi = params.rotor_force_min, params.rotor_force_max
    ones = np.ones((8, 1))
    G = np.block([[-B, ones], [B, ones]])
    h = np.concatenate([r0 - lo, hi - r0])
    objective = np.zeros(B.shape[1] + 1)
    objective[-1] = 1.0
    return _maximize(objective, G, h)[0]


def x_force_margin(robot: Robot, q_p: ArrayLike, force_x: float) -> float:
    """The best rotor margin (N) holding ``q_p`` at rest under a steady world force
    ``force_x`` (N) along world x on the tool (the tool pushes with ``−force_x``).

    The robot pitches by ``θ = atan(−F_x / (m_t g))``: its thrusts stay in the tilted plane
    of the chain, so along x' the tool force balances gravity's share ``m_t g sin θ``. In that
    plane the loads are gravity ``g cos θ`` and the tool force's ``F_x sin θ``, i.e. ``cos θ``
    times the hover under a tool force of ``(0, 0, −F_x² / (m_t g))``: the rolls of that hover
    (:func:`~flypar.robot.equilibrium.hover_equilibrium`) and ``cos θ`` times its thrusts.
    The torques balance the rest of eq. (14) at that tilted q9 (the moments of the x forces
    about y and z among them), their redundancy chosen for the largest margin.

    Returns
    -------
    float
        ≥ 0 when every rotor can stay within its limits (N); < 0 by how much the best
        allocation breaks one.
    """
    q_p = as_vector(q_p, 4, "q_p")
    p = robot.params
    weight = p.total_mass * p.gravity
    theta = math.atan2(-force_x, weight)
    hover = hover_equilibrium(robot, q_p, tool_force=(0.0, 0.0, -(force_x**2) / weight))
    q9 = hover.q9.copy()
    q9[THETA] = theta
    thrusts = math.cos(theta) * hover.thrusts
    full = full_dynamics(robot, q9, np.zeros(9))
    rhs = full.c - full.J_f.T @ thrusts
    rhs[X] -= force_x
    return _best_margin(p, *_torque_family(robot, full, thrusts, rhs))


def moment_margin(robot: Robot, q_p: ArrayLike, yaw: float, pitch: float = 0.0) -> float:
    """The best rotor margin (N) holding ``q_p`` at rest (the hover's thrusts and roll
    torques) under a steady world moment ``yaw`` about world z and ``pitch`` about world y
    (N·m), e.g. :meth:`OutOfPlaneAuthority.pair_moment` of a gust: ≥ 0 when it can be held."""
    q_p = as_vector(q_p, 4, "q_p")
    hover = hover_equilibrium(robot, q_p)
    full = full_dynamics(robot, hover.q9, np.zeros(9))
    rhs = full.c - full.J_f.T @ hover.thrusts
    rhs[PSI] -= yaw
    rhs[THETA] -= pitch
    return _best_margin(robot.params, *_torque_family(robot, full, hover.thrusts, rhs))


@dataclass(frozen=True)
class OutOfPlaneAuthority:
    """What the rotors can hold out of the robot's plane at a static pose (x = ψ = θ = 0).

    Every force and moment here is what the world applies (a gust, a wall's friction) and
    the robot holds at rest with each rotor within its limits, e.g. the tool force of
    :class:`flypar.Disturbances` ``tool_force=(F_x, 0, 0)``; the tool pushing on the world
    along +x is a held force along −x.

    Attributes
    ----------
    q_p : numpy.ndarray
        (4,) the pose [y, z, φ, q21] (m, rad).
    tool_force_x_plus, tool_force_x_minus : float
        The largest steady force (N) on the tool along world +x and along −x
        (:func:`x_force_margin` ≥ 0 up to it), the torques' redundancy at its best; the
        robot pitches by ``θ = atan(∓F / (m_t g))`` to hold it.
    yaw_moment_plus, yaw_moment_minus : float
        The largest steady moment (N·m) about world +z and −z that the drones' drag
        moments ``c (f1 − f2 + f3 − f4)`` hold, each drone's thrust, roll and pitch torques
        as in the hover, the drag moments' share about y cancelling.
    best_yaw_moment_plus, best_yaw_moment_minus : float
        The same with the drones' pitch torques free too (:func:`moment_margin` ≥ 0 up
        to it): a drone's pitch torque has a share ``sin φ_i`` about z when it rolls.
        flypar's cascade allocates by minimum norm and reaches about the drag moments' bound.
    drone_yaw_moment : numpy.ndarray
        (2, 2) each drone's body yaw (drag) moment range [τz_min, τz_max] (N·m) at the
        hover's thrust, roll and pitch torques (:func:`yaw_moment_range`).
    drone_com : numpy.ndarray
        (2, 3) the drones' CoMs G1, G2 at the hover (m, world).
    """

    q_p: np.ndarray
    tool_force_x_plus: float
    tool_force_x_minus: float
    yaw_moment_plus: float
    yaw_moment_minus: float
    best_yaw_moment_plus: float
    best_yaw_moment_minus: float
    drone_yaw_moment: np.ndarray
    drone_com: np.ndarray

    def pair_moment(self, force_x: float) -> tuple[float, float]:
        """The moment (N·m) about world z and about world y of ``force_x`` (N) along world x
        on drone 1's CoM and ``−force_x`` on drone 2's: ``(y2 − y1) F_x`` and
        ``(z1 − z2) F_x`` (a couple: the same about any point)."""
        (_, y1, z1), (_, y2, z2) = self.drone_com
        return float((y2 - y1) * force_x), float((z1 - z2) * force_x)

    def holds_yaw(self, moment: float) -> bool:
        """Whether a steady moment ``moment`` (N·m) about world z is within the drag
        moments' authority [−:attr:`yaw_moment_minus`, :attr:`yaw_moment_plus`]."""
        return -self.yaw_moment_minus <= moment <= self.yaw_moment_plus


def out_of_plane_authority(robot: Robot, q_p: ArrayLike) -> OutOfPlaneAuthority:
    """The force along world x and the moment about world z the rotors hold at ``q_p``.

    Parameters
    ----------
    robot : Robot
    q_p : (4,) the chain's pose [y, z, φ, q21] (m, rad); x = ψ = θ = 0, the drones at the
        rolls the statics require.

    Returns
    -------
    OutOfPlaneAuthority
        The x forces to :data:`TOLERANCE` by :func:`x_force_margin` (:data:`SCAN_LIMIT` if
        larger); the yaw moments exactly: linear programs over the torques that may change
        (the rotor forces affine in them at the hover's thrusts), solved at their vertices.

    Raises
    ------
    ParameterError
        If the pose cannot be held at rest within the rotor limits even without a load.
    SingularityError
        At a Type-2 singularity (links aligned).
    """
    q_p = as_vector(q_p, 4, "q_p")
    p = robot.params
    hover = hover_equilibrium(robot, q_p)
    rotors = hover.rotor_forces
    _check_hover(q_p, min(rotors.min() - p.rotor_force_min, p.rotor_force_max - rotors.max()))
    full = full_dynamics(robot, hover.q9, np.zeros(9))
    drag = _yaw_extremes(robot, full, hover, (2, 5))  # the rotors' (least, most) about z
    best = _yaw_extremes(robot, full, hover, (1, 2, 4, 5))
    x_plus, x_minus = (
        _largest_feasible(
            lambda force, sign=sign: x_force_margin(robot, q_p, sign * force),
            x_force_margin(robot, q_p, 0.0),
        )
        for sign in (1.0, -1.0)
    )
    positions = robot.joint_positions(hover.q9)
    return OutOfPlaneAuthority(  # the world's moment is the opposite of the rotors'
        q_p=q_p,
        tool_force_x_plus=x_plus,
        tool_force_x_minus=x_minus,
        yaw_moment_plus=max(0.0, -drag[0]),
        yaw_moment_minus=max(0.0, drag[1]),
        best_yaw_moment_plus=max(0.0, -best[0]),
        best_yaw_moment_minus=max(0.0, best[1]),
        drone_yaw_moment=yaw_moment_range(p, hover.thrusts, hover.torques),
        drone_com=np.array([positions["G1"], positions["G2"]]),
    )


__all__ = [
    "ANGLE_RANGE_DEG",
    "MAP_RANGE_DEG",
    "OutOfPlaneAuthority",
    "check_angle_deg",
    "force_capability",
    "moment_margin",
    "out_of_plane_authority",
    "rotor_margin",
    "x_force_margin",
    "yaw_moment_range",
]
