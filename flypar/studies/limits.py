"""The robot's limits on the square, written down: the heaviest tool it carries and the
fastest edge time it flies, with the paper's chain shapes and with planned ones.

Each is a bisection on a question answered before any run, from the open-loop inverse
dynamics along the square (:mod:`flypar.planning.inverse`) with the drones' exact rolls:

* the paper's shapes carry a tool when every rotor force of that inverse lies within the
  rotor limits less ``rotor_margin``, and the rolls exist (every reversal ratio < 1);
* planned shapes carry it when :func:`flypar.plan` finds shapes that do (its own margins);
* an edge time is flyable under the same two conditions.

The closed loop adds its feedback on top of the open-loop forces (measured: 0.7–0.9 N at
the default noise, docs/agility.md), which ``rotor_margin`` keeps room for.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

from ..control.rolls import reversals_of, worst_reversal
from ..control.trajectory import SQUARE_START, square
from ..errors import FlyparError, InputError
from ..planning import DemandEvaluator, PlanLimits, plan
from ..robot.model import default_configuration
from ..robot.params import RobotParams
from ..robot.robot import load_robot


@dataclass(frozen=True)
class SquareLimits:
    """The square's limits for one robot (``None``: not found within the search range)."""

    heaviest_tool_paper: float | None
    """kg, the paper's shapes, at ``t_e``."""
    heaviest_tool_planned: float | None
    """kg, planned shapes, at ``t_e``."""
    fastest_paper: float | None
    """s, the shortest edge time of the paper's shapes."""
    fastest_planned: float | None
    """s, the shortest edge time of planned shapes (None when not searched)."""
    t_e: float
    rotor_margin: float
    searched_fastest_planned: bool = True
    """Whether the planned shapes' fastest edge time was searched (not with ``--quick``)."""

    def lines(self) -> list[str]:
        """The report, one line each."""

        def show(value, unit):
            return "not found in the range" if value is None else f"{value:.3f} {unit}"

        return [
            f"heaviest tool at t_e = {self.t_e:g} s (rotors within their limits less "
            f"{self.rotor_margin:g} N): the paper's shapes {show(self.heaviest_tool_paper, 'kg')}, "
            f"planned {show(self.heaviest_tool_planned, 'kg')}",
            f"fastest edge time (the rolls exist, rotors within their limits): the paper's "
            f"shapes {show(self.fastest_paper, 's')}, planned "
            + (
                show(self.fastest_planned, "s")
                if self.searched_fastest_planned
                else "not searched (--quick)"
            ),
        ]


def paper_square_flies(params: RobotParams, t_e: float, rotor_margin: float) -> bool:
    """Whether the paper's square at ``t_e`` keeps every rotor force of its open-loop inverse
    within the limits less ``rotor_margin`` and has its rolls (every reversal ratio < 1)."""
    robot = load_robot(params)
    trajectory = square(default_configuration()[[1, 2, 5, 6]], t_e, SQUARE_START)
    evaluator = DemandEvaluator(robot)
    worst = worst_reversal(reversals_of(robot, trajectory, evaluator.chain_forces))
    if worst is not None and worst.ratio >= 1.0:
        return False
    forces = evaluator(trajectory, dt=min(0.01, t_e / 100.0)).rotor_forces
    low, high = params.rotor_force_min + rotor_margin, params.rotor_force_max - rotor_margin
    return bool(forces.min() >= low and forces.max() <= high)


def planned_square_flies(params: RobotParams, t_e: float, limits: PlanLimits, **options) -> bool:
    """Whether :func:`flypar.plan` finds shapes for the square at ``t_e``."""
    try:
        plan(robot=load_robot(params), t_e=t_e, limits=limits, **options)
    except FlyparError:
        return False
    return True


def bisect(
    flies: Callable[[float], bool], good: float, bad: float, tolerance: float
) -> float | None:
    """The value nearest ``bad`` (to ``tolerance``) between ``good`` and ``bad`` at which
    ``flies`` still holds, or None when it does not hold at ``good``."""
    if not flies(good):
        return None
    if flies(bad):
        return bad
    while abs(bad - good) > tolerance:
        middle = 0.5 * (good + bad)
        good, bad = (middle, bad) if flies(middle) else (good, middle)
    return good


def square_limits(
    params: RobotParams | None = None,
    t_e: float = 3.0,
    rotor_margin: float = 1.0,
    mass_range: tuple[float, float] = (0.1, 3.0),
    time_range: tuple[float, float] = (0.9, 3.0),
    tolerance: tuple[float, float] = (0.02, 0.01),
    planned_fastest: bool = True,
    progress: Callable[[str], None] | None = None,
) -> SquareLimits:
    """The :class:`SquareLimits` of ``params`` (default: docs/model.md's): the tool mass by
    bisection in ``mass_range`` (kg) to ``tolerance[0]``, the edge time in ``time_range``
    (s) to ``tolerance[1]``. ``planned_fastest`` False skips the slowest search (a plan with
    mid-edge bumps per step). ``progress``, if given, receives a line per step."""
    params = RobotParams() if params is None else params
    half_range = 0.5 * (params.rotor_force_max - params.rotor_force_min)
    if not (0.0 <= rotor_margin < half_range):
        raise InputError(
            f"rotor_margin = {rotor_margin:g} N leaves no force within the rotors' "
            f"[{params.rotor_force_min:g}, {params.rotor_force_max:g}] N: it must be at least 0 "
            f"and below {half_range:g} N"
        )
    limits = PlanLimits(rotor_margin=rotor_margin)

    def told(question: str, unit: str, flies: Callable[[float], bool]):
        def step(value: float) -> bool:
            answer = flies(value)
            if progress is not None:
                progress(f"  {question} {value:.3f} {unit}: {'yes' if answer else 'no'}")
            return answer

        return step

    def with_tool(mass: float) -> RobotParams:
        return replace(params, effector_mass=mass)

    low, high = mass_range
    heaviest_paper = bisect(
        told("the paper's shapes carry", "kg",
             lambda m: paper_square_flies(with_tool(m), t_e, rotor_margin)),
        low, high, tolerance[0],
    )  # fmt: skip
    heaviest_planned = bisect(
        told("planned shapes carry", "kg",
             lambda m: planned_square_flies(with_tool(m), t_e, limits, shaped=True)),
        low, high, tolerance[0],
    )  # fmt: skip
    slow, fast = time_range[1], time_range[0]
    fastest_paper = bisect(
        told("the paper's shapes fly t_e =", "s", lambda t: paper_square_flies(params, t, 0.0)),
        slow, fast, tolerance[1],
    )  # fmt: skip
    fastest_planned = None
    if planned_fastest:
        relaxed = PlanLimits(rotor_margin=0.0)
        fastest_planned = bisect(
            told("planned shapes fly t_e =", "s",
                 lambda t: planned_square_flies(params, t, relaxed, shaped=True, polish=False)),
            slow, fast, tolerance[1],
        )  # fmt: skip
    return SquareLimits(
        heaviest_paper,
        heaviest_planned,
        fastest_paper,
        fastest_planned,
        t_e,
        rotor_margin,
        planned_fastest,
    )


__all__ = ["SquareLimits", "bisect", "paper_square_flies", "planned_square_flies", "square_limits"]
