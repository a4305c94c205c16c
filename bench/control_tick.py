"""Cost of one control tick (estimator + cascade + allocation), both engines side by side.

The inputs are the measurements and references of the default square (t_e = 3 s, noise
±1e-3, seed 0), recorded once and replayed through a fresh estimator and controller of
each engine, called from Python as a user's loop would. The compiled tick is also timed
inside the kernel, against the floor of the same Pinocchio C++ calls timed there; the
Python reference is also timed stage by stage.

    python bench/control_tick.py [--ticks N] [--out DIR]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

import flypar
from flypar.control.cascade import CascadeController
from flypar.control.estimator import StateEstimator
from flypar.engine import CompiledController, CompiledEstimator, compiled_robot, kernel
from flypar.robot.dynamics import tick_terms
from flypar.world.sensors import SensorSettings

try:
    from common import stats_us, table, time_calls, write
except ImportError:  # imported as bench.control_tick
    from .common import stats_us, table, time_calls, write

LOCAL = pin.ReferenceFrame.LOCAL
WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
ENGINES = {
    "compiled": (CompiledEstimator, CompiledController),
    "python": (StateEstimator, CascadeController),
}


def record(ticks: int) -> flypar.Result:
    """The first ``ticks`` ticks of the default square: its measurements and references."""
    return flypar.simulate("square", t_e=3.0, noise=1e-3, seed=0, duration=max(ticks, 2) * 1e-3)


def replay(engine: str, robot, run: flypar.Result, ticks: int) -> list[int]:
    """ns of each tick (estimator update + cascade step) of ``engine`` over the recording."""
    estimator_class, controller_class = ENGINES[engine]
    estimator = estimator_class(SensorSettings(), 1e-3)
    controller = controller_class(robot)
    references = [run.trajectory(t) for t in run.t[:ticks]]
    clock = time.perf_counter_ns
    samples, predicted = [], None
    for k in range(min(ticks, len(run.t))):
        start = clock()
        q_e, v_e = estimator.update(run.q_measured[k], predicted)
        out = controller.step(q_e, v_e, *references[k], estimator.b)
        predicted = out.predicted_acceleration
        samples.append(clock() - start)
    return samples


def python_stages(robot, run: flypar.Result, ticks: int) -> dict:
    """The Python reference's tick, stage by stage (ns samples per stage)."""
    controller = CascadeController(robot)
    names = ("Pinocchio terms", "chain loop", "lateral loop", "filters", "attitude loop")
    names += ("allocation",)
    stages = {name: [] for name in names}
    clock = time.perf_counter_ns
    for k in range(min(ticks, len(run.t))):
        q9, v9, b = run.q_estimated[k], run.v_estimated[k], run.disturbance_estimated[k]
        q_p, qd_p, qdd_p = run.trajectory(run.t[k])
        t0 = clock()
        terms = tick_terms(robot, q9, v9)
        t1 = clock()
        u_p, f_u, f, u_phi = controller.chain_loop(terms, q9, v9, q_p, qd_p, qdd_p, b)
        t2 = clock()
        u_theta = controller.lateral_loop(terms, q9, f)
        t3 = clock()
        q_a_d = np.array([0.0, u_theta, *u_phi])
        qd_a_d, qdd_a_d = controller.attitude_filters(q_a_d)
        t4 = clock()
        u_a, f, tau = controller.attitude_loop(terms, q9, v9, q_a_d, qd_a_d, qdd_a_d, f, b)
        t5 = clock()
        controller.allocate(terms, f, tau)
        t6 = clock()
        for name, (a, b_) in zip(
            names, ((t0, t1), (t1, t2), (t2, t3), (t3, t4), (t4, t5), (t5, t6)), strict=True
        ):
            stages[name].append(b_ - a)
    return stages


def bare_python_calls(robot, q9: np.ndarray, v9: np.ndarray):
    """The Pinocchio calls of the kernel's floor, made through Pinocchio's Python bindings."""
    model, data = robot.model, robot.model.createData()
    chain, chain_data = robot.chain_model, robot.chain_model.createData()
    q, v = robot.to_pinocchio(q9, v9)
    a = np.zeros(model.nv)
    cut, tip = robot.cut_frame_ids
    g1, g2 = robot.frame_ids["drone1_com"], robot.frame_ids["drone2_com"]

    j1 = robot.joint_ids["joint1"]

    def tick():
        for _ in range(2):
            pin.forwardKinematics(model, data, q, v)
            pin.updateFramePlacement(model, data, cut)
            pin.updateFramePlacement(model, data, tip)
            pin.getFrameVelocity(model, data, cut, LOCAL)
            pin.getFrameVelocity(model, data, tip, LOCAL)
            pin.computeJointJacobians(model, data, q)
            pin.getFrameJacobian(model, data, cut, LOCAL)
            pin.forwardKinematics(model, data, q, v, a)
            pin.getFrameAcceleration(model, data, cut, LOCAL)
            pin.getFrameAcceleration(model, data, tip, LOCAL)
        pin.getJointJacobian(model, data, j1, WORLD_ALIGNED)
        pin.getFrameJacobian(model, data, cut, WORLD_ALIGNED)
        pin.getClassicalAcceleration(model, data, j1, WORLD_ALIGNED)
        pin.getFrameClassicalAcceleration(model, data, cut, WORLD_ALIGNED)
        pin.crba(chain, chain_data, q)
        pin.rnea(chain, chain_data, q, v, a)
        pin.getFrameJacobian(model, data, g1, LOCAL)
        pin.getFrameJacobian(model, data, g2, LOCAL)
        pin.crba(model, data, q)
        pin.rnea(model, data, q, v, a)
        pin.centerOfMass(model, data, q, v, False)

    return tick


def run(ticks: int = 12_000, out=None, quiet: bool = False) -> dict:
    """Time ``ticks`` ticks on each engine, the kernel's own tick and floor; print and write."""
    robot = flypar.load_robot()
    recording = record(ticks)
    python_ticks = min(ticks, 2000)  # the reference is slow: a sample is enough
    samples = {
        "compiled": replay("compiled", robot, recording, ticks),
        "python": replay("python", robot, recording, python_ticks),
    }
    states = np.column_stack([recording.q_estimated, recording.v_estimated, recording.q_p_desired])[
        :ticks
    ]
    cascade = CompiledController(robot).kernel
    in_kernel = kernel().time_ticks(cascade, states, np.zeros(9))
    floor = kernel().time_tick_floor(compiled_robot(robot), np.ascontiguousarray(states[:, :18]))
    middle = len(states) // 2
    python_floor = time_calls(
        bare_python_calls(robot, states[middle, :9], states[middle, 9:18]),
        repeats=max(min(ticks, 2000), 20),
    )
    engines = {name: stats_us(s) for name, s in samples.items()}
    engines["compiled"]["in_kernel"] = stats_us(in_kernel)
    engines["python"]["stages"] = {
        name: stats_us(s) for name, s in python_stages(robot, recording, python_ticks).items()
    }
    figures = {
        "ticks": len(samples["compiled"]),
        "engines": engines,
        "floor_us": stats_us(floor)["median_us"],
        "floor": stats_us(floor),
        "python_floor": stats_us(python_floor),
        "target_median_us": 20.0,
    }
    compiled, python = engines["compiled"], engines["python"]
    figures["speedup"] = python["median_us"] / compiled["median_us"]
    figures["kernel_ratio_to_floor"] = compiled["in_kernel"]["median_us"] / figures["floor_us"]
    path = write("control_tick", figures, out)
    if not quiet:

        def row(name, s, ratio=""):
            return (name, *(f"{s[k]:.1f}" for k in ("median_us", "p90_us", "p99_us")), ratio)

        rows = [
            row("compiled, from Python", compiled, f"{figures['speedup']:.0f}× faster"),
            row("compiled, inside the kernel", compiled["in_kernel"]),
            row("floor: the same Pinocchio C++ calls", figures["floor"]),
            row("python reference", python),
        ]
        rows += [row(f"  {name}", s) for name, s in python["stages"].items()]
        rows.append(
            row("floor: those calls through Pinocchio's Python bindings", figures["python_floor"])
        )
        print(
            f"control tick (estimator + cascade + allocation), {figures['ticks']} ticks of the "
            "square; target: compiled median ≤ 20 µs, in the kernel ≤ 2× the floor "
            f"({figures['kernel_ratio_to_floor']:.2f}×)"
        )
        print(table(rows, ("", "median µs", "p90 µs", "p99 µs", "")))
        print(f"wrote {path}")
    return figures


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=12_000)
    parser.add_argument("--out", default=None, help="folder for the JSON (default bench/results)")
    args = parser.parse_args()
    run(args.ticks, args.out)
