"""Kinematics of paper §2 against the closed forms of docs/model.md and finite differences."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest
from conftest import hand_poses, random_q9

from flypar import SingularityError
from flypar.robot.kinematics import SINGULARITY_THRESHOLD, planar_projection

L, D = 0.6, 0.2


@pytest.mark.parametrize("planar", [True, False])
def test_joint_positions_closed_form(robot, rng, planar):
    for _ in range(20):
        q9 = random_q9(rng, planar)
        positions = robot.joint_positions(q9)
        expected = hand_poses(q9, L, D)
        for key in ("r1", "r2", "r3", "G1", "G2"):
            np.testing.assert_allclose(positions[key], expected[key][1], atol=1e-13, err_msg=key)


def test_planar_closed_form_of_the_conventions(robot, rng):
    for _ in range(10):
        q9 = random_q9(rng, planar=True)
        y, z, phi, q21 = q9[[1, 2, 5, 6]]
        pos = robot.joint_positions(q9)
        c1, s1, c2, s2 = np.cos(phi), np.sin(phi), np.cos(phi + q21), np.sin(phi + q21)
        np.testing.assert_allclose(pos["r1"], [0.0, y + L * c1, z + L * s1], atol=1e-13)
        np.testing.assert_allclose(pos["r2"], [0.0, y + L * c2, z + L * s2], atol=1e-13)


def _hand_J_p(q9):
    phi, q21 = q9[5], q9[6]
    s1, c1, s2, c2 = np.sin(phi), np.cos(phi), np.sin(phi + q21), np.cos(phi + q21)
    return np.array(
        [
            [1.0, 0.0, -L * s1, 0.0],
            [0.0, 1.0, L * c1, 0.0],
            [1.0, 0.0, -L * s2, -L * s2],
            [0.0, 1.0, L * c2, L * c2],
        ]
    )


def test_chain_jacobian_closed_form_and_determinant(robot, rng):
    for _ in range(20):
        q9 = random_q9(rng)
        J_p = robot.chain_jacobian(q9)
        np.testing.assert_allclose(J_p, _hand_J_p(q9), atol=1e-13)
        assert np.linalg.det(J_p) == pytest.approx(-(L**2) * np.sin(q9[6]), abs=1e-13)


def test_chain_jacobian_off_plane_is_that_of_the_projection(robot, rng):
    q9 = random_q9(rng)
    np.testing.assert_array_equal(
        robot.chain_jacobian(q9), robot.chain_jacobian(planar_projection(q9))
    )


def _drone_se3(q9, key):
    rotation, position = hand_poses(q9, L, D)[key]
    return pin.SE3(rotation, position)


def test_drone_jacobian_against_finite_differences_on_se3(robot, rng):
    """Each drone's body twist (at G_i, in D_i) from J v9 equals log6(T(q)⁻¹ T(q + ε v9)) / ε."""
    eps = 1e-6
    for _ in range(20):
        q9, v9 = random_q9(rng), rng.uniform(-1.0, 1.0, 9)
        J = robot.drone_jacobian(q9)
        assert J.shape == (12, 9)
        for row, key in ((0, "G1"), (6, "G2")):
            minus, plus = _drone_se3(q9 - eps * v9, key), _drone_se3(q9 + eps * v9, key)
            twist = pin.log6(minus.actInv(plus)).vector / (2 * eps)
            np.testing.assert_allclose(J[row : row + 6] @ v9, twist, atol=1e-8, err_msg=key)


def test_drone_jacobian_full_rank_except_at_singularity(robot, rng):
    q9 = random_q9(rng)
    assert np.linalg.matrix_rank(robot.drone_jacobian(q9), tol=1e-9) == 9
    q9[6] = 0.0  # links aligned
    assert np.linalg.matrix_rank(robot.drone_jacobian(q9), tol=1e-9) < 9


def test_singularity_policy(robot):
    q9 = np.array([0.0, 0.0, 1.5, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0])
    assert robot.singularity_margin(q9) == pytest.approx(np.sin(1.0))
    robot.check_singularity(q9)  # far from it: silent
    q9[6] = np.pi - 0.5 * SINGULARITY_THRESHOLD
    with pytest.raises(SingularityError, match=r"q21 = 3\.11.*below the singularity threshold"):
        robot.check_singularity(q9)
    q9[6] = 1.5 * SINGULARITY_THRESHOLD
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot.check_singularity(q9)
    assert len(caught) == 1 and "close to a Type-2 singularity" in str(caught[0].message)
