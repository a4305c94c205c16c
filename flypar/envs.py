"""Gymnasium environments: the closed loop of :func:`flypar.simulate`, one control period a step.

Registered as ``flypar/Square-v0``, ``flypar/Stabilise-v0`` and ``flypar/Push-v0`` by
``import flypar`` when Gymnasium is installed (``import flypar.envs`` does the same;
Gymnasium 1.x reads no entry points): ``import flypar, gymnasium;
gymnasium.make("flypar/Square-v0")``, or ``gymnasium.make("flypar.envs:flypar/Square-v0")``
without importing flypar first. Each step holds an action for ``hold`` control periods
of 1 ms.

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
    scenario's end: ``truncated``. ``info`` has the time and the tick; the info of the
    step that ends the episode by these rules (``terminated``, or ``truncated`` at the
    scenario's end) also has the ``result`` (:class:`flypar.Result`, its log up to
    then). An episode cut by a wrapper (``TimeLimit``, ``max_episode_steps``) has none:
    ``env.unwrapped.result()`` gives it at any step.
Rendering: ``render_mode="rgb_array"``: :meth:`FlyparEnv.render` returns the robot in
    the y–z plane (the plant's true state; the desired tool position as a red cross,
    the walls shaded) as a (360, 480, 3) uint8 frame, drawn by matplotlib's Agg (no
    display needed); ``render_mode=None`` (default): no frames.
"""

from __future__ import annotations

import dataclasses
import difflib
import inspect
import math
import time

import numpy as np

from .errors import DivergenceError, InputError
from .sim import Result, build_loop, simulate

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
#: The log's columns that :meth:`SimulationLoop.last_row` writes.
LAST_ROW = ("rotor_forces", "rotor_forces_applied", "external_forces")
#: The environment's own options; any other keyword is one of :func:`flypar.simulate`'s.
OPTIONS = ("scenario", "action", "hold", "residual_limit", "render_mode")
#: The keywords of :func:`flypar.simulate` an environment takes (all but these three).
SIMULATE_OPTIONS = tuple(
    name
    for name in inspect.signature(simulate).parameters
    if name not in ("scenario", "seed", "progress")
)
#: Size (pixels) of a rendered frame: (height, width).
FRAME_SIZE = (360, 480)


def _check_options(simulate_options: dict) -> None:
    """Refuse the keywords that are neither the environment's nor :func:`flypar.simulate`'s."""
    for name in ("seed", "progress"):
        if name in simulate_options:
            raise InputError(f"{name} is not an environment option (give reset(seed=...))")
    for name in simulate_options:
        if name not in SIMULATE_OPTIONS:
            valid = OPTIONS + SIMULATE_OPTIONS
            close = difflib.get_close_matches(name, valid, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InputError(
                f"unknown option {name!r} of flypar's environments{hint}; the options are "
                f"{', '.join(OPTIONS[1:])} and simulate()'s {', '.join(SIMULATE_OPTIONS)}"
            )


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
    render_mode : {None, "rgb_array"}
        ``"rgb_array"``: :meth:`render` returns a frame of the robot; ``None``: no frames.
    **simulate_options
        Any keyword of :func:`flypar.simulate` (:data:`SIMULATE_OPTIONS`) but ``seed``
        (given to :meth:`reset`) and ``progress``: ``noise``, ``duration``, ``params``,
        ``disturbances``, ... Any other name is refused (:class:`~flypar.InputError`).

    Raises
    ------
    InputError
        On a bad option, naming it (and listing the valid ones for an unknown name).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1000.0}

    def __init__(
        self,
        scenario: str = "square",
        action: str = "residual",
        hold: int = 1,
        residual_limit: float = 2.0,
        render_mode: str | None = None,
        **simulate_options,
    ) -> None:
        _check_options(simulate_options)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        if action not in ACTIONS:
            raise InputError(f"action must be one of {ACTIONS}, got {action!r}")
        if not (isinstance(hold, int) and hold >= 1):
            raise InputError(f"hold must be a positive number of control periods, got {hold!r}")
        if not (math.isfinite(residual_limit) and residual_limit > 0):
            raise InputError(f"residual_limit must be a positive force (N), got {residual_limit!r}")
        self.scenario, self.action_kind, self.hold = scenario, action, hold
        self.render_mode = render_mode
        # a frame per step is real time at the control rate over hold
        self.metadata = {**type(self).metadata, "render_fps": 1000.0 / hold}
        self.simulate_options = simulate_options
        # checks the options once; the policy acts between the loop's tick and its advance
        self._run = build_loop(scenario, seed=0, stepwise=True, **simulate_options)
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
        self._begun = False
        self._failure = None
        self._canvas = self._canvas_run = None

    # -- gymnasium ---------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        options = self.simulate_options
        self._run = build_loop(self.scenario, seed=int(seed), stepwise=True, **options)
        self._k = 0
        self._started = time.perf_counter()
        self._begun, self._failure = True, None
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
        self._failure = failure
        if terminated or truncated:
            info["result"] = self.result()
        return self._observation(self._k), reward, terminated, truncated, info

    def result(self) -> Result | None:
        """The episode's :class:`flypar.Result` so far: its log up to the current tick.

        What the last ``info["result"]`` holds when the episode ends by the
        environment's rules; this also serves an episode that a wrapper cut
        (``TimeLimit``), or one still running (a copy: later steps leave it as it is).
        After a divergence, the log up to it with ``summary["diverged"]`` (``None`` if
        it diverged at the first tick).

        Raises
        ------
        InputError
            Before the first :meth:`reset`.
        """
        if not self._begun:
            raise InputError("the environment has no episode yet: call reset() first")
        run, k, failure = self._run, self._k, self._failure
        saved = run.k, run.failure
        # the last row (what the plant would apply) is the next step's to write: keep it
        kept = {name: run.log[name][k].copy() for name in LAST_ROW}
        run.k = k
        if failure is None:
            run.last_row()
        run.k, run.failure = k + 1, failure
        try:
            result = run.result(time.perf_counter() - self._started)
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

    def render(self) -> np.ndarray | None:
        """A frame (360, 480, 3) uint8 of the robot now, with ``render_mode="rgb_array"``.

        The plant's true q9 in the y–z plane (links, tool, drones as bars of their rotor
        span), the desired tool position (red cross), the walls shaded, the time in the
        title; the view is fixed around the start so that frames line up. ``None`` with
        ``render_mode=None``.
        """
        if self.render_mode is None:
            return None
        if not self._begun:
            raise InputError("the environment has no episode yet: call reset() first")
        from .viz.plots import draw_chain

        run = self._run
        if self._canvas is None or self._canvas_run is not run:
            self._new_canvas()
        ax = self._axes
        for artist in self._drawn:  # the last frame's robot and target
            artist.remove()
        before = (len(ax.lines), len(ax.patches), len(ax.texts))
        draw_chain(ax, run.plant.robot, run.plant.paper_state()[0])
        desired = run.parts.reference[0]
        ax.plot(desired[0], desired[1], "x", color="tab:red", ms=8, mew=2, zorder=4)
        self._drawn = [
            *ax.lines[before[0] :],
            *ax.patches[before[1] :],
            *ax.texts[before[2] :],
        ]
        ax.set_xlim(*self._view[0])
        ax.set_ylim(*self._view[1])
        ax.set_title(f"flypar {self.scenario}, t = {self._k * run.options.dt:.3f} s")
        self._canvas.draw()
        return np.asarray(self._canvas.buffer_rgba())[..., :3].copy()

    def _new_canvas(self) -> None:
        """The figure of this episode's frames: the fixed view around the start, the walls."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from .viz.plots import draw_wall

        run = self._run
        height, width = FRAME_SIZE
        figure = Figure(figsize=(width / 100, height / 100), dpi=100)
        figure.subplots_adjust(left=0.12, right=0.97, bottom=0.13, top=0.9)
        self._canvas, self._canvas_run = FigureCanvasAgg(figure), run
        self._axes = ax = figure.add_subplot()
        start = run.log["q"][0]
        self._view = (start[1] - 1.0, start[1] + 1.0), (start[2] - 0.5, start[2] + 1.0)
        for wall in run.options.environment:
            draw_wall(ax, wall, *self._view)
        ax.grid(True, alpha=0.3)
        self._drawn = []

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


def register_envs() -> None:
    """Register :data:`ENVIRONMENTS` with Gymnasium (done on import)."""
    for env_id, scenario in ENVIRONMENTS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=FlyparEnv, kwargs={"scenario": scenario})


register_envs()

__all__ = [
    "ACTIONS",
    "ENVIRONMENTS",
    "FRAME_SIZE",
    "OPTIONS",
    "SIMULATE_OPTIONS",
    "FlyparEnv",
    "register_envs",
]
