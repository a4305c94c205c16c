"""Gymnasium environments: the closed loop of :func:`flypar.simulate`, one control period a step.

Registered as ``flypar/Square-v0``, ``flypar/Stabilise-v0`` and ``flypar/Push-v0``
(``gymnasium.make("flypar/Square-v0")`` once flypar is installed, or after ``import
flypar.envs``). Each step holds an action for ``hold`` control periods of 1 ms.

Action (8,), N, drone 1's rotors 1–4 then drone 2's:
    ``action="residual"`` (default): added to the cascade's rotor forces (within
    ±``residual_limit``); all zeros is the cascade itself, and the episode's log is then
    :func:`flypar.simulate`'s, bit for bit. ``action="rotor_forces"``: the rotor forces
    themselves, within the rotor limits.
Observation: what the controller sees, never the plant's truth: the estimated q9 and
    dq9/dt (9 + 9), the reference q_p^d, dq_p^d/dt, d²q_p^d/dt² (4 + 4 + 4), and for the
    push the normal force the controller sees and the desired one (N): 30 or 32 values.
Reward per control period (summed over ``hold``):
    ``−(e / 1 cm)² − 0.01 Σ (f_k / f_max)² − 0.1 (rotors clipped)``, with e the tool's
    distance from its desired position (m), f the applied rotor forces; the push adds
    ``−(normal force error / 1 N)²``.
Termination: the run's divergence rules (tracking error above ``divergence_bound``, the
    singular band, NaN, the loop opened, no contact found): ``terminated``; the
    scenario's end: ``truncated``. ``info`` has the time, the tick and, at the end, the
    ``result`` (:class:`flypar.Result`, its log up to then).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .errors import DivergenceError, InputError
from .sim import _prepare

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - the test extra installs it
    raise ImportError("flypar.envs needs gymnasium: pip install -e '.[gym]'") from exc

#: The registered environments: id → scenario.
ENVIRONMENTS = {
    "flypar/Square-v0": "square",
    "flypar/Stabilise-v0": "stabilise",
    "flypar/Push-v0": "push",
}
ACTIONS = ("residual", "rotor_forces")


class FlyparEnv(gymnasium.Env):
    """One of flypar's scenarios as a Gymnasium environment (see the module's docstring).

    Parameters
    ----------
    scenario : {"square", "stabilise", "push"}
    action : {"residual", "rotor_forces"}
    hold : int
        Control periods (1 ms) each action is held.
    residual_limit : float
        Bound (N) of a residual action.
    **simulate_options
        Any keyword of :func:`flypar.simulate` but ``seed`` (given to :meth:`reset`) and
        ``progress``: ``noise``, ``duration``, ``params``, ``disturbances``, ...
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: str = "square",
        action: str = "residual",
        hold: int = 1,
        residual_limit: float = 2.0,
        **simulate_options,
    ) -> None:
        if action not in ACTIONS:
            raise InputError(f"action must be one of {ACTIONS}, got {action!r}")
        if not (isinstance(hold, int) and hold >= 1):
            raise InputError(f"hold must be a positive number of control periods, got {hold!r}")
        if not (math.isfinite(residual_limit) and residual_limit > 0):
            raise InputError(f"residual_limit must be a positive force (N), got {residual_limit!r}")
        for name in ("seed", "progress"):
            if name in simulate_options:
                raise InputError(f"{name} is not an environment option (give reset(seed=...))")
        self.scenario, self.action_kind, self.hold = scenario, action, hold
        self.simulate_options = simulate_options
        # checks the options once; the policy acts between the loop's tick and its advance
        self._run = _prepare(scenario, seed=0, stepwise=True, **simulate_options)
        p = self._run.robot.params
        self._limits = (p.rotor_force_min, p.rotor_force_max)
        if action == "residual":
            self.action_space = spaces.Box(-residual_limit, residual_limit, (8,), np.float64)
        else:
            self.action_space = spaces.Box(*self._limits, (8,), np.float64)
        size = 32 if scenario == "push" else 30
        self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float64)
        self._k = 0
        self._started = 0.0

    # -- gymnasium ---------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        self._run = _prepare(self.scenario, seed=int(seed), stepwise=True, **self.simulate_options)
        self._k = 0
        self._started = time.perf_counter()
        failure = self._tick(0)
        if failure is not None:  # pragma: no cover - the start is checked before
            raise InputError(f"the run cannot start: {failure[1]}")
        return self._observation(0), {"t": 0.0, "tick": 0}

    def step(self, action):
        u = np.asarray(action, dtype=float)
        if u.shape != (8,) or not np.all(np.isfinite(u)):
            raise InputError(f"an action is 8 finite rotor forces (N), got {action!r}")
        run, reward = self._run, 0.0
        terminated = truncated = False
        failure = None
        for _ in range(self.hold):
            k = self._k
            if k >= run.n:
                truncated = True
                break
            command = run.log["rotor_forces_commanded"][k]
            forces = command + u if self.action_kind == "residual" else u
            if not np.array_equal(forces, command):  # the policy's, not the cascade's
                run.log["rotor_forces_commanded"][k] = forces
                run.parts.observer.predicted = run.parts.cascade.predict(forces)
            run.k = k
            failure = run.advance(forces)
            reward += self._reward(k)
            if failure is None:
                self._k = k + 1
                failure = self._tick(self._k)
            if failure is not None:
                terminated = True
                break
            if run.task is not None and run.task.finished(self._k * run.options.dt):
                truncated = True
                break
        if self._k >= run.n and not terminated:
            truncated = True
        info = {"t": self._k * run.options.dt, "tick": self._k}
        if terminated or truncated:
            info["result"] = self._result(failure)
        return self._observation(self._k), reward, terminated, truncated, info

    # -- the loop -----------------------------------------------------------------
    def _tick(self, k: int):
        self._run.k = k
        return self._run.tick()

    def _observation(self, k: int) -> np.ndarray:
        log = self._run.log
        _, rate, acceleration = self._run.parts.reference
        parts = [
            log["q_estimated"][k],
            log["v_estimated"][k],
            log["q_p_desired"][k],
            rate,
            acceleration,
        ]
        if self.scenario == "push":
            parts.append([log["force_measured"][k], log["force_desired"][k]])
        return np.concatenate(parts).astype(np.float64)

    def _reward(self, k: int) -> float:
        log, low_high = self._run.log, self._limits
        error = float(log["effector_error"][k])
        effort = float(np.sum((log["rotor_forces_applied"][k] / low_high[1]) ** 2))
        clipped = float(np.count_nonzero(log["saturated"][k]))
        reward = -((error / 0.01) ** 2) - 0.01 * effort - 0.1 * clipped
        if self.scenario == "push":
            wall = self._run.options.environment[0]
            normal = float(log["contact_force"][k] @ wall.n)
            reward -= (normal - float(log["force_desired"][k])) ** 2
        return reward

    def _result(self, failure):
        run = self._run
        run.k = self._k
        if failure is None:
            run.last_row()
        run.k, run.failure = self._k + 1, failure
        try:
            return run.result(time.perf_counter() - self._started)
        except DivergenceError as exc:  # it holds the log up to the failure
            return exc.result
        return None  # pragma: no cover


def register_envs() -> None:
    """Register :data:`ENVIRONMENTS` with Gymnasium (done on import)."""
    for env_id, scenario in ENVIRONMENTS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=FlyparEnv, kwargs={"scenario": scenario})


register_envs()

__all__ = ["ACTIONS", "ENVIRONMENTS", "FlyparEnv", "register_envs"]
