"""The plant: constrained forward dynamics, integration on the manifold, inputs and limits."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_q9
from open_tree import build_open_tree

import flypar
from flypar import InputError, Plant, hover_equilibrium
from flypar.robot.allocation import (
    clip_rotor_forces,
    mixer_matrix,
    rotor_forces_to_wrenches,
    wrenches_to_rotor_forces,
)
from flypar.robot.dynamics import evaluate_state

Q_P_DEFAULT = flypar.default_configuration()[[1, 2, 5, 6]]


@pytest.fixture(scope="module")
def plant_robot():
    return flypar.load_robot()


def test_accelerations_equal_those_of_an_open_tree(plant_robot, rng):
    robot = plant_robot
    plant = Plant(robot)
    model, T = build_open_tree(robot.params)
    data = model.createData()
    for _ in range(20):
        q9, v9 = random_q9(rng), rng.uniform(-2.0, 2.0, 9)
        rotor_forces = rng.uniform(0.0, 12.0, 8)
        wrenches = rotor_forces_to_wrenches(robot.params, rotor_forces)
        q, v = robot.to_pinocchio(q9, v9)
        a = plant.acceleration(q, v, wrenches)
        state = evaluate_state(robot, q9, v9)
        qdd, *_ = np.linalg.lstsq(state.S, a - state.a_drift, rcond=None)
        # the open tree under the same wrenches
        q_o, v_o = T @ q9, T @ v9
        pin.computeJointJacobians(model, data, q_o)
        J = np.vstack(
            [
                pin.getFrameJacobian(model, data, model.getFrameId(n), pin.ReferenceFrame.LOCAL)
                for n in ("G1", "G2")
            ]
        )
        qdd_open = np.linalg.solve(T, pin.aba(model, data, q_o, v_o, J.T @ wrenches.ravel()))
        np.testing.assert_allclose(qdd, qdd_open, atol=1e-8)
        # and the Pinocchio acceleration is consistent with the weld
        assert np.abs(state.S @ qdd + state.a_drift - a).max() < 1e-9


def test_free_fall_conserves_energy_and_keeps_the_loop_closed(plant_robot):
    """Zero rotor forces from a moving 3D state with every joint swinging, default settings."""
    plant = Plant(plant_robot)
    q9 = np.array([0.1, -0.2, 1.5, 0.3, -0.2, 0.9, 1.2, 0.4, -0.3])
    v9 = np.array([0.5, -0.3, 2.0, 0.4, -0.5, 1.5, -2.0, 3.0, -2.5])
    plant.reset(q9, v9)
    energy0 = plant.energy
    worst_energy, worst_residual = 0.0, 0.0
    for k in range(20_000):
        plant.step(np.zeros(8))
        if k < 5000:
            worst_energy = max(worst_energy, abs(plant.energy - energy0))
        if k % 100 == 99:
            worst_residual = max(worst_residual, plant.constraint_residual)
    assert plant.time == pytest.approx(20.0)
    assert worst_energy < 1e-5
    assert worst_residual < 1e-8
    # the joints really swung: the internal angles changed
    assert np.abs(plant.q9[5:] - q9[5:]).min() > 0.1
    # zero thrust is within limits: nothing was clipped
    assert plant.saturations == []


def test_hover_equilibrium_holds(plant_robot):
    hover = hover_equilibrium(plant_robot, Q_P_DEFAULT)
    plant = Plant(plant_robot)
    plant.reset(hover.q9)
    worst = 0.0
    for _ in range(1000):
        plant.step(hover.rotor_forces)
        worst = max(worst, np.abs(plant.q9 - hover.q9).max())
    assert worst < 1e-6
    assert plant.saturations == []


def test_hover_equilibrium_is_static(plant_robot):
    robot = plant_robot
    hover = hover_equilibrium(robot, Q_P_DEFAULT)
    full = robot.full_dynamics(hover.q9, np.zeros(9))
    np.testing.assert_allclose(full.acceleration(hover.thrusts, hover.torques), 0.0, atol=1e-12)
    np.testing.assert_allclose(hover.rolls, [-0.1090779, 0.1090779], atol=1e-7)
    assert hover.thrusts.sum() * np.cos(hover.rolls[0]) == pytest.approx(
        robot.params.total_mass * robot.params.gravity, rel=1e-12
    )
    limits = robot.params.rotor_force_min, robot.params.rotor_force_max
    assert np.all((hover.rotor_forces > limits[0]) & (hover.rotor_forces < limits[1]))


def test_planar_inputs_keep_the_motion_planar(plant_robot):
    """Thrusts and roll torques only (no pitch or yaw moment), from a planar moving state."""
    hover = hover_equilibrium(plant_robot, Q_P_DEFAULT)
    plant = Plant(plant_robot)
    q9 = hover.q9.copy()
    q9[[1, 5, 6]] += (0.05, 0.1, -0.1)
    plant.reset(q9, np.array([0.0, 0.2, -0.1, 0.0, 0.0, 0.3, -0.2, 0.5, -0.4]))
    worst = 0.0
    for k in range(5000):
        swing = 0.1 * np.sin(2 * np.pi * k / 1000)
        wrenches = np.zeros((2, 6))
        wrenches[:, 2] = hover.thrusts * (1.0 + swing)
        wrenches[:, 3] = hover.torques[[0, 3]] + (swing, -swing)
        plant.step(wrenches=wrenches)
        worst = max(worst, np.abs(plant.q9[[0, 3, 4]]).max())
    assert worst < 1e-10
    assert np.abs(plant.q9[[1, 2, 5, 6]] - q9[[1, 2, 5, 6]]).max() > 0.05  # it did move


def _energy_error(robot, scheme, substeps, duration=0.5):
    plant = Plant(robot, substeps=substeps, scheme=scheme)
    plant.reset(
        np.array([0.0, 0.0, 1.5, 0.3, -0.2, 0.9, 1.2, 0.4, -0.3]),
        np.array([0.0, 0.0, 0.0, 2.0, -1.5, 4.0, -6.0, 8.0, -7.0]),
    )
    energy0 = plant.energy
    for _ in range(int(round(duration / plant.settings.dt))):
        plant.step(wrenches=np.zeros((2, 6)))
    return abs(plant.energy - energy0)


def test_munthe_kaas_rk4_is_fourth_order_and_naive_rk4_second(plant_robot):
    """Halving the step divides the energy error by ≈ 16 for Munthe-Kaas RK4, ≈ 4 naively."""
    errors = [_energy_error(plant_robot, "rk4", n) for n in (1, 2, 4)]
    naive = _energy_error(plant_robot, "rk4-naive", 1) / _energy_error(plant_robot, "rk4-naive", 2)
    assert 10.0 < errors[0] / errors[1] < 24.0
    assert 10.0 < errors[1] / errors[2] < 24.0  # still fourth order at small steps
    assert 3.0 < naive < 5.5


# -- allocation -------------------------------------------------------------
def test_mixer_is_the_documented_one_and_invertible(plant_robot, rng):
    p = plant_robot.params
    f = np.array([1.0, 2.0, 3.0, 4.0])
    fz, tx, ty, tz = mixer_matrix(p) @ f
    assert fz == 10.0
    assert tx == pytest.approx(p.arm_length * (2.0 - 4.0))
    assert ty == pytest.approx(p.arm_length * (3.0 - 1.0))
    assert tz == pytest.approx(p.yaw_moment_coefficient * (1.0 - 2.0 + 3.0 - 4.0))
    forces = rng.uniform(0.0, 12.0, 8)
    w = rotor_forces_to_wrenches(p, forces)
    np.testing.assert_array_equal(w[:, :2], 0.0)
    back = wrenches_to_rotor_forces(p, w[:, 2], w[:, 3:].ravel())
    np.testing.assert_allclose(back, forces, atol=1e-12)


def test_saturation_is_clipped_and_reported(plant_robot):
    plant = Plant(plant_robot)
    plant.reset(flypar.default_configuration())
    commanded = np.full(8, 5.0)
    commanded[[2, 6]] = (13.5, -1.0)
    saturation = plant.step(commanded)
    assert saturation is not None and saturation.rotors == (2, 6)
    assert saturation.excess[2] == pytest.approx(1.5) and saturation.excess[6] == pytest.approx(
        -1.0
    )
    assert saturation.worst == pytest.approx(1.5) and saturation.time == 0.0
    np.testing.assert_array_equal(plant.applied_rotor_forces[[2, 6]], (12.0, 0.0))
    assert plant.saturations == [saturation]
    assert "rotor 2 by +1.5 N" in str(saturation)
    assert plant.step(np.full(8, 5.0)) is None and len(plant.saturations) == 1
    applied, excess = clip_rotor_forces(plant_robot.params, commanded)
    assert np.count_nonzero(excess) == 2 and applied.max() == 12.0


def test_bad_inputs_are_named(plant_robot):
    plant = Plant(plant_robot)
    with pytest.raises(InputError, match=r"rotor_forces must have shape \(8,\)"):
        plant.step(np.zeros(4))
    with pytest.raises(InputError, match=r"rotor_forces\[3\] is nan"):
        plant.step([0, 0, 0, np.nan, 0, 0, 0, 0])
    with pytest.raises(InputError, match="either rotor_forces"):
        plant.step()
    with pytest.raises(InputError, match="wrenches"):
        plant.step(wrenches=np.zeros(12))
    with pytest.raises(InputError, match="substeps"):
        Plant(plant_robot, substeps=0)
    with pytest.raises(InputError, match="scheme"):
        Plant(plant_robot, scheme="leapfrog")
    with pytest.raises(InputError, match="dt"):
        Plant(plant_robot, dt=-1e-3)


def test_state_accessors(plant_robot):
    plant = Plant(plant_robot)
    q9, v9 = flypar.default_configuration(), np.arange(9) * 0.1
    plant.reset(q9, v9, time=2.0)
    np.testing.assert_allclose(plant.q9, q9, atol=1e-14)
    np.testing.assert_allclose(plant.v9, v9, atol=1e-13)
    q, v = plant.state
    assert q.shape == (17,) and v.shape == (15,) and plant.time == 2.0
    plant.reset_pinocchio(q, v)
    np.testing.assert_allclose(plant.q9, q9, atol=1e-14)
