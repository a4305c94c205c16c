"""The ``flypar`` command.

``flypar model`` prints the robot's summary and draws its default pose;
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
        "--params", metavar="FILE", type=Path, help="robot parameters as TOML (default: robot.md's)"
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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``flypar`` command."""
    parser = argparse.ArgumentParser(
        prog="flypar",
        description="Model, simulate and control the flying parallel robot (Six et al. 2017).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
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
