"""The ``flypar`` command.

``flypar square`` and ``flypar stabilise`` (alias ``stabilize``) run the paper's
closed-loop experiments (§5.3, §5.2), print their summary and write the log and
figures; ``flypar model`` prints the robot's summary and draws its default pose;
``flypar urdf`` regenerates the URDF from parameters. Every subcommand takes
``--params FILE`` (robot parameters as TOML). Bad input prints the usage line
and a message, and exits with status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import FlyparError


def _add_params(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--params",
        metavar="FILE",
        type=Path,
        help="robot parameters as TOML (default: the project's, see docs/model.md)",
    )


def _load_params(args: argparse.Namespace):
    from .params import RobotParams

    return RobotParams() if args.params is None else RobotParams.load(args.params)


def _cmd_urdf(args: argparse.Namespace) -> int:
    from .urdf import DEFAULT_URDF, write_urdf

    path = write_urdf(args.out or DEFAULT_URDF, _load_params(args))
    print(f"wrote {path}")
    return 0


def _cmd_model(args: argparse.Namespace) -> int:
    from .model import default_configuration, load_robot
    from .plots import pose_figure

    robot = load_robot(_load_params(args))
    print(robot.summary())
    q9 = default_configuration()
    print("  default pose     q9 = " + ", ".join(f"{x:.4g}" for x in q9))
    out = Path(args.out)
    path = out / "default_pose.png"
    pose_figure(robot, q9, path, title="default pose: φ = q21 = 60°, drones level")
    print(f"wrote {path}")
    return 0


def _bounded(convert, lowest: float, inclusive: bool, what: str):
    """An argparse type: ``convert`` the text, then require it ≥ (or >) ``lowest`` and finite."""

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            kind = "an integer" if convert is int else "a number"
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind}") from None
        above = value >= lowest if inclusive else value > lowest
        if not (above and value < float("inf")):
            raise argparse.ArgumentTypeError(f"{text!r} must be {what}")
        return value

    return parse


_positive = _bounded(float, 0.0, False, "a positive number")
_non_negative = _bounded(float, 0.0, True, "a non-negative number")
_count = _bounded(int, 1, True, "at least 1")


def _cmd_run(args: argparse.Namespace) -> int:
    from .errors import DivergenceError
    from .sim import simulate, summary_table

    scenario = "stabilise" if args.command in ("stabilise", "stabilize") else "square"
    try:
        result = simulate(
            scenario,
            params=_load_params(args),
            t_e=args.te,
            noise=args.noise,
            seed=args.seed,
            duration=args.duration,
            perturbation_compensation=not args.no_perturbation_compensation,
            progress=not args.quiet,
        )
    except DivergenceError as exc:
        print(f"flypar {args.command}: {exc}", file=sys.stderr)
        if exc.result is not None:
            paths = exc.result.save(args.out)
            print(
                f"wrote the partial run ({', '.join(sorted(p.name for p in paths.values()))}) "
                f"to {args.out}/",
                file=sys.stderr,
            )
        return 1
    print(summary_table(result.summary))
    paths = result.save(args.out)
    print(f"wrote {', '.join(sorted(p.name for p in paths.values()))} to {args.out}/")
    if args.viz:
        from .model import load_robot
        from .viz import replay

        print("replaying in Meshcat (Ctrl-C to stop) ...")
        replay(load_robot(result.params), result.t, result.q)
    return 0


def _add_run_flags(parser: argparse.ArgumentParser, scenario: str) -> None:
    _add_params(parser)
    parser.add_argument(
        "--te",
        type=_positive,
        default=3.0,
        metavar="S",
        help="time per edge of the square (s, default 3)",
    )
    parser.add_argument(
        "--noise",
        type=_non_negative,
        default=1e-3,
        metavar="X",
        help="half-width of the uniform measurement noise (m or rad, default "
        "1e-3; 0 = ideal sensors, no encoder quantisation)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the noise (default 0)")
    parser.add_argument(
        "--duration",
        type=_positive,
        metavar="S",
        help="length of the run (s; default 6 for stabilise, 3 + 4 te + 1 for square)",
    )
    parser.add_argument(
        "--no-perturbation-compensation", action="store_true", help="switch eq. (29) off"
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        default=f"out/{scenario}",
        help=f"output folder (default: out/{scenario})",
    )
    parser.add_argument("--viz", action="store_true", help="replay the run in Meshcat afterwards")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _noise_list(text: str) -> list[float]:
    values = [_non_negative(part) for part in text.split(",") if part.strip()]
    if not values:
        raise argparse.ArgumentTypeError("give at least one noise level, e.g. 1e-3,1e-2")
    return values


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import markdown, sweep

    result = sweep(
        args.noise,
        args.seeds,
        t_e=args.te,
        duration=args.duration,
        params=_load_params(args) if args.params else None,
        workers=args.workers,
        scheduler=args.scheduler,
        out=args.out,
        progress=not args.quiet,
    )
    print(markdown(result.table), end="")
    print(f"wrote {', '.join(sorted(p.name for p in result.paths.values()))} to {args.out}/")
    if result.interrupted:
        done = len(result.runs)
        print(f"flypar sweep: interrupted; kept the {done} finished runs", file=sys.stderr)
        return 130
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``flypar`` command."""
    parser = argparse.ArgumentParser(
        prog="flypar",
        description="Model, simulate and control the flying parallel robot (Six et al. 2017).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("square", help="track the square of paper §5.3 (the main job)")
    _add_run_flags(p, "square")
    p.set_defaults(func=_cmd_run)
    p = sub.add_parser(
        "stabilise", aliases=["stabilize"], help="stabilise from level drones, paper §5.2"
    )
    _add_run_flags(p, "stabilise")
    p.set_defaults(func=_cmd_run)
    p = sub.add_parser("sweep", help="Monte Carlo robustness: the square for noise levels × seeds")
    _add_params(p)
    p.add_argument(
        "--noise",
        type=_noise_list,
        default=[1e-3, 3e-3, 1e-2],
        metavar="LIST",
        help="comma-separated noise half-widths (default 1e-3,3e-3,1e-2)",
    )
    p.add_argument(
        "--seeds",
        type=_count,
        default=20,
        metavar="N",
        help="seeds 0 … N−1 per noise level (default 20)",
    )
    p.add_argument(
        "--te", type=_positive, default=3.0, metavar="S", help="time per edge (s, default 3)"
    )
    p.add_argument("--duration", type=_positive, metavar="S", help="shorten every run (s)")
    p.add_argument(
        "--workers", type=_count, metavar="N", help="local processes (default: one per core)"
    )
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on a Dask cluster, e.g. tcp://127.0.0.1:8786"
    )
    p.add_argument("--out", metavar="DIR", default="out/sweep", help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)
    p = sub.add_parser("model", help="print the robot's summary and draw its default pose")
    _add_params(p)
    p.add_argument("--out", metavar="DIR", default="out", help="output folder (default: out)")
    p.set_defaults(func=_cmd_model)
    p = sub.add_parser("urdf", help="write the URDF generated from the parameters")
    _add_params(p)
    p.add_argument(
        "--out",
        metavar="FILE",
        type=Path,
        help="URDF file to write (default: urdf/flying_parallel_robot.urdf)",
    )
    p.set_defaults(func=_cmd_urdf)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the ``flypar`` command with ``argv``; return its exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except FlyparError as exc:
        parser.print_usage(sys.stderr)
        print(f"flypar {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
