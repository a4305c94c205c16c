"""Monte Carlo robustness sweeps: the square for each noise level and seed, in parallel.

The paper claims robustness "up to noise ±1e-2"; :func:`sweep` measures it. Runs go
to local processes by default, or to a Dask cluster given its scheduler address.
Every finished run is appended to ``runs.csv`` as it arrives, so an interrupted
sweep (Ctrl-C) keeps what it finished; the per-noise table is written as
``sweep.csv`` and ``sweep.md``, and ``sweep.png`` plots the error against the noise.
"""

from __future__ import annotations

import csv
import math
import os
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .errors import DivergenceError, FlyparError, InputError
from .params import RobotParams

#: Columns of ``runs.csv``, one row per run.
RUN_FIELDS = (
    "noise",
    "seed",
    "t_e",
    "status",
    "effector_rms_mm",
    "effector_max_mm",
    "rotor_force_min_N",
    "rotor_force_max_N",
    "saturation_ticks",
    "wall_s",
    "message",
)


@dataclass
class SweepResult:
    """The runs of a sweep and their table by noise level."""

    runs: list[dict]
    table: list[dict]
    interrupted: bool = False
    paths: dict[str, Path] = field(default_factory=dict)


def run_one(
    noise: float,
    seed: int,
    t_e: float = 3.0,
    duration: float | None = None,
    params: dict | None = None,
) -> dict:
    """One square run; returns its row of ``runs.csv`` (never raises for a diverged run)."""
    from .sim import simulate

    started = time.perf_counter()
    row = {"noise": noise, "seed": seed, "t_e": t_e}
    robot_params = RobotParams.from_dict(params) if params else None
    try:
        summary = simulate(
            "square", params=robot_params, t_e=t_e, noise=noise, seed=seed, duration=duration
        ).summary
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


def aggregate(runs: Iterable[dict]) -> list[dict]:
    """The table by noise level: success rate, error mean ± std (successful runs), forces."""
    table = []
    runs = list(runs)
    for noise in sorted({r["noise"] for r in runs}):
        group = [r for r in runs if r["noise"] == noise]
        ok = [r for r in group if r["status"] == "ok"]

        def mean_std(key, rows=ok):
            values = np.array([r[key] for r in rows], dtype=float)
            if values.size == 0:
                return math.nan, math.nan
            return float(values.mean()), float(values.std(ddof=1) if values.size > 1 else 0.0)

        rms, rms_std = mean_std("effector_rms_mm")
        peak, peak_std = mean_std("effector_max_mm")
        forces_lo = [r["rotor_force_min_N"] for r in ok]
        forces_hi = [r["rotor_force_max_N"] for r in ok]
        table.append(
            {
                "noise": noise,
                "runs": len(group),
                "succeeded": len(ok),
                "success_rate": len(ok) / len(group),
                "effector_rms_mm_mean": rms,
                "effector_rms_mm_std": rms_std,
                "effector_max_mm_mean": peak,
                "effector_max_mm_std": peak_std,
                "rotor_force_min_N": min(forces_lo) if ok else math.nan,
                "rotor_force_max_N": max(forces_hi) if ok else math.nan,
                "saturation_ticks": int(sum(r["saturation_ticks"] for r in group)),
            }
        )
    return table


def markdown(table: Sequence[dict]) -> str:
    """The sweep's table in Markdown."""
    lines = [
        "| noise | success | effector RMS (mm) | effector max (mm) | rotor forces (N) "
        "| clipped ticks |",
        "| ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for row in table:
        lines.append(
            f"| {row['noise']:g} | {row['succeeded']}/{row['runs']} "
            f"| {row['effector_rms_mm_mean']:.3f} ± {row['effector_rms_mm_std']:.3f} "
            f"| {row['effector_max_mm_mean']:.3f} ± {row['effector_max_mm_std']:.3f} "
            f"| {row['rotor_force_min_N']:.2f} – {row['rotor_force_max_N']:.2f} "
            f"| {row['saturation_ticks']} |"
        )
    return "\n".join(lines) + "\n"


def _plot(table: Sequence[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    noise = [r["noise"] for r in table]
    fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    for key, label, style in (("rms", "RMS", "o-"), ("max", "max", "s--")):
        ax.errorbar(
            noise,
            [r[f"effector_{key}_mm_mean"] for r in table],
            yerr=[r[f"effector_{key}_mm_std"] for r in table],
            fmt=style,
            capsize=3,
            label=f"effector error, {label} (mean ± std)",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("measurement noise half-width (m or rad)")
    ax.set_ylabel("effector position error (mm)")
    ax.set_title("square tracking against measurement noise")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _write_table(table: Sequence[dict], out: Path) -> dict[str, Path]:
    paths = {"table_csv": out / "sweep.csv", "table_md": out / "sweep.md"}
    with paths["table_csv"].open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(table[0]) if table else ["noise"])
        writer.writeheader()
        writer.writerows(table)
    paths["table_md"].write_text(markdown(table))
    if table:
        paths["plot"] = out / "sweep.png"
        _plot(table, paths["plot"])
    return paths


def sweep(
    noises: Sequence[float],
    seeds: int | Sequence[int] = 20,
    *,
    t_e: float = 3.0,
    duration: float | None = None,
    params: RobotParams | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    out: str | Path | None = None,
    progress: bool = True,
) -> SweepResult:
    """Run the square for every noise level × seed, in parallel, and tabulate it.

    Parameters
    ----------
    noises : sequence of float
        Noise half-widths (m or rad).
    seeds : int or sequence of int
        A count N (seeds 0 … N − 1) or the seeds themselves.
    t_e, duration, params :
        As for :func:`flypar.simulate` (``duration`` shortens every run).
    workers : int, optional
        Local processes (default: the machine's cores). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://HOST:PORT``): the runs go to its cluster.
    out : path, optional
        Folder for ``runs.csv``, ``sweep.csv``, ``sweep.md`` and ``sweep.png``.
    progress : bool
        Show a progress bar.

    Returns
    -------
    SweepResult
        ``interrupted`` is True when Ctrl-C stopped it; the finished runs are kept.
    """
    noises = [float(n) for n in noises]
    if not noises or any(not (math.isfinite(n) and n >= 0) for n in noises):
        raise InputError(f"noise levels must be non-negative numbers, got {noises!r}")
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    if not seed_list:
        raise InputError("a sweep needs at least one seed")
    if workers is not None and workers < 1:
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    param_dict = asdict(params) if params is not None else None
    tasks = [(n, s) for n in noises for s in seed_list]
    folder = Path(out) if out is not None else None
    runs_file = None
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        runs_file = (folder / "runs.csv").open("w", newline="")
        writer = csv.DictWriter(runs_file, fieldnames=RUN_FIELDS)
        writer.writeheader()
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(tasks), desc="sweep", unit="run")
    runs: list[dict] = []
    interrupted = False
    client = pool = None
    try:
        if scheduler is not None:
            from dask.distributed import Client
            from dask.distributed import as_completed as dask_completed

            client = Client(scheduler, timeout="10s")
            futures = [
                client.submit(run_one, n, s, t_e, duration, param_dict, pure=False)
                for n, s in tasks
            ]
            completed = dask_completed(futures)
        else:
            pool = ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1)
            futures = [pool.submit(run_one, n, s, t_e, duration, param_dict) for n, s in tasks]
            completed = as_completed(futures)
        for future in completed:
            row = future.result()
            runs.append(row)
            if runs_file is not None:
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
    runs.sort(key=lambda r: (r["noise"], r["seed"]))
    result = SweepResult(runs, aggregate(runs), interrupted)
    if folder is not None:
        result.paths = {"runs": folder / "runs.csv", **_write_table(result.table, folder)}
    return result
