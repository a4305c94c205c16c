"""What the world does to the robot: external forces, wind, measurement delay; and rotor lag.

:class:`Disturbances` describes the first three (everything off by default, so the
paper's experiments are unchanged); the plant applies the forces
(:func:`external_forces`: the tool force, the coloured-noise force :class:`Wind`, the
drag of a mean wind with Dryden gusts :class:`DrydenTurbulence`, built together by
:func:`drone_wind`) and the loop of :func:`flypar.simulate` the measurement delay.
Forces are in the world frame (N). A rotor's lag is a property of the robot, not of the
world (:attr:`RobotParams.rotor_time_constant`): the plant lags its rotors by
:class:`RotorLag` with its robot's time constant (``plant_params``), the controller
assumes its model's (``params``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterError
from ..validation import check_non_negative, check_positive
from .turbulence import MAX_ALTITUDE, DrydenTurbulence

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
    mean_wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The mean wind, world frame (m/s): a steady drag on each drone, and the airspeed
    that carries the Dryden gusts (:class:`DrydenTurbulence`)."""
    gust_intensity: float = 0.0
    """σ_w, the vertical intensity of the Dryden gusts (m/s); the horizontal ones,
    σ_u = σ_v, follow from ``turbulence_altitude`` (1.89 σ_w at 10 m). 0: no gusts."""
    turbulence_altitude: float = 10.0
    """h (m, 0 < h ≤ 304.8, MIL-F-8785C's low altitude), from which the gusts' length
    scales follow: L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2 (h in feet; 67 m
    at 10 m)."""
    drag_area: float = 0.05
    """C_dA of each drone (m²): the air of velocity w pushes its CoM with
    ``½ ρ C_dA |w| w`` (ρ = 1.225 kg/m³; 0.28 N at 3 m/s, 0.12 N at 2 m/s)."""

    def __post_init__(self) -> None:
        check_non_negative("tool_force_start", self.tool_force_start)
        check_non_negative("wind_std", self.wind_std)
        object.__setattr__(self, "tool_force", _vector3("tool_force", self.tool_force, "N"))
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
        self._check_turbulence()

    def _check_turbulence(self) -> None:
        """Refuse a bad mean wind, gust intensity, altitude or drag area."""
        object.__setattr__(self, "mean_wind", _vector3("mean_wind", self.mean_wind, "m/s"))
        check_non_negative("gust_intensity", self.gust_intensity)
        altitude = check_positive("turbulence_altitude", self.turbulence_altitude)
        if altitude > MAX_ALTITUDE:
            raise ParameterError(
                "turbulence_altitude",
                altitude,
                f"must be at most {MAX_ALTITUDE:g} m (1000 ft: the low-altitude Dryden model)",
            )
        check_positive("drag_area", self.drag_area)

    @property
    def any(self) -> bool:
        """Whether any disturbance is on (a setting of one that is off does not count)."""
        return bool(self.differences())

    @property
    def dryden(self) -> bool:
        """Whether the air moves: a mean wind, Dryden gusts, or both."""
        return any(self.mean_wind) or self.gust_intensity > 0.0

    @property
    def external(self) -> bool:
        """Whether the plant has external forces to apply (tool force, wind or air)."""
        return any(self.tool_force) or self.wind_std > 0.0 or self.dryden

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
        period of a zero tool force, the drag area in still air (no mean wind, no
        gusts) and the altitude without gusts.
        """
        default = Disturbances()
        inert = set()
        if self.wind_std == 0.0:
            inert |= {"wind_axes", "wind_correlation_time"}
        if self.gust_intensity == 0.0:
            inert |= {"turbulence_altitude"}
            if not any(self.mean_wind):
                inert |= {"drag_area"}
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

    @classmethod
    def of(cls, time_constant: float, dt: float) -> RotorLag | None:
        """The lag of rotors of ``time_constant`` (s), or None when they do not lag (0)."""
        return cls(time_constant, dt) if time_constant > 0.0 else None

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


class DroneForces(Protocol):
    """What pushes the two drones: :class:`Wind`, :class:`DrydenTurbulence`, :class:`DroneWind`."""

    def step(self) -> np.ndarray:
        """The forces (2, 3) on drone 1 and drone 2 for the coming period (N, world frame)."""
        ...


class DroneWind:
    """The coloured-noise force and the Dryden turbulence's drag together: they add.

    ``sources`` are stepped in their order, each on its own seeded stream.
    """

    def __init__(self, *sources: DroneForces) -> None:
        self.sources = sources

    @property
    def turbulence(self) -> DrydenTurbulence | None:
        """The Dryden turbulence among the sources (its :attr:`~DrydenTurbulence.air_velocity`)."""
        return next((s for s in self.sources if isinstance(s, DrydenTurbulence)), None)

    def step(self) -> np.ndarray:
        """The sum (2, 3) of the sources' forces for the coming period (N, world frame)."""
        forces = [source.step() for source in self.sources]
        return sum(forces[1:], forces[0])


def drone_wind(disturbances: Disturbances, dt: float, seed: int) -> DroneForces | None:
    """What pushes the drones in a run of ``disturbances`` at period ``dt`` (s) and ``seed``.

    A :class:`Wind` (``wind_std`` > 0), a :class:`DrydenTurbulence` (a mean wind or gusts),
    a :class:`DroneWind` of both, or ``None``; each on a stream of its own of ``seed``.
    """
    sources: list[DroneForces] = []
    d = disturbances
    if d.wind_std > 0:
        sources.append(Wind(d.wind_std, d.wind_correlation_time, dt, seed, d.wind_axes))
    if d.dryden:
        sources.append(
            DrydenTurbulence(
                d.mean_wind, d.gust_intensity, d.turbulence_altitude, d.drag_area, dt, seed
            )
        )
    if len(sources) > 1:
        return DroneWind(*sources)
    return sources[0] if sources else None


def external_forces(
    disturbances: Disturbances, t: float, wind: DroneForces | None = None
) -> np.ndarray | None:
    """The (3, 3) world forces on [tool, drone 1 CoM, drone 2 CoM] for the period from ``t``
    (N), or ``None`` when there are none; draws the drones' next forces from ``wind``
    (:func:`drone_wind`: the coloured-noise force, the Dryden turbulence's drag or both)."""
    if not disturbances.external:
        return None
    forces = np.zeros((3, 3))
    forces[0] = disturbances.tool_force_at(t)
    if wind is not None:
        forces[1:] = wind.step()
    return forces


def _vector3(name: str, value: object, unit: str) -> tuple[float, float, float]:
    """``value`` as 3 finite floats, or a :class:`ParameterError` naming ``name``."""
    message = f"must be 3 finite numbers ({unit})"
    try:
        vector = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(name, value, message) from exc
    if vector.shape != (3,) or not np.all(np.isfinite(vector)) or isinstance(value, str):
        raise ParameterError(name, value, message)
    return tuple(float(f) for f in vector)


__all__ = [
    "EXTERNAL_FORCE_POINTS",
    "Disturbances",
    "DroneForces",
    "DroneWind",
    "RotorLag",
    "Wind",
    "drone_wind",
    "external_forces",
]
