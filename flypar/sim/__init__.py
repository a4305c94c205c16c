"""One run: its options, the loop at 1 kHz, its scenarios, its result and summary, the checks.

``options`` (what a run was asked) → ``checks`` (refused before it starts) →
``scenarios`` (:func:`build_loop`, :func:`simulate`: the parts of a run assembled) →
``loop`` (:class:`SimulationLoop`, :class:`CompiledLoop`: one control period a step) →
``log``, ``result`` (:class:`Result`, saved by ``output``'s rules) → ``summary``.
"""

from ..errors import SimulationError
from .log import LOG_COLUMNS
from .loop import CompiledLoop, SimulationLoop
from .options import SCENARIOS, SimulationOptions, check_noise
from .result import Result
from .scenarios import build_loop, make_trajectory, simulate
from .summary import failure_cause, push_summary, rotor_name, summarize, summary_table

__all__ = [
    "LOG_COLUMNS",
    "CompiledLoop",
    "Result",
    "SCENARIOS",
    "SimulationError",
    "SimulationLoop",
    "SimulationOptions",
    "build_loop",
    "check_noise",
    "failure_cause",
    "make_trajectory",
    "push_summary",
    "rotor_name",
    "simulate",
    "summarize",
    "summary_table",
]
