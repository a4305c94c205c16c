"""Monte Carlo robustness sweeps: the square for each noise level and seed, in parallel.

The paper claims robustness "up to noise ±1e-2"; :func:`sweep` measures it. Runs go
to local processes by default, or to a Dask cluster given its scheduler address.
Every finished run is appended to ``runs.csv`` as it arrives, so an interrupted
sweep (Ctrl-C) keeps what it finished; the per-noise table is written as
``sweep.csv`` and ``sweep.md``, and ``sweep.png`` plots the error against the noise.
A sweep can draw each run's plant (``mismatch``) and its conditions (:class:`Conditions`:
the rotors' lag, the wind, the measurement delay, the noise) from the run's seed.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import socket
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import (
    DivergenceError,
    FlyparError,
    InputError,
    OutputError,
    ParameterError,
    SchedulerError,
)
from ..robot.params import RobotParams
from ..sim.output import SWEEP_FILES, prepare_folder
from ..validation import check_positive
from ..world.disturbances import Disturbances
from .sweep_tables import (
    CONDITION_COLUMNS,
    _save,
    _write_conditions,
    _write_table,
    aggregate,
    conditions_markdown,
    conditions_table,
    markdown,
    mismatch_figure,
)

if TYPE_CHECKING:
    from ..control.cascade import Gains

#: Columns of ``runs.csv``, one row per run.
RUN_FIELDS = (
    "noise",
    "seed",
    "t_e",
    "duration_s",
    "status",
    "effector_rms_mm",
    "effector_max_mm",
    "rotor_force_min_N",
    "rotor_force_max_N",
    "saturation_ticks",
    "wall_s",
    "window",
    "message",
)


#: Columns a sweep with :class:`Conditions` adds to ``runs.csv``: each run's plant and
#: model rotor time constants (s), wind std (N) and measurement delay (ticks); its noise is
#: the ``noise`` column.
CONDITION_FIELDS = tuple(CONDITION_COLUMNS)


@dataclass
class SweepResult:
    """The runs of a sweep and their table by noise level (or, with drawn conditions,
    :func:`~flypar.studies.sweep_tables.conditions_table`'s)."""

    runs: list[dict]
    table: list[dict]
    interrupted: bool = False
    paths: dict[str, Path] = field(default_factory=dict)
    skipped: int = 0
    """Runs found in ``runs.csv`` and not run again (``resume``)."""
    conditions: Conditions | None = None
    """What each run drew, if anything."""

    def markdown(self) -> str:
        """The table in Markdown, as ``sweep.md`` has it."""
        if self.conditions is None:
            return markdown(self.table, self.runs)
        c = self.conditions
        return conditions_markdown(self.table, self.runs, c.describe(), c.columns)


#: What a mismatch sweep leaves alone: the rotor limits (the actuator's, known), gravity,
#: and the rotors' lag (a sweep draws it with :class:`Conditions`, ``rotor_lag``).
NOT_MISMATCHED = ("rotor_force_min", "rotor_force_max", "rotor_time_constant", "gravity")
#: The physical parameters a mismatch sweep draws: every other field of RobotParams.
MISMATCHED = tuple(f.name for f in fields(RobotParams) if f.name not in NOT_MISMATCHED)
#: Largest mismatch fraction accepted: beyond, parameters can lose their meaning (d ≥ L).
MISMATCH_MAX = 0.5


def check_mismatch(mismatch: float) -> float:
    """``mismatch`` if it is a fraction in [0, :data:`MISMATCH_MAX`)."""
    if isinstance(mismatch, bool) or not isinstance(mismatch, (int, float)):
        raise ParameterError("mismatch", mismatch, "must be a number")
    if not (math.isfinite(mismatch) and 0.0 <= mismatch < MISMATCH_MAX):
        raise ParameterError(
            "mismatch", mismatch, f"must be a fraction in [0, {MISMATCH_MAX:g}), e.g. 0.1"
        )
    return float(mismatch)


def mismatched_params(model: RobotParams, mismatch: float, seed: int) -> RobotParams:
    """The plant of one mismatch run: every parameter of :data:`MISMATCHED` drawn uniformly
    within ±``mismatch`` (a fraction) of ``model``'s, seeded by ``seed``.

    Each principal moment of the drone's inertia is drawn on its own (off-diagonal
    terms are scaled with the geometric mean of their two moments' factors).
    """
    check_mismatch(mismatch)
    rng = np.random.default_rng([int(seed), 0x4D49534D])  # its own stream: "MISM"
    values = {}
    for name in MISMATCHED:
        if name == "drone_inertia":
            factors = 1.0 + rng.uniform(-mismatch, mismatch, 3)
            scale = np.sqrt(np.outer(factors, factors))
            values[name] = tuple(map(tuple, np.array(model.drone_inertia) * scale))
        else:
            values[name] = getattr(model, name) * (1.0 + rng.uniform(-mismatch, mismatch))
    return replace(model, **values)


def plant_columns(plant: RobotParams) -> dict[str, float]:
    """The drawn parameters of a mismatch run as ``runs.csv`` columns (``plant_<name>``)."""
    columns = {}
    for name in MISMATCHED:
        if name == "drone_inertia":
            for k, axis in enumerate("xyz"):
                columns[f"plant_drone_inertia_{axis}{axis}"] = plant.drone_inertia[k][k]
        else:
            columns[f"plant_{name}"] = getattr(plant, name)
    return columns


#: The stream of a run's drawn conditions ("COND"), one sub-stream per condition: the
#: measurement noise's, the wind's and a mismatch's draws are unchanged by it.
CONDITIONS_STREAM = 0x434F4E44


def _range(name: str, value: object, highest: float, unit: str, whole: bool = False):
    """``value`` as a range ``(low, high)`` within [0, ``highest``]: a pair, or one value
    (fixed: ``(value, value)``); ``None`` stays ``None``. Integers when ``whole``."""
    if value is None:
        return None
    kind = "whole numbers" if whole else "numbers"
    example = "(0, 3)" if whole else "(0.02, 0.05)"
    single = isinstance(value, (int, float, np.integer, np.floating))
    try:
        low, high = (value, value) if single else value
    except (TypeError, ValueError):
        low = high = None
    for bound in (low, high):
        if isinstance(bound, (bool, np.bool_)) or not isinstance(
            bound, (int, np.integer) if whole else (int, float, np.integer, np.floating)
        ):
            raise ParameterError(
                name,
                value,
                f"must be one value or a pair (low, high) of {kind} ({unit}), e.g. {example}",
            )
        if not math.isfinite(bound):
            raise ParameterError(name, value, f"must be finite ({unit})")
    if low > high:
        raise ParameterError(
            name, value, f"its low end {low:g} is above its high end {high:g}: give low, high"
        )
    if low < 0 or high > highest:
        limit = "" if math.isinf(highest) else f" and <= {highest:g}"
        raise ParameterError(name, value, f"must be >= 0{limit} ({unit})")
    convert = int if whole else float
    return convert(low), convert(high)


def _text(bounds: tuple[float, float], scale: float = 1.0) -> str:
    low, high = (scale * b for b in bounds)
    return f"{low:g}" if low == high else f"U({low:g}, {high:g})"


@dataclass(frozen=True)
class Conditions:
    """The conditions each run of a sweep draws from its seed: the rotors' lag, the wind,
    the measurement delay and the noise.

    A pair ``(low, high)`` is a uniform range (the delay's: whole ticks, both ends
    included), one value a fixed one; ``None`` leaves that condition to the sweep's other
    options (``params``, ``plant_params``, ``disturbances``, the noise levels). Each
    condition is drawn on a stream of its own seeded by the run's seed, so the measurement
    noise, the wind's own course and a mismatch's plant are those of the same seed without
    conditions, and setting one condition does not change another's draws.

    Raises
    ------
    ParameterError
        Naming the field: a range with low > high, a negative lag or wind, a delay that is
        not whole ticks, a noise outside [0, :data:`flypar.sim.options.NOISE_MAX`], a lag
        error outside [0, 1) or without ``rotor_lag``, a correlation time <= 0, unknown axes.

    Examples
    --------
    >>> lab_day = Conditions(rotor_lag=(0.02, 0.05), lag_error=0.2, wind=(0.0, 0.1),
    ...                      wind_axes="xyz", delay=(0, 3), noise=(1e-3, 3e-3))
    >>> drawn = lab_day.draw(seed=4)
    >>> 0.02 <= drawn["rotor_lag"] <= 0.05 and drawn["delay"] in (0, 1, 2, 3)
    True
    """

    rotor_lag: float | tuple[float, float] | None = None
    """The plant's rotor time constant (s, >= 0). It replaces the one of ``plant_params``
    (after a mismatch's draw) and of ``params``, the controller's model: the same lag, or
    with ``lag_error`` one off by up to that fraction."""
    lag_error: float = 0.0
    """The controller's model lag is the plant's × (1 + U(−lag_error, lag_error)), a
    fraction in [0, 1); 0: the controller knows the plant's lag exactly."""
    wind: float | tuple[float, float] | None = None
    """The wind's std on each drone, per axis (N, >= 0); ``disturbances`` must have none."""
    wind_time: float = 0.5
    """The wind's correlation time (s, > 0)."""
    wind_axes: str = "yz"
    """The world axes the wind blows along, as :attr:`Disturbances.wind_axes` (``"xyz"``: in
    3-D, as on a lab day)."""
    delay: int | tuple[int, int] | None = None
    """The measurement delay (whole ticks, >= 0); ``disturbances`` must have none."""
    noise: float | tuple[float, float] | None = None
    """The measurement noise half-width (m or rad); a sweep that draws it takes no noise
    levels (``noises=None``)."""

    def __post_init__(self) -> None:
        from ..sim.options import NOISE_MAX

        for name, highest, unit, whole in (
            ("rotor_lag", math.inf, "s", False),
            ("wind", math.inf, "N", False),
            ("delay", math.inf, "ticks", True),
            ("noise", NOISE_MAX, "m or rad", False),
        ):
            object.__setattr__(self, name, _range(name, getattr(self, name), highest, unit, whole))
        error = self.lag_error
        if isinstance(error, bool) or not isinstance(error, (int, float)):
            raise ParameterError("lag_error", error, "must be a number")
        if not (math.isfinite(error) and 0.0 <= error < 1.0):
            raise ParameterError("lag_error", error, "must be a fraction in [0, 1), e.g. 0.2")
        if error > 0 and self.rotor_lag is None:
            raise ParameterError(
                "lag_error",
                error,
                "is relative to the plant's drawn lag: give rotor_lag (--rotor-lag) too",
            )
        object.__setattr__(self, "lag_error", float(error))
        object.__setattr__(self, "wind_time", check_positive("wind_time", self.wind_time))
        Disturbances(wind_axes=self.wind_axes)  # names a bad "wind_axes"

    def draw(self, seed: int) -> dict[str, float | int]:
        """The conditions of the run of ``seed``, those that are set: ``rotor_lag`` (the
        plant's) and ``model_lag`` (the controller's) in s, ``wind`` (std, N), ``delay``
        (ticks), ``noise`` (m or rad). The same seed gives the same draws."""

        def stream(k: int) -> np.random.Generator:
            return np.random.default_rng([int(seed), CONDITIONS_STREAM, k])

        drawn: dict[str, float | int] = {}
        if self.rotor_lag is not None:
            lag = float(stream(0).uniform(*self.rotor_lag))
            error = float(stream(1).uniform(-self.lag_error, self.lag_error))
            drawn |= {"rotor_lag": lag, "model_lag": lag * (1.0 + error)}
        if self.wind is not None:
            drawn["wind"] = float(stream(2).uniform(*self.wind))
        if self.delay is not None:
            drawn["delay"] = int(stream(3).integers(*self.delay, endpoint=True))
        if self.noise is not None:
            drawn["noise"] = float(stream(4).uniform(*self.noise))
        return drawn

    @property
    def columns(self) -> tuple[str, ...]:
        """The :data:`CONDITION_FIELDS` this set draws (the table of runs shows them)."""
        set_ = {
            "plant_rotor_lag_s": self.rotor_lag is not None,
            "model_rotor_lag_s": self.lag_error > 0,
            "wind_std_N": self.wind is not None,
            "delay_ticks": self.delay is not None,
        }
        return tuple(name for name in CONDITION_FIELDS if set_[name])

    @property
    def varying(self) -> tuple[str, ...]:
        """The conditions drawn from a range (not fixed), as the keys of
        :data:`~flypar.studies.sweep_tables.PANELS`."""
        ranges = {
            "plant_rotor_lag_s": self.rotor_lag,
            "lag_error": (0.0, self.lag_error) if self.rotor_lag is not None else None,
            "wind_std_N": self.wind,
            "delay_ticks": self.delay,
            "noise": self.noise,
        }
        return tuple(k for k, r in ranges.items() if r is not None and r[0] < r[1])

    def describe(self) -> str:
        """The conditions in words, for the sweep's table."""
        parts = []
        if self.rotor_lag is not None:
            known = (
                f"the controller's model lag is the plant's × (1 + U(−{self.lag_error:g}, "
                f"{self.lag_error:g}))"
                if self.lag_error > 0
                else "known to the controller"
            )
            parts.append(f"plant rotor lag {_text(self.rotor_lag, 1e3)} ms, {known}")
        if self.wind is not None:
            parts.append(
                f"wind std {_text(self.wind)} N on each drone along {self.wind_axes}, "
                f"correlation time {self.wind_time:g} s"
            )
        if self.delay is not None:
            low, high = self.delay
            ticks = f"{low} ticks" if low == high else f"{low}–{high} ticks (uniform, whole)"
            parts.append(f"measurement delay {ticks}")
        if self.noise is not None:
            parts.append(f"noise {_text(self.noise)} (m or rad)")
        return "; ".join(parts) if parts else "none"


def run_one(
    noise: float | None,
    seed: int,
    t_e: float = 3.0,
    duration: float | None = None,
    params: dict | None = None,
    gains: dict | None = None,
    plant_params: dict | None = None,
    disturbances: dict | None = None,
    disturbance_observer: bool = True,
    mismatch: float = 0.0,
    conditions: dict | None = None,
    out_of_plane: bool = False,
) -> dict:
    """One square run; returns its row of ``runs.csv`` (never raises for a diverged run).

    With ``mismatch`` > 0 the plant's parameters are drawn around ``plant_params``
    (default: the controller's, ``params``; :func:`mismatched_params`, seeded by ``seed``)
    and the row keeps them. With ``conditions`` (a :class:`Conditions` as a dict) the run
    draws them (:meth:`Conditions.draw`, seeded by ``seed``; a drawn noise replaces
    ``noise``, which may then be ``None``), the plant's lag set after the mismatch's draw,
    and the row keeps the run's conditions (:data:`CONDITION_FIELDS`).
    """
    from ..control.cascade import Gains
    from ..control.presets import out_of_plane_settings
    from ..sim import simulate

    started = time.perf_counter()
    drawn = Conditions(**conditions).draw(seed) if conditions else {}
    noise = drawn.get("noise", noise)
    row = {"noise": noise, "seed": seed, "t_e": t_e}
    try:
        robot_params, plant, world = _run_setup(
            params, plant_params, disturbances, mismatch, seed, conditions, drawn, row
        )
        run_gains = Gains.from_dict(gains) if gains else None
        settings = out_of_plane_settings(run_gains) if out_of_plane else {"gains": run_gains}
        result = simulate(
            "square",
            params=robot_params,
            **settings,
            t_e=t_e,
            noise=noise,
            seed=seed,
            duration=duration,
            plant_params=plant,
            disturbances=world,
            disturbance_observer=disturbance_observer,
        )
        summary = result.summary
        row["status"] = "ok"
        row["message"] = ""
    except DivergenceError as exc:
        summary = exc.result.summary if exc.result is not None else None
        row["status"] = "diverged"
        row["message"] = str(exc)
    except FlyparError as exc:
        summary = None
        row["status"] = "error"
        row["message"] = str(exc)
    row["duration_s"] = summary["duration_s"] if summary is not None else math.nan
    row["window"] = _window_text(summary) if summary is not None else ""
    if summary is not None:
        row |= {
            "effector_rms_mm": summary["effector_error_mm"]["rms"],
            "effector_max_mm": summary["effector_error_mm"]["max"],
            "rotor_force_min_N": summary["rotor_force_range_N"][0],
            "rotor_force_max_N": summary["rotor_force_range_N"][1],
            "saturation_ticks": summary["saturation"]["ticks"],
        }
    else:
        row |= dict.fromkeys(
            ("effector_rms_mm", "effector_max_mm", "rotor_force_min_N", "rotor_force_max_N"),
            math.nan,
        ) | {"saturation_ticks": 0}
    row["wall_s"] = time.perf_counter() - started
    return row


def _run_setup(params, plant_params, disturbances, mismatch, seed, conditions, drawn, row):
    """A run's (params, plant_params, disturbances): the plant drawn (``mismatch``), then the
    ``drawn`` conditions applied; ``row`` gains the drawn plant and the run's conditions."""
    robot_params = RobotParams.from_dict(params) if params else RobotParams()
    plant = RobotParams.from_dict(plant_params) if plant_params else None
    world = Disturbances(**disturbances) if disturbances else None
    if mismatch > 0:
        plant = mismatched_params(plant or robot_params, mismatch, seed)
        row |= plant_columns(plant)
    if not conditions:
        return robot_params, plant, world
    if "rotor_lag" in drawn:
        plant = replace(plant or robot_params, rotor_time_constant=drawn["rotor_lag"])
        robot_params = replace(robot_params, rotor_time_constant=drawn["model_lag"])
    world = world or Disturbances()
    if "wind" in drawn:
        world = replace(
            world,
            wind_std=drawn["wind"],
            wind_correlation_time=conditions["wind_time"],
            wind_axes=conditions["wind_axes"],
        )
    if "delay" in drawn:
        world = replace(world, measurement_delay=drawn["delay"])
    row |= {
        "plant_rotor_lag_s": (plant or robot_params).rotor_time_constant,
        "model_rotor_lag_s": robot_params.rotor_time_constant,
        "wind_std_N": world.wind_std,
        "delay_ticks": world.measurement_delay,
    }
    return robot_params, plant, world


def _window_text(summary: dict) -> str:
    start, end = summary["window_s"]
    return f"{start:g}–{end:g} s: {summary['window_reason']}"


def read_runs(path: str | Path) -> list[dict]:
    """The rows of a ``runs.csv``, with numbers as numbers.

    Raises
    ------
    OutputError
        If the file lacks the columns of :data:`RUN_FIELDS`.
    """
    with Path(path).open(newline="") as handle:
        reader = csv.DictReader(handle)
        missing = set(RUN_FIELDS) - set(reader.fieldnames or ())
        if missing:
            raise OutputError(path, f"is not a flypar runs.csv: no column {sorted(missing)}")
        numbers = [
            key
            for key in reader.fieldnames or ()
            if key not in ("status", "message", "window")
            and (key in RUN_FIELDS or key in CONDITION_FIELDS or key.startswith("plant_"))
        ]
        rows = []
        for raw in reader:
            row = dict(raw)
            for key in numbers:
                row[key] = _number(row[key], key in ("seed", "saturation_ticks", "delay_ticks"))
            rows.append(row)
    return rows


def _number(text: str, whole: bool) -> float | int:
    """A ``runs.csv`` cell as a number; an empty one (a run that failed before its
    conditions were set) as NaN."""
    if text == "":
        return math.nan
    return int(text) if whole else float(text)


def check_scheduler(address: str, timeout: float = 2.0) -> None:
    """Refuse a Dask scheduler address that does not answer, before any run starts.

    Raises
    ------
    SchedulerError
        If ``address`` is not ``tcp://HOST:PORT`` or nothing listens there.
    """
    match = re.fullmatch(r"(?:tcp://)?\[?([^\]]+?)\]?:(\d+)", address.strip())
    if match is None:
        raise SchedulerError(f"scheduler address {address!r} is not tcp://HOST:PORT")
    host, port = match.group(1), int(match.group(2))
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise SchedulerError(
            f"no Dask scheduler answers at {address} ({exc.strerror or exc}); start one "
            "(`dask scheduler`) or drop --scheduler to run on local processes"
        ) from None


def sweep(
    noises: Sequence[float] | None,
    seeds: int | Sequence[int] = 20,
    *,
    t_e: float = 3.0,
    duration: float | None = None,
    params: RobotParams | None = None,
    gains: Gains | None = None,
    plant_params: RobotParams | None = None,
    disturbances: Disturbances | None = None,
    disturbance_observer: bool = True,
    mismatch: float = 0.0,
    conditions: Conditions | None = None,
    out_of_plane: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
) -> SweepResult:
    """Run the square for every noise level × seed, in parallel, and tabulate it.

    Parameters
    ----------
    noises : sequence of float, or None
        Noise half-widths (m or rad), each in [0, :data:`flypar.sim.options.NOISE_MAX`];
        ``None`` when ``conditions`` draws the noise (then one run per seed).
    seeds : int or sequence of int
        A count N (seeds 0 … N − 1) or the seeds themselves.
    t_e, duration, params, gains, plant_params, disturbances, disturbance_observer :
        As for :func:`flypar.simulate` (``duration`` shortens every run).
    mismatch : float
        A fraction in [0, 0.5): each run's plant draws every physical parameter
        (:data:`MISMATCHED`) uniformly within ±``mismatch`` of the plant's,
        ``plant_params`` (default: the controller's, ``params``), seeded by the run's
        seed; ``runs.csv`` keeps the drawn values (``plant_*`` columns) and
        ``mismatch.png`` plots the errors.
    conditions : Conditions, optional
        What each run draws from its seed besides: its plant's rotor lag (set after the
        mismatch's draw) and its controller's, its wind, measurement delay and noise.
        ``runs.csv`` keeps each run's (:data:`CONDITION_FIELDS`, and ``noise``),
        ``sweep.md`` lists them run by run under the table (with the worst run), and
        ``conditions.png`` plots the errors against those drawn from a range.
    out_of_plane : bool
        Fly every run with :func:`flypar.control.out_of_plane_settings` (the lateral
        loop cancelling the estimated x force; ``gains`` then replace its gains).
    workers : int, optional
        Local processes (default: the machine's cores). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://HOST:PORT``): the runs go to its cluster.
        It is checked before any run starts (:func:`check_scheduler`).
    out : path, optional
        Folder for ``runs.csv``, ``sweep.json`` (the sweep's options), ``sweep.csv``,
        ``sweep.md`` and ``sweep.png``. A folder that holds a sweep is refused
        unless ``resume`` or ``overwrite``.
    resume : bool
        Keep the runs already in ``out/runs.csv`` and run only the missing ones;
        the sweep's options must be those of the runs kept.
    overwrite : bool
        Replace the sweep in ``out``.
    progress : bool
        Show a progress bar.

    Returns
    -------
    SweepResult
        ``interrupted`` is True when Ctrl-C stopped it; the finished runs are kept.
    """
    _check_conditions(conditions, noises, disturbances)
    noises, seed_list = _check_sweep(noises, seeds, workers, resume, overwrite, out, scheduler)
    check_mismatch(mismatch)
    _check_square(t_e, params)
    config = {
        "t_e": t_e,
        "duration": duration,
        "params": asdict(params) if params is not None else None,
        "gains": asdict(gains) if gains is not None else None,
        "plant_params": asdict(plant_params) if plant_params is not None else None,
        "disturbances": (
            asdict(disturbances) if disturbances is not None and disturbances.any else None
        ),
        "disturbance_observer": bool(disturbance_observer),
        "mismatch": mismatch,
    }
    if conditions is not None:  # absent otherwise: sweeps without conditions resume as before
        config["conditions"] = asdict(conditions)
    if out_of_plane:  # likewise
        config["out_of_plane"] = True
    folder = None
    done: list[dict] = []
    if out is not None:
        folder = prepare_folder(
            out,
            overwrite=overwrite,
            markers=SWEEP_FILES,
            allow_existing=resume,
            remedy="choose another --out, pass --resume to run only its missing runs, or "
            "--overwrite to replace it",
        )
        done = _resumed_runs(folder, config) if resume else []
    drawn_noise = noises is None  # a run per seed, its noise drawn

    def key(r: dict) -> tuple:
        return (r["seed"],) if drawn_noise else (r["noise"], r["seed"])

    finished = {key(r) for r in done}
    tasks = [(n, s) for n in noises or [None] for s in seed_list]
    tasks = [t for t in tasks if (t[1:] if drawn_noise else t) not in finished]
    runs, interrupted = _run_all(tasks, config, folder, resume, workers, scheduler, progress)
    runs = sorted(done + runs, key=key)
    result = SweepResult(runs, [], interrupted, skipped=len(done), conditions=conditions)
    if conditions is not None:
        result.table = _write_drawn(runs, folder, conditions, result.paths)
    else:
        result.table = aggregate(runs)
        if folder is not None:
            result.paths = {"runs": folder / "runs.csv", **_write_table(result.table, runs, folder)}
    if folder is not None and mismatch > 0 and runs:
        result.paths["mismatch_plot"] = folder / "mismatch.png"
        _save(mismatch_figure(runs, mismatch), result.paths["mismatch_plot"])
    return result


def _write_drawn(
    runs: list[dict], folder: Path | None, conditions: Conditions, paths: dict[str, Path]
) -> list[dict]:
    """A conditions sweep's table, written with its figures to ``folder`` (``paths``
    gains them) when there is one."""
    noise_drawn = conditions.noise is not None
    if folder is None:
        return conditions_table(runs, noise_drawn)
    table, written = _write_conditions(
        runs, folder, conditions.describe(), conditions.columns, conditions.varying, noise_drawn
    )
    paths |= {"runs": folder / "runs.csv", **written}
    return table


def _check_conditions(conditions, noises, disturbances) -> None:
    """Refuse conditions that are not a :class:`Conditions`, or that another option sets."""
    if disturbances is not None and not isinstance(disturbances, Disturbances):
        raise InputError(
            f"disturbances must be a flypar.Disturbances, got {type(disturbances).__name__}"
        )
    if conditions is None:
        if noises is None:
            raise InputError("a sweep needs noise levels, or conditions that draw the noise")
        return
    if not isinstance(conditions, Conditions):
        raise InputError(
            f"conditions must be a flypar.studies.sweep.Conditions, got {type(conditions).__name__}"
        )
    if (conditions.noise is None) == (noises is None):
        raise InputError(
            "give noise levels or conditions.noise (drawn per run), one of them: "
            "noises=None with conditions.noise"
        )
    world = disturbances or Disturbances()
    for name, field_name, value in (
        ("wind", "wind_std", world.wind_std),
        ("delay", "measurement_delay", world.measurement_delay),
    ):
        if getattr(conditions, name) is not None and value != 0:
            raise InputError(
                f"conditions.{name} draws what disturbances.{field_name} = {value!r} sets: "
                "give one of them"
            )


def _check_sweep(noises, seeds, workers, resume, overwrite, out, scheduler):
    """The noise levels and seeds of a sweep, its options checked before any run."""
    from ..sim.options import check_noise

    if noises is not None:
        noises = [float(n) for n in noises]
        if not noises:
            raise InputError("a sweep needs at least one noise level")
        for n in noises:
            check_noise(n)
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    if not seed_list:
        raise InputError("a sweep needs at least one seed")
    if workers is not None and workers < 1:
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    if resume and (overwrite or out is None):
        raise InputError("resume needs an output folder, and excludes overwrite")
    if scheduler is not None:
        check_scheduler(scheduler)
    return noises, seed_list


def _check_square(t_e: float, params: RobotParams | None) -> None:
    """Refuse before any run a square that no run of the sweep flies: an edge time past the
    hour's, or one whose rolls have no exact solution for the controller's model (the
    refusal of ``flypar square``, docs/agility.md)."""
    from ..control.trajectory import SQUARE_START, square
    from ..engine import default_chain_forces
    from ..robot.model import Q_P, default_configuration
    from ..robot.robot import load_robot
    from ..sim.checks import check_rolls
    from ..sim.options import check_edge_time

    robot = load_robot(params)
    trajectory = square(default_configuration()[list(Q_P)], check_edge_time(t_e), SQUARE_START)
    check_rolls(robot, trajectory, default_chain_forces(robot))


def _runs_writer(folder: Path | None, config: dict, resume: bool):
    """``runs.csv``, open to append each finished run (and ``sweep.json``), or (None, None)."""
    if folder is None:
        return None, None
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sweep.json").write_text(json.dumps(config, indent=2) + "\n")
    appending = resume and (folder / "runs.csv").exists()
    handle = (folder / "runs.csv").open("a" if appending else "w", newline="")
    mismatched = tuple(plant_columns(RobotParams())) if config["mismatch"] > 0 else ()
    drawn = CONDITION_FIELDS if config.get("conditions") is not None else ()
    writer = csv.DictWriter(handle, fieldnames=RUN_FIELDS + drawn + mismatched)
    if not appending:
        writer.writeheader()
    return handle, writer


def _run_all(tasks, config, folder, resume, workers, scheduler, progress):
    """Run every (noise, seed) of ``tasks`` on local processes or a Dask cluster, appending
    each finished run to ``runs.csv``; (the runs, whether Ctrl-C stopped it)."""
    runs_file, writer = _runs_writer(folder, config, resume)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(tasks), desc="sweep", unit="run")
    runs: list[dict] = []
    interrupted = False
    client = pool = None
    arguments = tuple(
        config[k] for k in ("t_e", "duration", "params", "gains", "plant_params", "disturbances")
    ) + (
        config["disturbance_observer"],
        config["mismatch"],
        config.get("conditions"),
        config.get("out_of_plane", False),
    )
    try:
        if not tasks:
            completed = []
        elif scheduler is not None:
            from dask.distributed import Client
            from dask.distributed import as_completed as dask_completed

            client = Client(scheduler, timeout="10s")
            futures = [client.submit(run_one, n, s, *arguments, pure=False) for n, s in tasks]
            completed = dask_completed(futures)
        else:
            pool = ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1)
            futures = [pool.submit(run_one, n, s, *arguments) for n, s in tasks]
            completed = as_completed(futures)
        for future in completed:
            row = future.result()
            runs.append(row)
            if writer is not None:
                writer.writerow(row)
                runs_file.flush()
            if bar is not None:
                bar.update(1)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        if pool is not None:
            pool.shutdown(wait=not interrupted, cancel_futures=True)
        if client is not None:
            client.close()
        if runs_file is not None:
            runs_file.close()
    return runs, interrupted


def _resumed_runs(folder: Path, config: dict) -> list[dict]:
    """The runs of ``folder/runs.csv``, if the sweep there had the options ``config``."""
    runs_path = folder / "runs.csv"
    if not runs_path.exists():
        return []
    saved_path = folder / "sweep.json"
    if saved_path.exists():
        saved = json.loads(saved_path.read_text())
        asked = json.loads(json.dumps(config))  # as it would be saved (tuples become lists)
        if saved != asked:
            changed = sorted(k for k in asked if saved.get(k) != asked[k])
            raise OutputError(
                folder,
                f"holds a sweep with other options ({', '.join(changed)}); resume it with "
                "the same options, or choose another --out",
            )
    return read_runs(runs_path)
