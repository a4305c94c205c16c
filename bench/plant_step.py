"""Cost of the plant per millisecond of simulated time, both engines side by side.

At the default settings (Munthe-Kaas RK4, one substep per 1 ms control period) on
the hover of the default pose, called from Python: the compiled plant and the Python
reference, each against the floor of its bare Pinocchio calls (the compiled one timed
inside the kernel); and, for the reference, every scheme and substep count of the
accuracy table of ``bench/plant_accuracy.py`` (measured there in free fall).

    python bench/plant_step.py [--steps N] [--accuracy-duration S] [--out DIR]
"""

from __future__ import annotations

import argparse

import eigenpy
import numpy as np
import pinocchio as pin

import flypar
from flypar.engine import CompiledPlant, compiled_robot, kernel

try:
    import plant_accuracy
    from common import bare_close_loop, stats_us, table, time_calls, write
except ImportError:  # imported as bench.plant_step
    from . import plant_accuracy
    from .common import bare_close_loop, stats_us, table, time_calls, write

LOCAL = pin.ReferenceFrame.LOCAL


def bare_pinocchio_calls(plant: flypar.Plant):
    """Exactly the Pinocchio calls of one default step (4 RK4 stages), nothing around them."""
    robot, model, data = plant.robot, plant.model, plant.data
    q, v = plant.state
    tau, theta, twist = np.zeros(model.nv), np.zeros(model.nv), np.zeros(6)
    cut, tip = robot.cut_frame_ids
    g1 = plant._drone1_frame
    cm, cd, prox = robot.constraint_models, robot.constraint_datas, plant._prox

    def close_loop(q_stage):
        bare_close_loop(model, data, q_stage, v, cut, tip)

    def step():
        for stage in range(4):
            if stage:
                q_stage = pin.integrate(model, q, theta)
                close_loop(q_stage)
                eigenpy.PartialPivLU(pin.Jexp6(twist))
            pin.computeFrameJacobian(model, data, q, g1, LOCAL)
            pin.constraintDynamics(model, data, q, v, tau, cm, cd, prox)
        close_loop(pin.integrate(model, q, theta))
        pin.forwardKinematics(model, data, q)  # the residual check
        a = pin.updateFramePlacement(model, data, cut)
        b = pin.updateFramePlacement(model, data, tip)
        pin.log6(a.actInv(b))

    return step


def run(steps: int = 5000, accuracy_duration: float = 5.0, out=None, quiet: bool = False) -> dict:
    """Time the default step on both engines and their floors; rerun the accuracy table."""
    robot = flypar.load_robot()
    hover = flypar.hover_equilibrium(robot, flypar.default_configuration()[[1, 2, 5, 6]])
    engines = {}
    for name, plant_class in (("compiled", CompiledPlant), ("python", flypar.Plant)):
        plant = plant_class(robot)
        plant.reset(hover.q9)
        samples = time_calls(lambda p=plant: p.step(hover.rotor_forces), repeats=steps)
        engines[name] = {"step_per_ms": stats_us(samples)}
        engines[name]["median_us_per_ms"] = engines[name]["step_per_ms"]["median_us"]
    plant = flypar.Plant(robot)
    plant.reset(hover.q9)
    engines["python"]["floor"] = stats_us(time_calls(bare_pinocchio_calls(plant), repeats=steps))
    compiled = CompiledPlant(robot)
    engines["compiled"]["in_kernel"] = stats_us(
        kernel().time_plant_steps(compiled.kernel, hover.q9, np.zeros(9), hover.rotor_forces, steps)
    )
    engines["compiled"]["floor"] = stats_us(
        kernel().time_plant_floor(compiled_robot(robot), hover.q9, np.zeros(9), steps)
    )
    for figures in engines.values():
        figures["ratio_to_floor"] = figures["median_us_per_ms"] / figures["floor"]["median_us"]
    accuracy = plant_accuracy.run(accuracy_duration, quiet=True)
    figures = {
        "settings": {
            "dt": plant.settings.dt,
            "substeps": plant.settings.substeps,
            "scheme": plant.settings.scheme,
        },
        "engines": engines,
        "speedup": engines["python"]["median_us_per_ms"] / engines["compiled"]["median_us_per_ms"],
        "schemes": accuracy,
        "target_us_per_ms": 30.0,
    }
    path = write("plant_step", figures, out)
    if not quiet:

        def row(label, s, ratio=""):
            return (label, *(f"{s[k]:.1f}" for k in ("median_us", "p90_us", "p99_us")), ratio)

        c, p = engines["compiled"], engines["python"]
        rows = [
            row("compiled, from Python", c["step_per_ms"], f"{figures['speedup']:.1f}× faster"),
            row("compiled, inside the kernel", c["in_kernel"]),
            row("floor: its Pinocchio C++ calls", c["floor"]),
            row("python reference", p["step_per_ms"]),
            row("floor: its Pinocchio calls from Python", p["floor"]),
        ]
        print("plant, µs per 1 ms of simulated time (rk4, 1 substep); target: compiled ≤ 30 µs")
        print(table(rows, ("", "median µs", "p90 µs", "p99 µs", "")))
        print(f"\nschemes, python reference (free fall, {accuracy_duration:g} s):")
        print(
            table(
                [
                    (
                        r["scheme"],
                        r["substeps"],
                        f"{r['wall_us_per_ms']:.0f}",
                        f"{r['energy_drift_J']:.2e}",
                        f"{r['max_residual']:.1e}",
                    )
                    for r in accuracy
                ],
                ("scheme", "substeps", "µs per 1 ms", "energy drift (J)", "max residual"),
            )
        )
        print(f"wrote {path}")
    return figures


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--accuracy-duration", type=float, default=5.0)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    run(args.steps, args.accuracy_duration, args.out)
