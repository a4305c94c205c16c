"""Dynamics of paper §3 from Pinocchio against hand derivations (sympy) and an open tree."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import hand_poses, random_q9
from open_tree import build_open_tree, open_tree_dynamics
from planar_lagrangian import planar_model

from flypar import SingularityError
from flypar.robot import dynamics as dyn

PLANAR = [1, 2, 5, 6, 7, 8]  # y, z, φ, q21, φ1, φ2 in q9
Q_P = [1, 2, 5, 6]


def planar_state(rng):
    q9 = random_q9(rng, planar=True)
    v9 = rng.uniform(-2.0, 2.0, 9)
    v9[[0, 3, 4]] = 0.0
    return q9, v9


# -- full robot -------------------------------------------------------------
def test_planar_block_against_the_planar_lagrangian(robot, rng):
    M_fn, c_fn = planar_model(robot.params, with_drones=True)
    for _ in range(10):
        q9, v9 = planar_state(rng)
        full = robot.full_dynamics(q9, v9)
        np.testing.assert_allclose(full.M[np.ix_(PLANAR, PLANAR)], M_fn(q9[PLANAR]), atol=1e-12)
        np.testing.assert_allclose(full.c[PLANAR], c_fn(q9[PLANAR], v9[PLANAR]), atol=1e-11)


def test_3d_against_an_open_tree(robot, rng):
    model, T = build_open_tree(robot.params)
    for _ in range(20):
        q9, v9 = random_q9(rng), rng.uniform(-2.0, 2.0, 9)
        M, c, J = open_tree_dynamics(model, T, q9, v9)
        full = robot.full_dynamics(q9, v9)
        np.testing.assert_allclose(full.M, M, atol=1e-9)
        np.testing.assert_allclose(full.c, c, atol=1e-9)
        np.testing.assert_allclose(full.J, J, atol=1e-9)
        np.testing.assert_allclose(robot.mass_matrix(q9), M, atol=1e-9)
        np.testing.assert_allclose(robot.nonlinear_effects(q9, v9), c, atol=1e-9)


def test_mass_matrix_symmetric_positive_definite(robot, rng):
    for _ in range(20):
        M = robot.mass_matrix(random_q9(rng))
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 1e-4


def test_energy_identity(robot, rng):
    """v9ᵀ (dM/dt − 2C) v9 = 0, i.e. v9ᵀ (c(q, v) − c(q, 0)) = ½ v9ᵀ (dM/dt) v9."""
    eps = 1e-6
    for _ in range(10):
        q9, v9 = random_q9(rng), rng.uniform(-2.0, 2.0, 9)
        M_dot = (robot.mass_matrix(q9 + eps * v9) - robot.mass_matrix(q9 - eps * v9)) / (2 * eps)
        coriolis = robot.nonlinear_effects(q9, v9) - robot.nonlinear_effects(q9, np.zeros(9))
        assert v9 @ coriolis == pytest.approx(0.5 * v9 @ M_dot @ v9, abs=1e-7)


def test_gravity_is_the_gradient_of_the_potential(robot, rng):
    p = robot.params
    l, g = p.link_length, p.gravity

    def potential(q9):
        poses = hand_poses(q9, l, p.joint_offset)
        p3, r1, r2 = poses["r3"][1], poses["r1"][1], poses["r2"][1]
        heights = {
            p.effector_mass: [p3[2]],
            p.link_mass: [(p3[2] + r1[2]) / 2, (p3[2] + r2[2]) / 2],
            p.drone_mass: [poses["G1"][1][2], poses["G2"][1][2]],
        }
        return g * sum(m * sum(z) for m, z in heights.items())

    eps = 1e-6
    for _ in range(10):
        q9 = random_q9(rng)
        gradient = [
            (potential(q9 + eps * e) - potential(q9 - eps * e)) / (2 * eps) for e in np.eye(9)
        ]
        np.testing.assert_allclose(robot.nonlinear_effects(q9, np.zeros(9)), gradient, atol=1e-7)


def test_torque_and_thrust_maps(robot, rng):
    q9, v9 = random_q9(rng), rng.uniform(-1.0, 1.0, 9)
    full = robot.full_dynamics(q9, v9)
    np.testing.assert_array_equal(full.J_f, full.J[[2, 8]])
    np.testing.assert_array_equal(full.J_tau, full.J[[3, 4, 5, 9, 10, 11]])
    w = rng.normal(size=12)
    w[[0, 1, 6, 7]] = 0.0  # eq. (3): thrust along body z only
    f, tau = w[[2, 8]], w[[3, 4, 5, 9, 10, 11]]
    np.testing.assert_allclose(full.generalized_force(f, tau), full.J.T @ w, atol=1e-13)
    np.testing.assert_allclose(full.M_inv_a, np.linalg.inv(full.M)[[3, 4, 7, 8]], atol=1e-12)
    np.testing.assert_allclose(full.A_tau, full.M_inv_a @ full.J_tau.T, atol=1e-14)


def test_A_tau_has_full_row_rank(robot, rng):
    for _ in range(50):
        A_tau = robot.full_dynamics(random_q9(rng), np.zeros(9)).A_tau
        assert A_tau.shape == (4, 6)
        assert np.linalg.svd(A_tau, compute_uv=False)[-1] > 1e-3


# -- passive chain ----------------------------------------------------------
def test_chain_against_the_planar_lagrangian(robot, rng):
    M_fn, c_fn = planar_model(robot.params, with_drones=False)
    for _ in range(10):
        q9, v9 = planar_state(rng)
        M_p, c_p = robot.chain_dynamics(q9, v9)
        np.testing.assert_allclose(M_p, M_fn(q9[Q_P]), atol=1e-13)
        np.testing.assert_allclose(c_p, c_fn(q9[Q_P], v9[Q_P]), atol=1e-12)


def _hand_J_p_and_drift(q9, v9, l):
    phi, q21, w, w21 = q9[5], q9[6], v9[5], v9[6]
    s1, c1, s2, c2 = np.sin(phi), np.cos(phi), np.sin(phi + q21), np.cos(phi + q21)
    J_p = np.array(
        [[1, 0, -l * s1, 0], [0, 1, l * c1, 0], [1, 0, -l * s2, -l * s2], [0, 1, l * c2, l * c2]]
    )
    drift = np.array(
        [-l * c1 * w**2, -l * s1 * w**2, -l * c2 * (w + w21) ** 2, -l * s2 * (w + w21) ** 2]
    )
    return J_p, drift


def test_M_t_and_c_t_from_r1_r2_and_the_drones_translations(robot, rng):
    """Eq. (8)–(11) by hand: M_t = J_p⁻ᵀ M_p + m_d J_p, c_t = J_p⁻ᵀ c_p + m_d (J̇_p q̇_p − g)."""
    p = robot.params
    M_fn, c_fn = planar_model(p, with_drones=False)
    for _ in range(10):
        q9, v9 = planar_state(rng)
        J_p, drift = _hand_J_p_and_drift(q9, v9, p.link_length)
        M_p, c_p = M_fn(q9[Q_P]), c_fn(q9[Q_P], v9[Q_P])
        gravity = np.array([0.0, -p.gravity, 0.0, -p.gravity])
        M_t, c_t = robot.passive_chain_model(q9, v9)
        np.testing.assert_allclose(
            M_t, np.linalg.solve(J_p.T, M_p) + p.drone_mass * J_p, atol=1e-11
        )
        expected_c_t = np.linalg.solve(J_p.T, c_p) + p.drone_mass * (drift - gravity)
        np.testing.assert_allclose(c_t, expected_c_t, atol=1e-10)


def test_eq_11_holds_on_the_full_robot(robot, rng):
    """Under planar inputs, the full model's q̈ satisfies R_inv (Ψ f − p) = M_t q̈_p + c_t."""
    for _ in range(10):
        q9, v9 = planar_state(rng)
        full = robot.full_dynamics(q9, v9)
        f = rng.uniform(10.0, 30.0, 2)
        tau = np.zeros(6)
        tau[[0, 3]] = rng.normal(scale=0.5, size=2)  # roll torques only: the motion stays planar
        qdd = full.acceleration(f, tau)
        np.testing.assert_allclose(qdd[[0, 3, 4]], 0.0, atol=1e-12)
        M_t, c_t = robot.passive_chain_model(q9, v9)
        coupling = dyn.drone_coupling(robot, v9, qdd[[7, 8]])
        lhs = dyn.rotation_inverse(q9) @ (dyn.PSI_MATRIX @ f - coupling)
        np.testing.assert_allclose(lhs, M_t @ qdd[Q_P] + c_t, atol=1e-10)


def test_printed_M_t_has_sign_errors_in_rows_2_and_4(robot, rng):
    """The paper's printed drone part of M_t differs from the derived one exactly in rows 2, 4."""
    p = robot.params
    q9, v9 = planar_state(rng)
    m, l = p.drone_mass, p.link_length
    s1, c1 = np.sin(q9[5]), np.cos(q9[5])
    s2, c2 = np.sin(q9[5] + q9[6]), np.cos(q9[5] + q9[6])
    printed = m * np.array(
        [[1, 0, -l * s1, 0], [0, 1, -l * c1, 0], [1, 0, -l * s2, -l * s2], [0, 1, -l * c2, -l * c2]]
    )
    M_p, _ = robot.chain_dynamics(q9, v9)
    J_p = robot.chain_jacobian(q9)
    derived = robot.passive_chain_model(q9, v9)[0] - np.linalg.solve(J_p.T, M_p)
    wrong = ~np.isclose(printed, derived, atol=1e-12)
    assert np.argwhere(wrong).tolist() == [[1, 2], [3, 2], [3, 3]]


def test_inverse_dynamic_model_eq_7(robot, rng):
    q9, v9 = planar_state(rng)
    qdd_p = rng.normal(size=4)
    forces = dyn.chain_joint_forces(robot, q9, v9, qdd_p)
    M_p, c_p = robot.chain_dynamics(q9, v9)
    np.testing.assert_allclose(robot.chain_jacobian(q9).T @ forces, M_p @ qdd_p + c_p, atol=1e-12)


def test_chain_model_evaluates_at_the_planar_projection(robot, rng):
    q9, v9 = random_q9(rng), rng.uniform(-1.0, 1.0, 9)
    projected_q9, projected_v9 = q9.copy(), v9.copy()
    projected_q9[[0, 3, 4]] = 0.0
    projected_v9[[0, 3, 4]] = 0.0
    M_t, c_t = robot.passive_chain_model(q9, v9)
    M_t_plane, c_t_plane = robot.passive_chain_model(projected_q9, projected_v9)
    np.testing.assert_array_equal(M_t, M_t_plane)
    np.testing.assert_array_equal(c_t, c_t_plane)


def test_chain_model_refuses_singular_configurations(robot):
    q9 = np.array([0.0, 0.0, 1.5, 0.0, 0.0, 1.0, 0.01, 0.0, 0.0])
    with pytest.raises(SingularityError, match="q21"):
        robot.passive_chain_model(q9, np.zeros(9))


def test_eq_8_to_10_helpers():
    R = dyn.drone_rotation(0.3)
    np.testing.assert_allclose(R @ np.array([-np.sin(0.3), np.cos(0.3)]), [0.0, 1.0], atol=1e-15)
    np.testing.assert_array_equal(dyn.PSI_MATRIX @ [2.0, 3.0], [0.0, 2.0, 0.0, 3.0])


# -- out of the plane -------------------------------------------------------
def test_total_mass_and_center_of_mass(robot, rng):
    p = robot.params
    assert dyn.total_mass(robot) == pytest.approx(3.954, abs=1e-12)
    q9, v9 = random_q9(rng), rng.uniform(-1.0, 1.0, 9)

    def com(q9):
        poses = hand_poses(q9, p.link_length, p.joint_offset)
        p3, r1, r2 = poses["r3"][1], poses["r1"][1], poses["r2"][1]
        weighted = p.effector_mass * p3 + p.link_mass * ((p3 + r1) / 2 + (p3 + r2) / 2)
        weighted += p.drone_mass * (poses["G1"][1] + poses["G2"][1])
        return weighted / p.total_mass

    x_G, v_G = dyn.center_of_mass(robot, q9, v9)
    np.testing.assert_allclose(x_G, com(q9), atol=1e-13)
    eps = 1e-6
    np.testing.assert_allclose(
        v_G, (com(q9 + eps * v9) - com(q9 - eps * v9)) / (2 * eps), atol=1e-8
    )


@pytest.mark.parametrize("theta", [0.01, 0.05, 0.1])
def test_eq_18_against_the_full_model(robot, rng, theta):
    q9, v9 = planar_state(rng)
    q9[4] = theta
    f = rng.uniform(15.0, 25.0, 2)
    full = robot.full_dynamics(q9, v9)
    qdd = full.acceleration(f, np.zeros(6))
    state = dyn.evaluate_state(robot, q9, v9)
    a = state.S @ qdd + state.a_drift
    pin.centerOfMass(robot.model, robot.data, state.q, state.v, a)
    x_G_dd = robot.data.acom[0][0]
    exact = dyn.lateral_acceleration(robot, q9, f, small_angle=False)
    approximate = dyn.lateral_acceleration(robot, q9, f)
    assert exact == pytest.approx(x_G_dd, rel=1e-9)
    # eq. (18) replaces sin θ by θ: relative error θ²/6 to leading order
    assert abs(approximate - x_G_dd) / abs(x_G_dd) == pytest.approx(theta**2 / 6, rel=0.01)
