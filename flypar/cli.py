"""The ``flypar`` command.

``flypar square`` and ``flypar stabilise`` (alias ``stabilize``) run the paper's
closed-loop experiments (§5.3, §5.2), print their summary and write the log and
figures; ``flypar model`` prints the robot's summary and draws its default pose;
``flypar urdf`` writes the URDF generated from parameters; ``flypar params``,
``flypar gains`` and ``flypar autopilot`` print complete TOML templates; ``flypar sweep``
runs Monte Carlo sweeps. Every subcommand takes ``--params FILE`` (robot parameters as TOML). Bad
input prints the subcommand's usage line and a message, and exits with status 2,
before any simulation time is spent; a closed output pipe ends the command quietly.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path

from .errors import FlyparError, InputError
from .sim.options import LONGEST_EDGE, MAX_DURATION


def _add_params(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--params",
        metavar="FILE",
        type=Path,
        help="robot parameters as TOML (default: the project's, see docs/model.md)",
    )


def _load_params(args: argparse.Namespace):
    from .robot.params import RobotParams

    return RobotParams() if args.params is None else RobotParams.load(args.params)


def _cmd_urdf(args: argparse.Namespace) -> int:
    from .robot.params import RobotParams
    from .robot.urdf import DEFAULT_URDF, write_urdf

    params = _load_params(args)
    if args.out is None and params != RobotParams():
        raise InputError(
            f"{args.params} differs from the default parameters, and without --out the "
            f"packaged {DEFAULT_URDF.name} would be rewritten: give --out FILE"
        )
    path = write_urdf(args.out or DEFAULT_URDF, params)
    print(f"wrote {path}")
    return 0


def _cmd_params(args: argparse.Namespace) -> int:
    if args.template and args.params:
        raise InputError("--template prints the defaults: give --template or --params, not both")
    print(_load_params(args).to_toml(comments=True), end="")
    return 0


def _cmd_gains(args: argparse.Namespace) -> int:
    if args.template and (args.gains or args.gain):
        raise InputError("--template prints the defaults: give --template or gains, not both")
    print(_load_gains(args).to_toml(comments=True), end="")
    return 0


def _cmd_model(args: argparse.Namespace) -> int:
    from .engine import engine_status
    from .robot.model import default_configuration
    from .robot.robot import load_robot
    from .viz.plots import pose_figure

    robot = load_robot(_load_params(args))
    print(robot.summary())
    q9 = default_configuration()
    print("  default pose     q9 = " + ", ".join(f"{x:.4g}" for x in q9))
    print(f"  engine           {engine_status()}")
    out = Path(args.out)
    path = out / "default_pose.png"
    pose_figure(robot, q9, path, title="default pose: φ = q21 = 60°, drones level")
    print(f"wrote {path}")
    return 0


def _bounded(convert, lowest: float, inclusive: bool, what: str, highest: float = float("inf")):
    """An argparse type: ``convert`` the text, then require it ≥ (or >) ``lowest``, finite
    and at most ``highest``."""

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            kind = "an integer" if convert is int else "a number"
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind}") from None
        above = value >= lowest if inclusive else value > lowest
        if not (above and value < float("inf") and value <= highest):
            raise argparse.ArgumentTypeError(f"{text!r} must be {what}")
        return value

    return parse


_positive = _bounded(float, 0.0, False, "a positive number")
_duration = _bounded(
    float, 0.0, False, f"a positive number of seconds, at most {MAX_DURATION:g}", MAX_DURATION
)
_edge_time = _bounded(
    float, 0.0, False, f"a positive number of seconds, at most {LONGEST_EDGE:g}", LONGEST_EDGE
)
_seed = _bounded(int, 0, True, "a non-negative integer")
_non_negative = _bounded(float, 0.0, True, "a non-negative number")
_count = _bounded(int, 1, True, "at least 1")


def _noise(text: str) -> float:
    """An argparse type: a measurement noise half-width (m or rad), as :func:`check_noise`."""
    from .sim.options import NOISE_MAX, check_noise

    value = _non_negative(text)
    try:
        return check_noise(value)
    except InputError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a measurement noise: at most {NOISE_MAX:g} (m or rad)"
        ) from None


def _gain(text: str) -> tuple[str, float]:
    """An argparse type: ``NAME=VALUE`` of one gain."""
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=VALUE, e.g. chain=4")
    return name.strip(), _positive(value)


def _load_gains(args: argparse.Namespace):
    from dataclasses import asdict

    from .control.cascade import Gains

    values = asdict(Gains.load(args.gains)) if getattr(args, "gains", None) else {}
    values |= dict(getattr(args, "gain", None) or [])
    return Gains.from_dict(values)


def _vector(count: int, what: str):
    """An argparse type: ``count`` comma-separated finite numbers."""

    def parse(text: str) -> tuple[float, ...]:
        parts = text.split(",")
        try:
            values = tuple(float(part) for part in parts)
        except ValueError:
            values = ()
        if len(values) != count or not all(abs(v) < float("inf") for v in values):
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}")
        return values

    return parse


def _wind(text: str) -> tuple[float, float]:
    std, tau = _vector(2, "STD,TAU, e.g. 0.3,0.5 (N, s)")(text)
    if std < 0 or tau <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: STD must be >= 0 N and TAU > 0 s")
    return std, tau


def _gusts(text: str) -> tuple[float, float]:
    """An argparse type: ``SIGMA_W[,ALTITUDE]`` of the Dryden gusts (m/s, m; altitude 10 m)."""
    from .world.disturbances import Disturbances
    from .world.turbulence import MAX_ALTITUDE

    parts = text.split(",")
    if len(parts) > 2:
        raise argparse.ArgumentTypeError(f"{text!r} is not SIGMA_W[,ALTITUDE], e.g. 1 or 1,20")
    sigma = _non_negative(parts[0])
    altitude = _positive(parts[1]) if len(parts) == 2 else Disturbances.turbulence_altitude
    if altitude > MAX_ALTITUDE:
        raise argparse.ArgumentTypeError(
            f"{text!r}: ALTITUDE must be at most {MAX_ALTITUDE:g} m (the low-altitude Dryden model)"
        )
    return sigma, altitude


def _add_disturbance_flags(parser: argparse.ArgumentParser, drawn: bool = False) -> None:
    """The plant and the world: the run commands' flags, or with ``drawn`` the sweep's, whose
    rotor lag, wind and delay are drawn per run (:func:`_add_condition_flags`)."""
    group = parser.add_argument_group("the plant is not the model (docs/robustness.md)")
    group.add_argument(
        "--plant-params",
        metavar="FILE",
        type=Path,
        help="the plant's robot parameters as TOML (default: the controller's, --params)",
    )
    if not drawn:
        _add_fixed_condition_flags(group)
    group.add_argument(
        "--tool-force",
        type=_vector(3, "FX,FY,FZ, e.g. 0,1,0 (N)"),
        metavar="FX,FY,FZ",
        help="force at the tool, world frame (N)",
    )
    group.add_argument(
        "--tool-force-start",
        type=_non_negative,
        default=0.0,
        metavar="S",
        help="when the tool force starts (s, default 0)",
    )
    group.add_argument(
        "--tool-force-period",
        type=_positive,
        metavar="S",
        help="make the tool force a sinusoid of this period (s)",
    )
    _add_air_flags(group)
    group.add_argument(
        "--wind-axes",
        default="yz",
        metavar="AXES",
        help='world axes of the wind, with --wind (default "yz", the robot\'s plane; "xyz" in 3-D)',
    )
    group.add_argument(
        "--no-disturbance-observer",
        action="store_true",
        help="do not estimate and cancel the acceleration the model does not explain",
    )


def _add_air_flags(group) -> None:
    """A run's moving air: a mean wind and Dryden gusts, and the drones' drag area."""
    group.add_argument(
        "--mean-wind",
        type=_vector(3, "WX,WY,WZ, e.g. 3,0,0 (m/s)"),
        metavar="WX,WY,WZ",
        help="mean wind, world frame (m/s): a steady drag on each drone that also carries "
        "the gusts",
    )
    group.add_argument(
        "--gusts",
        type=_gusts,
        metavar="SIGMA_W[,ALTITUDE]",
        help="Dryden turbulence: vertical gust intensity sigma_w (m/s) and the altitude "
        "that sets the gusts' scales (m, default 10)",
    )
    group.add_argument(
        "--drag-area",
        type=_positive,
        metavar="CDA",
        help="drag area C_dA of each drone (m², default 0.05), with --mean-wind or --gusts",
    )


def _add_fixed_condition_flags(group) -> None:
    """A run's rotor lag, wind and delay, each one value (the sweep draws them instead)."""
    group.add_argument(
        "--rotor-lag",
        type=_non_negative,
        metavar="S",
        help="time constant of each rotor's first-order lag (s), the robot's: the plant "
        "lags by it and the controller knows it (default: --params', 0)",
    )
    group.add_argument(
        "--plant-rotor-lag",
        type=_non_negative,
        metavar="S",
        help="the plant's rotor time constant (s) when it is not the controller's "
        "(default: --rotor-lag's); e.g. --plant-rotor-lag 0.03 alone: a lag the controller "
        "is not told of",
    )
    group.add_argument(
        "--wind",
        type=_wind,
        metavar="STD,TAU",
        help="random force on each drone: std (N) and correlation time (s), e.g. 0.3,0.5",
    )
    group.add_argument(
        "--delay",
        type=_bounded(int, 0, True, "a whole number of ticks >= 0"),
        default=0,
        metavar="N",
        help="the controller sees the measurement of N ticks ago (default 0)",
    )


def _disturbances(args: argparse.Namespace):
    from .world.disturbances import Disturbances

    wind = args.wind or (0.0, 0.5)
    return Disturbances(
        **_tool_and_air(args),
        wind_std=wind[0],
        wind_correlation_time=wind[1],
        measurement_delay=args.delay,
    )


def _tool_and_air(args: argparse.Namespace) -> dict:
    """The fields of :class:`Disturbances` the run commands and the sweep share: the tool
    force, the moving air and the wind's axes."""
    from .world.disturbances import Disturbances

    gusts = args.gusts or (0.0, Disturbances.turbulence_altitude)
    return {
        "tool_force": args.tool_force or (0.0, 0.0, 0.0),
        "tool_force_start": args.tool_force_start,
        "tool_force_period": args.tool_force_period,
        "wind_axes": args.wind_axes,
        "mean_wind": args.mean_wind or (0.0, 0.0, 0.0),
        "gust_intensity": gusts[0],
        "turbulence_altitude": gusts[1],
        "drag_area": Disturbances.drag_area if args.drag_area is None else args.drag_area,
    }


def _plant_params(args: argparse.Namespace):
    from .robot.params import RobotParams

    return None if args.plant_params is None else RobotParams.load(args.plant_params)


def _robot_and_plant(args: argparse.Namespace):
    """(params, plant_params) of a run: --params and --plant-params, with --rotor-lag (the
    robot's: both) and --plant-rotor-lag (the plant's alone) applied."""
    from dataclasses import replace

    params, plant_params = _load_params(args), _plant_params(args)
    if args.rotor_lag is not None:
        params = replace(params, rotor_time_constant=args.rotor_lag)
        if plant_params is not None:
            plant_params = replace(plant_params, rotor_time_constant=args.rotor_lag)
    if args.plant_rotor_lag is not None:
        plant = params if plant_params is None else plant_params
        plant_params = replace(plant, rotor_time_constant=args.plant_rotor_lag)
    return params, plant_params


def _progress(args: argparse.Namespace) -> bool:
    """Show a progress bar: not asked to be quiet, and the bar's stream is a terminal."""
    return not args.quiet and sys.stderr.isatty()


def _cmd_run(args: argparse.Namespace) -> int:
    from .errors import DivergenceError
    from .sim import simulate, summary_table
    from .sim.output import prepare_folder

    scenario = {"stabilize": "stabilise"}.get(args.command, args.command)
    (params, plant_params) = _robot_and_plant(args)
    gains = _load_gains(args) if (args.gains or args.gain) else None  # None: the task's own
    disturbances = _disturbances(args)
    out = prepare_folder(args.out, overwrite=args.overwrite)  # before planning or simulating
    extra = {}
    if scenario == "square":  # the others have no --te
        extra["t_e"] = 3.0 if args.te is None else args.te
        if args.plan is not None:  # the planner's shapes (flypar plan)
            extra["trajectory"] = _planned_square(args, params, extra["t_e"])
    offboard = _offboard(args)
    if offboard is not None:
        extra["offboard"] = offboard
    sensors = _sensors(args)
    if sensors is not None:
        extra["sensors"] = sensors
    if scenario in ("push", "ceiling"):
        extra.update(_push_options(args, ceiling=scenario == "ceiling"))
    elif args.out_of_plane:  # its controller (with the gains asked for) and estimator
        from .control.presets import out_of_plane_settings

        own = gains if (args.gains or args.gain) else None
        extra.update(out_of_plane_settings(own, not args.no_perturbation_compensation))
    save = {
        "formats": args.format,
        "dpi": args.dpi,
        "replay": not args.no_replay,
        "overwrite": args.overwrite,
    }
    try:
        result = simulate(
            scenario,
            params=params,
            gains=gains,
            **extra,
            noise=args.noise,
            seed=args.seed,
            duration=args.duration,
            perturbation_compensation=not args.no_perturbation_compensation,
            plant_params=plant_params,
            disturbances=disturbances,
            disturbance_observer=not args.no_disturbance_observer,
            plant=args.plant,
            engine=args.engine,
            progress=_progress(args),
        )
    except DivergenceError as exc:
        print(f"flypar {args.command}: {exc}", file=sys.stderr)
        if exc.result is not None:
            paths = exc.result.save(out, **save)
            print(
                f"wrote the partial run ({', '.join(sorted(p.name for p in paths.values()))}) "
                f"to {out}/",
                file=sys.stderr,
            )
        return 1
    paths = result.save(out, **save)  # the results first: a closed pipe cannot lose them
    print(summary_table(result.summary))
    print(f"wrote {', '.join(sorted(p.name for p in paths.values()))} to {out}/")
    if args.viz:
        _serve(result)
    return 0


def _planned_square(args: argparse.Namespace, params, t_e: float):
    """The square's trajectory of ``--plan``: read from its FILE (whose edge times an explicit
    --te must match), or planned now at ``t_e``."""
    from .errors import InputError
    from .planning import load_plan, plan
    from .robot.robot import load_robot

    if args.plan != "now":
        trajectory = load_plan(args.plan)
        edges = trajectory.durations
        if args.te is not None and any(abs(e - args.te) > 1e-9 for e in edges):
            raise InputError(
                f"--te {args.te:g} s disagrees with the edge times of {args.plan} "
                f"({', '.join(f'{e:g}' for e in edges)} s): fly it without --te, or plan "
                f"again with flypar plan --te {args.te:g}"
            )
        return trajectory
    print(f"planning the square's shapes at t_e = {t_e:g} s…", flush=True)
    result = plan(robot=load_robot(params), t_e=t_e)
    peak = result.peak_rotor_force
    print(f"planned the square's shapes at t_e = {t_e:g} s: peak rotor force {peak:.2f} N")
    return result.trajectory


def _cmd_plan(args: argparse.Namespace) -> int:
    from .planning import fastest, plan, save_plan
    from .robot.robot import load_robot
    from .sim.output import prepare_folder
    from .viz.plots import figure_plan

    robot = load_robot(_load_params(args))
    out = prepare_folder(args.out, overwrite=True, markers=("plan.json",))
    out.mkdir(parents=True, exist_ok=True)
    options = {"robot": robot, "objective": args.objective, "shaped": args.shaped}
    if args.fastest:
        print("searching the shortest edge time with feasible shapes (bisection)…", flush=True)
        result = fastest(**options, low=args.fastest_low, high=args.te)
    else:
        print(f"planning the square's shapes at t_e = {args.te:g} s…", flush=True)
        result = plan(t_e=args.te, **options)
    path = save_plan(result, out / "plan.json")
    figure = figure_plan(result, robot.params.rotor_force_min, robot.params.rotor_force_max)
    figure.savefig(out / "plan_margin.png", dpi=120)
    for name, value in result.summary().items():
        print(f"{name}: {value}")
    print(f"wrote {path.name}, plan_margin.png to {out}/; fly it: flypar square --plan {path}")
    return 0


def _cmd_limits(args: argparse.Namespace) -> int:
    from .studies.limits import square_limits

    print("bisecting the tool's mass and the edge time (each step checks or plans the square)…")
    limits = square_limits(
        _load_params(args),
        t_e=args.te,
        rotor_margin=args.rotor_margin,
        planned_fastest=not args.quick,
        progress=lambda line: print(line, flush=True),
    )
    for line in limits.lines():
        print(line)
    return 0


def _serve(run) -> None:
    """Serve ``run``'s animation on a live Meshcat server until Ctrl-C or SIGTERM; then
    stop the server that Meshcat started (a SIGTERM reaches this process alone, and its
    server would outlive it, holding port 7000)."""
    import signal
    import time

    from .viz.replay import serve

    def stop(signum, frame):
        raise KeyboardInterrupt

    viewer = serve(run)
    print(f"serving the run's animation at {viewer.url()} (Ctrl-C to stop)", flush=True)
    previous = signal.signal(signal.SIGTERM, stop)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        print("stopped")
    finally:
        signal.signal(signal.SIGTERM, previous)
        server = getattr(getattr(viewer, "window", None), "server_proc", None)
        if server is not None and server.poll() is None:
            server.terminate()
            server.wait(timeout=5.0)


def _cmd_mjcf(args: argparse.Namespace) -> int:
    from .robot.mjcf import write_mjcf

    path = write_mjcf(args.out, _load_params(args), meshes=not args.boxes)
    print(f"wrote {path}: load it with mujoco.MjModel.from_xml_path({str(path)!r})")
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    from .viz.replay import load_run, write_replay

    run = load_run(args.folder, _load_params(args) if args.params else None)
    out = Path(args.out) if args.out else Path(args.folder) / "replay.html"
    path = write_replay(run, out)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB): open it in a browser")
    if args.viz:
        _serve(run)
    return 0


def _push_options(args: argparse.Namespace, ceiling: bool = False) -> dict:
    """simulate()'s push options from the push command's flags (the wall's block, or the
    ceiling's)."""
    from .control.interaction import ceiling_wall, push_wall

    wall = (ceiling_wall if ceiling else push_wall)(
        stiffness=args.wall_stiffness, damping=args.wall_damping, friction=args.friction
    )
    return {"environment": [wall], "force": args.force, "mode": args.mode}


def _sensors(args: argparse.Namespace):
    """The :class:`SensorSettings` of a run's flags (--noise, --seed, the motion capture's,
    the push's force sensor), or None where they are simulate()'s own."""
    from .world.sensors import SensorSettings

    fields = {}
    if args.mocap_rate is not None or args.mocap_latency is not None:
        if args.mocap_rate is None:
            raise InputError("--mocap-latency is the motion capture's: give --mocap-rate with it")
        fields.update(mocap_rate=args.mocap_rate, mocap_latency=args.mocap_latency or 0.0)
    no_sensor = getattr(args, "no_force_sensor", False)  # the push's flags
    force_noise = getattr(args, "force_noise", None)
    if no_sensor or force_noise is not None:
        fields.update(
            force_sensor=not no_sensor, force_noise=0.05 if force_noise is None else force_noise
        )
    if not fields:
        return None
    return SensorSettings(
        noise=args.noise,
        encoder_counts=None if args.noise == 0 else SensorSettings.encoder_counts,
        seed=args.seed,
        **fields,
    )


def _add_push_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--force",
        type=_positive,
        default=2.0,
        metavar="N",
        help="desired normal force during the slide (N, default 2); refused above the "
        "robot's capability at the contact pose",
    )
    parser.add_argument(
        "--wall-stiffness",
        type=_positive,
        default=1000.0,
        metavar="K",
        help="the tool's pad on the wall (N/m, default 1000)",
    )
    parser.add_argument(
        "--wall-damping",
        type=_bounded(float, 0.0, True, "a damping (N·s/m)"),
        default=10.0,
        metavar="C",
        help="its damping (N·s/m, default 10)",
    )
    parser.add_argument(
        "--friction",
        type=_bounded(float, 0.0, True, "a friction coefficient"),
        default=0.3,
        metavar="MU",
        help="Coulomb friction coefficient between the tool and the wall (default 0.3)",
    )
    parser.add_argument(
        "--mode",
        choices=("force", "impedance"),
        default="force",
        help="force/position control in contact: direct force control with integral "
        "action (default) or impedance",
    )
    parser.add_argument(
        "--no-force-sensor",
        action="store_true",
        help="no force sensor at the tool: the force is estimated from the disturbance estimate",
    )
    parser.add_argument(
        "--force-noise",
        type=_bounded(float, 0.0, True, "a force noise (N)"),
        metavar="N",
        help="half-width of the force sensor's uniform noise (N, default 0.05)",
    )


def _add_gain_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--gains",
        metavar="FILE",
        type=Path,
        help="controller gains as TOML (`flypar gains --template` prints one)",
    )
    parser.add_argument(
        "--gain",
        metavar="NAME=VALUE",
        type=_gain,
        action="append",
        help="set one gain (rad/s), over --gains: roll, yaw_pitch, chain, lateral or "
        "damping; repeat for several, e.g. --gain chain=4 --gain roll=25",
    )


def _add_out_of_plane_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out-of-plane",
        action="store_true",
        help="cancel forces out of the robot's plane: the lateral loop cancels the "
        "estimated x force, at 4 rad/s, with the attitude's feedforward from the models "
        "(flypar.out_of_plane_settings; --gains/--gain then replace its gains)",
    )


def _outer_rate(text: str) -> float:
    """An argparse type: an outer rate (Hz) that divides the 1 kHz control rate."""
    from .control.autopilot import ticks_per_period
    from .errors import ParameterError

    rate = _positive(text)
    try:
        ticks_per_period("--outer-rate", rate, 1e-3)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc.reason}") from None
    return rate


def _add_autopilot_flags(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("the drones' own autopilots (docs/autopilot.md)")
    group.add_argument(
        "--autopilot",
        nargs="?",
        const=True,
        metavar="FILE",
        help="fly the drones with their own autopilots (PX4-like attitude and rate loops), "
        "the cascade offboard at --outer-rate; FILE: the autopilots' settings as TOML "
        "(flypar autopilot --template prints them)",
    )
    group.add_argument(
        "--outer-rate",
        type=_outer_rate,
        metavar="HZ",
        help="rate of the offboard estimator and cascade, and of the setpoints (Hz, default "
        "250; it divides 1000 and is at least 25: 250, 200, 125, 100, 50, 40, 25), with "
        "--autopilot",
    )
    group.add_argument(
        "--setpoints",
        choices=("torque", "rates", "attitude"),  # flypar.control.autopilot.SETPOINT_LEVELS
        help="what the drones are sent (default torque): thrust and torques; attitude, body "
        "rates and thrust; or attitude and thrust alone (SET_ATTITUDE_TARGET), with --autopilot",
    )
    group.add_argument(
        "--mocap-rate",
        type=_bounded(float, 0.0, False, "a rate in Hz > 0, at most 1000", 1000.0),
        metavar="HZ",
        help="measure the tool's, the links' and the drones' poses by a motion capture at "
        "this rate (Hz), q21 by the encoders every millisecond (default: every coordinate "
        "every control period)",
    )
    group.add_argument(
        "--mocap-latency",
        type=_bounded(float, 0.0, True, "a time in s >= 0, at most 0.1", 0.1),
        metavar="S",
        help="age of a motion-capture sample when the estimator gets it (s, default 0), "
        "with --mocap-rate",
    )


def _offboard(args: argparse.Namespace):
    """The autopilot mode of --autopilot, --outer-rate and --setpoints, or None."""
    if not getattr(args, "autopilot", None):
        for flag, value in (("--outer-rate", args.outer_rate), ("--setpoints", args.setpoints)):
            if value is not None:
                raise InputError(f"{flag} sets the autopilot mode: give --autopilot with it")
        return None
    from .control.autopilot import AutopilotSettings
    from .control.offboard import Offboard

    settings = AutopilotSettings()
    if args.autopilot is not True:
        settings = AutopilotSettings.load(args.autopilot)
    return Offboard(
        outer_rate=250.0 if args.outer_rate is None else args.outer_rate,
        setpoints=args.setpoints or "torque",
        autopilot=settings,
    )


def _cmd_autopilot(args: argparse.Namespace) -> int:
    from .control.autopilot import AutopilotSettings

    if args.template and args.autopilot:
        raise InputError("--template prints the defaults: give --template or FILE, not both")
    settings = AutopilotSettings.load(args.autopilot) if args.autopilot else AutopilotSettings()
    print(settings.to_toml(comments=True), end="")
    return 0


def _add_run_flags(parser: argparse.ArgumentParser, scenario: str) -> None:
    _add_params(parser)
    _add_gain_flags(parser)
    _add_autopilot_flags(parser)
    if scenario == "square":
        parser.add_argument(
            "--te",
            type=_edge_time,
            metavar="S",
            help="time per edge of the square (s, default 3; with --plan FILE, the plan's)",
        )
        _add_plan_flag(parser)
    parser.add_argument(
        "--noise",
        type=_noise,
        default=1e-3,
        metavar="X",
        help="half-width of the uniform measurement noise (m or rad, default "
        "1e-3, at most 0.1; 0 = ideal sensors, no encoder quantisation)",
    )
    parser.add_argument("--seed", type=_seed, default=0, help="seed of the noise (default 0)")
    default = {
        "stabilise": "6",
        "square": "3 + 4 te + 1",
        "push": "until 1 s after the back-off",
        "ceiling": "until 1 s after the back-off",
        "flip": "until 2 s after the return",
    }[scenario]
    parser.add_argument(
        "--duration",
        type=_duration,
        metavar="S",
        help=f"length of the run (s, default {default}); the summary says its window",
    )
    parser.add_argument(
        "--no-perturbation-compensation", action="store_true", help="switch eq. (29) off"
    )
    if scenario not in ("push", "ceiling"):  # the push flies its own controller
        _add_out_of_plane_flag(parser)
    parser.add_argument(
        "--out",
        metavar="DIR",
        default=f"out/{scenario}",
        help=f"output folder (default: out/{scenario}); one that holds another run is "
        "refused unless --overwrite",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace the run already in --out")
    parser.add_argument(
        "--format",
        type=_formats,
        default=("png",),
        metavar="LIST",
        help="figure formats, comma-separated: png, pdf, svg (default png)",
    )
    parser.add_argument(
        "--dpi", type=_count, default=120, metavar="N", help="figure resolution (default 120)"
    )
    parser.add_argument(
        "--viz",
        action="store_true",
        help="serve the run's animation on a live Meshcat server afterwards, until Ctrl-C",
    )
    parser.add_argument(
        "--no-replay", action="store_true", help="do not write replay.html (the run's Meshcat page)"
    )
    parser.add_argument(
        "--plant",
        choices=("pinocchio", "mujoco"),
        default="pinocchio",
        help="the simulator the controller flies: flypar's (default) or MuJoCo's",
    )
    parser.add_argument(
        "--engine",
        choices=("compiled", "python"),  # flypar.engine.ENGINES
        default="compiled",
        help="who computes the loop: the compiled engine (default) or the Python reference",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_disturbance_flags(parser)


def _angle(singular_band: bool = False):
    """An argparse type: an angle in degrees, as :func:`flypar.robot.capability.check_angle_deg`."""

    def parse(text: str) -> float:
        from .robot.capability import check_angle_deg

        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number (deg)") from None
        try:
            return check_angle_deg("angle", value, singular_band=singular_band)
        except FlyparError as exc:
            raise argparse.ArgumentTypeError(f"{text}° {exc.reason}") from None

    return parse


def _cmd_capability(args: argparse.Namespace) -> int:
    import math

    from .errors import ParameterError
    from .robot.capability import force_capability, out_of_plane_authority
    from .robot.robot import load_robot
    from .studies.capability_map import DIRECTIONS, capability_figure

    robot = load_robot(_load_params(args))
    q_p = [0.0, 1.5, math.radians(args.phi), math.radians(args.q21)]
    try:  # every value before the first line: a pose that cannot hover is refused first
        reach = {name: force_capability(robot, q_p, u) for name, u in DIRECTIONS.items()}
        authority = out_of_plane_authority(robot, q_p)
    except ParameterError as exc:
        if exc.field != "q_p":
            raise
        args.parser.error(
            f"argument --phi/--q21: φ = {args.phi:g}°, q21 = {args.q21:g}°: {exc.reason}"
        )
    print(
        f"largest tool force (N) at φ = {args.phi:g}°, q21 = {args.q21:g}°, rotors within "
        f"[{robot.params.rotor_force_min:g}, {robot.params.rotor_force_max:g}] N:"
    )
    for name, force in reach.items():
        print(f"  along {name}: {force:8.3f}")
    a = authority
    yaw, pitch = a.pair_moment(1.0)
    print("out of the plane, held at rest (the world's force or moment on the robot):")
    print(
        f"  tool force along +x: {a.tool_force_x_plus:8.3f} N, "
        f"along -x: {a.tool_force_x_minus:.3f} N"
    )
    print(
        f"  moment about +z:     {a.yaw_moment_plus:8.3f} N·m, about -z: {a.yaw_moment_minus:.3f} "
        f"N·m (drag moments; with the pitch torques {a.best_yaw_moment_plus:.3f} and "
        f"{a.best_yaw_moment_minus:.3f})"
    )
    print(
        f"  F along +x on drone 1 and -F on drone 2: {yaw:+.3f}·F N·m about z, "
        f"{pitch:+.3f}·F N·m about y"
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = capability_figure(robot, args.phi, args.q21, out / "capability.png", step=args.step)
    print(f"wrote {path}")
    return 0


def _formats(text: str) -> tuple[str, ...]:
    from .sim.output import parse_formats

    try:
        return parse_formats(text)
    except FlyparError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _noise_list(text: str) -> list[float]:
    parts = text.split(",")
    if any(not part.strip() for part in parts):
        raise argparse.ArgumentTypeError(
            f"{text!r} has an empty entry: give noise levels like 1e-3,1e-2"
        )
    return [_noise(part.strip()) for part in parts]


def _mismatch(text: str) -> float:
    """An argparse type: a mismatch fraction, as :func:`flypar.studies.sweep.check_mismatch`."""
    from .studies.sweep import MISMATCH_MAX, check_mismatch

    value = _non_negative(text)
    try:
        return check_mismatch(value)
    except FlyparError:
        raise argparse.ArgumentTypeError(
            f"{text!r} must be a fraction in [0, {MISMATCH_MAX:g}), e.g. 0.1"
        ) from None


def _condition(name: str, whole: bool = False):
    """An argparse type: ``LO,HI`` (a uniform range) or one value (fixed), checked as the
    field ``name`` of :class:`flypar.studies.sweep.Conditions`; the range ``(LO, HI)``."""

    def parse(text: str) -> tuple[float, float]:
        from .studies.sweep import Conditions

        kind = "whole numbers of ticks" if whole else "numbers"
        try:
            values = [(int if whole else float)(part) for part in text.split(",")]
        except ValueError:
            values = []
        if len(values) not in (1, 2):
            raise argparse.ArgumentTypeError(f"{text!r} is not LO,HI or one value ({kind})")
        try:
            conditions = Conditions(**{name: values[0] if len(values) == 1 else tuple(values)})
        except FlyparError as exc:
            raise argparse.ArgumentTypeError(f"{text!r}: {getattr(exc, 'reason', exc)}") from None
        return getattr(conditions, name)

    return parse


def _lag_error(text: str) -> float:
    """An argparse type: the controller's relative lag error, a fraction in [0, 1)."""
    value = _non_negative(text)
    if value >= 1.0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a fraction in [0, 1), e.g. 0.2")
    return value


def _sweep_conditions(args: argparse.Namespace):
    """The sweep's :class:`~flypar.studies.sweep.Conditions`, or ``None`` if it draws none."""
    from .studies.sweep import Conditions

    ranges = {
        "rotor_lag": args.rotor_lag,
        "wind": args.wind,
        "delay": args.delay,
        "noise": args.noise_range,
    }
    if all(value is None for value in ranges.values()) and args.lag_error == 0.0:
        return None
    return Conditions(
        **ranges, lag_error=args.lag_error, wind_time=args.wind_time, wind_axes=args.wind_axes
    )


def _sweep_disturbances(args: argparse.Namespace):
    """The sweep's fixed disturbances: the tool force and the moving air (the wind and delay
    are drawn; the axes, with no wind here, are checked)."""
    from .world.disturbances import Disturbances

    return Disturbances(**_tool_and_air(args))


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .studies.sweep import sweep

    conditions = _sweep_conditions(args)
    if conditions is not None and conditions.noise is not None:
        noises = None
    elif args.noise is not None:
        noises = args.noise
    else:
        noises = [1e-3] if args.mismatch or conditions else [1e-3, 3e-3, 1e-2]
    result = sweep(
        noises,
        args.seeds,
        t_e=args.te,
        duration=args.duration,
        params=_load_params(args) if args.params else None,
        gains=_load_gains(args) if (args.gains or args.gain) else None,
        plant_params=_plant_params(args),
        disturbances=_sweep_disturbances(args),
        disturbance_observer=not args.no_disturbance_observer,
        mismatch=args.mismatch,
        conditions=conditions,
        out_of_plane=args.out_of_plane,
        workers=args.workers,
        scheduler=args.scheduler,
        out=args.out,
        resume=args.resume,
        overwrite=args.overwrite,
        progress=_progress(args),
    )
    print(result.markdown(), end="")
    if result.skipped:
        print(f"resumed: {result.skipped} runs were already in {args.out}/runs.csv")
    print(f"wrote {', '.join(sorted(p.name for p in result.paths.values()))} to {args.out}/")
    if result.interrupted:
        done = len(result.runs)
        print(f"flypar sweep: interrupted; kept the {done} finished runs", file=sys.stderr)
        return 130
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``flypar`` command."""
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="flypar",
        description="Model, simulate and control the flying parallel robot (Six et al. 2017).",
    )
    parser.add_argument("--version", action="version", version=f"flypar {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, func, help: str, aliases=()) -> argparse.ArgumentParser:
        # no abbreviations: ``sweep --seed 3`` is refused, not read as ``--seeds 3``
        p = sub.add_parser(
            name, aliases=list(aliases), help=help, description=help, allow_abbrev=False
        )
        p.set_defaults(func=func, parser=p)
        return p

    _add_run_commands(command)
    _add_plan_command(command)
    _add_limits_command(command)
    _add_capability_command(command)
    _add_replay_commands(command)
    _add_sweep_command(command)
    _add_file_commands(command)
    return parser


def _add_run_commands(command) -> None:
    """``square``, ``stabilise`` and ``push``: one run each."""
    _add_run_flags(
        command("square", _cmd_run, "track the square of paper §5.3 (the main job)"), "square"
    )
    _add_run_flags(
        command(
            "stabilise", _cmd_run, "stabilise from level drones, paper §5.2", aliases=["stabilize"]
        ),
        "stabilise",
    )
    p = command(
        "push", _cmd_run, "press the tool on a wall and slide it along (force/position control)"
    )
    _add_run_flags(p, "push")
    _add_push_flags(p)
    _add_run_flags(
        command(
            "flip",
            _cmd_run,
            "swing the chain through the Type-2 singularity to the tool above the drones, "
            "hold, and back (docs/reconfiguration.md)",
        ),
        "flip",
    )
    p = command(
        "ceiling",
        _cmd_run,
        "flip the tool above the drones, then press it on a ceiling at 2.8 m and slide it "
        "along (docs/reconfiguration.md)",
    )
    _add_run_flags(p, "ceiling")
    _add_push_flags(p)


def _add_plan_flag(parser: argparse.ArgumentParser) -> None:
    """``square --plan [FILE]``."""
    parser.add_argument(
        "--plan",
        nargs="?",
        const="now",
        metavar="FILE",
        help="fly the planner's chain shapes: those of FILE (written by `flypar plan`), "
        "or, without FILE, planned now at --te",
    )


def _add_plan_command(command) -> None:
    """``plan``: the square's chain shapes chosen for the rotors (flypar.plan)."""
    p = command(
        "plan",
        _cmd_plan,
        "choose the square's chain shapes for the rotors: the lowest peak force (default) or "
        "the widest margin to their limits",
    )
    _add_params(p)
    p.add_argument(
        "--te", type=_edge_time, default=3.0, metavar="S", help="time per edge (s, default 3)"
    )
    p.add_argument(
        "--objective",
        choices=("peak", "margin"),
        default="peak",
        help="minimise the peak rotor force (default) or maximise the margin to both limits",
    )
    p.add_argument(
        "--shaped",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also shape each edge's middle (bumps in φ, q21; default); --no-shaped: the "
        "corners' shapes alone, faster to plan",
    )
    p.add_argument(
        "--fastest",
        action="store_true",
        help="search the shortest edge time in [--fastest-low, --te] with feasible shapes",
    )
    p.add_argument(
        "--fastest-low",
        type=_positive,
        default=0.9,
        metavar="S",
        help="the search's shortest edge time (s, default 0.9)",
    )
    p.add_argument(
        "--out", metavar="DIR", default="out/plan", help="output folder (default out/plan)"
    )


def _add_limits_command(command) -> None:
    """``limits``: the heaviest tool and the fastest square, paper's shapes and planned."""
    p = command(
        "limits",
        _cmd_limits,
        "the heaviest tool the square carries and its fastest edge time, with the paper's "
        "chain shapes and with planned ones",
    )
    _add_params(p)
    p.add_argument(
        "--te", type=_positive, default=3.0, metavar="S", help="edge time of the tool search"
    )
    p.add_argument(
        "--rotor-margin",
        type=_bounded(float, 0.0, True, "a margin (N), ≥ 0"),
        default=1.0,
        metavar="N",
        help="kept off the rotor limits in the tool search, for the feedback (N, default 1)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="skip the planned fastest edge time (the slow search: a plan per step)",
    )


def _add_capability_command(command) -> None:
    """``capability``: the statics' largest push at a pose, and its map."""
    p = command(
        "capability", _cmd_capability, "how hard the tool can push: the statics' largest force"
    )
    _add_params(p)
    p.add_argument(
        "--phi",
        type=_angle(),
        default=100.0,
        metavar="DEG",
        help="φ of the pose (deg, in [-180, 180]; default 100)",
    )
    p.add_argument(
        "--q21",
        type=_angle(singular_band=True),
        default=60.0,
        metavar="DEG",
        help="q21 of the pose (deg, in [-180, 180] and out of the singular band around 0 and "
        "±180, the links aligned; default 60)",
    )
    p.add_argument(
        "--step",
        type=_bounded(float, 0.5, True, "a grid step (deg)"),
        default=10.0,
        metavar="DEG",
        help="grid step of the map over the chain's shapes (deg, default 10)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default="out/capability",
        help="output folder (default out/capability)",
    )


def _add_sweep_command(command) -> None:
    """``sweep``: the square for noise levels × seeds (or plant mismatch), in parallel."""
    p = command("sweep", _cmd_sweep, "Monte Carlo robustness: the square for noise levels × seeds")
    _add_params(p)
    _add_gain_flags(p)
    _add_out_of_plane_flag(p)
    noise = p.add_mutually_exclusive_group()
    noise.add_argument(
        "--noise",
        type=_noise_list,
        metavar="LIST",
        help="comma-separated noise half-widths, each in [0, 0.1], a grid: every seed at "
        "each (default 1e-3,3e-3,1e-2; 1e-3 with --mismatch or a drawn condition)",
    )
    noise.add_argument(
        "--noise-range",
        type=_condition("noise"),
        metavar="LO,HI",
        help="instead of --noise: draw each run's noise half-width uniformly in [LO, HI] "
        "(in [0, 0.1]), or fix it (one value); one run per seed",
    )
    p.add_argument(
        "--mismatch",
        type=_mismatch,
        default=0.0,
        metavar="X",
        help="draw every physical parameter of each run's plant uniformly within ±X "
        "(a fraction in [0, 0.5)) of the plant's (--plant-params; default the controller's, "
        "--params), seeded by the run's seed",
    )
    p.add_argument(
        "--seeds",
        type=_count,
        default=20,
        metavar="N",
        help="seeds 0 … N−1 per noise level (default 20)",
    )
    p.add_argument(
        "--te", type=_edge_time, default=3.0, metavar="S", help="time per edge (s, default 3)"
    )
    p.add_argument("--duration", type=_duration, metavar="S", help="shorten every run (s)")
    p.add_argument(
        "--workers", type=_count, metavar="N", help="local processes (default: one per core)"
    )
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on a Dask cluster, e.g. tcp://127.0.0.1:8786"
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default="out/sweep",
        help="output folder (default out/sweep); one that holds a sweep is refused unless "
        "--resume or --overwrite",
    )
    group = p.add_mutually_exclusive_group()
    group.add_argument(
        "--resume", action="store_true", help="skip the runs already in --out/runs.csv"
    )
    group.add_argument("--overwrite", action="store_true", help="replace the sweep in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_disturbance_flags(p, drawn=True)
    _add_condition_flags(p)


def _add_condition_flags(parser: argparse.ArgumentParser) -> None:
    """The sweep's conditions drawn per run: LO,HI a uniform range, one value a fixed one."""
    group = parser.add_argument_group(
        "each run's conditions, drawn from its seed (LO,HI: uniform; one value: fixed)"
    )
    group.add_argument(
        "--rotor-lag",
        type=_condition("rotor_lag"),
        metavar="LO,HI",
        help="the plant's rotor time constant (s, >= 0), drawn per run; the controller's "
        "model lag is the same unless --lag-error (without it: --plant-params' and "
        "--params' lags; in square, stabilise and push --rotor-lag is one value, the "
        "robot's, and --plant-rotor-lag the plant's)",
    )
    group.add_argument(
        "--lag-error",
        type=_lag_error,
        default=0.0,
        metavar="E",
        help="with --rotor-lag: the controller's model lag is the plant's × (1 + U(−E, E)), "
        "E a fraction in [0, 1) (default 0: the controller knows the lag exactly)",
    )
    group.add_argument(
        "--wind",
        type=_condition("wind"),
        metavar="LO,HI",
        help="the wind's std on each drone (N, >= 0), drawn per run, along --wind-axes "
        "(pass xyz for a lab day); unlike square's --wind STD,TAU its correlation time is "
        "--wind-time",
    )
    group.add_argument(
        "--wind-time",
        type=_positive,
        default=0.5,
        metavar="S",
        help="the wind's correlation time (s, default 0.5)",
    )
    group.add_argument(
        "--delay",
        type=_condition("delay", whole=True),
        metavar="LO,HI",
        help="the measurement delay (whole ticks >= 0), drawn per run in LO … HI, both included",
    )


def _add_replay_commands(command) -> None:
    """``mjcf`` and ``replay``: the robot for MuJoCo, a run's Meshcat page."""
    p = command("mjcf", _cmd_mjcf, "write the robot as an MJCF model for MuJoCo")
    _add_params(p)
    p.add_argument(
        "--out", metavar="FILE", default="flying_parallel_robot.xml", help="the MJCF file to write"
    )
    p.add_argument(
        "--boxes", action="store_true", help="boxes for the drones instead of the hector mesh"
    )
    p = command("replay", _cmd_replay, "write a run folder's replay.html (its Meshcat page)")
    p.add_argument("folder", metavar="DIR", help="a run folder (holding log.npz)")
    _add_params(p)
    p.add_argument("--out", metavar="FILE", help="the page to write (default: DIR/replay.html)")
    p.add_argument("--viz", action="store_true", help="also serve it on a live Meshcat server")


def _add_file_commands(command) -> None:
    """``model``, ``urdf``, ``params``, ``gains``: the robot's files and summaries."""
    p = command("model", _cmd_model, "print the robot's summary and draw its default pose")
    _add_params(p)
    p.add_argument("--out", metavar="DIR", default="out", help="output folder (default: out)")
    p = command("urdf", _cmd_urdf, "write the URDF generated from the parameters")
    _add_params(p)
    p.add_argument(
        "--out",
        metavar="FILE",
        type=Path,
        help="URDF file to write (default, and only with the default parameters: the "
        "packaged urdf/flying_parallel_robot.urdf)",
    )
    p = command(
        "params", _cmd_params, "print the robot parameters as TOML, every field with its unit"
    )
    _add_params(p)
    p.add_argument("--template", action="store_true", help="print the defaults (excludes --params)")
    p = command(
        "autopilot",
        _cmd_autopilot,
        "print the drones' autopilot settings as TOML, with their units and sources",
    )
    p.add_argument("autopilot", nargs="?", metavar="FILE", help="settings to print (TOML)")
    p.add_argument("--template", action="store_true", help="print the defaults (excludes FILE)")
    p = command("gains", _cmd_gains, "print the controller gains as TOML, with their units")
    _add_gain_flags(p)
    p.add_argument(
        "--template", action="store_true", help="print the defaults (excludes --gains, --gain)"
    )


#: A negative number, as argparse would mistake for an option (``-1e-3``, ``-.5``).
_NEGATIVE = re.compile(r"^-(\d|\.\d)")


def _join_negative_values(argv: list[str]) -> list[str]:
    """``--flag -1e-3`` → ``--flag=-1e-3``, so that argparse reads the value and checks it."""
    joined: list[str] = []
    for token in argv:
        if (
            joined
            and _NEGATIVE.match(token)
            and joined[-1].startswith("--")
            and "=" not in joined[-1]
        ):
            joined[-1] = f"{joined[-1]}={token}"
        else:
            joined.append(token)
    return joined


def main(argv: list[str] | None = None) -> int:
    """Run the ``flypar`` command with ``argv``; return its exit status."""
    parser = build_parser()
    args, unknown = parser.parse_known_args(
        _join_negative_values(sys.argv[1:] if argv is None else argv)
    )
    if unknown:  # refused by the subcommand, with its own usage line
        args.parser.error(f"unrecognized arguments: {' '.join(unknown)}")
    try:
        return args.func(args)
    except FlyparError as exc:
        args.parser.print_usage(sys.stderr)
        print(f"flypar {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader closed the pipe (``flypar square | head``): stop quietly; the
        # results were written before anything was printed
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:  # a path that cannot be written (a folder, a file, no permission)
        args.parser.print_usage(sys.stderr)
        where = f": {exc.filename}" if exc.filename else ""
        print(f"flypar {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
