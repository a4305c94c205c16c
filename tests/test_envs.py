"""The Gymnasium environments: Gymnasium's checker, and the cascade through them is simulate."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import flypar

gymnasium = pytest.importorskip("gymnasium")

import flypar.envs  # noqa: E402
from flypar.envs import ENVIRONMENTS, FlyparEnv  # noqa: E402


@pytest.mark.parametrize("env_id", list(ENVIRONMENTS))
def test_gymnasiums_checker_passes(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(env_id, duration=0.2, render_mode="rgb_array")
    check_env(env.unwrapped)  # with its render check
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
        if steps == 500:  # a snapshot on the way changes nothing, and later steps not it
            snapshot = env.result()
            assert "result" not in info and snapshot.t[-1] == pytest.approx(0.5)
            first_rows = {name: getattr(snapshot, name).copy() for name in flypar.sim.LOG_COLUMNS}
    assert truncated and not terminated and steps == int(round(duration * 1000))
    reference = flypar.simulate(scenario, duration=duration, seed=seed)
    rollout = info["result"]
    for name in flypar.sim.LOG_COLUMNS:
        assert np.array_equal(getattr(rollout, name), getattr(reference, name)), name
        assert np.array_equal(getattr(snapshot, name), first_rows[name]), name
        # the snapshot is the run's first 0.5 s (its last row: what the plant would apply)
        assert np.array_equal(getattr(snapshot, name)[:500], getattr(reference, name)[:500]), name
    # the observation is the estimate and the reference, never the plant's truth
    assert np.array_equal(observation[:9], reference.q_estimated[-1])
    assert not np.array_equal(observation[:9], reference.q[-1])


def test_rotor_force_actions_held_over_several_ticks():
    env = FlyparEnv("stabilise", action="rotor_forces", hold=5, duration=0.5)
    env.reset(seed=0)
    hover = flypar.hover_equilibrium(
        env.loop.robot, flypar.default_configuration()[list(flypar.Q_P)]
    )
    _, reward, terminated, truncated, info = env.step(hover.rotor_forces)
    assert info["tick"] == 5 and not (terminated or truncated)
    assert reward < 0.0
    log = env.loop.log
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


def test_an_episode_cut_by_time_limit_gives_its_result_through_unwrapped():
    env = gymnasium.make("flypar/Stabilise-v0", duration=1.0, max_episode_steps=100)
    env.reset(seed=3)
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated or steps > 1000):
        _, _, terminated, truncated, info = env.step(np.zeros(8))
        steps += 1
    assert truncated and not terminated and steps == 100
    assert "result" not in info  # TimeLimit's truncation, not the environment's
    result = env.unwrapped.result()
    assert len(result.t) == 101 and result.t[-1] == pytest.approx(0.1)
    assert result.summary["duration_s"] == pytest.approx(0.1)
    reference = flypar.simulate("stabilise", duration=1.0, seed=3)
    for name in flypar.sim.LOG_COLUMNS:
        assert np.array_equal(getattr(result, name), getattr(reference, name)[:101]), name
    with pytest.raises(flypar.InputError, match="reset"):
        FlyparEnv("stabilise", duration=0.1).result()


def _tool_pixel(env, frame):
    """Centre (column, row) of the frame's tool marker (tab:orange) and where it should be."""
    orange = np.array([255, 127, 14])
    rows, columns = np.nonzero(np.abs(frame.astype(int) - orange).max(axis=2) < 30)
    assert rows.size > 10
    q9 = env.loop.plant.paper_state()[0]
    x, y = env._frames.axes.transData.transform((q9[1], q9[2]))
    return np.array([columns.mean(), rows.mean()]), np.array([x, frame.shape[0] - y])


def test_rgb_array_frames_show_the_robot_where_it_is():
    assert FlyparEnv.metadata["render_modes"] == ["rgb_array"]
    quiet = gymnasium.make("flypar/Stabilise-v0", render_mode=None, duration=0.1)
    quiet.reset(seed=0)
    assert quiet.render() is None
    env = FlyparEnv("stabilise", action="rotor_forces", hold=50, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (*flypar.envs.FRAME_SIZE, 3) and first.dtype == np.uint8
    seen, expected = _tool_pixel(env, first)
    assert np.abs(seen - expected).max() < 2.0  # pixels
    for _ in range(4):  # 0.2 s with the rotors off: the robot falls by about g t²/2
        env.step(np.zeros(8))
    fallen = env.render()
    assert env.loop.plant.paper_state()[0][2] == pytest.approx(1.5 - 0.5 * 9.81 * 0.2**2, abs=2e-3)
    moved, expected = _tool_pixel(env, fallen)
    assert np.abs(moved - expected).max() < 2.0
    assert moved[1] - seen[1] > 30.0  # 0.196 m down: 36 pixels
    assert np.count_nonzero(np.any(fallen != first, axis=2)) > 500


def test_unknown_options_and_render_modes_are_refused_by_name():
    with pytest.raises(flypar.InputError, match=r"option 'durtion'.*did you mean 'duration'"):
        gymnasium.make("flypar/Square-v0", durtion=1.0)
    with pytest.raises(flypar.InputError, match=r"'stepwise'.*render_mode.*noise, duration"):
        FlyparEnv("square", stepwise=False)
    with pytest.raises(flypar.InputError, match="render_mode must be None or one of"):
        FlyparEnv("square", render_mode="rgb")
    assert "duration" in flypar.envs.SIMULATE_OPTIONS and "seed" not in flypar.envs.SIMULATE_OPTIONS


@pytest.mark.parametrize(
    "code",
    [
        "import gymnasium, flypar; env = gymnasium.make('flypar/Square-v0', duration=0.01)",
        "import flypar, gymnasium; env = gymnasium.make('flypar/Push-v0')",
        "import gymnasium; env = gymnasium.make('flypar.envs:flypar/Stabilise-v0', duration=0.01)",
    ],
)
def test_the_environments_are_registered_as_the_docs_say(code):
    """In a fresh interpreter: ``import flypar`` registers them (Gymnasium 1.x reads no
    entry point), or the ``module:id`` form of Gymnasium's make imports flypar.envs."""
    done = subprocess.run(
        [sys.executable, "-c", code + "; print(env.unwrapped.scenario)"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] in ("square", "push", "stabilise")


# -- the kernel's episode, and several robots in one call ---------------------------------
from flypar.envs.episode import KernelEpisode, PythonEpisode  # noqa: E402
from flypar.envs.vector import FlyparVectorEnv  # noqa: E402


@pytest.mark.parametrize("scenario", ["square", "push"])
def test_the_kernels_episode_is_the_python_loops(scenario):
    """The same policy (residuals held over several periods) on the kernel's episode and on
    the Python loop around the same compiled parts: the same observations, rewards, ends."""
    rng = np.random.default_rng(5)
    hold = 7 if scenario == "square" else 50  # the push: into the press (from 8.85 s)
    options = {"duration": 0.6} if scenario == "square" else {}
    kernel_loop = flypar.build_loop(scenario, seed=3, **options)
    python_loop = flypar.build_loop(scenario, seed=3, stepwise=True, **options)
    fast, slow = KernelEpisode(kernel_loop, True), PythonEpisode(python_loop, True)
    assert np.array_equal(fast.start(), slow.start())
    steps = 0
    while True:
        u = rng.uniform(-0.2, 0.2, 8) if steps % 3 else np.zeros(8)
        a, b = fast.act(u, hold), slow.act(u, hold)
        assert fast.k == slow.k and a[1:] == b[1:], steps
        assert a[0] == pytest.approx(b[0], rel=1e-12, abs=1e-12)
        assert np.allclose(fast.observation(), slow.observation(), rtol=0, atol=1e-9), steps
        steps += 1
        if a[1] or a[2] or (scenario == "push" and steps * hold >= 9500):
            break
    assert fast.reward(fast.k - 1) == pytest.approx(slow.reward(slow.k - 1), rel=1e-12)
    r1, r2 = fast.result(), slow.result()
    assert np.abs(r1.q - r2.q).max() < 1e-9
    if scenario == "push":
        assert r1.phases == pytest.approx(r2.phases) and "press" in r1.phases


def test_several_robots_in_one_kernel_call_are_each_the_single_environment():
    vector = FlyparVectorEnv(3, "square", hold=5, duration=0.3, threads=2)
    observations, _ = vector.reset(seed=10)
    singles = [FlyparEnv("square", hold=5, duration=0.3) for _ in range(3)]
    firsts = [env.reset(seed=10 + i)[0] for i, env in enumerate(singles)]
    assert np.array_equal(observations, np.array(firsts))
    rng = np.random.default_rng(0)
    for _ in range(59):  # 295 ms: all end at the next step
        u = rng.uniform(-0.3, 0.3, (3, 8))
        obs, rewards, terminated, truncated, _ = vector.step(u)
        for i, env in enumerate(singles):
            o, r, term, trunc, _ = env.step(u[i])
            assert (
                np.array_equal(obs[i], o)
                and rewards[i] == r
                and (term, trunc) == (terminated[i], truncated[i])
            )
    obs, rewards, terminated, truncated, info = vector.step(np.zeros((3, 8)))
    assert truncated.all() and not terminated.any() and info["_result"].all()
    for i, env in enumerate(singles):
        assert env.step(np.zeros(8))[3]
        assert np.array_equal(vector.result(i).q, env.unwrapped.result().q)
        assert np.array_equal(info["result"][i].q, env.unwrapped.result().q)  # delivered
    obs, rewards, _, truncated, info = vector.step(np.zeros((3, 8)))  # the next-step autoreset
    assert not truncated.any() and np.all(rewards == 0.0) and info == {}
    assert np.allclose(obs[:, 2], 1.5, atol=1e-3) and vector._k.tolist() == [0, 0, 0]


def test_the_vector_environment_is_made_by_gymnasium_and_refuses_what_is_not_compiled():
    envs = gymnasium.make_vec(
        "flypar/Stabilise-v0", num_envs=2, vectorization_mode="vector_entry_point", duration=0.1
    )
    observations, _ = envs.reset(seed=0)
    assert observations.shape == (2, 30) and envs.action_space.shape == (2, 8)
    one, _, _, _, _ = envs.step(np.zeros((2, 8)))
    single = threads_one = FlyparVectorEnv(2, "stabilise", duration=0.1, threads=1)
    single.reset(seed=0)
    assert np.array_equal(one, threads_one.step(np.zeros((2, 8)))[0])
    with pytest.raises(flypar.InputError, match="runs in the kernel"):
        FlyparVectorEnv(2, "stabilise", engine="python")
    with pytest.raises(flypar.InputError, match=r"actions are \(2, 8\)"):
        envs.unwrapped.step(np.zeros(8))
    with pytest.raises(flypar.InputError, match="num_envs must be a positive"):
        FlyparVectorEnv(0)


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_a_step_after_the_end_is_refused_and_the_result_kept(engine):
    lagging = flypar.RobotParams(rotor_time_constant=0.05)  # not told to the controller
    env = gymnasium.make("flypar/Square-v0", plant_params=lagging, hold=10, engine=engine)
    env.reset(seed=0)
    terminated = False
    while not terminated:  # rotors lagging 50 ms, untold: the rotor limits give out at 0.6 s
        _, _, terminated, truncated, info = env.step(np.zeros(8))
        assert not truncated
    kept = info["result"]
    assert "rotor limits" in kept.summary["diverged"]["message"] + str(
        kept.summary["diverged"]["cause"]["message"]
    )
    with pytest.raises(flypar.SimulationError, match="the episode has ended .* call reset"):
        env.step(np.zeros(8))
    again = env.unwrapped.result()
    assert np.array_equal(again.q, kept.q) and again.summary["diverged"] == kept.summary["diverged"]
    env.reset(seed=1)
    assert env.step(np.zeros(8))[4]["tick"] == 10


def test_bad_actions_are_named_in_the_single_and_the_vector_environment():
    from flypar.envs.vector import FlyparVectorEnv

    env = FlyparEnv()
    env.reset(seed=0)
    with pytest.raises(flypar.InputError, match="8 finite residuals added to the cascade's"):
        env.step("hi")
    with pytest.raises(flypar.InputError, match="8 finite rotor forces"):
        rotor = FlyparEnv(action="rotor_forces")
        rotor.reset(seed=0)
        rotor.step(np.full(8, np.nan))
    vector = FlyparVectorEnv(2)
    vector.reset(seed=0)
    actions = np.zeros((2, 8))
    actions[1, 3] = np.nan
    with pytest.raises(flypar.InputError, match="robot 1's rotor 3 is nan"):
        vector.step(actions)
    with pytest.raises(flypar.InputError, match="draws no frames"):
        FlyparVectorEnv(2, render_mode="rgb_array")
