"""The compiled engine: the hot path in C++ on Pinocchio's C++ API, one step at a time.

flypar has two engines that compute the same closed loop:

``"python"``
    The readable reference: :mod:`flypar.robot.dynamics`, :mod:`flypar.control`,
    :mod:`flypar.control.estimator`, :mod:`flypar.world.plant` and the loop of :mod:`flypar.sim`.
``"compiled"`` (the default)
    ``flypar._kernel``, built from ``flypar/cpp`` (one C++ file per Python module it
    mirrors) against the Pinocchio of the installed ``pin`` wheel. The tests hold it
    equal to the reference: one tick to 1e-10, one plant step to 1e-12, whole runs to
    1e-6 m.

This module is the boundary. Its classes have the methods of the reference classes
(:class:`CompiledController` those of :class:`~flypar.control.CascadeController`,
:class:`CompiledEstimator` those of :class:`~flypar.control.estimator.StateEstimator`,
:class:`CompiledPlant` those of :class:`~flypar.world.plant.Plant`) and check every input
in Python, once, with the named errors of :mod:`flypar.errors`, before the kernel
sees it. The kernel's model is built from the same URDF text as the Python model
(:func:`flypar.robot.urdf.urdf_string` of the robot's parameters, or the robot's URDF file).

Examples
--------
>>> import flypar
>>> from flypar.engine import CompiledPlant
>>> robot = flypar.load_robot()
>>> plant = CompiledPlant(robot)
>>> plant.reset(flypar.default_configuration())
>>> hover = flypar.hover_equilibrium(robot, [0.0, 1.5, 1.047, 1.047])
>>> plant.step(hover.rotor_forces)
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .control.cascade import (
    ContactReference,
    ControllerSettings,
    ControlOutput,
    RotorLagModel,
    pd_gains,
)
from .control.estimator import EstimatorSettings, StateEstimator
from .control.filters import butterworth_sections
from .control.rolls import python_chain_forces
from .errors import EngineError, InputError, SimulationError, SingularityError
from .robot.allocation import Mixer, Saturation
from .robot.dynamics import total_mass
from .robot.robot import Robot
from .robot.urdf import urdf_string
from .validation import as_vector
from .world.contact import check_walls
from .world.disturbances import RotorLag
from .world.plant import DEFAULT_SUBSTEPS, PaperState, PlantSettings, _default_q9
from .world.sensors import SensorSettings

#: The engines of :func:`flypar.simulate`: the compiled one (the default) and the reference.
ENGINES = ("compiled", "python")
#: How to build the compiled engine, for the error when it is missing.
BUILD_HINT = (
    "build it with `make kernel` (a C++17 compiler is needed; the Makefile installs the "
    "rest), or `pip install --no-build-isolation -e .` after installing the build "
    'requirements of pyproject.toml; or run the Python reference: engine="python" '
    "(`--engine python` on the command line)"
)


def kernel():
    """The compiled module ``flypar._kernel``; :class:`EngineError` if it cannot be used."""
    try:
        from . import _kernel
    except ImportError as exc:
        raise EngineError(f"flypar's compiled engine is not built ({exc}); {BUILD_HINT}") from exc
    if _kernel.pinocchio_version != pin.__version__:
        raise EngineError(
            f"flypar's compiled engine was built against Pinocchio {_kernel.pinocchio_version} "
            f"but Pinocchio {pin.__version__} is installed; rebuild it: {BUILD_HINT}"
        )
    return _kernel


def available() -> bool:
    """Whether the compiled engine is built and matches the installed Pinocchio."""
    try:
        kernel()
    except EngineError:
        return False
    return True


def engine_status() -> str:
    """One line on the compiled engine: built (against which Pinocchio), or why not."""
    try:
        return f"compiled (flypar._kernel, built against Pinocchio {kernel().pinocchio_version})"
    except EngineError as exc:
        return f"python only: {exc}"


def check_engine(engine: object) -> str:
    """``engine`` if it is one of :data:`ENGINES` (and, for "compiled", built)."""
    if engine not in ENGINES:
        raise InputError(f"unknown engine {engine!r}; choose one of {ENGINES}")
    if engine == "compiled":
        kernel()
    return engine


def compiled_robot(robot: Robot):
    """The kernel's model of ``robot``, built once from its URDF text and kept on it."""
    cached = robot.__dict__.get("_compiled_robot")
    if cached is None:
        text = urdf_string(robot.params) if robot.urdf_path is None else robot.urdf_path.read_text()
        cached = kernel().Robot(text, robot.params.gravity, robot.params.drone_mass)
        robot.__dict__["_compiled_robot"] = cached
    return cached


def compiled_chain_forces(robot: Robot):
    """:data:`flypar.control.rolls.ChainForces` of ``robot`` in the kernel: F = M_t q̈_p + c_t
    (N, 4) at desired chain states (N, 4) each (eq. 11), as the reference's
    :func:`~flypar.control.rolls.python_chain_forces` computes them."""
    evaluator = kernel().TermsEvaluator(compiled_robot(robot))

    def chain_forces(q_p: np.ndarray, qd_p: np.ndarray, qdd_p: np.ndarray) -> np.ndarray:
        out = np.empty((len(q_p), 4))
        states = (np.ascontiguousarray(x, dtype=float) for x in (q_p, qd_p, qdd_p))
        evaluator.chain_forces(*states, out)
        return out

    return chain_forces


def default_chain_forces(robot: Robot):
    """Eq. (11)'s F along a reference (:data:`flypar.control.rolls.ChainForces`) for the
    checks and the exact rolls before a run, which both engines then read: the kernel's
    where it is built (the Python reference's equals it, tests/test_agility.py, and takes
    0.5 ms a sample: 6 s for the default square), else the reference's."""
    return (compiled_chain_forces if available() else python_chain_forces)(robot)


def _mixer(mixer: Mixer):
    compiled = kernel().Mixer()
    compiled.matrix, compiled.inverse = mixer.matrix, mixer.inverse
    compiled.low, compiled.high = mixer.limits
    return compiled


def kernel_walls(walls):
    """The kernel's walls of ``walls`` (flypar.Wall)."""
    out = []
    for wall in walls:
        compiled = kernel().Wall()
        compiled.point, compiled.n = wall._p0, wall._n
        compiled.stiffness, compiled.damping, compiled.friction = (
            wall.stiffness,
            wall.damping,
            wall.friction,
        )
        compiled.top = np.inf if wall.top is None else wall.top
        out.append(compiled)
    return out


def controller_config(robot: Robot, settings: ControllerSettings, mixer: Mixer | None = None):
    """The kernel's view of ``settings`` for ``robot`` (gains, masses, filters, ``mixer``:
    the robot's by default)."""
    s = settings
    config = kernel().ControllerConfig()
    config.kp_p, config.kd_p = pd_gains(s.gains.chain, s.gains.damping)
    config.kp_x, config.kd_x = pd_gains(s.gains.lateral, s.gains.damping)
    lag = RotorLagModel.of(robot.params.rotor_time_constant, s)
    config.kp_a, config.kd_a = s.gains.attitude(1.0 if lag is None else lag.lead, s.dt)
    config.total_mass = total_mass(robot)
    config.drone_mass = robot.params.drone_mass
    config.offsets = np.array(robot.params.offsets)
    config.perturbation_compensation = s.perturbation_compensation
    config.keep_torques = s.keep_torques
    config.lateral_disturbance = s.lateral_disturbance
    config.yaw_gives_way = s.yaw_gives_way
    config.dt = s.dt
    config.sections = butterworth_sections(
        s.derivative_filter_order, s.derivative_cutoff_hz, 1.0 / s.dt
    )
    config.exact_feedforward = s.attitude_feedforward == "exact"
    if s.attitude_feedforward == "reference":
        config.reference_feedforward = True
        config.reference_sections = butterworth_sections(
            s.derivative_filter_order, s.reference_cutoff_hz, 1.0 / s.dt
        )
    config.mixer = _mixer(Mixer(robot.params) if mixer is None else mixer)
    if lag is not None:
        config.rotor_lag = True
        config.lag_decay, config.lag_mean_weight, config.lag_lead = (
            lag.decay,
            lag.mean_weight,
            lag.lead,
        )
    i = s.interaction
    config.impedance = i.mode == "impedance"
    config.normal_damping, config.admittance = i.normal_damping, i.admittance
    config.force_gain, config.force_integral = i.force_gain, i.force_integral
    config.integral_limit = i.integral_limit
    config.impedance_stiffness, config.impedance_damping = (
        i.impedance_stiffness,
        i.impedance_damping,
    )
    config.tare_weight = i.tare_weight(s.dt)
    return config


class CompiledController:
    """:class:`~flypar.control.CascadeController` in the kernel: the same :meth:`step`.

    Parameters
    ----------
    robot : Robot
    settings : ControllerSettings, optional
    """

    def __init__(self, robot: Robot, settings: ControllerSettings | None = None) -> None:
        self.robot = robot
        self.settings = ControllerSettings() if settings is None else settings
        self.mixer = Mixer(robot.params)
        self._module = kernel()
        self.kernel = self._module.Cascade(
            compiled_robot(robot), controller_config(robot, self.settings, self.mixer)
        )

    def reset(self) -> None:
        """Forget the filters' history (the next tick starts them at rest)."""
        self.kernel.reset()

    def step(
        self,
        q9: ArrayLike,
        v9: ArrayLike,
        q_p_desired: ArrayLike,
        qd_p_desired: ArrayLike,
        qdd_p_desired: ArrayLike,
        disturbance: ArrayLike | None = None,
        contact: ContactReference | None = None,
        tool_force: ArrayLike | None = None,
        rolls: ArrayLike | None = None,
        crossing: ArrayLike | None = None,
    ) -> ControlOutput:
        """One tick, as :meth:`CascadeController.step <flypar.control.CascadeController.step>`."""
        reference = None if contact is None else _contact(contact, self._module)
        try:  # the kernel takes float arrays of the right shapes, and refuses NaN
            values = self.kernel.step(
                q9,
                v9,
                q_p_desired,
                qd_p_desired,
                qdd_p_desired,
                disturbance,
                reference,
                tool_force,
                rolls,
                crossing,
            )
        except OverflowError as exc:  # a state the cascade cannot invert: never a silent NaN
            raise SingularityError(f"{exc} (reset() it before its next tick)") from None
        except (TypeError, ValueError):  # name what is wrong, or convert (lists, ints)
            values = self.kernel.step(
                _vector(q9, 9, "q9"),
                _vector(v9, 9, "v9"),
                _vector(q_p_desired, 4, "q_p_desired"),
                _vector(qd_p_desired, 4, "qd_p_desired"),
                _vector(qdd_p_desired, 4, "qdd_p_desired"),
                None if disturbance is None else _vector(disturbance, 9, "disturbance"),
                reference,
                None if tool_force is None else _vector(tool_force, 3, "tool_force"),
                None if rolls is None else _vector(rolls, 6, "rolls"),
                None if crossing is None else _vector(crossing, 5, "crossing"),
            )
        return _control_output(values, reference is not None)

    def predict(self, rotor_forces: ArrayLike) -> np.ndarray:
        """The model's q̈9 (9,) at the last tick's state under ``rotor_forces`` (8,) (N)."""
        return self.kernel.predict(as_vector(rotor_forces, 8, "rotor_forces"))

    def unexplained_tool_force(self, b: ArrayLike) -> np.ndarray:
        """Λ b_tool (3,) (N) at the last tick's state (see the reference)."""
        return self.kernel.unexplained_tool_force(as_vector(b, 9, "b"))

    @property
    def terms(self):
        """The last tick's model terms (a copy): M_t, c_t, c, J_f, J_tau, M_inv_a, A_tau, ..."""
        return self.kernel.terms


class CompiledAutopilot:
    """:class:`~flypar.control.autopilot.Autopilot` in the kernel: the same :meth:`step`.

    Parameters are the reference's: ``settings``, the drone's ``params`` (its mixer), the
    tuned ``inertia`` (3,) (kg·m²) and the control period ``dt`` (s).
    """

    def __init__(self, settings, params, inertia, dt: float) -> None:
        from .control.autopilot import Autopilot
        from .control.filters import butterworth_sections

        reference = Autopilot(settings, params, inertia, dt)  # checks the rates, and the rest
        s = self.settings = settings
        config = kernel().AutopilotConfig()
        config.attitude_ticks, config.rate_ticks = reference.attitude_ticks, reference.rate_ticks
        config.rate_dt = reference.rate_dt
        config.k_att, config.k_p = reference._k_att, np.array(s.rate_p)
        config.k_i, config.k_d = np.array(s.rate_i), np.array(s.rate_d)
        config.integrator_limit, config.max_rates = (
            np.array(s.integrator_limit),
            np.array(s.max_rates),
        )
        config.inertia = reference.inertia
        config.yaw_weight = reference._yaw_weight
        config.yaw_torque_limit = s.yaw_torque_limit
        config.gyro_sections = butterworth_sections(2, s.gyro_cutoff_hz, s.rate_loop_rate)
        config.d_sections = butterworth_sections(2, s.d_cutoff_hz, s.rate_loop_rate)
        config.mixer = _mixer(reference.mixer)
        self.mixer = reference.mixer
        self.attitude_ticks, self.rate_ticks = reference.attitude_ticks, reference.rate_ticks
        self.kernel = kernel().Autopilot(config)

    def reset(self) -> None:
        """Back to the state before the first tick."""
        self.kernel.reset()

    @property
    def k(self) -> int:
        """The control periods stepped since the last reset."""
        return self.kernel.k

    def step(self, attitude: ArrayLike, gyro: ArrayLike, setpoint) -> np.ndarray:
        """One control period, as :meth:`flypar.control.autopilot.Autopilot.step`."""
        from .control.autopilot import SETPOINT_LEVELS

        return self.kernel.step(
            np.asarray(attitude, dtype=float),
            np.asarray(gyro, dtype=float),
            SETPOINT_LEVELS.index(setpoint.level),
            np.asarray(setpoint.attitude, dtype=float),
            np.asarray(setpoint.body_rates, dtype=float),
            float(setpoint.thrust),
            np.asarray(setpoint.torque, dtype=float),
        )

    def __getattr__(self, name: str):  # rate_setpoint, integral, rates, torque, rotor_forces
        if name in ("rate_setpoint", "integral", "rates", "torque", "rotor_forces"):
            return getattr(self.kernel, name)
        raise AttributeError(name)


#: Where each field of ControlOutput sits in the kernel's output array.
_OUTPUT_SLICES = {}
for _name, _size in zip(
    (f.name for f in dataclasses.fields(ControlOutput)),
    (8, 2, 6, 4, 4, 4, 4, 4, 4, 2, 9, 3),
    strict=True,
):
    _start = sum(s.stop - s.start for s in _OUTPUT_SLICES.values())
    _OUTPUT_SLICES[_name] = slice(_start, _start + _size)


def _control_output(values: np.ndarray, in_contact: bool) -> ControlOutput:
    """A ControlOutput of the kernel's output array (views of it), without the frozen
    dataclass's per-field __setattr__ (a third of a compiled tick otherwise)."""
    out = object.__new__(ControlOutput)
    fields = {name: values[where] for name, where in _OUTPUT_SLICES.items()}
    if not in_contact:
        fields["contact_force"] = None
    out.__dict__.update(fields)
    return out


def _contact(contact: ContactReference, module):
    """The kernel's (``module``'s) ContactReference of ``contact`` (checked)."""
    if not isinstance(contact, ContactReference):
        raise InputError(f"contact must be a flypar.ContactReference, got {type(contact).__name__}")
    reference = module.ContactReference()
    reference.normal = as_vector(contact.normal, 3, "contact.normal")
    reference.force_desired = float(contact.force_desired)
    reference.touched = contact.touch is not None
    if contact.touch is not None:
        reference.touch = as_vector(contact.touch, 3, "contact.touch")
    reference.approach_speed = float(contact.approach_speed)
    reference.force_steady = bool(contact.force_steady)
    return reference


class CompiledEstimator:
    """:class:`~flypar.control.estimator.StateEstimator` in the kernel: the same :meth:`update`.

    The gains are the reference's (computed once in Python); the kernel fuses the
    measurements.
    """

    def __init__(
        self,
        sensor: SensorSettings,
        dt: float,
        settings: EstimatorSettings | None = None,
        std_floor: float | None = None,
    ) -> None:
        reference = StateEstimator(sensor, dt, settings, std_floor)
        self.settings, self.dt = reference.settings, dt
        self.measurement_std = reference.measurement_std
        self.position_gain, self.velocity_gain = reference.position_gain, reference.velocity_gain
        self.disturbance_gain = reference.disturbance_gain
        on = self.disturbance_gain is not None
        self.kernel = kernel().Estimator(
            self.position_gain,
            self.velocity_gain,
            self.disturbance_gain if on else np.zeros(9),
            on,
            float(dt),
        )
        self.predicted: np.ndarray | None = None
        """The model's q̈9 for the command in force until the next measurement."""

    @property
    def q(self) -> np.ndarray:
        """The estimated q9 (9,)."""
        return self.kernel.q

    @property
    def v(self) -> np.ndarray:
        """The estimated v9 (9,)."""
        return self.kernel.v

    @property
    def b(self) -> np.ndarray:
        """The estimated unexplained acceleration (9,) (m/s², rad/s²); zeros when off."""
        return self.kernel.b

    @property
    def rate_bias(self) -> np.ndarray:
        """The estimated bias (9,) of the measured rates (rad/s)."""
        return self.kernel.rate_bias

    def fuse_rates(
        self, rates: ArrayLike, gain: ArrayLike, age: float = 0.0, bias_gain: float = 0.0
    ) -> np.ndarray:
        """As the reference's: the rates corrected towards measured ones (NaN: none)."""
        rates = np.asarray(rates, dtype=float).reshape(9)  # NaN: not measured
        self.kernel.fuse_rates(rates, as_vector(gain, 9, "gain"), float(age), float(bias_gain))
        return self.kernel.v

    def reset(self, q9: ArrayLike, v9: ArrayLike | None = None) -> None:
        """Start from ``q9`` (9,), at rest unless ``v9`` is given."""
        v9 = np.zeros(9) if v9 is None else as_vector(v9, 9, "v9")
        self.kernel.reset(as_vector(q9, 9, "q9"), v9)

    def update(
        self,
        measured_q9: ArrayLike,
        acceleration: ArrayLike | None = None,
        fresh: ArrayLike | None = None,
        age: ArrayLike | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Fuse one measurement; ``acceleration`` (9,) is the model's q̈9 since the last one;
        ``fresh`` and ``age`` as the reference's (which coordinates are new, how old)."""
        mask = None if fresh is None else np.asarray(fresh, dtype=float)
        try:  # the kernel takes float arrays of the right shapes, and refuses NaN
            return self.kernel.update(measured_q9, acceleration, mask, age)
        except (TypeError, ValueError):  # name what is wrong, or convert (lists, ints)
            a = None if acceleration is None else as_vector(acceleration, 9, "acceleration")
            mask = None if fresh is None else as_vector(mask, 9, "fresh")
            age = None if age is None else as_vector(age, 9, "age")
            return self.kernel.update(as_vector(measured_q9, 9, "measured_q9"), a, mask, age)


class _LagState:
    """The compiled plant's rotor lag, as :class:`~flypar.world.disturbances.RotorLag` shows it."""

    def __init__(self, plant: CompiledPlant, time_constant: float) -> None:
        self._plant, self.time_constant = plant, time_constant

    @property
    def forces(self) -> np.ndarray | None:
        """(8,) the rotor forces now (N); ``None`` until the first command."""
        return self._plant.kernel.lag_forces


class CompiledPlant(PaperState):
    """:class:`~flypar.world.plant.Plant` in the kernel: the same constructor and methods.

    Parameters are those of :class:`~flypar.world.plant.Plant`.
    """

    def __init__(
        self,
        robot: Robot,
        dt: float = 1e-3,
        substeps: int = DEFAULT_SUBSTEPS,
        scheme: str = "rk4",
        environment=None,
    ) -> None:
        self.settings = PlantSettings(dt, substeps, scheme)
        self.environment = check_walls(environment)
        self.robot = robot
        self.model = robot.model
        self._mixer = Mixer(robot.params)
        self.kernel = kernel().Plant(
            compiled_robot(robot),
            float(self.settings.dt),
            int(self.settings.substeps),
            self.settings.scheme,
            _mixer(self._mixer),
            kernel_walls(self.environment),
        )
        self.rotor_lag = None
        lag = RotorLag.of(robot.params.rotor_time_constant, dt)
        if lag is not None:
            self.kernel.set_rotor_lag(lag.decay, lag.mean_weight)
            self.rotor_lag = _LagState(self, lag.time_constant)
        self.saturations: list[Saturation] = []
        self.reset(_default_q9())

    # -- state ----------------------------------------------------------------
    def reset(self, q9: ArrayLike, v9: ArrayLike | None = None, time: float = 0.0) -> None:
        """Start from the paper's coordinates ``q9`` (9,) and ``v9`` (9,) (at rest by default)."""
        v9 = np.zeros(9) if v9 is None else as_vector(v9, 9, "v9")
        self.kernel.reset(as_vector(q9, 9, "q9"), v9, float(time))
        self.saturations = []

    def reset_pinocchio(self, q: ArrayLike, v: ArrayLike, time: float = 0.0) -> None:
        """Start from Pinocchio's ``q`` (17,), ``v`` (15,); drone 2's free-flyer is re-closed."""
        q = as_vector(q, self.model.nq, "q")
        v = as_vector(v, self.model.nv, "v")
        self.kernel.reset_pinocchio(q, v, float(time))
        self.saturations = []

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return self.kernel.time

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio's (q (17,), v (15,)), copies."""
        return self.kernel.q, self.kernel.v

    def paper_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q9, v9), each (9,): the paper's coordinates and their rates (copies)."""
        return self.kernel.paper_state()

    @property
    def constraint_residual(self) -> float:
        """Loop-closure error of the current state (m, rad)."""
        return self.kernel.residual

    @property
    def clipped_rotor_forces(self) -> np.ndarray:
        """(8,) the last step's command clipped to the rotor limits (N)."""
        return self.kernel.clipped

    @property
    def applied_rotor_forces(self) -> np.ndarray:
        """(8,) the rotor forces the last step applied (N): clipped, then lagged."""
        return self.kernel.applied

    def contact_force(self) -> np.ndarray:
        """The force (3,) (N, world) the walls apply to the tool in the current state."""
        return self.kernel.contact_force()

    @property
    def energy(self) -> float:
        """Total mechanical energy, kinetic plus gravitational (J)."""
        return self.kernel.energy()

    def acceleration(
        self, q: ArrayLike, v: ArrayLike, wrenches: ArrayLike, external: ArrayLike | None = None
    ) -> np.ndarray:
        """Pinocchio's constrained acceleration (15,) at (q, v): see the reference."""
        return self.kernel.acceleration(
            as_vector(q, self.model.nq, "q"),
            as_vector(v, self.model.nv, "v"),
            _wrenches(wrenches),
            None if external is None else _external(external),
        )

    # -- stepping -------------------------------------------------------------
    def step(
        self,
        rotor_forces: ArrayLike | None = None,
        *,
        wrenches: ArrayLike | None = None,
        external_forces: ArrayLike | None = None,
    ) -> Saturation | None:
        """Advance one control period, as :meth:`Plant.step <flypar.world.plant.Plant.step>`."""
        if (rotor_forces is None) == (wrenches is None):
            raise InputError("give either rotor_forces (8,) or wrenches (2, 6), not both or none")
        external = None if external_forces is None else _external(external_forces)
        start = self.kernel.time
        saturation = None
        if rotor_forces is not None:
            failure = self.kernel.step(as_vector(rotor_forces, 8, "rotor_forces"), external)
            excess = self.kernel.excess
            if excess.any():
                rotors = tuple(int(k) for k in np.flatnonzero(excess))
                saturation = Saturation(start, rotors, excess)
                self.saturations.append(saturation)
        else:
            failure = self.kernel.step_wrenches(_wrenches(wrenches), external)
        if failure is not None:
            _, message, when = failure
            raise SimulationError(message, when)
        return saturation


def _vector(value: ArrayLike, size: int, name: str) -> np.ndarray:
    """``value`` checked (:func:`~flypar.validation.as_vector`) and C-contiguous."""
    return np.ascontiguousarray(as_vector(value, size, name))


def _wrenches(wrenches: ArrayLike) -> np.ndarray:
    w = np.asarray(wrenches, dtype=float)
    if w.shape != (2, 6) or not np.all(np.isfinite(w)):
        raise InputError(f"wrenches must be a finite (2, 6) array, got shape {w.shape}")
    return w


def _external(forces: ArrayLike) -> np.ndarray:
    external = np.asarray(forces, dtype=float)
    if external.shape != (3, 3) or not np.all(np.isfinite(external)):
        raise InputError(f"external_forces must be a finite (3, 3) array (N), got {forces!r}")
    return external


__all__ = [
    "ENGINES",
    "CompiledController",
    "CompiledEstimator",
    "CompiledPlant",
    "EngineError",
    "available",
    "check_engine",
    "compiled_robot",
    "engine_status",
    "kernel",
    "kernel_walls",
]
