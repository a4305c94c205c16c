"""The robustness cases: the square flown on a robot that is not the controller's model.

Each case of :data:`CASES` changes the plant (its parameters, or a disturbance)
and leaves the controller on the default model. :func:`robustness_table` flies
them with the disturbance estimation on and off (docs/robustness.md).
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..errors import DivergenceError
from ..robot.params import RobotParams
from ..world.disturbances import Disturbances


@dataclass(frozen=True)
class Case:
    """One way the plant differs from the model, and the effector RMS it must reach (mm)."""

    label: str
    plant: dict = dataclasses.field(default_factory=dict)
    """RobotParams fields of the plant that differ from the defaults."""
    disturbances: Disturbances = dataclasses.field(default_factory=Disturbances)
    target_mm: float | None = None
    """The effector RMS over the square it must stay under with the estimation on."""

    def plant_params(self, model: RobotParams | None = None) -> RobotParams | None:
        """The plant's parameters (``None``: the model's)."""
        model = RobotParams() if model is None else model
        if not self.plant:
            return None
        values = {}
        for name, change in self.plant.items():
            values[name] = change(getattr(model, name)) if callable(change) else change
        return dataclasses.replace(model, **values)


def _scale(factor: float):
    return lambda value: value * factor


#: The cases of docs/robustness.md, by name.
CASES: dict[str, Case] = {
    "nominal": Case("nothing", target_mm=0.6),
    "tool_light": Case("tool mass 0.4 kg", {"effector_mass": 0.4}, target_mm=2.0),
    "tool_heavy": Case("tool mass 0.6 kg", {"effector_mass": 0.6}, target_mm=2.0),
    "drones_light": Case("drone mass −5 %", {"drone_mass": _scale(0.95)}, target_mm=2.0),
    "drones_heavy": Case("drone mass +5 %", {"drone_mass": _scale(1.05)}, target_mm=2.0),
    "offset_short": Case("joint offset d = 0.19 m", {"joint_offset": 0.19}, target_mm=2.0),
    "offset_long": Case("joint offset d = 0.21 m", {"joint_offset": 0.21}, target_mm=2.0),
    "links_short": Case("link length −2 %", {"link_length": _scale(0.98)}, target_mm=1.0),
    "links_long": Case("link length +2 %", {"link_length": _scale(1.02)}, target_mm=1.0),
    "push": Case(
        "1 N at the tool along +y from 5 s",
        disturbances=Disturbances(tool_force=(0.0, 1.0, 0.0), tool_force_start=5.0),
        target_mm=3.0,
    ),
    "pickup": Case(
        "tool picks up 0.2 kg at 6 s",
        disturbances=Disturbances(tool_force=(0.0, 0.0, -0.2 * 9.81), tool_force_start=6.0),
        target_mm=3.0,
    ),
    "rotor_lag": Case(
        "rotor time constant 20 ms, the controller not told",
        {"rotor_time_constant": 0.02},
        target_mm=3.0,
    ),
    "delay": Case("2 ticks of measurement delay", disturbances=Disturbances(measurement_delay=2)),
    "wind": Case(
        "wind 0.3 N std, 0.5 s, on each drone",
        disturbances=Disturbances(wind_std=0.3, wind_correlation_time=0.5),
        target_mm=3.0,
    ),
}


def run_case(name: str, disturbance_observer: bool = True, **simulate_options) -> dict:
    """Fly the square (t_e = 3 s, noise ±1e-3, seed 0 unless overridden) on case ``name``.

    Returns the effector error over the square (``rms_mm``, ``max_mm``), whether the
    run completed, and the summary (or the partial run's, if it diverged).
    """
    from ..sim import simulate

    case = CASES[name]
    try:
        result = simulate(
            "square",
            plant_params=case.plant_params(),
            disturbances=case.disturbances,
            disturbance_observer=disturbance_observer,
            **simulate_options,
        )
        summary, completed = result.summary, True
    except DivergenceError as exc:
        summary = exc.result.summary if exc.result is not None else {}
        completed = False
        result = exc.result
    row = {
        "case": name,
        "label": case.label,
        "disturbance_observer": disturbance_observer,
        "completed": completed,
        "rms_mm": summary.get("effector_error_mm", {}).get("rms", float("nan")),
        "max_mm": summary.get("effector_error_mm", {}).get("max", float("nan")),
        "summary": summary,
    }
    if name == "push" and result is not None:
        row["recovery_s"] = recovery_time(result, case.disturbances.tool_force_start, 1e-3)
    return row


def recovery_time(result, since: float, bound: float) -> float:
    """Time (s) from ``since`` until the effector error, past its peak after ``since``,
    is back under ``bound`` (m): 0 if it never left, ``inf`` if it never returns."""
    after = np.flatnonzero(result.t >= since)
    errors = result.effector_error[after]
    if errors.max() < bound:
        return 0.0
    peak = int(np.argmax(errors))
    back = np.flatnonzero(errors[peak:] < bound)
    if len(back) == 0:
        return float("inf")
    return float(result.t[after[peak + back[0]]] - since)


def _run(arguments):
    name, observer = arguments
    return run_case(name, observer)


def robustness_table(
    names: list[str] | None = None, observer: tuple[bool, ...] = (True, False), processes: int = 2
) -> list[dict]:
    """:func:`run_case` for every case in ``names`` (all by default) and observer setting."""
    names = list(CASES) if names is None else names
    jobs = [(name, on) for name in names for on in observer]
    if processes <= 1:
        return [_run(job) for job in jobs]
    with ProcessPoolExecutor(processes) as pool:
        return list(pool.map(_run, jobs))


def markdown(rows: list[dict]) -> str:
    """The table of :func:`robustness_table` as Markdown: one line per case."""
    by_case: dict[str, dict] = {}
    for row in rows:
        by_case.setdefault(row["case"], {})[row["disturbance_observer"]] = row
    lines = [
        "| plant differs by | target (mm) | estimation on: RMS / max (mm) | off: RMS / max (mm) |",
        "| --- | --- | --- | --- |",
    ]

    def cell(row):
        if row is None:
            return "–"
        text = f"{row['rms_mm']:.3g} / {row['max_mm']:.3g}"
        return text if row["completed"] else f"diverged ({text} until then)"

    for name, runs in by_case.items():
        case = CASES[name]
        target = "completes" if case.target_mm is None else f"≤ {case.target_mm:g}"
        lines.append(
            f"| {case.label} | {target} | {cell(runs.get(True))} | {cell(runs.get(False))} |"
        )
    return "\n".join(lines)


__all__ = ["CASES", "Case", "markdown", "recovery_time", "robustness_table", "run_case"]
