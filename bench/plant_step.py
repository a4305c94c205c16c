"""Cost of the plant per millisecond of simulated time, against the bare Pinocchio calls.

At the default settings (Munthe-Kaas RK4, one substep per 1 ms control period) on
the hover of the default pose, and for every scheme and substep count of the
accuracy table of ``bench/plant_accuracy.py`` (measured there in free fall).

    python bench/plant_step.py [--steps N] [--accuracy-duration S] [--out DIR]
"""

from __future__ import annotations

import argparse

import eigenpy
import numpy as np
import pinocchio as pin

import flypar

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
    """Time the default step and the floor; rerun the accuracy table; print and write."""
    robot = flypar.load_robot()
    hover = flypar.hover_equilibrium(robot, flypar.default_configuration()[[1, 2, 5, 6]])
    plant = flypar.Plant(robot)
    plant.reset(hover.q9)
    samples = time_calls(lambda: plant.step(hover.rotor_forces), repeats=steps)
    floor = time_calls(bare_pinocchio_calls(plant), repeats=steps)
    accuracy = plant_accuracy.run(accuracy_duration, quiet=True)
    figures = {
        "settings": {
            "dt": plant.settings.dt,
            "substeps": plant.settings.substeps,
            "scheme": plant.settings.scheme,
        },
        "step_per_ms": stats_us(samples),
        "floor": stats_us(floor),
        "schemes": accuracy,
        "target_us_per_ms": 50.0,
    }
    figures["ratio_to_floor"] = figures["step_per_ms"]["median_us"] / figures["floor"]["median_us"]
    path = write("plant_step", figures, out)
    if not quiet:
        s, f = figures["step_per_ms"], figures["floor"]
        print("plant, µs per 1 ms of simulated time; target ≤ 50 µs at the default settings")
        print(
            table(
                [
                    (
                        "default (rk4, 1 substep)",
                        f"{s['median_us']:.1f}",
                        f"{s['p90_us']:.1f}",
                        f"{s['p99_us']:.1f}",
                        f"{figures['ratio_to_floor']:.1f}×",
                    ),
                    (
                        "floor: bare Pinocchio calls",
                        f"{f['median_us']:.1f}",
                        f"{f['p90_us']:.1f}",
                        f"{f['p99_us']:.1f}",
                        "1.0×",
                    ),
                ],
                ("", "median µs", "p90 µs", "p99 µs", "÷ floor"),
            )
        )
        print(f"\nschemes (free fall, {accuracy_duration:g} s):")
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
