"""One run: its options, the loop at 1 kHz, its scenarios, its result and summary, the checks.

``options`` (what a run was asked) → ``checks`` (refused before it starts) → ``parts``
(:class:`Run` from a :class:`Task`, a :class:`Vehicle`, a :class:`World` and the
sensors) → ``scenarios`` (:func:`simulate`, :func:`build_loop`: the same by keywords) →
``loop`` (:class:`SimulationLoop`, :class:`CompiledLoop`: one control period a step) →
``log``, ``result`` (:class:`Result`, saved by ``output``'s rules) → ``summary``.
"""

from ..errors import SimulationError
from .log import LOG_COLUMNS
from .loop import CompiledLoop, SimulationLoop
from .options import SCENARIOS, SimulationOptions, check_noise
from .parts import (
    Flip,
    Follow,
    Push,
    Run,
    Square,
    Stabilise,
    Task,
    Vehicle,
    World,
    offboard_controller,
)
from .result import Result
from .scenarios import build_loop, run_from, simulate
from .summary import failure_cause, push_summary, rotor_name, summarize, summary_table

__all__ = [
    "LOG_COLUMNS",
    "CompiledLoop",
    "Result",
    "SCENARIOS",
    "SimulationError",
    "SimulationLoop",
    "SimulationOptions",
    "Flip",
    "Follow",
    "Push",
    "Run",
    "Square",
    "Stabilise",
    "Task",
    "Vehicle",
    "World",
    "build_loop",
    "offboard_controller",
    "run_from",
    "check_noise",
    "failure_cause",
    "push_summary",
    "rotor_name",
    "simulate",
    "summarize",
    "summary_table",
]
