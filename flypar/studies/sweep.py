"""Monte Carlo robustness sweeps: the square for each noise level and seed, in parallel.

The paper claims robustness "up to noise ±1e-2"; :func:`sweep` measures it. Runs go
to local processes by default, or to a Dask cluster given its scheduler address.
Every finished run is appended to ``runs.csv`` as it arrives, so an interrupted
sweep (Ctrl-C) keeps what it finished; the per-noise table is written as
``sweep.csv`` and ``sweep.md``, and ``sweep.png`` plots the error against the noise.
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
from ..world.disturbances import Disturbances
from .sweep_tables import _save, _write_table, aggregate, mismatch_figure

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


@dataclass
class SweepResult:
    """The runs of a sweep and their table by noise level."""

    runs: list[dict]
    table: list[dict]
    interrupted: bool = False
    paths: dict[str, Path] = field(default_factory=dict)
    skipped: int = 0
    """Runs found in ``runs.csv`` and not run again (``resume``)."""


#: What a mismatch sweep leaves alone: the rotor limits (the actuator's, known) and gravity.
NOT_MISMATCHED = ("rotor_force_min", "rotor_force_max", "gravity")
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


def run_one(
    noise: float,
    seed: int,
    t_e: float = 3.0,
    duration: float | None = None,
    params: dict | None = None,
    gains: dict | None = None,
    plant_params: dict | None = None,
    disturbances: dict | None = None,
    disturbance_observer: bool = True,
    mismatch: float = 0.0,
) -> dict:
    """One square run; returns its row of ``runs.csv`` (never raises for a diverged run).

    With ``mismatch`` > 0 the plant's parameters are drawn around ``plant_params``
    (default: the controller's, ``params``; :func:`mismatched_params`, seeded by ``seed``)
    and the row keeps them.
    """
    from ..control.cascade import Gains
    from ..sim import simulate

    started = time.perf_counter()
    row = {"noise": noise, "seed": seed, "t_e": t_e}
    robot_params = RobotParams.from_dict(params) if params else RobotParams()
    plant = RobotParams.from_dict(plant_params) if plant_params else None
    try:
        if mismatch > 0:
            plant = mismatched_params(plant or robot_params, mismatch, seed)
            row |= plant_columns(plant)
        result = simulate(
            "square",
            params=robot_params,
            gains=Gains.from_dict(gains) if gains else None,
            t_e=t_e,
            noise=noise,
            seed=seed,
            duration=duration,
            plant_params=plant,
            disturbances=Disturbances(**disturbances) if disturbances else None,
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
        rows = []
        for raw in reader:
            row = dict(raw)
            for key in RUN_FIELDS:
                if key in ("status", "message", "window"):
                    continue
                row[key] = int(row[key]) if key in ("seed", "saturation_ticks") else float(row[key])
            rows.append(row)
    return rows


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
    noises: Sequence[float],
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
    noises : sequence of float
        Noise half-widths (m or rad), each in [0, :data:`flypar.sim.options.NOISE_MAX`].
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
    noises, seed_list = _check_sweep(noises, seeds, workers, resume, overwrite, out, scheduler)
    check_mismatch(mismatch)
    if disturbances is not None and not isinstance(disturbances, Disturbances):
        raise InputError(
            f"disturbances must be a flypar.Disturbances, got {type(disturbances).__name__}"
        )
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
    finished = {(r["noise"], r["seed"]) for r in done}
    tasks = [(n, s) for n in noises for s in seed_list if (n, s) not in finished]
    runs, interrupted = _run_all(tasks, config, folder, resume, workers, scheduler, progress)
    runs = sorted(done + runs, key=lambda r: (r["noise"], r["seed"]))
    result = SweepResult(runs, aggregate(runs), interrupted, skipped=len(done))
    if folder is not None:
        result.paths = {"runs": folder / "runs.csv", **_write_table(result.table, runs, folder)}
        if mismatch > 0 and runs:
            result.paths["mismatch_plot"] = folder / "mismatch.png"
            _save(mismatch_figure(runs, mismatch), result.paths["mismatch_plot"])
    return result


def _check_sweep(noises, seeds, workers, resume, overwrite, out, scheduler):
    """The noise levels and seeds of a sweep, its options checked before any run."""
    from ..sim.options import check_noise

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


def _runs_writer(folder: Path | None, config: dict, resume: bool):
    """``runs.csv``, open to append each finished run (and ``sweep.json``), or (None, None)."""
    if folder is None:
        return None, None
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sweep.json").write_text(json.dumps(config, indent=2) + "\n")
    appending = resume and (folder / "runs.csv").exists()
    handle = (folder / "runs.csv").open("a" if appending else "w", newline="")
    mismatched = tuple(plant_columns(RobotParams())) if config["mismatch"] > 0 else ()
    writer = csv.DictWriter(handle, fieldnames=RUN_FIELDS + mismatched)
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
    ) + (config["disturbance_observer"], config["mismatch"])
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
