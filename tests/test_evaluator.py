"""The controller's hot path reproduces the readable reference of flypar.dynamics."""

from __future__ import annotations

import numpy as np
from conftest import random_q9

from flypar import dynamics as dyn
from flypar.evaluator import ModelEvaluator


def test_tick_terms_equal_the_reference(robot, rng):
    evaluator = ModelEvaluator(robot)
    for planar in (True, False):
        for _ in range(15):
            q9, v9 = random_q9(rng, planar), rng.uniform(-2.0, 2.0, 9)
            terms = evaluator.tick_terms(q9, v9)
            full = dyn.full_dynamics(robot, q9, v9)
            M_t, c_t = dyn.passive_chain_model(robot, q9, v9)
            x_G, v_G = dyn.center_of_mass(robot, q9, v9)
            np.testing.assert_allclose(terms.M_t, M_t, atol=1e-10)
            np.testing.assert_allclose(terms.c_t, c_t, atol=1e-10)
            np.testing.assert_allclose(terms.c, full.c, atol=1e-10)
            np.testing.assert_allclose(terms.J_f, full.J_f, atol=1e-12)
            np.testing.assert_allclose(terms.J_tau, full.J_tau, atol=1e-12)
            np.testing.assert_allclose(terms.M_inv_a, full.M_inv_a, atol=1e-10)
            np.testing.assert_allclose(terms.A_tau, full.A_tau, atol=1e-10)
            np.testing.assert_allclose(terms.A_tau_pinv, np.linalg.pinv(full.A_tau), atol=1e-10)
            np.testing.assert_allclose(
                terms.M_llt.solve(np.eye(9)), np.linalg.inv(full.M), atol=1e-9
            )
            assert abs(terms.x_G - x_G[0]) < 1e-12 and abs(terms.vx_G - v_G[0]) < 1e-12


def test_evaluator_leaves_the_robot_data_alone(robot, rng):
    evaluator = ModelEvaluator(robot)
    assert evaluator.data is not robot.data
    evaluator.tick_terms(random_q9(rng), rng.uniform(-1.0, 1.0, 9))
