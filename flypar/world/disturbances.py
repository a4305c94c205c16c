"""What the world does to the robot: external forces, wind, measurement delay; and rotor lag.

:class:`Disturbances` describes the first three (everything off by default, so the
paper's experiments are unchanged); the plant applies the forces
(:func:`external_forces`, :class:`Wind`) and the loop of :func:`flypar.simulate` the
measurement delay. Forces are in the world frame (N). A rotor's lag is a property of the
robot, not of the world (:attr:`RobotParams.rotor_time_constant`): the plant lags its
rotors by :class:`RotorLag` with its robot's time constant (``plant_params``), the
controller assumes its model's (``params``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterError
from ..validation import check_non_negative, check_positive

#: Rows of the (3, 3) external forces: where each force acts.
EXTERNAL_FORCE_POINTS = ("tool", "drone1_com", "drone2_com")


@dataclass(frozen=True)
class Disturbances:
    """The disturbances of one run; the defaults switch every one of them off.

    Examples
    --------
    >>> import flypar
    >>> gust = flypar.Disturbances(tool_force=(0.0, 1.0, 0.0), tool_force_start=5.0)
    >>> gust.tool_force_at(6.0)
    array([0., 1., 0.])
    """

    tool_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Force applied at the tool (joint ③), world frame (N): a step at ``tool_force_start``,
    or the amplitude of a sinusoid with ``tool_force_period``."""
    tool_force_start: float = 0.0
    """When the tool force starts (s); 0: from the start."""
    tool_force_period: float | None = None
    """Period of a sinusoidal tool force ``F sin(2π (t − start) / period)`` (s);
    ``None``: a constant force (a step)."""
    wind_std: float = 0.0
    """Standard deviation of the random force on each drone, per world axis (N)."""
    wind_correlation_time: float = 0.5
    """Correlation time of that force, a first-order coloured noise (s)."""
    wind_axes: str = "yz"
    """The world axes the wind blows along: ``"yz"`` (the robot's plane, the default)
    or any of ``"x"``, ``"y"``, ``"z"`` (``"xyz"``: in 3-D; out of the plane the robot
    has little authority, see docs/robustness.md)."""
    measurement_delay: int = 0
    """The controller sees the measurement of this many ticks ago."""

    def __post_init__(self) -> None:
        check_non_negative("tool_force_start", self.tool_force_start)
        check_non_negative("wind_std", self.wind_std)
        force = self.tool_force
        try:
            vector = np.array(force, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ParameterError("tool_force", force, "must be 3 finite numbers (N)") from exc
        if vector.shape != (3,) or not np.all(np.isfinite(vector)) or isinstance(force, str):
            raise ParameterError("tool_force", force, "must be 3 finite numbers (N)")
        object.__setattr__(self, "tool_force", tuple(float(f) for f in vector))
        if self.tool_force_period is not None:
            check_positive("tool_force_period", self.tool_force_period)
        check_positive("wind_correlation_time", self.wind_correlation_time)
        axes = self.wind_axes
        if (
            not isinstance(axes, str)
            or not axes
            or set(axes) - set("xyz")
            or len(set(axes)) < len(axes)
        ):
            raise ParameterError("wind_axes", axes, 'must be some of "x", "y", "z", e.g. "yz"')
        delay = self.measurement_delay
        if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or delay < 0:
            raise ParameterError("measurement_delay", delay, "must be a whole number of ticks >= 0")
        object.__setattr__(self, "measurement_delay", int(delay))

    @property
    def any(self) -> bool:
        """Whether any disturbance is on (a setting of one that is off does not count)."""
        return bool(self.differences())

    @property
    def external(self) -> bool:
        """Whether the plant has external forces to apply (tool force or wind)."""
        return any(self.tool_force) or self.wind_std > 0.0

    def tool_force_at(self, t: float) -> np.ndarray:
        """The tool force (3,) (N, world frame) at time ``t`` (s)."""
        force = np.array(self.tool_force)
        if t < self.tool_force_start - 1e-12:
            return np.zeros(3)
        if self.tool_force_period is None:
            return force
        return force * math.sin(
            2.0 * math.pi * (t - self.tool_force_start) / self.tool_force_period
        )

    def differences(self) -> dict:
        """The fields that differ from the defaults, by name (for a run's summary).

        Only the disturbances that act: without wind (``wind_std`` 0) its axes and
        correlation time change nothing and are left out, and so are the start and
        period of a zero tool force.
        """
        default = Disturbances()
        inert = set()
        if self.wind_std == 0.0:
            inert |= {"wind_axes", "wind_correlation_time"}
        if not any(self.tool_force):
            inert |= {"tool_force_start", "tool_force_period"}
        return {
            name: (list(value) if isinstance(value, tuple) else value)
            for name in self.__dataclass_fields__
            if name not in inert and (value := getattr(self, name)) != getattr(default, name)
        }


class RotorLag:
    """First-order lag of the eight rotor forces: ``T ḟ = f_cmd − f``.

    The command is held over each control period, so the lag has an exact
    solution there: :meth:`step` returns the force's mean over the period (what
    the plant applies: its impulse is exact) and moves the state to the period's
    end. A step of the command reaches 1 − e⁻¹ = 63 % after one time constant.
    """

    def __init__(self, time_constant: float, dt: float) -> None:
        check_positive("rotor_time_constant", time_constant)
        self.time_constant = float(time_constant)
        self.decay = math.exp(-dt / time_constant)
        self.mean_weight = time_constant / dt * (1.0 - self.decay)
        self.forces: np.ndarray | None = None
        """(8,) the rotor forces now (N); ``None`` until the first command."""

    def reset(self, forces: ArrayLike | None = None) -> None:
        """Start at ``forces`` (8,), or at the first command when ``None``."""
        self.forces = None if forces is None else np.array(forces, dtype=float)

    def step(self, command: np.ndarray) -> np.ndarray:
        """The mean force (8,) over one period under ``command`` (8,); advances the state."""
        if self.forces is None:
            self.forces = np.array(command, dtype=float)
        start = self.forces
        mean = command + (start - command) * self.mean_weight
        self.forces = command + (start - command) * self.decay
        return mean


class Wind:
    """A random force on each drone: per world axis an Ornstein–Uhlenbeck process.

    Standard deviation ``std`` (N) and correlation time ``correlation_time`` (s),
    sampled exactly at the control period and held over it; it starts from its
    stationary distribution. Seeded: the same seed gives the same wind.
    """

    def __init__(
        self, std: float, correlation_time: float, dt: float, seed: int, axes: str = "xyz"
    ) -> None:
        self.std = float(std)
        self._mask = np.array([float(axis in axes) for axis in "xyz"])
        self.decay = math.exp(-dt / correlation_time)
        self._innovation = std * math.sqrt(1.0 - self.decay**2)
        self._rng = np.random.default_rng([int(seed), 0x57494E44])  # its own stream: "WIND"
        self.forces = self.std * self._rng.standard_normal((2, 3))
        """(2, 3) the force on drone 1 and drone 2 now (N, world frame), on every axis."""

    def step(self) -> np.ndarray:
        """The force (2, 3) for the coming period, along the wind's axes; advances the process."""
        current = self.forces * self._mask
        self.forces = self.decay * self.forces + self._innovation * self._rng.standard_normal(
            (2, 3)
        )
        return current


def external_forces(
    disturbances: Disturbances, t: float, wind: Wind | None = None
) -> np.ndarray | None:
    """The (3, 3) world forces on [tool, drone 1 CoM, drone 2 CoM] for the period from ``t``
    (N), or ``None`` when there are none; draws the wind's next value (:meth:`Wind.step`)."""
    if not disturbances.external:
        return None
    forces = np.zeros((3, 3))
    forces[0] = disturbances.tool_force_at(t)
    if wind is not None:
        forces[1:] = wind.step()
    return forces


__all__ = ["EXTERNAL_FORCE_POINTS", "Disturbances", "RotorLag", "Wind", "external_forces"]
