"""Wall time and real-time factor of the whole default square, logging on as in the CLI.

Both engines side by side: the compiled one (the whole loop in the kernel) and the Python
reference; and the compiled autopilot mode (torque setpoints at 250 Hz, rotors of 30 ms:
docs/autopilot.md). With ``--profile`` it also prints where the compiled run's time goes
(cProfile, by own time: what is left in Python).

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


def profile(duration: float, top: int = 15, engine: str = "compiled") -> str:
    """cProfile of a run of ``duration`` seconds: the functions with the most own time."""
    robot = flypar.load_robot()
    profiler = cProfile.Profile()
    profiler.enable()
    flypar.simulate("square", duration=duration, robot=robot, engine=engine)
    profiler.disable()
    text = io.StringIO()
    pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(top)
    return text.getvalue()


def time_runs(engine: str, robot, t_e: float, duration, repeats: int, **options) -> dict:
    """Wall times of ``repeats`` runs of the square on ``engine``; the best one's figures."""
    flypar.simulate("square", t_e=t_e, duration=0.05, robot=robot, engine=engine, **options)
    walls = []
    for _ in range(repeats):
        start = time.perf_counter_ns()
        result = flypar.simulate(
            "square", t_e=t_e, duration=duration, robot=robot, engine=engine, **options
        )
        walls.append((time.perf_counter_ns() - start) / 1e9)
    best, simulated = min(walls), float(result.t[-1])
    return {
        "simulated_s": simulated,
        "wall_s": walls,
        "best_wall_s": best,
        "real_time_factor": simulated / best,
        "per_tick_us": best / len(result.t) * 1e6,
        "effector_rms_mm": result.summary["effector_error_mm"]["rms"],
    }


def run(
    t_e: float = 3.0,
    duration=None,
    repeats: int = 1,
    out=None,
    quiet=False,
    with_profile=False,
    python_repeats: int = 1,
) -> dict:
    """Run the square with logging (as ``flypar square``) on both engines; keep the best."""
    robot = flypar.load_robot()
    lagging = flypar.load_robot(flypar.RobotParams(rotor_time_constant=0.03))
    engines = {
        "compiled": time_runs("compiled", robot, t_e, duration, repeats),
        "python": time_runs("python", robot, t_e, duration, python_repeats),
        "compiled, autopilots at 250 Hz": time_runs(
            "compiled", lagging, t_e, duration, repeats, offboard=flypar.Offboard(250.0)
        ),
    }
    figures = {
        "t_e_s": t_e,
        "simulated_s": engines["compiled"]["simulated_s"],
        "engines": engines,
        "speedup": engines["compiled"]["real_time_factor"] / engines["python"]["real_time_factor"],
        "target_real_time_factor": 25.0,
    }
    if with_profile:
        figures["profile"] = profile(min(figures["simulated_s"], 3.0))
    path = write("scenario", figures, out)
    if not quiet:
        print(
            f"square, t_e = {t_e:g} s, {figures['simulated_s']:g} s simulated, full log; "
            "target: compiled real-time factor ≥ 25 (direct and autopilot modes)"
        )
        rows = [
            (
                name,
                f"{e['best_wall_s']:.2f}",
                f"{e['real_time_factor']:.1f}",
                f"{e['per_tick_us']:.0f}",
                f"{e['effector_rms_mm']:.4f}",
            )
            for name, e in engines.items()
        ]
        header = ("engine", "wall time (s)", "real-time factor", "µs per tick (all in)")
        print(table(rows, (*header, "effector RMS (mm)")))
        print(f"the compiled engine is {figures['speedup']:.0f}× faster")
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
