"""The Gymnasium environment: the closed loop of :func:`flypar.simulate`, a policy in it.

Registered by ``import flypar`` (:mod:`flypar.envs`). Each step holds an action for
``hold`` control periods of 1 ms; with the compiled engine on flypar's plant the step's
periods run in the kernel in one call (:class:`~flypar.envs.episode.KernelEpisode`),
otherwise on the Python loop around the engine's parts (the MuJoCo plant,
``engine="python"``, a controller or disturbance of one's own).

Action (8,), N, drone 1's rotors 1–4 then drone 2's:
    ``action="residual"`` (default): added to the cascade's rotor forces (a residual
    beyond ±``residual_limit`` is clipped to it); all zeros is the cascade itself, and the
    episode's log is then :func:`flypar.simulate`'s, bit for bit.
    ``action="rotor_forces"``: the rotor forces themselves; beyond the rotor limits the
    rotors clip them, as they clip the cascade's (the reward counts the clipped rotors).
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

import difflib
import inspect
import math

import gymnasium
import numpy as np
from gymnasium import spaces

from ..errors import InputError, SimulationError
from ..sim import Result, build_loop, simulate
from .episode import episode, observation_size
from .render import FRAME_SIZE, Frames

ACTIONS = ("residual", "rotor_forces")
#: The environment's own options; any other keyword is one of :func:`flypar.simulate`'s.
OPTIONS = ("scenario", "action", "hold", "residual_limit", "render_mode")
#: The keywords of :func:`flypar.simulate` an environment takes (all but these three).
SIMULATE_OPTIONS = tuple(
    name
    for name in inspect.signature(simulate).parameters
    if name not in ("scenario", "seed", "progress")
)


def check_options(simulate_options: dict) -> None:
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


def check_action_options(action: str, hold: int, residual_limit: float) -> None:
    """Refuse an unknown action kind, a hold that is not a positive count, a bad bound."""
    if action not in ACTIONS:
        raise InputError(f"action must be one of {ACTIONS}, got {action!r}")
    if isinstance(hold, bool) or not (isinstance(hold, int) and hold >= 1):
        raise InputError(f"hold must be a positive number of control periods, got {hold!r}")
    if not (math.isfinite(residual_limit) and residual_limit > 0):
        raise InputError(f"residual_limit must be a positive force (N), got {residual_limit!r}")


def action_space(action: str, residual_limit: float, params) -> spaces.Box:
    """The (8,) Box of an action (N): ±``residual_limit``, or the rotor limits."""
    if action == "residual":
        return spaces.Box(-residual_limit, residual_limit, (8,), np.float64)
    return spaces.Box(params.rotor_force_min, params.rotor_force_max, (8,), np.float64)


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
        ``disturbances``, ``engine``, ... Any other name is refused (:class:`~flypar.InputError`).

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
        check_options(simulate_options)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        check_action_options(action, hold, residual_limit)
        self.scenario, self.action_kind, self.hold = scenario, action, hold
        self.render_mode = render_mode
        # a frame per step is real time at the control rate over hold
        self.metadata = {**type(self).metadata, "render_fps": 1000.0 / hold}
        self.simulate_options = simulate_options
        loop = build_loop(scenario, seed=0, **simulate_options)  # checks the options once
        self.action_space = action_space(action, residual_limit, loop.robot.params)
        size = observation_size(loop.options.scenario)
        self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float64)
        self._episode = None
        self._frames = None

    # -- gymnasium ---------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        loop = build_loop(self.scenario, seed=int(seed), **self.simulate_options)
        self._episode = episode(loop, self.action_kind == "residual")
        self._frames = None
        return self._episode.start(), {"t": 0.0, "tick": 0}

    def step(self, action):
        if self._episode is None:
            raise InputError("the environment has no episode yet: call reset() first")
        try:
            u = np.asarray(action, dtype=float)
        except (TypeError, ValueError):
            u = None
        if u is None or u.shape != (8,) or not math.isfinite(u.sum()):  # NaN, inf: the sum
            what = "residuals added to the cascade's " if self.action_kind == "residual" else ""
            raise InputError(f"an action is 8 finite {what}rotor forces (N), got {action!r}")
        run = self._episode
        if run.over:
            raise SimulationError(
                f"the episode has ended (at t = {run.time():.3f} s): call reset() to start "
                "another; result() still gives this one",
                run.time(),
            )
        reward, terminated, truncated = run.act(u, self.hold)
        info = {"t": run.time(), "tick": run.k}
        if terminated or truncated:
            info["result"] = run.result()
        return run.observation(), reward, terminated, truncated, info

    @property
    def loop(self):
        """The episode's loop (:class:`~flypar.sim.loop.SimulationLoop`): its log so far, its
        plant, its robot. ``None`` before the first :meth:`reset`."""
        return None if self._episode is None else self._episode.loop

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
        if self._episode is None:
            raise InputError("the environment has no episode yet: call reset() first")
        return self._episode.result()

    def render(self) -> np.ndarray | None:
        """A frame (360, 480, 3) uint8 of the robot now, with ``render_mode="rgb_array"``.

        The plant's true q9 in the y–z plane (links, tool, drones as bars of their rotor
        span), the desired tool position (red cross), the walls shaded, the time in the
        title; the view is fixed around the start so that frames line up. ``None`` with
        ``render_mode=None``.
        """
        if self.render_mode is None:
            return None
        if self._episode is None:
            raise InputError("the environment has no episode yet: call reset() first")
        run = self._episode.loop
        if self._frames is None:
            title = f"flypar {self.scenario}"
            walls = run.options.environment
            self._frames = Frames(run.plant.robot, run.log["q"][0], walls, title)
        k = self._episode.k
        q9 = run.plant.paper_state()[0]
        return self._frames.frame(q9, run.log["q_p_desired"][k][:2], self._episode.time())


__all__ = ["ACTIONS", "FRAME_SIZE", "OPTIONS", "SIMULATE_OPTIONS", "FlyparEnv"]
