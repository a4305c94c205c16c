"""Out-of-plane authority: the force along x and the yaw moment the rotors hold, and the
summary's record of the ticks on which a drone was asked for more yaw than it had."""

from __future__ import annotations

import math

import numpy as np
import pytest

import flypar
from flypar.robot.allocation import wrenches_to_rotor_forces
from flypar.robot.capability import (
    moment_margin,
    out_of_plane_authority,
    x_force_margin,
    yaw_moment_range,
)
from flypar.robot.dynamics import full_dynamics
from flypar.sim import summary_table

V = [0.0, 1.5, math.radians(60.0), math.radians(60.0)]  # the default pose: the symmetric V
BENT = [0.0, 1.5, math.radians(100.0), math.radians(60.0)]  # the capability command's


@pytest.fixture(scope="module")
def robot():
    return flypar.load_robot()


@pytest.fixture(scope="module")
def authority(robot):
    return out_of_plane_authority(robot, V)


# -- the statics by hand -----------------------------------------------------------------
def _planar_statics(p: flypar.RobotParams, phi: float, q21: float, g: float, load_z: float):
    """Thrusts (2,), rolls (2,) and roll torques τx (2,) holding the chain's shape at rest in
    its plane under gravity ``g`` and a force ``load_z`` (N) of the world on the tool along
    the plane's z: free bodies of the links (moments about the tool) and of the drones."""
    l, m_l, m_e, m_d, d = p.link_length, p.link_mass, p.effector_mass, p.drone_mass, p.joint_offset
    a1 = l * np.array([math.cos(phi), math.sin(phi)])  # r1 − p3
    a2 = l * np.array([math.cos(phi + q21), math.sin(phi + q21)])  # r2 − p3

    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    A = np.zeros((4, 4))  # unknowns: the drones' forces on the chain [f1y, f1z, f2y, f2z]
    rhs = np.zeros(4)
    A[0, [0, 2]] = 1.0
    A[1, [1, 3]] = 1.0
    rhs[1] = (m_e + 2 * m_l) * g - load_z
    A[2, :2] = [-a1[1], a1[0]]
    rhs[2] = -cross(0.5 * a1, [0.0, -m_l * g])
    A[3, 2:] = [-a2[1], a2[0]]
    rhs[3] = -cross(0.5 * a2, [0.0, -m_l * g])
    f = np.linalg.solve(A, rhs).reshape(2, 2)
    thrusts, rolls, tau_x = [], [], []
    for f_i, d_i in zip(f, (d, -d), strict=True):
        vector = f_i + np.array([0.0, m_d * g])
        roll = math.atan2(-vector[0], vector[1])
        thrusts.append(float(np.hypot(*vector)))
        rolls.append(roll)
        tau_x.append(cross(-d_i * np.array([math.cos(roll), math.sin(roll)]), f_i))
    return np.array(thrusts), np.array(rolls), np.array(tau_x)


def _mixer(p: flypar.RobotParams) -> np.ndarray:
    """W (12, 8): the two drones' body wrenches [fx, fy, fz, τx, τy, τz] of 8 rotor forces."""
    L, c = p.arm_length, p.yaw_moment_coefficient
    one = np.array(
        [
            [0, 0, 0, 0],
            [0, 0, 0, 0],
            [1, 1, 1, 1],
            [0, L, 0, -L],
            [-L, 0, L, 0],
            [c, -c, c, -c],
        ],
        dtype=float,
    )
    W = np.zeros((12, 8))
    W[:6, :4] = one
    W[6:, 4:] = one
    return W


def _q9(q_p, rolls, theta: float = 0.0) -> np.ndarray:
    y, z, phi, q21 = q_p
    return np.array([0.0, y, z, 0.0, theta, phi, q21, rolls[0], rolls[1]])


# -- the yaw moment ----------------------------------------------------------------------
def test_the_yaw_authority_at_the_default_pose_is_the_mixers(robot, authority):
    """At the V each drone holds thrust T and roll torque τx, rolled by ∓β. With
    a = T/4, r = |τx|/(2L), u = τz/(4c), s = τy/(2L) its rotors are a + u ∓ s (1, 3) and
    a − u ± r (2, 4). Drag moments alone (s = 0, equal τz: their shares about y cancel):
    u ∈ [max(−a, a + r − 12), min(12 − a, a − r)], about z 2 cos β · 4c u. With the pitch
    torques too, the best is symmetric (u1 = u2, s2 = −s1): about z 2 (4c cos β u − 2L sin β
    s1), |s1| ≤ min(a + u, 12 − a − u)."""
    p = robot.params
    lo, hi, L, c = p.rotor_force_min, p.rotor_force_max, p.arm_length, p.yaw_moment_coefficient
    T, rolls, tau_x = _planar_statics(p, V[2], V[3], p.gravity, 0.0)
    assert T[0] == pytest.approx(T[1]) and rolls[0] == pytest.approx(-rolls[1])
    a, r, beta = T[0] / 4, abs(tau_x[0]) / (2 * L), abs(rolls[0])
    u_low, u_high = max(lo - a, a + r - hi), min(hi - a, a - r - lo)
    drone = 4 * c * np.array([u_low, u_high])
    assert authority.drone_yaw_moment == pytest.approx(np.array([drone, drone]), abs=1e-9)
    assert authority.drone_yaw_moment[0] == pytest.approx([-0.31217, 0.18142], abs=1e-5)
    # the world's moment held is the opposite of the rotors'
    assert authority.yaw_moment_plus == pytest.approx(-2 * math.cos(beta) * drone[0], abs=1e-9)
    assert authority.yaw_moment_minus == pytest.approx(2 * math.cos(beta) * drone[1], abs=1e-9)
    assert authority.yaw_moment_plus == pytest.approx(0.62062, abs=1e-5)
    assert authority.yaw_moment_minus == pytest.approx(0.36069, abs=1e-5)

    kinks = [u_low, u_high, (lo + hi) / 2 - a]  # the objective is linear between them

    def best(sign):
        values = []
        for u in kinks:
            if u_low <= u <= u_high:
                room = min(a + u - lo, hi - a - u)  # |s1|
                values.append(
                    2 * (4 * c * math.cos(beta) * u + sign * 2 * L * math.sin(beta) * room)
                )
        return max(values) if sign > 0 else min(values)

    assert authority.best_yaw_moment_minus == pytest.approx(best(+1), abs=1e-9)
    assert authority.best_yaw_moment_plus == pytest.approx(-best(-1), abs=1e-9)
    assert authority.best_yaw_moment_minus == pytest.approx(0.82745, abs=1e-5)  # 2.3× the drag's
    # about +z the drag's bound has rotors 1 and 3 at 0 N: no room left for a pitch torque
    assert authority.best_yaw_moment_plus == pytest.approx(authority.yaw_moment_plus, abs=1e-12)


def test_a_yaw_moment_at_the_drag_authority_is_held_by_the_model(robot, authority):
    """The hand's rotor forces at the bound (rotor 2 of drone 1 at 0 N) and a pair of x
    forces on the drones making the opposite moment: Pinocchio's q̈ of eq. (15) is zero."""
    p = robot.params
    L = p.arm_length
    T, rolls, tau_x = _planar_statics(p, V[2], V[3], p.gravity, 0.0)
    q9 = _q9(V, rolls)
    rotors = []
    for i in range(2):
        a, half = T[i] / 4, tau_x[i] / (2 * L)
        u = min(p.rotor_force_max - a, a - abs(half) - p.rotor_force_min)
        rotors += [a + u, a - u + half, a + u, a - u - half]
    rotors = np.array(rotors)
    assert rotors.min() == pytest.approx(p.rotor_force_min, abs=1e-12)
    assert rotors.max() <= p.rotor_force_max
    yaw_per_newton, pitch_per_newton = authority.pair_moment(1.0)
    assert pitch_per_newton == pytest.approx(0.0, abs=1e-12)  # the drones at one height
    force = -authority.yaw_moment_minus / yaw_per_newton  # the world's moment about −z
    full = full_dynamics(robot, q9, np.zeros(9))
    J = robot.drone_jacobian(q9)
    generalized = J.T @ (_mixer(p) @ rotors)
    for k, (row, roll) in enumerate(((slice(0, 3), rolls[0]), (slice(6, 9), rolls[1]))):
        R = np.array(
            [[1, 0, 0], [0, math.cos(roll), -math.sin(roll)], [0, math.sin(roll), math.cos(roll)]]
        )
        generalized += J[row].T @ R.T @ np.array([force if k == 0 else -force, 0.0, 0.0])
    qdd = np.linalg.solve(full.M, generalized - full.c)
    assert np.abs(qdd).max() < 1e-9
    assert force == pytest.approx(0.36155, abs=1e-5)  # N on each drone, opposite ways


def test_the_pair_moment_is_the_models_generalized_force(robot):
    for q_p in (V, BENT):
        authority = out_of_plane_authority(robot, q_p)
        hover = flypar.hover_equilibrium(robot, q_p)
        J = robot.drone_jacobian(hover.q9)
        generalized = np.zeros(9)
        for k, (row, roll) in enumerate(
            ((slice(0, 3), hover.rolls[0]), (slice(6, 9), hover.rolls[1]))
        ):
            R = np.array(
                [
                    [1, 0, 0],
                    [0, math.cos(roll), -math.sin(roll)],
                    [0, math.sin(roll), math.cos(roll)],
                ]
            )
            generalized += J[row].T @ R.T @ np.array([2.0 if k == 0 else -2.0, 0.0, 0.0])
        yaw, pitch = authority.pair_moment(2.0)
        assert generalized[3] == pytest.approx(yaw, abs=1e-12)  # ψ: about world z
        assert generalized[4] == pytest.approx(pitch, abs=1e-12)  # θ: about world y
        assert np.abs(np.delete(generalized, [3, 4])).max() < 1e-12
    assert authority.pair_moment(1.0) == pytest.approx((-0.85846, 0.37926), abs=1e-5)


def test_the_yaw_moment_range_is_where_the_mixer_fits_the_limits(robot):
    p = robot.params
    rng = np.random.default_rng(3)
    for _ in range(50):
        thrusts = rng.uniform(8.0, 40.0, 2)
        torques = rng.uniform(-1.0, 1.0, 6)
        low, high = yaw_moment_range(p, thrusts, torques)[0]
        if low > high:
            continue
        for bound, outward in ((low, -1e-6), (high, 1e-6)):
            tau = torques.copy()
            tau[2] = bound
            rotors = wrenches_to_rotor_forces(p, thrusts, tau)[:4]
            assert rotors.min() >= -1e-12 and rotors.max() <= 12.0 + 1e-12
            assert min(rotors.min(), 12.0 - rotors.max()) == pytest.approx(0.0, abs=1e-12)
            tau[2] = bound + outward
            rotors = wrenches_to_rotor_forces(p, thrusts, tau)[:4]
            assert rotors.min() < 0.0 or rotors.max() > 12.0
    assert yaw_moment_range(p, np.zeros((5, 2)), np.zeros((5, 6))).shape == (5, 2, 2)


# -- an independent linear program in the rotor forces (scipy's) ----------------------------
def _linprog_margin(robot, q9, b):
    """max t with W x's generalized force Jᵀ W x = b (9,) and every rotor in [lo + t, hi − t]."""
    optimize = pytest.importorskip("scipy.optimize")
    p = robot.params
    A = robot.drone_jacobian(q9).T @ _mixer(p)
    eye = np.eye(8)
    ones = np.ones((8, 1))
    res = optimize.linprog(
        c=np.r_[np.zeros(8), -1.0],
        A_ub=np.block([[-eye, ones], [eye, ones]]),
        b_ub=np.r_[-np.full(8, p.rotor_force_min), np.full(8, p.rotor_force_max)],
        A_eq=np.c_[A, np.zeros(9)],
        b_eq=b,
        bounds=[(None, None)] * 9,
        method="highs",
    )
    assert res.status == 0, res.message
    return -res.fun, res.x[:8]


def _x_force_by_hand(robot, q_p, force):
    """(q9, b): the tilted pose holding ``force`` (N, world x) on the tool, by hand: along
    x' the tool force cancels gravity's m_t g sin θ, so tan θ = −F / (m_t g); in the
    chain's plane gravity is g cos θ and the tool force's share F sin θ."""
    p = robot.params
    theta = math.atan(-force / (p.total_mass * p.gravity))
    _, rolls, _ = _planar_statics(
        p, q_p[2], q_p[3], p.gravity * math.cos(theta), force * math.sin(theta)
    )
    q9 = _q9(q_p, rolls, theta)
    b = full_dynamics(robot, q9, np.zeros(9)).c.copy()
    b[0] -= force
    return q9, b


@pytest.mark.parametrize(("q_p", "expected"), [(V, (15.2631, 15.2631)), (BENT, (2.2729, 1.6916))])
def test_the_x_force_authority_is_a_linear_programs(robot, q_p, expected):
    authority = out_of_plane_authority(robot, q_p)
    for sign, value in ((1.0, authority.tool_force_x_plus), (-1.0, authority.tool_force_x_minus)):
        low, high = 0.0, 40.0  # the hand's bisection on scipy's margin
        while high - low > 1e-7:
            mid = 0.5 * (low + high)
            margin, _ = _linprog_margin(robot, *_x_force_by_hand(robot, q_p, sign * mid))
            low, high = (mid, high) if margin >= 0.0 else (low, mid)
        assert value == pytest.approx(low, abs=1e-5)
    assert (authority.tool_force_x_plus, authority.tool_force_x_minus) == pytest.approx(
        expected, abs=1e-4
    )


def test_an_x_force_just_under_the_authority_is_held_and_one_above_is_not(robot, authority):
    force = 0.999 * authority.tool_force_x_plus
    q9, b = _x_force_by_hand(robot, V, force)
    margin, rotors = _linprog_margin(robot, q9, b)
    assert margin > 0.0
    full = full_dynamics(robot, q9, np.zeros(9))
    generalized = robot.drone_jacobian(q9).T @ (_mixer(robot.params) @ rotors)
    generalized[0] += force  # the world's force on the tool
    assert np.abs(np.linalg.solve(full.M, generalized - full.c)).max() < 1e-7
    assert math.degrees(q9[4]) == pytest.approx(-21.46, abs=0.01)  # the pitch that holds it
    assert x_force_margin(robot, V, force) > 0.0
    assert x_force_margin(robot, V, 1.01 * authority.tool_force_x_plus) < 0.0
    assert _linprog_margin(robot, *_x_force_by_hand(robot, V, 1.01 * force))[0] < 0.0


@pytest.mark.parametrize("q_p", [V, BENT])
def test_the_yaw_authority_is_a_linear_programs(robot, q_p):
    """In the rotor forces, with the model's Jacobian: every row of eq. (14) but ψ held at
    the hover's rolls; drag moments alone also keep each drone's pitch torque L (f3 − f1)."""
    optimize = pytest.importorskip("scipy.optimize")
    p = robot.params
    hover = flypar.hover_equilibrium(robot, q_p)
    A = robot.drone_jacobian(hover.q9).T @ _mixer(p)
    c = full_dynamics(robot, hover.q9, np.zeros(9)).c
    rest = [k for k in range(9) if k != 3]
    pitch = np.zeros((2, 8))
    pitch[0, [0, 2]] = pitch[1, [4, 6]] = [-p.arm_length, p.arm_length]
    found = {}
    for name, (A_eq, b_eq) in {
        "drag": (np.vstack([A[rest], pitch]), np.r_[c[rest], hover.torques[[1, 4]]]),
        "best": (A[rest], c[rest]),
    }.items():
        for sign in (1.0, -1.0):
            res = optimize.linprog(
                c=sign * A[3],
                A_eq=A_eq,
                b_eq=b_eq,
                bounds=[(p.rotor_force_min, p.rotor_force_max)] * 8,
                method="highs",
            )
            assert res.status == 0, res.message
            found[name, sign] = res.fun
    # the world's moment held about z is c_ψ − (the rotors' generalized force on ψ)
    authority = out_of_plane_authority(robot, q_p)
    assert authority.yaw_moment_plus == pytest.approx(c[3] - found["drag", 1.0], abs=1e-7)
    assert authority.yaw_moment_minus == pytest.approx(-c[3] - found["drag", -1.0], abs=1e-7)
    assert authority.best_yaw_moment_plus == pytest.approx(c[3] - found["best", 1.0], abs=1e-7)
    assert authority.best_yaw_moment_minus == pytest.approx(-c[3] - found["best", -1.0], abs=1e-7)
    assert moment_margin(robot, q_p, 1.001 * authority.best_yaw_moment_plus) < 0.0
    assert moment_margin(robot, q_p, 0.999 * authority.best_yaw_moment_plus) > 0.0


# -- in a run: the summary's yaw record ----------------------------------------------------
def _pair(force: float, ramp: float = 0.0, start: float = 0.5):
    """x forces on the drones' CoMs, ``force`` on drone 1 and ``−force`` on drone 2 (N), from
    ``start`` (s), reached in ``ramp`` seconds."""

    def forces(t, q9, v9):
        out = np.zeros((3, 3))
        if t >= start:
            share = 1.0 if ramp == 0.0 else min(1.0, (t - start) / ramp)
            out[1, 0], out[2, 0] = force * share, -force * share
        return out

    return forces


def test_the_nominal_run_has_no_yaw_record():
    result = flypar.simulate("stabilise", duration=1.0)
    record = result.summary["yaw_authority"]
    assert record == {
        "ticks": 0,
        "first_time_s": None,
        "last_time_s": None,
        "drones": [],
        "worst": None,
    }
    assert "yaw moment short" not in summary_table(result.summary)


@pytest.mark.parametrize("side", ["plus", "minus"])
def test_a_gust_just_under_the_yaw_authority_is_held(authority, side):
    """Noise off, the pair ramped over 2 s to 95 % of the drag moments' authority: no
    drone is asked for more yaw than it has, and each gives half of the moment."""
    moment = 0.95 * getattr(authority, f"yaw_moment_{side}") * (1.0 if side == "plus" else -1.0)
    force = moment / authority.pair_moment(1.0)[0]
    result = flypar.simulate(
        "stabilise", duration=4.5, noise=0.0, encoder_counts=None, forces=_pair(force, 2.0)
    )
    assert result.summary["yaw_authority"]["ticks"] == 0
    beta = abs(flypar.hover_equilibrium(flypar.load_robot(), V).rolls[0])
    asked = result.torques[-1, [2, 5]]
    assert asked == pytest.approx([-moment / (2 * math.cos(beta))] * 2, rel=0.02)


def test_a_gust_beyond_the_yaw_authority_is_reported_when_it_crosses_it(authority):
    """Ramped to 105 % of the authority about +z: it crosses it at 0.5 + 2/1.05 = 2.40 s."""
    force = 1.05 * authority.yaw_moment_plus / authority.pair_moment(1.0)[0]
    result = flypar.simulate(
        "stabilise", duration=4.5, noise=0.0, encoder_counts=None, forces=_pair(force, 2.0)
    )
    record = result.summary["yaw_authority"]
    assert record["ticks"] > 100 and record["drones"] == [1, 2]
    assert 2.2 < record["first_time_s"] < 2.6
    worst = record["worst"]
    assert worst["asked_N_m"] < worst["available_N_m"] < 0.0  # asked for more than it had
    assert worst["range_N_m"][0] == worst["available_N_m"]
    line = (
        f"worst: drone {worst['drone']} asked {worst['asked_N_m']:+.3f} N·m at "
        f"{worst['time_s']:.3f} s"
    )
    assert line in summary_table(result.summary)


def test_a_gust_well_above_the_yaw_authority_says_so_when_the_run_fails(authority):
    force = 0.6  # N on each drone: 0.6 N·m about −z, 1.7 times the drag moments' 0.36
    assert not authority.holds_yaw(authority.pair_moment(force)[0])
    with pytest.raises(flypar.DivergenceError, match="more yaw moment than the rotors had") as info:
        flypar.simulate("stabilise", duration=3.0, forces=_pair(force))
    cause = info.value.result.summary["diverged"]["cause"]
    record = cause["yaw_authority"]
    assert cause["cause"] == "rotor_limits"
    assert 0.5 <= record["first_time_s"] < info.value.time
    assert record["worst"]["asked_N_m"] > record["worst"]["available_N_m"] > 0.0


def test_the_capability_command_prints_the_out_of_plane_authority(authority, tmp_path, capsys):
    from flypar.cli import main

    assert (
        main(["capability", "--phi", "60", "--q21", "60", "--step", "30", "--out", str(tmp_path)])
        == 0
    )
    out = capsys.readouterr().out
    a = authority
    assert f"tool force along +x: {a.tool_force_x_plus:8.3f} N" in out
    assert f"along -x: {a.tool_force_x_minus:.3f} N" in out
    assert f"moment about +z:     {a.yaw_moment_plus:8.3f} N·m" in out
    assert f"about -z: {a.yaw_moment_minus:.3f} N·m" in out
    assert f"{a.best_yaw_moment_plus:.3f} and {a.best_yaw_moment_minus:.3f}" in out
