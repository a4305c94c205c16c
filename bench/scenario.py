"""Wall time and real-time factor of the whole default square, logging on as in the CLI.

With ``--profile`` it also prints where the time goes (cProfile, by own time).

    python bench/scenario.py [--te 3] [--duration S] [--repeats N] [--profile] [--out DIR]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time

import flypar

try:
    from common import table, write
except ImportError:  # imported as bench.scenario
    from .common import table, write


def profile(duration: float, top: int = 15) -> str:
    """cProfile of a run of ``duration`` seconds: the functions with the most own time."""
    robot = flypar.load_robot()
    profiler = cProfile.Profile()
    profiler.enable()
    flypar.simulate("square", duration=duration, robot=robot)
    profiler.disable()
    text = io.StringIO()
    pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(top)
    return text.getvalue()


def run(
    t_e: float = 3.0, duration=None, repeats: int = 1, out=None, quiet=False, with_profile=False
) -> dict:
    """Run the square ``repeats`` times with logging (as ``flypar square``); keep the best."""
    robot = flypar.load_robot()
    flypar.simulate("square", t_e=t_e, duration=0.05, robot=robot)  # warm-up
    walls, simulated = [], 0.0
    for _ in range(repeats):
        start = time.perf_counter_ns()
        result = flypar.simulate("square", t_e=t_e, duration=duration, robot=robot)
        walls.append((time.perf_counter_ns() - start) / 1e9)
        simulated = float(result.t[-1])
    best = min(walls)
    figures = {
        "t_e_s": t_e,
        "simulated_s": simulated,
        "wall_s": walls,
        "best_wall_s": best,
        "real_time_factor": simulated / best,
        "per_tick_us": best / (len(result.t)) * 1e6,
        "target_real_time_factor": 10.0,
    }
    if with_profile:
        figures["profile"] = profile(min(simulated, 3.0))
    path = write("scenario", figures, out)
    if not quiet:
        print(f"square, t_e = {t_e:g} s, {simulated:g} s simulated; target: real-time factor ≥ 10")
        print(
            table(
                [
                    (
                        f"{best:.2f}",
                        f"{figures['real_time_factor']:.2f}",
                        f"{figures['per_tick_us']:.0f}",
                    )
                ],
                ("wall time (s)", "real-time factor", "µs per tick (all in)"),
            )
        )
        if with_profile:
            print(figures["profile"])
        print(f"wrote {path}")
    return figures


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--te", type=float, default=3.0)
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    run(args.te, args.duration, args.repeats, args.out, with_profile=args.profile)
