"""Accuracy of the plant's integration schemes against their cost.

Free fall (zero rotor forces) from a moving 3D state with every joint swinging:
the largest change of total mechanical energy over ``duration`` seconds, the
largest loop-closure residual, and the wall time per simulated millisecond.

    python bench/plant_accuracy.py [--duration 5] [--out bench/results]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import flypar
from flypar.world.plant import SCHEMES

Q9 = np.array([0.1, -0.2, 1.5, 0.3, -0.2, 0.9, 1.2, 0.4, -0.3])
V9 = np.array([0.5, -0.3, 2.0, 0.4, -0.5, 1.5, -2.0, 3.0, -2.5])


def measure(robot, scheme: str, substeps: int, duration: float) -> dict:
    """One row of the table: energy drift (J), residual (m, rad), wall µs per simulated ms."""
    plant = flypar.Plant(robot, substeps=substeps, scheme=scheme)
    plant.reset(Q9, V9)
    energy0 = plant.energy
    drift = residual = 0.0
    steps = int(round(duration / plant.settings.dt))
    start = time.perf_counter_ns()
    for _ in range(steps):
        plant.step(np.zeros(8))
        drift = max(drift, abs(plant.energy - energy0))
        residual = max(residual, plant.constraint_residual)
    wall = (time.perf_counter_ns() - start) / 1e3 / steps  # includes the energy readout
    return {
        "scheme": scheme,
        "substeps": substeps,
        "energy_drift_J": drift,
        "relative_drift": drift / abs(energy0),
        "max_residual": residual,
        "wall_us_per_ms": wall,
    }


def run(duration=5.0, substeps=(1, 2, 4), schemes=tuple(SCHEMES), out=None, quiet=False) -> list:
    """Measure every scheme × substep count; print a Markdown table; return the rows."""
    robot = flypar.load_robot()
    rows = [measure(robot, s, n, duration) for s in schemes for n in substeps]
    if out is not None:
        import json

        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "plant_accuracy.json").write_text(json.dumps(rows, indent=2))
    if quiet:
        return rows
    print(f"free fall, {duration:g} s, dt = 1 ms")
    print("| scheme | substeps | energy drift (J) | relative | max residual | µs per 1 ms |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        print(
            f"| {r['scheme']} | {r['substeps']} | {r['energy_drift_J']:.2e} | "
            f"{r['relative_drift']:.1e} | {r['max_residual']:.1e} | {r['wall_us_per_ms']:.0f} |"
        )
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--out", default=str(Path(__file__).parent / "results"))
    args = parser.parse_args()
    run(args.duration, out=args.out)
