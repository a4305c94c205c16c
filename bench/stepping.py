"""Ticks per second of a loop stepped from Python: the compiled loop, the environments.

Each figure is the default square (16 s, full log) stepped to its end, the best of
``--repeats`` runs, the time of the steps alone (not of building the loop or the env):

* the compiled loop stepped one control period at a time (``loop.step()``);
* ``flypar/Square-v0`` (``gymnasium.make``) with a zero residual at ``hold`` = 1 and 10;
* :class:`flypar.envs.FlyparVectorEnv` with N robots (hold 10) on the machine's cores,
  against the single environment at the same hold: the speed-up of one kernel call for
  all of them, the GIL released.

Targets: the loop and Square-v0 at hold 1 ≥ 20k ticks/s, Square-v0 at hold 10 ≥ 25k,
the vector environment ≥ 1.6× the single one on 2 cores.

    python bench/stepping.py [--duration S] [--repeats N] [--robots 2,4,8] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import flypar

try:
    from common import table, write
except ImportError:  # imported as bench.stepping
    from .common import table, write


def _best(function, repeats: int) -> float:
    """The best ticks per second of ``function()``, which returns (ticks run, seconds)."""
    return max(ticks / seconds for ticks, seconds in (function() for _ in range(repeats)))


def _met(ok: bool) -> str:
    return "yes" if ok else "NO (a shared machine varies by up to 2×: run it again)"


def loop_steps(duration) -> tuple[int, float]:
    loop = flypar.build_loop("square", duration=duration)
    start = time.perf_counter()
    while not loop.done:
        loop.step()
    return loop.k, time.perf_counter() - start


def environment(hold: int, duration):
    import gymnasium

    def run() -> tuple[int, float]:
        env = gymnasium.make("flypar/Square-v0", hold=hold, duration=duration)
        env.reset(seed=0)
        action = np.zeros(8)
        start = time.perf_counter()
        while True:
            _, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                return info["tick"], time.perf_counter() - start

    return run


def vector(robots: int, hold: int, duration):
    from flypar.envs import FlyparVectorEnv

    def run() -> tuple[int, float]:
        envs = FlyparVectorEnv(robots, "square", hold=hold, duration=duration)
        envs.reset(seed=0)
        action = np.zeros((robots, 8))
        start = time.perf_counter()
        while True:  # every robot ends at the same step (same scenario and duration)
            _, _, terminated, truncated, _ = envs.step(action)
            if (terminated | truncated).all():
                return int(envs._k.sum()), time.perf_counter() - start

    return run


def run(duration=None, repeats: int = 2, robots=(2, 4, 8), out=None, quiet=False) -> dict:
    """Time the loop and the environments stepped from Python (see the module's docstring)."""
    single = {hold: _best(environment(hold, duration), repeats) for hold in (1, 10)}
    vectors = {n: _best(vector(n, 10, duration), repeats) for n in robots}
    figures = {
        "duration_s": duration if duration is not None else 16.0,
        "cores": os.cpu_count(),
        "loop_step_ticks_per_s": _best(lambda: loop_steps(duration), repeats),
        "env_ticks_per_s": {f"hold_{h}": rate for h, rate in single.items()},
        "vector_ticks_per_s": {f"{n}_robots_hold_10": rate for n, rate in vectors.items()},
        "vector_speedup": {f"{n}_robots": rate / single[10] for n, rate in vectors.items()},
        "real_time_factor": flypar.simulate("square", duration=duration).summary[
            "real_time_factor"
        ],
        "targets": {
            "loop_step_ticks_per_s": 20000,
            "env_hold_1_ticks_per_s": 20000,
            "env_hold_10_ticks_per_s": 25000,
            "vector_speedup": 1.6,
            "real_time_factor": 25.0,
        },
    }
    path = write("stepping", figures, out)
    if not quiet:
        loop_rate = figures["loop_step_ticks_per_s"]
        rows = [
            ("compiled loop, step() per period", loop_rate, 20000),
            ("Square-v0, hold 1", single[1], 20000),
            ("Square-v0, hold 10", single[10], 25000),
        ]
        rows = [(what, f"{rate:.0f}", f"≥ {target / 1e3:g}k", _met(rate >= target))
                for what, rate, target in rows]  # fmt: skip
        rows += [
            (
                f"vector env, {n} robots, hold 10",
                f"{rate:.0f} ({rate / single[10]:.2f}×)",
                "≥ 1.6×",
                _met(rate / single[10] >= 1.6),
            )
            for n, rate in vectors.items()
        ]
        print(table(rows, ("what", "ticks/s", "target", "met")))
        print(f"simulate('square'): {figures['real_time_factor']:.1f}× real time (target ≥ 25)")
        print(f"wrote {path}")
    return figures


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--robots", default="2,4,8", help="robot counts of the vector env")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    counts = tuple(int(n) for n in args.robots.split(","))
    run(args.duration, args.repeats, counts, args.out)
