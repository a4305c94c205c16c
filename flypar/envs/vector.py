"""Several robots in one kernel call: a Gymnasium vector environment on the compiled loop.

``FlyparVectorEnv(num_envs, scenario, ...)`` (or ``gymnasium.make_vec("flypar/Square-v0",
num_envs=4, vectorization_mode="vector_entry_point")``) steps ``num_envs`` episodes of the
same scenario, each with its own seed, in one call into the kernel
(``_kernel.act_batch``): the GIL is released and the robots are shared among
``threads`` OpenMP threads (default: the cores), each robot's loop owning its Pinocchio
data. Each sub-episode is that of :class:`~flypar.envs.env.FlyparEnv` with the same
options, bit for bit; an ended one is reset on the next step (Gymnasium's next-step
autoreset), with the next seed of the vector's generator.
"""

from __future__ import annotations

import os

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..engine import kernel
from ..errors import InputError
from ..sim import CompiledLoop, build_loop
from .env import action_space, check_action_options, check_options
from .episode import KernelEpisode, observation_size


class FlyparVectorEnv(VectorEnv):
    """``num_envs`` robots of one scenario, stepped together in the kernel.

    Parameters
    ----------
    num_envs : int
        How many robots.
    scenario, action, hold, residual_limit, **simulate_options :
        As :class:`~flypar.envs.env.FlyparEnv`'s (the compiled engine on flypar's plant:
        every part compiled).
    threads : int, optional
        OpenMP threads the robots are shared among (default: the machine's cores).

    The step at which robot ``i``'s episode ends (terminated or truncated) gives its
    :class:`flypar.Result` in ``info["result"][i]`` (``info["_result"]`` masks the robots
    that ended, Gymnasium's convention for vector infos); the next step resets it.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 2,
        scenario: str = "square",
        action: str = "residual",
        hold: int = 1,
        residual_limit: float = 2.0,
        threads: int | None = None,
        render_mode: str | None = None,
        **simulate_options,
    ) -> None:
        if isinstance(num_envs, bool) or not (isinstance(num_envs, int) and num_envs >= 1):
            raise InputError(f"num_envs must be a positive number of robots, got {num_envs!r}")
        if render_mode is not None:
            raise InputError(
                "the vector environment draws no frames (render_mode=None): render one robot "
                "with flypar.envs.FlyparEnv(render_mode='rgb_array')"
            )
        check_options(simulate_options)
        check_action_options(action, hold, residual_limit)
        self.threads = int(threads or os.cpu_count() or 1)
        if self.threads < 1:
            raise InputError(f"threads must be a positive number, got {threads!r}")
        self.num_envs, self.scenario, self.hold = num_envs, scenario, hold
        self.residual = action == "residual"
        self.simulate_options = simulate_options
        loop = build_loop(scenario, seed=0, **simulate_options)
        if not isinstance(loop, CompiledLoop):
            raise InputError(
                "the vector environment runs in the kernel: the compiled engine on flypar's "
                "plant, with flypar's controller (use gymnasium.vector.SyncVectorEnv otherwise)"
            )
        self.force_max = loop.robot.params.rotor_force_max
        size = observation_size(loop.options.scenario)
        self.single_action_space = action_space(action, residual_limit, loop.robot.params)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float64)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._episodes: list[KernelEpisode | None] = [None] * num_envs
        self._kernels: list = [None] * num_envs
        """Each robot's kernel loop, as act_batch takes them (kept with the episodes)."""
        self._observations = np.zeros((num_envs, size))
        self._k = np.zeros(num_envs, dtype=np.int32)
        self._rewards = np.zeros(num_envs)
        self._terminated = np.zeros(num_envs, dtype=bool)
        self._truncated = np.zeros(num_envs, dtype=bool)
        self._ended = np.zeros(num_envs, dtype=bool)

    def _start(self, i: int, seed: int) -> None:
        loop = build_loop(self.scenario, seed=int(seed), **self.simulate_options)
        run = self._episodes[i] = KernelEpisode(loop, self.residual)
        self._kernels[i] = loop._kernel
        self._observations[i] = run.start()
        self._k[i] = 0

    def _next_seed(self) -> int:
        return int(self.np_random.integers(0, 2**31 - 1))

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Start every robot's episode; ``seed``: one int (robot i gets ``seed + i``), a list."""
        super().reset(seed=seed if isinstance(seed, int) or seed is None else seed[0])
        if seed is None:
            seeds = [self._next_seed() for _ in range(self.num_envs)]
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            if len(seed) != self.num_envs:
                raise InputError(f"seed must be one int or {self.num_envs} of them, got {seed!r}")
            seeds = [int(s) for s in seed]
        for i, s in enumerate(seeds):
            self._start(i, s)
        self._ended[:] = False
        return self._observations.copy(), {}

    def step(self, actions):
        """Every robot's ``hold`` periods in one kernel call; the ended ones are reset."""
        if self._episodes[0] is None:
            raise InputError("the environment has no episode yet: call reset() first")
        try:
            u = np.ascontiguousarray(actions, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"actions are ({self.num_envs}, 8) numbers, got {actions!r}") from None
        if u.shape != (self.num_envs, 8):
            raise InputError(
                f"actions are ({self.num_envs}, 8) rotor forces (N), got shape {u.shape}"
            )
        if not np.all(np.isfinite(u)):
            bad = np.argwhere(~np.isfinite(u))[0]
            raise InputError(
                f"actions must be finite: robot {bad[0]}'s rotor {bad[1]} is {u[tuple(bad)]}"
            )
        active = ~self._ended
        self._rewards[:] = 0.0
        self._terminated[:] = self._truncated[:] = False
        kernel().act_batch(
            self._kernels,
            self._k,
            self.hold,
            u,
            self.residual,
            self.force_max,
            self._observations,
            self._rewards,
            self._terminated,
            self._truncated,
            active,
            self.threads,
        )
        for i in np.flatnonzero(self._ended):  # next-step autoreset
            self._start(i, self._next_seed())
        for i in np.flatnonzero(active):
            self._episodes[i].k = int(self._k[i])
        self._ended = self._terminated | self._truncated
        info = {}
        if self._ended.any():  # each ended episode's result, before the next step resets it
            results = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(self._ended):
                self._episodes[i].sync()
                results[i] = self._episodes[i].result()
            info = {"result": results, "_result": self._ended.copy()}
        return (
            self._observations.copy(),
            self._rewards.copy(),
            self._terminated.copy(),
            self._truncated.copy(),
            info,
        )

    def result(self, i: int):
        """Robot ``i``'s episode so far, as :meth:`FlyparEnv.result`."""
        if self._episodes[i] is None:
            raise InputError("the environment has no episode yet: call reset() first")
        return self._episodes[i].result()


__all__ = ["FlyparVectorEnv"]
