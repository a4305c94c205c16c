"""A sweep's table by noise level, its Markdown and its figures (error against noise, mismatch)."""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..robot.params import RobotParams

if TYPE_CHECKING:
    pass


def aggregate(runs: Iterable[dict]) -> list[dict]:
    """The table by noise level: its success rate, and over its successful runs the error's
    mean ± std, the commanded rotor forces' range and the clipped ticks (their sum).

    A run that diverged or failed has no part in the errors, forces or ticks: its log
    stops early (its window is not the scenario's) and ends in the divergence.
    """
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
                "saturation_ticks": int(sum(r["saturation_ticks"] for r in ok)),
            }
        )
    return table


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
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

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
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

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
    ax.set_yscale("log")
    ax.set_xlabel("measurement noise half-width (m or rad)")
    ax.set_ylabel("effector position error (mm)")
    ax.set_title("square tracking against measurement noise")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig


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


__all__ = ["aggregate", "markdown", "mismatch_figure", "sweep_figure"]
