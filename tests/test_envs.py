"""The Gymnasium environments: Gymnasium's checker, and the cascade through them is simulate."""

from __future__ import annotations

import numpy as np
import pytest

import flypar

gymnasium = pytest.importorskip("gymnasium")

import flypar.envs  # noqa: E402
from flypar.envs import ENVIRONMENTS, FlyparEnv  # noqa: E402


@pytest.mark.parametrize("env_id", list(ENVIRONMENTS))
def test_gymnasiums_checker_passes(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(env_id, duration=0.2)
    check_env(env.unwrapped, skip_render_check=True)
    size = 32 if "Push" in env_id else 30
    assert env.observation_space.shape == (size,)
    assert env.action_space.shape == (8,)


@pytest.mark.parametrize("scenario, seed", [("stabilise", 3), ("square", 0)])
def test_the_cascade_through_the_environment_is_simulate_bit_for_bit(scenario, seed):
    duration = 1.0 if scenario == "stabilise" else 3.5
    env = FlyparEnv(scenario, duration=duration)
    observation, _ = env.reset(seed=seed)
    done, steps = False, 0
    while not done:
        observation, reward, terminated, truncated, info = env.step(np.zeros(8))
        done, steps = terminated or truncated, steps + 1
    assert truncated and not terminated and steps == int(round(duration * 1000))
    reference = flypar.simulate(scenario, duration=duration, seed=seed)
    rollout = info["result"]
    for name in flypar.sim.LOG_COLUMNS:
        assert np.array_equal(getattr(rollout, name), getattr(reference, name)), name
    # the observation is the estimate and the reference, never the plant's truth
    assert np.array_equal(observation[:9], reference.q_estimated[-1])
    assert not np.array_equal(observation[:9], reference.q[-1])


def test_rotor_force_actions_held_over_several_ticks():
    env = FlyparEnv("stabilise", action="rotor_forces", hold=5, duration=0.5)
    env.reset(seed=0)
    hover = flypar.hover_equilibrium(
        env._run.robot, flypar.default_configuration()[list(flypar.Q_P)]
    )
    _, reward, terminated, truncated, info = env.step(hover.rotor_forces)
    assert info["tick"] == 5 and not (terminated or truncated)
    assert reward < 0.0
    log = env._run.log
    assert np.array_equal(log["rotor_forces_commanded"][:5], np.tile(hover.rotor_forces, (5, 1)))


def test_a_random_policy_ends_as_a_divergence_with_its_log():
    env = FlyparEnv("square", action="rotor_forces")
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    terminated = False
    for _ in range(5000):
        _, _, terminated, truncated, info = env.step(rng.uniform(0.0, 12.0, 8))
        if terminated or truncated:
            break
    assert terminated and not truncated
    result = info["result"]
    assert result is not None
    assert result.summary["diverged"]["reason"] in ("tracking_error", "singularity", "nan")


def test_bad_actions_and_options_are_refused():
    env = FlyparEnv("stabilise", duration=0.1)
    env.reset(seed=0)
    with pytest.raises(flypar.InputError, match="8 finite"):
        env.step(np.zeros(7))
    with pytest.raises(flypar.InputError, match="8 finite"):
        env.step(np.full(8, np.nan))
    with pytest.raises(flypar.InputError, match="action"):
        FlyparEnv("stabilise", action="torques")
    with pytest.raises(flypar.InputError, match="hold"):
        FlyparEnv("stabilise", hold=0)
    with pytest.raises(flypar.InputError, match="reset"):
        FlyparEnv("stabilise", seed=3)
