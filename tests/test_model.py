"""Robot: Pinocchio model shape, the loop constraint, maps to and from the paper's coordinates."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_q9

from flypar import InputError, default_configuration


def test_model_shape(robot):
    assert (robot.nq, robot.nv) == (17, 15)
    assert robot.constraint_rows == 6
    assert robot.nv - robot.constraint_rows == 9
    weld = robot.constraint_models[0]
    assert weld.type == pin.ContactType.CONTACT_6D
    assert weld.joint1_id == robot.joint_ids["joint3"]
    assert weld.joint2_id == robot.joint_ids["joint2"]


def test_round_trip(robot, rng):
    for planar in (True, False):
        for _ in range(20):
            q9, v9 = random_q9(rng, planar), rng.uniform(-2.0, 2.0, 9)
            q, v = robot.to_pinocchio(q9, v9)
            q9_back, v9_back = robot.from_pinocchio(q, v)
            np.testing.assert_allclose(q9_back, q9, atol=1e-13)
            np.testing.assert_allclose(v9_back, v9, atol=1e-12)


def test_loop_is_closed_exactly(robot, rng):
    for _ in range(50):
        q = robot.to_pinocchio(random_q9(rng))
        assert robot.constraint_residual(q) < 1e-12


def test_weld_velocity_holds(robot, rng):
    """v = S v9 satisfies the constraint's velocity equation J_c v = 0."""
    for _ in range(10):
        q9, v9 = random_q9(rng), rng.uniform(-2.0, 2.0, 9)
        q, v = robot.to_pinocchio(q9, v9)
        pin.computeJointJacobians(robot.model, robot.data, q)
        J_c = pin.getConstraintJacobian(
            robot.model, robot.data, robot.constraint_models[0], robot.constraint_datas[0]
        )
        assert np.abs(J_c @ v).max() < 1e-12


def test_velocity_map_against_finite_differences(robot, rng):
    eps = 1e-6
    for _ in range(10):
        q9 = random_q9(rng)
        S = robot.velocity_map(q9)
        S_fd = np.empty_like(S)
        for j in range(9):
            step = np.zeros(9)
            step[j] = eps
            q_plus, q_minus = robot.to_pinocchio(q9 + step), robot.to_pinocchio(q9 - step)
            S_fd[:, j] = pin.difference(robot.model, q_minus, q_plus) / (2 * eps)
        np.testing.assert_allclose(S, S_fd, atol=1e-8)


def test_default_pose_closed_and_summary(robot):
    q = robot.to_pinocchio(default_configuration())
    assert robot.constraint_residual(q) < 1e-14
    text = robot.summary()
    assert "nv = 15" in text and "3.954 kg" in text and "9 DoF" in text


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (np.zeros(8), r"q9 must have shape \(9,\), got shape \(8,\)"),
        ([0, 0, 1, 0, 0, np.nan, 1, 0, 0], r"q9\[5\] is nan"),
        ([0, 0, 1, 0, 0, 0, np.inf, 0, 0], r"q9\[6\] is inf"),
        ("nine", "q9 must be an array of 9 numbers"),
    ],
)
def test_bad_input_is_named(robot, value, message):
    with pytest.raises(InputError, match=message):
        robot.to_pinocchio(value)


def test_bad_pinocchio_state_is_named(robot):
    with pytest.raises(InputError, match=r"q must have shape \(17,\)"):
        robot.from_pinocchio(np.zeros(9))
    q = robot.to_pinocchio(default_configuration())
    with pytest.raises(InputError, match=r"v\[3\] is nan"):
        robot.from_pinocchio(q, np.array([0, 0, 0, np.nan] + [0] * 11))
