"""One episode of an environment: the run's loop, a policy acting between its ticks.

Each control period of a step the policy's action replaces the cascade's rotor forces of
the tick (or is added to them, a residual), the plant advances and the next period is
ticked; the reward sums over the periods. :class:`PythonEpisode` is the readable
reference, on the Python loop (:class:`~flypar.sim.loop.SimulationLoop`) around the
engine's parts; :class:`KernelEpisode` runs the same steps in the kernel
(``flypar/cpp/sim/loop.cpp``, ``Loop.act``), the N periods of a step in one call. The
tests hold them equal.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..errors import DivergenceError, InputError
from ..sim import CompiledLoop, Result, SimulationLoop

#: The log's columns that :meth:`SimulationLoop.last_row` writes.
LAST_ROW = ("rotor_forces", "rotor_forces_applied", "external_forces")
#: Reward weights: the tool's error scale (m), the effort's and the clipping's weights.
ERROR_SCALE, EFFORT_WEIGHT, CLIPPING_WEIGHT = 0.01, 0.01, 0.1


def observation_size(scenario: str) -> int:
    """30 values (estimated q9 and v9, the reference), 32 for the push (and its forces)."""
    return 32 if scenario == "push" else 30


class PythonEpisode:
    """An episode on the Python loop: the policy acts between ``tick`` and ``advance``.

    Parameters
    ----------
    loop : SimulationLoop
        Built with ``stepwise=True``, before its first tick.
    residual : bool
        Whether an action is added to the cascade's rotor forces (else it replaces them).
    """

    def __init__(self, loop: SimulationLoop, residual: bool) -> None:
        self.loop, self.residual = loop, residual
        self.k = 0
        """The last tick ticked: the observation's."""
        self.failure: tuple | None = None
        self.over = False
        """Whether the episode has ended (terminated or truncated): no step after it."""
        self.force_max = loop.robot.params.rotor_force_max
        self.scenario = loop.options.scenario
        self.started = time.perf_counter()

    def start(self) -> np.ndarray:
        """Tick 0 (the start pose is checked before: it cannot fail); its observation."""
        self.loop.k = 0
        failure = self.loop.tick()
        if failure is not None:  # pragma: no cover - the start is checked before
            raise InputError(f"the run cannot start: {failure[1]}")
        return self.observation()

    def act(self, action: np.ndarray, hold: int) -> tuple[float, bool, bool]:
        """``hold`` periods with ``action`` (8,) (N): (reward, terminated, truncated)."""
        run, reward = self.loop, 0.0
        terminated = truncated = False
        failure = None
        for _ in range(hold):
            k = self.k
            if k >= run.n:
                truncated = True
                break
            command = run.log["rotor_forces_commanded"][k]
            forces = command + action if self.residual else action
            if not np.array_equal(forces, command):  # the policy's, not the cascade's
                run.log["rotor_forces_commanded"][k] = forces
                run.parts.observer.predicted = run.parts.cascade.predict(forces)
            run.k = k
            failure = run.advance(forces)
            reward += self.reward(k)
            if failure is None:
                self.k = run.k = k + 1
                failure = run.tick()
            if failure is not None:
                terminated = True
                break
            if run.task is not None and run.task.finished(self.k * run.options.dt):
                truncated = True
                break
        if self.k >= run.n and not terminated:
            truncated = True
        self.failure = failure
        self.over = terminated or truncated
        return reward, terminated, truncated

    def observation(self) -> np.ndarray:
        """What the controller sees at the last tick: the estimate, the reference, the forces."""
        log, k = self.loop.log, self.k
        _, rate, acceleration = self.loop.parts.reference
        parts = [log["q_estimated"][k], log["v_estimated"][k], log["q_p_desired"][k]]
        parts += [rate, acceleration]
        if self.scenario == "push":
            parts.append([log["force_measured"][k], log["force_desired"][k]])
        return np.concatenate(parts).astype(np.float64)

    def reward(self, k: int) -> float:
        """Period ``k``'s reward: ``−(e / 1 cm)² − 0.01 Σ (f / f_max)² − 0.1 (clipped)``,
        the push's ``−(normal force error / 1 N)²`` added."""
        log = self.loop.log
        error = float(log["effector_error"][k])
        effort = float(np.sum((log["rotor_forces_applied"][k] / self.force_max) ** 2))
        clipped = float(np.count_nonzero(log["saturated"][k]))
        reward = -((error / ERROR_SCALE) ** 2) - EFFORT_WEIGHT * effort - CLIPPING_WEIGHT * clipped
        if self.scenario == "push":
            wall = self.loop.options.environment[0]
            normal = float(log["contact_force"][k] @ wall.n)
            reward -= (normal - float(log["force_desired"][k])) ** 2
        return reward

    def time(self) -> float:
        """The last tick's time (s)."""
        return self.k * self.loop.options.dt

    def result(self) -> Result | None:
        """The episode's :class:`Result` so far (a copy; ``None`` if it failed at tick 0)."""
        run, k, failure = self.loop, self.k, self.failure
        saved = run.k, run.failure
        # the last row (what the plant would apply) is the next step's to write: keep it
        kept = {name: run.log[name][k].copy() for name in LAST_ROW}
        run.k = k
        if failure is None:
            run.last_row()
        run.k, run.failure = k + 1, failure
        try:
            result = run.result(time.perf_counter() - self.started)
        except DivergenceError as exc:  # it holds the log up to the failure
            result = exc.result
        finally:
            run.k, run.failure = saved
        if result is not None:
            copies = {name: getattr(result, name).copy() for name in run.log}
            result = dataclasses.replace(result, **copies)
        for name, row in kept.items():
            run.log[name][k] = row
        return result


class KernelEpisode(PythonEpisode):
    """:class:`PythonEpisode` in the kernel: a step's periods in one call (``Loop.act``).

    ``loop`` is a :class:`~flypar.sim.loop.CompiledLoop` before its first tick.
    """

    def __init__(self, loop: CompiledLoop, residual: bool) -> None:
        super().__init__(loop, residual)
        self.buffer = np.zeros(observation_size(self.scenario))

    def start(self) -> np.ndarray:
        kernel = self.loop._kernel
        if not kernel.start():  # pragma: no cover - the start is checked before
            raise InputError("the run cannot start at its start pose")
        kernel.observe(0, self.buffer)
        return self.buffer.copy()

    def act(self, action: np.ndarray, hold: int) -> tuple[float, bool, bool]:
        self.k, reward, terminated, truncated = self.loop._kernel.act(
            self.k, hold, action, self.residual, self.force_max, self.buffer
        )
        if terminated or truncated:
            self.sync()
        self.over = terminated or truncated
        return reward, terminated, truncated

    def sync(self) -> None:
        """Read the kernel loop's failure and the push's phases (:meth:`CompiledLoop.sync`)."""
        self.loop.sync()
        self.failure = self.loop.failure

    def result(self) -> Result | None:
        self.sync()
        return super().result()

    def observation(self) -> np.ndarray:
        return self.buffer.copy()

    def reward(self, k: int) -> float:
        return self.loop._kernel.reward(k, self.force_max)


def episode(loop: SimulationLoop, residual: bool) -> PythonEpisode:
    """The episode of ``loop``: in the kernel for a compiled loop, else the Python one."""
    kind = KernelEpisode if isinstance(loop, CompiledLoop) else PythonEpisode
    return kind(loop, residual)


__all__ = ["KernelEpisode", "PythonEpisode", "episode", "observation_size"]
