"""A sweep's table by noise level, its Markdown and its figures (error against noise, mismatch);
for a sweep that draws each run's conditions, the table of its runs and their conditions."""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from ..robot.params import RobotParams
from ..viz.plots import pyplot


def aggregate(runs: Iterable[dict]) -> list[dict]:
    """The table by noise level: its success rate, and over its successful runs the error's
    mean ± std, the commanded rotor forces' range and the clipped ticks (their sum).

    A run that diverged or failed has no part in the errors, forces or ticks: its log
    stops early (its window is not the scenario's) and ends in the divergence.
    """
    runs = list(runs)
    return [
        {"noise": noise, **_summary([r for r in runs if r["noise"] == noise])}
        for noise in sorted({r["noise"] for r in runs})
    ]


def _summary(group: Sequence[dict]) -> dict:
    """:func:`aggregate`'s row of one group of runs, without its noise level."""
    ok = [r for r in group if r["status"] == "ok"]

    def mean_std(key):
        values = np.array([r[key] for r in ok], dtype=float)
        if values.size == 0:
            return math.nan, math.nan
        return float(values.mean()), float(values.std(ddof=1) if values.size > 1 else 0.0)

    rms, rms_std = mean_std("effector_rms_mm")
    peak, peak_std = mean_std("effector_max_mm")
    return {
        "runs": len(group),
        "succeeded": len(ok),
        "success_rate": len(ok) / len(group),
        "effector_rms_mm_mean": rms,
        "effector_rms_mm_std": rms_std,
        "effector_max_mm_mean": peak,
        "effector_max_mm_std": peak_std,
        "rotor_force_min_N": min(r["rotor_force_min_N"] for r in ok) if ok else math.nan,
        "rotor_force_max_N": max(r["rotor_force_max_N"] for r in ok) if ok else math.nan,
        "saturation_ticks": int(sum(r["saturation_ticks"] for r in ok)),
    }


def markdown(table: Sequence[dict], runs: Sequence[dict] = ()) -> str:
    """The sweep's table in Markdown; with ``runs``, a footer saying what the table is over:
    the successful runs' window once, then how many runs diverged or failed, and when."""
    lines = [
        "| noise | success | effector RMS (mm) | effector max (mm) | rotor forces (N) "
        "| clipped ticks |",
        "| ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for row in table:
        if row["succeeded"] == 0:
            lines.append(f"| {row['noise']:g} | 0/{row['runs']} | no successful run | — | — | — |")
            continue
        lines.append(
            f"| {row['noise']:g} | {row['succeeded']}/{row['runs']} "
            f"| {row['effector_rms_mm_mean']:.3f} ± {row['effector_rms_mm_std']:.3f} "
            f"| {row['effector_max_mm_mean']:.3f} ± {row['effector_max_mm_std']:.3f} "
            f"| {row['rotor_force_min_N']:.2f} – {row['rotor_force_max_N']:.2f} "
            f"| {row['saturation_ticks']} |"
        )
    footer = _footer(runs)
    if footer:
        lines.append("")
        lines.extend(footer)
    return "\n".join(lines) + "\n"


def _footer(runs: Sequence[dict]) -> list[str]:
    """What the table is over (the successful runs, their window), and the runs left out."""
    if not runs:
        return []
    lines = []
    windows = sorted({r["window"] for r in runs if r["status"] == "ok" and r.get("window")})
    if windows:
        lines.append(
            "Over the successful runs: clipped ticks over the whole run, errors and "
            "commanded rotor forces over the window " + "; ".join(windows) + "."
        )
    for status, what in (("diverged", "diverged"), ("error", "failed with an error")):
        left_out = [r for r in runs if r["status"] == status]
        if not left_out:
            continue
        runs_word = "run" if len(runs) == 1 else "runs"
        which = ", ".join(
            f"noise {r['noise']:g} seed {r['seed']}"
            + (f" at t = {when:g} s" if (when := _diverged_at(r)) is not None else "")
            for r in left_out
        )
        lines.append(f"{len(left_out)} of {len(runs)} {runs_word} {what}: {which}.")
    return lines


#: The time a run's message starts with (:class:`flypar.errors.SimulationError`).
_MESSAGE_TIME = re.compile(r"t = ([-+0-9.eE]+) s: ")


def _diverged_at(row: dict) -> float | None:
    """When a diverged run diverged (s), from its message; ``None`` for other runs."""
    if row["status"] != "diverged":
        return None
    match = _MESSAGE_TIME.match(row.get("message") or "")
    if match is not None:
        return float(match.group(1))
    duration = row.get("duration_s")
    return float(duration) if duration is not None and math.isfinite(duration) else None


def _plot(table: Sequence[dict], path: Path) -> None:
    _save(sweep_figure(table), path)


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=120)
    plt.close(fig)


def mismatch_figure(runs: Sequence[dict], mismatch: float, target_mm: float = 3.0):
    """A mismatch sweep's effector RMS per run, against the plant's tool-mass and
    drone-mass errors (%), with the runs that did not complete marked."""
    plt = pyplot()

    model = RobotParams()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8), layout="constrained", sharey=True)
    for ax, name, label in (
        (axes[0], "effector_mass", "tool mass error (%)"),
        (axes[1], "drone_mass", "drone mass error (%)"),
    ):
        for status, marker, color in (("ok", "o", "tab:blue"), ("diverged", "x", "tab:red")):
            rows = [r for r in runs if r["status"] == status and f"plant_{name}" in r]
            error = [100.0 * (float(r[f"plant_{name}"]) / getattr(model, name) - 1.0) for r in rows]
            rms = [r["effector_rms_mm"] for r in rows]
            if rows:
                ax.plot(error, rms, marker, color=color, ls="", label=f"{status} ({len(rows)})")
        ax.axhline(target_mm, color="0.4", ls="--", lw=1.0, label=f"{target_mm:g} mm")
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("effector RMS over the square (mm)")
    axes[0].legend(fontsize=8)
    fig.suptitle(
        f"square on {len(runs)} plants drawn within ±{100 * mismatch:g} % of the model",
        fontsize=10,
    )
    return fig


def sweep_figure(table: Sequence[dict]):
    """The effector error against the noise; a level with no successful run is marked."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    ok = [r for r in table if r["succeeded"] > 0]
    failed = [r for r in table if r["succeeded"] == 0]
    for key, label, style in (("rms", "RMS", "o-"), ("max", "max", "s--")):
        ax.errorbar(
            [r["noise"] for r in ok],
            [r[f"effector_{key}_mm_mean"] for r in ok],
            yerr=[r[f"effector_{key}_mm_std"] for r in ok],
            fmt=style,
            capsize=3,
            label=f"effector error, {label} (mean ± std)",
        )
    for k, r in enumerate(failed):
        ax.axvline(r["noise"], color="tab:red", lw=1.0, ls=":")
        ax.annotate(
            f"noise {r['noise']:g}: no successful run (0/{r['runs']})",
            (r["noise"], 0.95 - 0.07 * k),
            xycoords=("data", "axes fraction"),
            xytext=(-4, 0),
            textcoords="offset points",
            ha="right",
            fontsize=8,
            color="tab:red",
        )
    if failed:
        ax.plot([], [], ":", color="tab:red", label="noise level with no successful run")
    ax.set_xscale("log")
    if ok:  # else nothing to scale: the failed levels' marks alone
        ax.set_yscale("log")
    ax.set_xlabel("measurement noise half-width (m or rad)")
    ax.set_ylabel("effector position error (mm)")
    ax.set_title("square tracking against measurement noise")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig


#: The ``runs.csv`` columns of each run's drawn conditions: their heading in the table of
#: runs and the factor from the column's unit to the heading's.
CONDITION_COLUMNS = {
    "plant_rotor_lag_s": ("plant lag (ms)", 1e3),
    "model_rotor_lag_s": ("model lag (ms)", 1e3),
    "wind_std_N": ("wind std (N)", 1.0),
    "delay_ticks": ("delay (ticks)", 1),
}
#: What :func:`conditions_figure` can plot the error against: its axis label and the value
#: of a run's row on it.
PANELS = {
    "plant_rotor_lag_s": ("plant rotor lag (ms)", lambda r: 1e3 * r["plant_rotor_lag_s"]),
    "lag_error": (
        "model lag error (%)",
        lambda r: (
            100.0 * (r["model_rotor_lag_s"] / r["plant_rotor_lag_s"] - 1.0)
            if r["plant_rotor_lag_s"] > 0
            else 0.0
        ),
    ),
    "wind_std_N": ("wind std (N)", lambda r: r["wind_std_N"]),
    "delay_ticks": ("measurement delay (ticks)", lambda r: r["delay_ticks"]),
    "noise": ("noise half-width (1e-3 m or rad)", lambda r: 1e3 * r["noise"]),
}


def conditions_table(runs: Iterable[dict], noise_drawn: bool) -> list[dict]:
    """The table of a sweep that draws each run's conditions: a row by noise level, or one
    over every run when the noise is drawn too (its ``noise`` is ``"drawn"``).

    Each row is :func:`aggregate`'s (success rate; over the completed runs the errors'
    mean ± std, the rotor forces' range, the clipped ticks) with the worst completed
    run's effector RMS and max error (mm) and their seeds.
    """
    runs = list(runs)
    groups = (
        {"drawn": runs}
        if noise_drawn
        else {n: [r for r in runs if r["noise"] == n] for n in sorted({r["noise"] for r in runs})}
    )
    table = []
    for noise, group in groups.items():
        row = {"noise": noise, **_summary(group)}
        ok = [r for r in group if r["status"] == "ok"]
        for key in ("rms", "max"):
            worst = max(ok, key=lambda r: r[f"effector_{key}_mm"]) if ok else None
            row[f"effector_{key}_mm_worst"] = worst[f"effector_{key}_mm"] if ok else math.nan
            row[f"worst_{key}_seed"] = worst["seed"] if ok else None
        table.append(row)
    return table


def conditions_markdown(
    table: Sequence[dict],
    runs: Sequence[dict],
    description: str,
    columns: Sequence[str] = tuple(CONDITION_COLUMNS),
) -> str:
    """A conditions sweep's tables in Markdown: what each run draws (``description``), the
    :func:`conditions_table`, then every run with its conditions (``columns``, of
    :data:`CONDITION_COLUMNS`) and results, and :func:`markdown`'s footer."""
    lines = [
        f"Each run's conditions, drawn from its seed: {description}.",
        "",
        "| noise | completed | effector RMS (mm) | worst RMS (mm) | effector max (mm) "
        "| worst max (mm) | rotor forces (N) | clipped ticks |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for row in table:
        noise = row["noise"] if isinstance(row["noise"], str) else f"{row['noise']:g}"
        if row["succeeded"] == 0:
            lines.append(f"| {noise} | 0/{row['runs']} | no completed run | — | — | — | — | — |")
            continue
        lines.append(
            f"| {noise} | {row['succeeded']}/{row['runs']} "
            f"| {row['effector_rms_mm_mean']:.3f} ± {row['effector_rms_mm_std']:.3f} "
            f"| {row['effector_rms_mm_worst']:.3f} (seed {row['worst_rms_seed']}) "
            f"| {row['effector_max_mm_mean']:.3f} ± {row['effector_max_mm_std']:.3f} "
            f"| {row['effector_max_mm_worst']:.3f} (seed {row['worst_max_seed']}) "
            f"| {row['rotor_force_min_N']:.2f} – {row['rotor_force_max_N']:.2f} "
            f"| {row['saturation_ticks']} |"
        )
    lines += ["", *_run_lines(runs, columns)]
    footer = _footer(runs)
    if footer:
        lines += ["", *footer]
    return "\n".join(lines) + "\n"


def _run_lines(runs: Sequence[dict], columns: Sequence[str]) -> list[str]:
    """The table of runs, in their order: seed, noise, the conditions ``columns``, status
    and results (a run that did not complete: when it stopped)."""
    headings = [CONDITION_COLUMNS[c][0] for c in columns]
    lines = [
        "| seed | noise | "
        + " | ".join([*headings, "status"])
        + " | effector RMS (mm) | effector max (mm) | clipped ticks |",
        "| ---: | ---: | " + "---: | " * len(columns) + "--- | ---: | ---: | ---: |",
    ]
    for r in runs:
        values = [f"{r[c] * CONDITION_COLUMNS[c][1]:.3g}" for c in columns]
        if r["status"] == "ok":
            results = f"{r['effector_rms_mm']:.3f} | {r['effector_max_mm']:.3f} "
            results += f"| {r['saturation_ticks']}"
            status = "ok"
        else:
            results = "— | — | —"
            when = _diverged_at(r)
            status = r["status"] + (f" at t = {when:g} s" if when is not None else "")
        lines.append(
            f"| {r['seed']} | {r['noise']:.3g} | "
            + " | ".join([*values, status])
            + f" | {results} |"
        )
    return lines


def conditions_figure(runs: Sequence[dict], panels: Sequence[str], target_mm: float = 3.0):
    """A conditions sweep's effector RMS per run against each drawn condition of ``panels``
    (keys of :data:`PANELS`), the runs that did not complete marked."""
    plt = pyplot()
    from matplotlib.ticker import FormatStrFormatter, LogFormatter, MaxNLocator

    fig, axes = plt.subplots(
        1,
        len(panels),
        figsize=(2.8 * len(panels) + 1.0, 3.6),
        layout="constrained",
        sharey=True,
        squeeze=False,
    )
    for ax, panel in zip(axes[0], panels, strict=True):
        label, value = PANELS[panel]
        for status, marker, color in (("ok", "o", "tab:blue"), ("diverged", "x", "tab:red")):
            rows = [r for r in runs if r["status"] == status]
            if rows:
                ax.plot(
                    [value(r) for r in rows],
                    [r["effector_rms_mm"] for r in rows],
                    marker,
                    color=color,
                    ls="",
                    label=f"{status} ({len(rows)})",
                )
        ax.axhline(target_mm, color="0.4", ls="--", lw=1.0, label=f"{target_mm:g} mm")
        ax.xaxis.set_major_locator(MaxNLocator(4, integer=panel == "delay_ticks"))
        ax.set_xlabel(label)
        ax.grid(alpha=0.3, which="both")
    axes[0][0].set_yscale("log")
    axes[0][0].yaxis.set_major_formatter(FormatStrFormatter("%g"))
    axes[0][0].yaxis.set_minor_formatter(LogFormatter(labelOnlyBase=False))
    axes[0][0].set_ylabel("effector RMS (mm)")
    axes[0][0].legend(fontsize=8)
    fig.suptitle(
        f"square, {len(runs)} runs under drawn conditions (a diverged run: its RMS until it "
        "stopped)",
        fontsize=10,
    )
    return fig


def _write_conditions(
    runs: Sequence[dict],
    out: Path,
    description: str,
    columns: Sequence[str],
    panels: Sequence[str],
    noise_drawn: bool,
) -> tuple[list[dict], dict[str, Path]]:
    """Write a conditions sweep's ``sweep.csv``, ``sweep.md``, ``sweep.png`` (the noise a
    grid) and ``conditions.png`` (some condition drawn from a range); (its table, the paths)."""
    table = conditions_table(runs, noise_drawn)
    paths = {"table_csv": out / "sweep.csv", "table_md": out / "sweep.md"}
    with paths["table_csv"].open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(table[0]) if table else ["noise"])
        writer.writeheader()
        writer.writerows(table)
    paths["table_md"].write_text(conditions_markdown(table, runs, description, columns))
    if table and not noise_drawn:
        paths["plot"] = out / "sweep.png"
        _plot(table, paths["plot"])
    if runs and panels:
        paths["conditions_plot"] = out / "conditions.png"
        _save(conditions_figure(runs, panels), paths["conditions_plot"])
    return table, paths


def _write_table(table: Sequence[dict], runs: Sequence[dict], out: Path) -> dict[str, Path]:
    paths = {"table_csv": out / "sweep.csv", "table_md": out / "sweep.md"}
    with paths["table_csv"].open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(table[0]) if table else ["noise"])
        writer.writeheader()
        writer.writerows(table)
    paths["table_md"].write_text(markdown(table, runs))
    if table:
        paths["plot"] = out / "sweep.png"
        _plot(table, paths["plot"])
    return paths


__all__ = [
    "CONDITION_COLUMNS",
    "aggregate",
    "conditions_figure",
    "conditions_markdown",
    "conditions_table",
    "markdown",
    "mismatch_figure",
    "sweep_figure",
]
