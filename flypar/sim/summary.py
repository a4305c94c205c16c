"""A run's summary: errors over its window, forces, saturation, and what gave out."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..control.interaction import CONTACT_FORCE_THRESHOLD, faces_down
from ..robot.capability import yaw_moment_range
from ..robot.kinematics import SINGULARITY_THRESHOLD
from ..robot.params import RobotParams
from .result import Result, _json_value, parameter_differences


def _stats(values: np.ndarray, scale: float) -> dict[str, float | None]:
    """Final, RMS and max of ``|values| · scale``; ``None`` each for no values at all."""
    if values.size == 0:
        return {"final": None, "rms": None, "max": None}
    values = np.abs(values) * scale
    return {
        "final": float(values[-1]),
        "rms": float(np.sqrt(np.mean(values**2))),
        "max": float(values.max()),
    }


def rotor_name(index: int) -> str:
    """``"drone i rotor k"`` of the rotor ``index`` (0–7) of the eight rotor forces."""
    return f"drone {index // 4 + 1} rotor {index % 4 + 1}"


def _worst_clipping(result: Result, rows: np.ndarray | None = None) -> dict | None:
    """The command furthest beyond the rotor limits (over ``rows``, default all), or None.

    Which rotor (:func:`rotor_name` and its index 0–7), when (s), what the cascade
    commanded and the limit it was clipped to (N).
    """
    commanded, clipped = result.rotor_forces_commanded, result.rotor_forces
    if rows is not None:
        commanded, clipped = commanded[rows], clipped[rows]
    excess = np.abs(commanded - clipped)
    if excess.size == 0 or not excess.max() > 0.0:
        return None
    k, j = np.unravel_index(int(excess.argmax()), excess.shape)
    time_s = result.t[k] if rows is None else result.t[rows][k]
    return {
        "rotor": rotor_name(int(j)),
        "index": int(j),
        "time_s": float(time_s),
        "commanded_N": float(commanded[k, j]),
        "limit_N": float(clipped[k, j]),
    }


def yaw_authority(result: Result) -> dict:
    """The ticks on which a drone was asked for a yaw moment its rotors could not give.

    At each tick drone i's commanded body yaw moment τiz (the log's ``torques``) is held
    against the range its rotors leave for it within the run's rotor limits at the thrust
    (``thrusts``) and the roll and pitch torques it was asked for
    (:func:`~flypar.robot.capability.yaw_moment_range`). A tick counts when that range
    holds τz = 0 (the thrust and the other torques fit the rotors) and not τiz: the yaw
    demand is what broke a limit. A tick whose thrust and roll or pitch torque alone leave
    no room for τz = 0 is the clipping record's (``saturation``), not this one's.

    Returns
    -------
    dict
        ``ticks`` (counted once however many drones), ``first_time_s``, ``last_time_s``
        (``None`` without one), ``drones`` (which were short, 1 and/or 2) and ``worst``
        (``None``, or the largest shortfall: ``drone``, ``time_s``, ``asked_N_m``, the bound
        on its side ``available_N_m``, and the range ``range_N_m`` [τz_min, τz_max] (N·m)).
    """
    thrusts, torques = result.thrusts, result.torques
    if result.autopilot is not None:  # what the autopilots asked of their rotors
        thrusts = result.autopilot["setpoint_thrust"]
        torques = result.autopilot["autopilot_torque"].reshape(len(result.t), 6)
    ranges = yaw_moment_range(result.params, thrusts, torques)
    low, high = ranges[..., 0], ranges[..., 1]
    asked = torques[:, [2, 5]]
    short = np.where(asked > high, asked - high, low - asked)
    short = np.where((low <= 0.0) & (high >= 0.0), np.maximum(short, 0.0), 0.0)
    rows = np.flatnonzero((short > 0.0).any(axis=1))
    record = {
        "ticks": int(rows.size),
        "first_time_s": float(result.t[rows[0]]) if rows.size else None,
        "last_time_s": float(result.t[rows[-1]]) if rows.size else None,
        "drones": [i + 1 for i in range(2) if (short[:, i] > 0.0).any()],
        "worst": None,
    }
    if rows.size:
        k, i = np.unravel_index(int(short.argmax()), short.shape)
        bound = high[k, i] if asked[k, i] > high[k, i] else low[k, i]
        record["worst"] = {
            "drone": int(i) + 1,
            "time_s": float(result.t[k]),
            "asked_N_m": float(asked[k, i]),
            "available_N_m": float(bound),
            "range_N_m": [float(low[k, i]), float(high[k, i])],
        }
    return record


def _yaw_sentence(record: dict) -> str:
    """The yaw record of :func:`yaw_authority` in a sentence (empty without a short tick)."""
    worst = record["worst"]
    if worst is None:
        return ""
    drones = record["drones"]
    who = "drones 1 and 2" if len(drones) == 2 else f"drone {drones[0]}"
    return (
        f"from {record['first_time_s']:.3f} s {who} asked for more yaw moment than the rotors "
        f"had (out of the plane) on {record['ticks']} ticks, worst drone {worst['drone']} "
        f"asked {worst['asked_N_m']:+.3f} N·m at {worst['time_s']:.3f} s with "
        f"{worst['available_N_m']:+.3f} N·m available"
    )


#: Time (s) without a clipped rotor that separates two episodes of clipping.
CLIPPING_GAP = 0.5


def _autopilot(offboard) -> dict | None:
    """The autopilot mode as the summary keeps it: its outer rate, its command level, and
    the autopilots' settings that differ from the defaults; ``None`` in the direct mode."""
    if offboard is None:
        return None
    from ..control.autopilot import AutopilotSettings

    default = AutopilotSettings()
    differs = {
        f.name: getattr(offboard.autopilot, f.name)
        for f in dataclasses.fields(AutopilotSettings)
        if getattr(offboard.autopilot, f.name) != getattr(default, f.name)
    }
    return {
        "outer_rate_hz": offboard.outer_rate,
        "setpoints": offboard.setpoints,
        "lead": offboard.lead,
        "attitude_feedforward": offboard.attitude_feedforward,
        "fuse_gyros": offboard.fuse_gyros,
        "differs": {k: list(v) if isinstance(v, tuple) else v for k, v in differs.items()},
    }


def failure_cause(result: Result, reason: str) -> dict:
    """What gave out in a run that failed with ``reason``, from its log up to the failure.

    ``"rotor_limits"`` when the rotors were clipped in the last :data:`CLIPPING_GAP`
    seconds before the failure (with that episode's start, its clipped ticks and its
    worst command, :func:`_worst_clipping`); else ``"singular_band"`` when the chain
    entered it, or ``"tracking"``. Each has the smallest singularity margin
    |sin q21| of the run (``margin``, at ``margin_time_s``) and a ``message`` that
    says it in a sentence; when a drone was asked for more yaw moment than its rotors had
    (:func:`yaw_authority`), also ``yaw_authority``, and the message says so; when the
    plant's rotors lag more than the controller's model says, ``untold_lag_s`` ([model,
    plant], s), and the message says how to tell it.
    """
    cause = _failure_cause(result, reason)
    yaw = yaw_authority(result)
    if yaw["ticks"]:
        cause["yaw_authority"] = yaw
        cause["message"] += f"; {_yaw_sentence(yaw)}"
    plant = result.plant_params
    model_lag = result.params.rotor_time_constant
    if plant is not None and plant.rotor_time_constant > model_lag:
        lag = plant.rotor_time_constant
        cause["untold_lag_s"] = [model_lag, lag]
        cause["message"] += (
            f"; the plant's rotors lag {1e3 * lag:g} ms and the controller's model "
            f"{1e3 * model_lag:g} ms: tell it (params=RobotParams(rotor_time_constant={lag:g}), "
            f'--rotor-lag {lag:g}; docs/control.md, "Rotors that lag")'
        )
    return cause


def _failure_cause(result: Result, reason: str) -> dict:
    """:func:`failure_cause` without its yaw record."""
    t, stopped = result.t, float(result.t[-1])
    clipped = np.flatnonzero(result.saturated.any(axis=1))
    margin = np.abs(np.sin(result.q[:, 6]))
    k = int(margin.argmin())
    smallest = {"margin": float(margin[k]), "margin_time_s": float(t[k])}
    if clipped.size and t[clipped[-1]] >= stopped - CLIPPING_GAP:
        gaps = np.flatnonzero(np.diff(t[clipped]) > CLIPPING_GAP)
        episode = clipped[gaps[-1] + 1 :] if gaps.size else clipped
        worst = _worst_clipping(result, episode)
        limits = f"[{result.params.rotor_force_min:g}, {result.params.rotor_force_max:g}] N"
        return {
            "cause": "rotor_limits",
            "start_s": float(t[episode[0]]),
            "ticks": int(episode.size),
            "worst": worst,
            **smallest,
            "message": (
                f"the rotor limits gave out: from {t[episode[0]]:.3f} s the controller asked "
                f"for forces beyond {limits} on {episode.size} ticks, worst {worst['rotor']} "
                f"commanded {worst['commanded_N']:.1f} N at {worst['time_s']:.3f} s"
            ),
        }
    quiet = f"no rotor was clipped in the last {CLIPPING_GAP:g} s"
    if reason == "singularity":
        return {
            "cause": "singular_band",
            **smallest,
            "message": f"the chain was driven into the singular band with the rotors in range "
            f"({quiet})",
        }
    return {
        "cause": "tracking",
        **smallest,
        "message": f"the tracking itself: {quiet}, and the singularity margin |sin q21| "
        f"stayed above {margin[k]:.3f}",
    }


def summarize(result: Result, wall_time: float | None = None) -> dict:
    """The run's summary: errors over the scenario's window, forces, rates, saturation and
    the drones' yaw moments beyond their rotors (:func:`yaw_authority`)."""
    o = result.options
    (start, end), reason = result.window()
    window = (result.t >= start - 1e-9) & (result.t <= end + 1e-9)
    sat_rows = np.flatnonzero(result.saturated.any(axis=1))
    excess = result.rotor_forces_commanded - result.rotor_forces
    forces = result.rotor_forces_commanded
    summary = {
        "scenario": o.scenario,
        "plant": o.plant,
        "engine": o.engine,
        "duration_s": float(result.t[-1]),
        "t_e_s": o.t_e if o.scenario == "square" else None,
        "noise": o.noise,
        "seed": int(o.seed),
        "encoder_counts": o.encoder_counts,
        "perturbation_compensation": o.perturbation_compensation,
        "disturbance_observer": o.disturbance_observer,
        "controller_differs": dict(o.controller_differs),
        "autopilot": _autopilot(o.offboard),
        "disturbances": o.disturbances.differences(),
        "plant_differs": (
            {}
            if result.plant_params is None
            else parameter_differences(result.params, result.plant_params)
        ),
        "params": {
            f.name: _json_value(getattr(result.params, f.name))
            for f in dataclasses.fields(RobotParams)
        },
        "environment": [
            {
                "point": list(w.point),
                "normal": list(w.normal),
                "stiffness": w.stiffness,
                "damping": w.damping,
                "friction": w.friction,
                "top": w.top,
            }
            for w in o.environment
        ],
        "window_s": [start, end],
        "window_reason": reason,
        "effector_error_mm": _stats(result.effector_error[window], 1e3),
        "phi_error_mrad": _stats(result.q_p_error[window, 2], 1e3),
        "q21_error_mrad": _stats(result.q_p_error[window, 3], 1e3),
        "lateral_x_mm": _stats(result.q[window, 0], 1e3),
        "rotor_force_range_N": [float(forces[window].min()), float(forces[window].max())],
        "rotor_force_range_whole_run_N": [float(forces.min()), float(forces.max())],
        "max_roll_rate_rad_s": float(np.abs(result.drone_rates[window]).max()),
        "saturation": {
            "ticks": int(len(sat_rows)),
            "first_time_s": float(result.t[sat_rows[0]]) if len(sat_rows) else None,
            "last_time_s": float(result.t[sat_rows[-1]]) if len(sat_rows) else None,
            "worst_excess_N": float(np.abs(excess).max()),
            "ticks_in_window": int(np.count_nonzero(result.saturated[window].any(axis=1))),
            "worst": _worst_clipping(result),
        },
        "yaw_authority": yaw_authority(result),
        "max_loop_residual": float(result.loop_residual.max()),
        "min_singularity_margin": float(np.abs(np.sin(result.q[:, 6])).min()),
        "singularity_threshold": SINGULARITY_THRESHOLD,
    }
    crossed = crossing_summary(result, window)
    if crossed is not None:
        summary["crossings"] = crossed
    if result.phases is not None:
        summary.update(push_summary(result, window))
    if wall_time is not None:
        summary["wall_time_s"] = wall_time
        summary["real_time_factor"] = float(result.t[-1] / wall_time) if wall_time > 0 else None
    return summary


#: Half-width (s) of the stretch about a crossing of the Type-2 singularity that the summary
#: reports apart (``crossings``).
CROSSING_WINDOW = 0.1


def crossing_summary(result: Result, window: np.ndarray) -> dict | None:
    """The desired chain's crossings of the Type-2 singularity (sin q21^d changes sign) and
    the effector error within :data:`CROSSING_WINDOW` s of them and outside (over
    ``window``), or None for a run without one. ``mode_at_end``: +1 when the run ends with
    the tool below the drones (sin q21 > 0), −1 above."""
    sine = np.sin(result.q_p_desired[:, 3])
    ticks = np.flatnonzero(np.sign(sine[:-1]) * np.sign(sine[1:]) < 0.0)
    if ticks.size == 0:
        return None
    times = result.t[ticks]
    near = (np.abs(result.t[:, None] - times[None, :]) <= CROSSING_WINDOW).any(axis=1)
    error = result.effector_error
    return {
        "times_s": [round(float(t), 6) for t in times],  # the tick's time, not its float error
        "window_s": CROSSING_WINDOW,
        "effector_error_near_mm": _stats(error[window & near], 1e3),
        "effector_error_outside_mm": _stats(error[window & ~near], 1e3),
        "mode_at_end": int(np.sign(np.sin(result.q[-1, 6]))),
    }


def push_summary(result: Result, window: np.ndarray) -> dict:
    """The push scenario's part of the summary (see docs/log.md)."""
    o = result.options
    wall = o.environment[0]
    phases = result.phases
    normal = result.contact_force @ wall.n  # the normal force pushing into the wall (N)
    force_error = normal - result.force_desired
    tangent = np.array([0.0, -wall.n[2], wall.n[1]])  # along the face, in the plane x = 0
    desired = np.column_stack([np.zeros(len(result.t)), result.q_p_desired[:, :2]])
    along = (result.q[:, :3] - desired) @ tangent
    summary = {
        "force_desired_N": o.push.force,
        "interaction_mode": o.interaction_mode,
        "force_sensor": o.force_sensor,
        "wall": {
            "stiffness_N_m": wall.stiffness,
            "damping_N_s_m": wall.damping,
            "friction": wall.friction,
        },
        "phases_s": {k: float(v) for k, v in phases.items()},
        "normal_force_error_N": _stats(force_error[window], 1.0),
        "tangential_error_mm": _stats(along[window], 1e3),
        "force_overshoot_N": None,
        "contact_losses": {"count": 0, "times_s": []},
        "rotor_force_range_after_20ms_N": None,
    }
    after = result.t > 0.02
    if after.any():
        forces = result.rotor_forces_commanded[after]
        summary["rotor_force_range_after_20ms_N"] = [float(forces.min()), float(forces.max())]
    if "press" in phases:
        pressing = (result.t >= phases["press"] - 1e-9) & (result.t < phases["slide"] - 1e-9)
        if pressing.any():
            summary["force_overshoot_N"] = max(0.0, float(force_error[pressing].max()))
        # a touch: the applied force above the threshold no force sensor can tell from noise
        touched = np.flatnonzero(normal > CONTACT_FORCE_THRESHOLD)
        if touched.size:
            first = touched[0]
            last = int(np.searchsorted(result.t, phases["back_off"] - 1e-9))
            held = result.in_contact[first:last]
            lost = np.flatnonzero(held[:-1] & ~held[1:]) + first + 1
            summary["contact_losses"] = {
                "count": int(lost.size),
                "times_s": [float(result.t[k]) for k in lost],
            }
            summary["first_touch_s"] = float(result.t[first])
    return summary


def _stats_row(label: str, stats: dict) -> str:
    """One line of the summary's table: final, RMS and max (``—`` where there is none)."""
    cells = ("—" if stats[k] is None else f"{stats[k]:.4g}" for k in ("final", "rms", "max"))
    return f"{label:24s}" + "".join(f"{cell:>10s}" for cell in cells)


def _crossing_rows(crossed: dict | None) -> list[str]:
    """The table's lines of a run through the Type-2 singularity (none without a crossing)."""
    if crossed is None:
        return []
    times = ", ".join(f"{t:.3f}" for t in crossed["times_s"])
    width = crossed["window_s"]
    rows = [f"{'crossings of q21 = π':24s}   at {times} s"]
    for label, key in ((f"effector ±{width:g} s", "near"), ("effector elsewhere", "outside")):
        stats = crossed[f"effector_error_{key}_mm"]
        if stats["rms"] is None:  # e.g. a push's crossing, before the window of its contact
            rows.append(f"  {label + ' (mm)':22s}   outside the summary's window")
        else:
            rows.append(_stats_row(f"  {label} (mm)", stats))
    return rows


def _header(summary: dict) -> list[str]:
    """The table's first lines: the window, and what differs from the defaults."""
    walls = summary.get("environment") or []
    name = summary["scenario"]
    if name == "push" and walls and faces_down(walls[0]["normal"]):
        name = "push on a ceiling"
    lines = [
        f"{name} (window {round(summary['window_s'][0], 3):g}–"
        f"{round(summary['window_s'][1], 3):g} s: "
        f"{summary.get('window_reason') or 'the scenario window'})"
    ]
    differs = summary.get("plant_differs") or {}
    if differs:
        changes = ", ".join(f"{name} {model} → {plant}" for name, (model, plant) in differs.items())
        lines.append(f"plant differs from the model: {changes}")
    if summary.get("disturbances"):
        changes = ", ".join(f"{name} = {value}" for name, value in summary["disturbances"].items())
        lines.append(f"disturbances: {changes}")
    if summary.get("disturbance_observer") is False:
        lines.append("disturbance estimation off (the paper's controller)")
    if summary.get("controller_differs"):
        changes = ", ".join(f"{k} = {v}" for k, v in summary["controller_differs"].items())
        lines.append(f"controller: {changes}")
    autopilot = summary.get("autopilot")
    if autopilot:
        rate = autopilot["outer_rate_hz"]
        line = f"autopilots: {autopilot['setpoints']} setpoints at {rate:g} Hz"
        if autopilot["differs"]:
            line += " (" + ", ".join(f"{k} = {v}" for k, v in autopilot["differs"].items()) + ")"
        lines.append(line)
    return lines


def summary_table(summary: dict) -> str:
    """The summary as a plain-text table for the terminal."""
    lines = _header(summary)
    lines.append(f"{'':24s}{'final':>10s}{'RMS':>10s}{'max':>10s}")
    for key, label in (
        ("effector_error_mm", "effector position (mm)"),
        ("phi_error_mrad", "φ error (mrad)"),
        ("q21_error_mrad", "q21 error (mrad)"),
        ("lateral_x_mm", "lateral x (mm)"),
    ):
        lines.append(_stats_row(label, summary[key]))
    if "normal_force_error_N" in summary:
        for key, label in (
            ("normal_force_error_N", "normal force (N)"),
            ("tangential_error_mm", "along the wall (mm)"),
        ):
            lines.append(_stats_row(label, summary[key]))
        overshoot = summary["force_overshoot_N"]
        lines.append(
            f"{'touch overshoot':24s}"
            + ("not touched" if overshoot is None else f"{overshoot:10.3f} N")
        )
        losses = summary["contact_losses"]
        times = ", ".join(f"{t:.3f}" for t in losses["times_s"][:5])
        lines.append(
            f"{'contact losses':24s}{losses['count']:10d}" + (f" (at {times} s)" if times else "")
        )
        lines.append(
            f"{'force sensing':24s}"
            + ("   sensor" if summary["force_sensor"] else "   estimated from b")
            + f", {summary['interaction_mode']} control"
        )
    lines += _crossing_rows(summary.get("crossings"))
    lo, hi = summary["rotor_force_range_N"]
    lines.append(f"{'commanded rotor forces':24s}{lo:10.3f} to {hi:.3f} N")
    lines.append(f"{'max drone roll rate':24s}{summary['max_roll_rate_rad_s']:10.3f} rad/s")
    sat = summary["saturation"]
    if sat["ticks"]:
        worst = sat["worst"]
        lines.append(
            f"{'rotor clipping':24s}{sat['ticks']:10d} ticks, {sat['first_time_s']:.3f}–"
            f"{sat['last_time_s']:.3f} s; worst: {worst['rotor']} asked "
            f"{worst['commanded_N']:.3f} N at {worst['time_s']:.3f} s"
        )
    else:
        lines.append(f"{'rotor clipping':24s}{'none':>10s}")
    yaw = summary.get("yaw_authority")
    if yaw and yaw["ticks"]:
        worst = yaw["worst"]
        lines.append(
            f"{'yaw moment short':24s}{yaw['ticks']:10d} ticks, {yaw['first_time_s']:.3f}–"
            f"{yaw['last_time_s']:.3f} s; worst: drone {worst['drone']} asked "
            f"{worst['asked_N_m']:+.3f} N·m at {worst['time_s']:.3f} s, "
            f"{worst['available_N_m']:+.3f} N·m available"
        )
    if "real_time_factor" in summary:
        lines.append(
            f"{'wall time':24s}{summary['wall_time_s']:10.2f} s "
            f"({summary['real_time_factor']:.2f}× real time)"
        )
    return "\n".join(lines)
