"""A run's result: its log, its options, its summary window, and where it is saved."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..control.trajectory import Trajectory
from ..robot.params import RobotParams
from .checks import (
    summary_window,
)
from .log import AUTOPILOT_COLUMNS, LOG_COLUMNS
from .options import SimulationOptions
from .output import FIGURE_FORMATS, prepare_folder


@dataclass
class Result:
    """A closed-loop run: time series (time first) and a summary.

    Every array has one row per control tick, at the tick's time ``t``; the
    commands in a row are those computed from that tick's measurement (and held
    until the next tick). See :data:`LOG_COLUMNS` for the columns and units.
    """

    options: SimulationOptions
    params: RobotParams
    """The controller's (and estimator's) model."""
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_measured: np.ndarray
    q_estimated: np.ndarray
    v_estimated: np.ndarray
    q_p_desired: np.ndarray
    roll_desired: np.ndarray
    attitude_desired: np.ndarray
    thrusts: np.ndarray
    torques: np.ndarray
    rotor_forces_commanded: np.ndarray
    rotor_forces: np.ndarray
    rotor_forces_applied: np.ndarray
    saturated: np.ndarray
    external_forces: np.ndarray
    disturbance_estimated: np.ndarray
    contact_force: np.ndarray
    in_contact: np.ndarray
    force_desired: np.ndarray
    force_measured: np.ndarray
    effector_error: np.ndarray
    q_p_error: np.ndarray
    drone_rates: np.ndarray
    loop_residual: np.ndarray
    summary: dict = field(default_factory=dict)
    trajectory: Trajectory | None = None
    plant_params: RobotParams | None = None
    """The plant's robot, when it is not the controller's model (``None``: the same)."""
    phases: dict | None = None
    """The push scenario's phases: name → start time (s), as the run found them."""
    autopilot: dict | None = None
    """The autopilot mode's columns (:data:`~flypar.sim.log.AUTOPILOT_COLUMNS`): the drones'
    setpoints and their autopilots' state, one row per tick; ``None`` in the direct mode."""

    def window(self) -> tuple[tuple[float, float], str]:
        """The interval (s) the summary's errors are computed over, and why.

        That of :func:`flypar.sim.checks.summary_window` for the planned run. A run
        that stopped early (diverged) keeps the part of it that ran, or, with
        fewer than two ticks in it, the whole run; the reason says so.
        """
        stopped = float(self.t[-1])
        if self.options.requested_window is None and self.phases is not None:
            if "hold" not in self.phases:
                return (0.0, stopped), "the whole run: it stopped before the contact"
            (start, end), reason = (self.phases["slide"], self.phases["hold"]), "the slide"
            reason += " along the wall"
        elif self.trajectory is None:
            return (0.0, stopped), "the whole run"
        else:
            planned = self.options.duration if self.options.duration is not None else stopped
            (start, end), reason = summary_window(
                self.trajectory, planned, self.options.requested_window
            )
        inside = np.count_nonzero((self.t >= start - 1e-9) & (self.t <= end + 1e-9))
        if inside < 2:
            reason = (
                f"the whole run: it stopped at {stopped:g} s, before the window {start:g}–{end:g} s"
                f" ({reason})"
            )
            return (0.0, stopped), reason
        if stopped < end - 1e-9:
            return (start, stopped), f"{reason}; the run stopped at {stopped:g} s"
        return (start, end), reason

    def arrays(self) -> dict[str, np.ndarray]:
        """The time series by name, as in :data:`LOG_COLUMNS` (and, in the autopilot mode,
        :data:`AUTOPILOT_COLUMNS`)."""
        return {name: getattr(self, name) for name in LOG_COLUMNS} | (self.autopilot or {})

    def save(
        self,
        out: str | Path,
        figures: bool = True,
        formats: tuple[str, ...] = ("png",),
        dpi: int = 120,
        replay: bool = True,
        overwrite: bool = False,
    ) -> dict[str, Path]:
        """Write ``summary.json``, ``log.npz``, the figures and ``replay.html`` to ``out``.

        ``formats`` are the figures' file types (``"png"``, ``"pdf"``, ``"svg"``) and
        ``dpi`` their resolution; ``replay`` writes the self-contained Meshcat page
        that plays the run (:mod:`flypar.viz.replay`). A folder that already holds
        another run is refused, as the CLI refuses it, unless ``overwrite``: then
        that run's figures are removed first, so the folder holds one run.

        Raises
        ------
        OutputError
            ``out`` is a file, cannot be written, or holds another run and not ``overwrite``
            (:func:`flypar.sim.output.prepare_folder`).
        """
        out = prepare_folder(
            out, overwrite=overwrite, remedy="save it elsewhere, or with overwrite=True"
        )
        out.mkdir(parents=True, exist_ok=True)
        for pattern in ("fig[0-9]_*.*", "push[0-9]_*.*"):
            for old in out.glob(pattern):
                if old.suffix.lstrip(".") in FIGURE_FORMATS:
                    old.unlink()
        paths = {"summary": out / "summary.json", "log": out / "log.npz"}
        paths["summary"].write_text(json.dumps(self.summary, indent=2) + "\n")
        described = LOG_COLUMNS | (AUTOPILOT_COLUMNS if self.autopilot else {})
        columns = json.dumps({k: {"unit": u, "meaning": m} for k, (_, u, m) in described.items()})
        np.savez_compressed(paths["log"], columns=np.array(columns), **self.arrays())
        if figures:
            from ..viz.plots import result_figures

            paths.update(result_figures(self, out, formats=formats, dpi=dpi))
        if replay:
            from ..viz.replay import write_replay

            paths["replay"] = write_replay(self, out / "replay.html")
        return paths


def parameter_differences(model: RobotParams, plant: RobotParams) -> dict:
    """The plant's parameters that differ from the model's: name → [model, plant]."""
    return {
        f.name: _json_value([getattr(model, f.name), getattr(plant, f.name)])
        for f in dataclasses.fields(RobotParams)
        if getattr(model, f.name) != getattr(plant, f.name)
    }


def _json_value(value):
    if isinstance(value, tuple | list):
        return [_json_value(v) for v in value]
    return value
