"""The options of a run as it used them, and the checks of their values."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..control.interaction import PushPlan
from ..control.trajectory import SQUARE_START
from ..errors import (
    InputError,
)
from ..world.contact import Wall
from ..world.disturbances import Disturbances
from ..world.sensors import ENCODER_COUNTS

SCENARIOS = ("stabilise", "square", "push", "flip", "ceiling")
#: The plants a run can fly on: flypar's (Pinocchio's constrained dynamics) or MuJoCo's.
PLANTS = ("pinocchio", "mujoco")
_ALIASES = {"stabilize": "stabilise"}
#: Default length of the stabilisation (s).
STABILISE_DURATION = 6.0
#: Time kept after the square's last edge by default (s).
SQUARE_TAIL = 1.0
#: Default bound on the effector's tracking error (m) beyond which a run counts as diverged.
DIVERGENCE_BOUND = 0.5
#: Largest measurement noise half-width accepted (m or rad).
NOISE_MAX = 0.1


@dataclass(frozen=True)
class SimulationOptions:
    """The options of :func:`simulate` (the CLI's flags), as the run used them."""

    scenario: str = "square"
    t_e: float | None = 3.0
    """The square's edge time (s); a trajectory of one's own: its edges' (None if unequal)."""
    noise: float = 1e-3
    seed: int = 0
    duration: float | None = None
    perturbation_compensation: bool = True
    encoder_counts: int | None = ENCODER_COUNTS
    dt: float = 1e-3
    divergence_bound: float = DIVERGENCE_BOUND
    requested_window: tuple[float, float] | None = None
    """The summary's window (s) asked for by the caller; ``None``: the trajectory's own
    (see :meth:`Result.window`)."""
    disturbance_observer: bool = True
    """Whether the estimator estimated, and the controller cancelled, the unexplained
    acceleration."""
    disturbances: Disturbances = field(default_factory=Disturbances)
    """The disturbances applied to the plant."""
    environment: tuple[Wall, ...] = ()
    """The walls the tool touches."""
    push: PushPlan | None = None
    """The push scenario's plan (``None`` for the other scenarios)."""
    interaction_mode: str = "force"
    """Force/position control mode in contact (:class:`~flypar.control.InteractionSettings`)."""
    force_sensor: bool = True
    """Whether the controller read a force sensor at the tool (runs with walls)."""
    plant: str = "pinocchio"
    """The simulator of the robot: flypar's Pinocchio plant, or MuJoCo (:data:`PLANTS`)."""
    engine: str = "compiled"
    """Who computed the loop: the compiled engine or the Python reference (:mod:`flypar.engine`)."""
    offboard: object | None = None
    """The autopilot mode (:class:`flypar.Offboard`) the run flew, or ``None``: the direct mode."""
    controller_differs: dict = field(default_factory=dict)
    """The controller's and the estimator's settings that differ from the defaults, by
    name (``gains.lateral``, ``estimator.disturbance_noise``, ...), as the summary keeps them."""


def check_seconds(name: str, value: float) -> float:
    """``value`` if it is a positive, finite time (s); else an InputError naming ``name``."""
    if isinstance(value, bool) or not (
        isinstance(value, (int, float, np.floating)) and np.isfinite(value) and value > 0
    ):
        raise InputError(f"{name} must be a positive number of seconds, got {value!r}")
    return float(value)


#: The longest run (s) flypar simulates at once: an hour is 3.6 million ticks at 1 kHz, and
#: its log alone about 3.5 GB (≈ 1 kB a tick).
MAX_DURATION = 3600.0


def check_duration(value: float) -> float:
    """``value`` if it is a positive time (s) of at most :data:`MAX_DURATION`."""
    seconds = check_seconds("duration", value)
    if seconds > MAX_DURATION:
        raise InputError(
            f"duration must be at most {MAX_DURATION:g} s (an hour of 1 kHz ticks, whose log "
            f"takes about 3.5 GB), got {value!r}: simulate a longer stretch in parts"
        )
    return seconds


#: The longest edge time (s) of the square: its 3 s of stabilisation, 4 edges and 1 s tail
#: within :data:`MAX_DURATION` (899 s).
LONGEST_EDGE = (MAX_DURATION - SQUARE_START - SQUARE_TAIL) / 4


def check_edge_time(t_e: float) -> float:
    """``t_e`` if it is a positive edge time (s) of at most :data:`LONGEST_EDGE`."""
    seconds = check_seconds("t_e", t_e)
    if seconds > LONGEST_EDGE:
        raise InputError(
            f"t_e = {t_e!r} s makes a run of {SQUARE_START + 4 * seconds + SQUARE_TAIL:g} s: "
            f"an edge may last at most {LONGEST_EDGE:g} s (the run at most {MAX_DURATION:g} s)"
        )
    return seconds


def check_motion_end(end: float) -> float:
    """``end`` (s), a trajectory's last motion, if it is at most :data:`MAX_DURATION`: the
    checks before a run sample the whole motion, whatever the run's own length."""
    if not (np.isfinite(end) and end <= MAX_DURATION):
        raise InputError(
            f"the trajectory moves until t = {end:g} s: at most {MAX_DURATION:g} s are "
            "simulated at once (the checks before the run sample all of its motion)"
        )
    return float(end)


def check_bound(value: float) -> float:
    """``value`` if it is a positive divergence bound (m)."""
    if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
        raise InputError(f"divergence_bound must be a positive length (m), got {value!r}")
    return float(value)


def check_seed(seed: int) -> int:
    """``seed`` if it is a non-negative integer (NumPy's generators take no other)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def check_noise(noise: float) -> float:
    """``noise`` if it is a measurement noise half-width in [0, :data:`NOISE_MAX`] (m or rad)."""
    if not (isinstance(noise, (int, float)) and np.isfinite(noise) and noise >= 0):
        raise InputError(f"noise must be a non-negative number (m or rad), got {noise!r}")
    if noise > NOISE_MAX:
        raise InputError(
            f"noise = {noise:g} (m or rad) is not a measurement noise: the half-width must be "
            f"at most {NOISE_MAX:g} (the paper studies up to 1e-2)"
        )
    return float(noise)
