"""Helpers shared by the benchmark scripts: timing statistics, machine facts, JSON output."""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

RESULTS = Path(__file__).resolve().parent / "results"


def machine() -> dict:
    """What the figures were measured on."""
    import eigenpy
    import pinocchio

    import flypar

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pinocchio": pinocchio.__version__,
        "eigenpy": eigenpy.__version__,
        "flypar": flypar.__version__,
        "platform": platform.platform(),
    }


def stats_us(samples_ns) -> dict:
    """Median, p90, p99, mean and min (µs) of samples in nanoseconds."""
    a = np.asarray(samples_ns, dtype=float) / 1e3
    return {
        "median_us": float(np.median(a)),
        "p90_us": float(np.percentile(a, 90)),
        "p99_us": float(np.percentile(a, 99)),
        "mean_us": float(a.mean()),
        "min_us": float(a.min()),
        "samples": int(a.size),
    }


def time_calls(function, repeats: int, warmup: int = 50) -> list[int]:
    """Wall time (ns) of ``repeats`` calls of ``function()`` after ``warmup`` calls."""
    for _ in range(warmup):
        function()
    samples = []
    clock = time.perf_counter_ns
    for _ in range(repeats):
        start = clock()
        function()
        samples.append(clock() - start)
    return samples


def write(name: str, payload: dict, out: str | Path | None = None) -> Path:
    """Write ``payload`` with the machine's facts as ``<out>/<name>.json``."""
    folder = Path(out) if out is not None else RESULTS
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.json"
    path.write_text(json.dumps({"machine": machine(), **payload}, indent=2) + "\n")
    return path


def table(rows: list[tuple], header: tuple) -> str:
    """A plain Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def bare_close_loop(model, data, q, v, cut: int, tip: int):
    """The Pinocchio calls of ``Robot.close_loop`` (placing drone 2), nothing else.

    Returns the placement of ``tip`` in drone 2's frame (for the callers' next calls).
    """
    local = pin.ReferenceFrame.LOCAL
    pin.forwardKinematics(model, data, q, v)
    c = pin.updateFramePlacement(model, data, cut)
    t = pin.updateFramePlacement(model, data, tip)
    v_cut = pin.getFrameVelocity(model, data, cut, local)
    v_tip = pin.getFrameVelocity(model, data, tip, local)
    pin.SE3ToXYZQUAT(c * t.inverse())
    t.act(v_cut - v_tip)
    return t
