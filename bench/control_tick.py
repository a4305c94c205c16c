"""Cost of one control tick of the cascade, by stage, against the bare Pinocchio calls.

The inputs are the estimated states and references of the default square (t_e = 3 s,
noise ±1e-3, seed 0), recorded once and replayed through a fresh controller.

    python bench/control_tick.py [--ticks N] [--out DIR]
"""

from __future__ import annotations

import argparse
import time

import eigenpy
import numpy as np
import pinocchio as pin

import flypar
from flypar.control import CascadeController

try:
    from common import bare_close_loop, stats_us, table, time_calls, write
except ImportError:  # imported as bench.control_tick
    from .common import bare_close_loop, stats_us, table, time_calls, write

LOCAL = pin.ReferenceFrame.LOCAL
WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def record(ticks: int):
    """Estimated (q9, v9), desired (q_p, q̇_p, q̈_p) and estimated disturbance b (9,) of the
    first ``ticks`` ticks of the square (the default controller: disturbance estimation on)."""
    result = flypar.simulate("square", t_e=3.0, noise=1e-3, seed=0, duration=max(ticks, 2) * 1e-3)
    references = [result.trajectory(t) for t in result.t]
    return result, [
        (
            result.q_estimated[k],
            result.v_estimated[k],
            *references[k],
            result.disturbance_estimated[k],
        )
        for k in range(len(result.t))
    ][:ticks]


def bare_pinocchio_calls(controller: CascadeController, q9: np.ndarray, v9: np.ndarray):
    """A function making exactly the Pinocchio (and eigenpy) calls of one tick, nothing else."""
    ev = controller.evaluator
    ev.tick_terms(q9, v9)  # fills the buffers with this state's q, v, a
    model, data, cmodel, cdata = ev.model, ev.data, ev.chain_model, ev.chain_data
    q, v, a = ev.q.copy(), ev.v.copy(), ev.a.copy()
    rpy = np.array([q9[5], q9[4], q9[3]])
    rpy_dot = np.array([v9[5], v9[4], v9[3]])
    cut, tip, g1, g2, j1 = ev._cut, ev._tip, ev._g1, ev._g2, ev._joint1
    M9, J_p = np.eye(9), np.eye(4)

    def load():
        R = pin.rpy.rpyToMatrix(rpy[0], rpy[1], rpy[2])
        pin.Quaternion(R).coeffs()
        pin.rpy.computeRpyJacobian(rpy)
        t = bare_close_loop(model, data, q, v, cut, tip)
        pin.computeJointJacobians(model, data, q)
        pin.getFrameJacobian(model, data, cut, LOCAL)
        t.action  # noqa: B018 - the adjoint, read from Pinocchio
        pin.skew(rpy)
        pin.rpy.computeRpyJacobianTimeDerivative(rpy, rpy_dot)
        pin.forwardKinematics(model, data, q, v, a)
        pin.getFrameAcceleration(model, data, cut, LOCAL)
        pin.getFrameAcceleration(model, data, tip, LOCAL)

    def tick():
        load()  # the planar projection
        pin.getJointJacobian(model, data, j1, WORLD_ALIGNED)
        pin.getFrameJacobian(model, data, cut, WORLD_ALIGNED)
        pin.getClassicalAcceleration(model, data, j1, WORLD_ALIGNED)
        pin.getFrameClassicalAcceleration(model, data, cut, WORLD_ALIGNED)
        pin.crba(cmodel, cdata, q)
        pin.rnea(cmodel, cdata, q, v, a)
        eigenpy.PartialPivLU(J_p)
        load()  # the measured state
        pin.getFrameJacobian(model, data, g1, LOCAL)
        pin.getFrameJacobian(model, data, g2, LOCAL)
        pin.crba(model, data, q)
        pin.rnea(model, data, q, v, a)
        ev._llt9.compute(M9)
        ev._llt4.compute(J_p)
        pin.centerOfMass(model, data, q, v, False)

    return tick


def run(ticks: int = 12_000, out=None, quiet: bool = False) -> dict:
    """Time ``ticks`` ticks (total and by stage) and the floor; print and write the figures."""
    robot = flypar.load_robot()
    _, inputs = record(ticks)
    controller = CascadeController(robot)
    clock = time.perf_counter_ns
    for item in inputs[: min(50, len(inputs))]:  # warm-up
        controller.step(*item)
    controller.reset()
    total = []
    for item in inputs:
        start = clock()
        controller.step(*item)
        total.append(clock() - start)
    # the same ticks, stage by stage
    controller = CascadeController(robot)
    names = (
        "Pinocchio terms",
        "chain loop",
        "lateral loop",
        "filters",
        "attitude loop",
        "allocation",
    )
    stages = {name: [] for name in names}
    for q9, v9, q_p, qd_p, qdd_p, b in inputs:
        t0 = clock()
        terms = controller.evaluator.tick_terms(q9, v9)
        t1 = clock()
        u_p, f_u, f, u_phi = controller.chain_loop(terms, q9, v9, q_p, qd_p, qdd_p, b)
        t2 = clock()
        u_theta = controller.lateral_loop(terms, q9, f)
        t3 = clock()
        q_a_d = np.array([0.0, u_theta, u_phi[0], u_phi[1]])
        qd_a_d, qdd_a_d = controller.attitude_filters(q_a_d)
        t4 = clock()
        u_a, f, tau = controller.attitude_loop(terms, q9, v9, q_a_d, qd_a_d, qdd_a_d, f, b)
        t5 = clock()
        controller.allocate(terms, f, tau)
        t6 = clock()
        for name, (a, b) in zip(
            names, ((t0, t1), (t1, t2), (t2, t3), (t3, t4), (t4, t5), (t5, t6)), strict=True
        ):
            stages[name].append(b - a)
    floor = time_calls(
        bare_pinocchio_calls(controller, *inputs[len(inputs) // 2][:2]),
        repeats=max(len(inputs), 100),
    )
    figures = {
        "ticks": len(inputs),
        "tick": stats_us(total),
        "stages": {name: stats_us(s) for name, s in stages.items()},
        "floor": stats_us(floor),
        "target_median_us": 50.0,
    }
    figures["ratio_to_floor"] = figures["tick"]["median_us"] / figures["floor"]["median_us"]
    path = write("control_tick", figures, out)
    if not quiet:
        rows = [
            (
                "whole tick",
                *(f"{figures['tick'][k]:.1f}" for k in ("median_us", "p90_us", "p99_us")),
                f"{figures['ratio_to_floor']:.1f}×",
            )
        ]
        rows += [
            (
                name,
                *(f"{s[k]:.1f}" for k in ("median_us", "p90_us", "p99_us")),
                f"{s['median_us'] / figures['floor']['median_us']:.1f}×",
            )
            for name, s in figures["stages"].items()
        ]
        rows.append(
            (
                "floor: bare Pinocchio calls",
                *(f"{figures['floor'][k]:.1f}" for k in ("median_us", "p90_us", "p99_us")),
                "1.0×",
            )
        )
        print(
            f"control tick, {len(inputs)} ticks of the square (noise ±1e-3); target: median ≤ 50 µs"
        )
        print(table(rows, ("", "median µs", "p90 µs", "p99 µs", "÷ floor")))
        print(f"wrote {path}")
    return figures


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=12_000)
    parser.add_argument("--out", default=None, help="folder for the JSON (default bench/results)")
    args = parser.parse_args()
    run(args.ticks, args.out)
