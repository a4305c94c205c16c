"""A drone's :class:`~flypar.control.autopilot.Setpoint` as a MAVLink SET_ATTITUDE_TARGET.

On a real robot each drone's autopilot (PX4, ArduPilot) receives the offboard computer's
setpoint as MAVLink's SET_ATTITUDE_TARGET (message 82). That message speaks the
autopilot's conventions, not flypar's:

* **frames.** flypar's world is z up (gravity along −z) and a drone's body is FLU (x
  forward, y left, z along the thrust); the autopilot's local frame is NED (x north, y east,
  z down) and its body frame FRD (x forward, y right, z down). The quaternion sent is that
  of ``R_NED_FRD = R_ned_world · R_world_flu · R_flu_frd``, with ``R_world_flu`` the
  setpoint's attitude, ``R_ned_world`` the user's ``world_to_ned`` (by default
  :data:`WORLD_TO_NED`: north = flypar x, east = −flypar y, down = −flypar z, a rotation of
  π about x) and ``R_flu_frd = FLU_TO_FRDᵀ`` (a rotation of π about the body's x). The body
  rates become ``(p, −q, −r)``. A level drone is then the identity in both conventions, a
  roll about flypar's x stays the same roll about NED's x, and a yaw about up becomes the
  opposite yaw about down.
* **thrust.** flypar's thrust is in newtons; the message's is normalised to [0, 1] (1:
  every rotor at full throttle), through the drone's :class:`ThrustCurve`.
* **what the autopilot uses.** The message's ``type_mask`` says which fields to ignore:
  the body rates at the ``"attitude"`` level, none at ``"rates"``. The ``"torque"`` level
  has no SET_ATTITUDE_TARGET form (PX4 takes it over ROS 2: VehicleThrustSetpoint and
  VehicleTorqueSetpoint), and :func:`attitude_target_fields` refuses it.

:func:`attitude_target_fields` returns the message's fields by MAVLink's own names, so
that ``MAVLink_set_attitude_target_message(**fields)`` (pymavlink) or any other encoder
builds it. This module depends on numpy alone; docs/mavlink.md shows the whole link.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..config import TomlSettings
from ..errors import InputError, ParameterError
from ..validation import as_vector

if TYPE_CHECKING:  # pragma: no cover
    from ..robot.params import RobotParams
    from .autopilot import Setpoint

# The bits of SET_ATTITUDE_TARGET's type_mask (MAVLink common.xml, enum
# ATTITUDE_TARGET_TYPEMASK): a set bit tells the vehicle to ignore that field.
#: Ignore ``body_roll_rate``.
ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE = 1
#: Ignore ``body_pitch_rate``.
ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE = 2
#: Ignore ``body_yaw_rate``.
ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE = 4
#: Ignore ``thrust`` (never set here: every level commands the thrust).
ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE = 64
#: Ignore ``q`` (never set here: the levels sent over MAVLink command the attitude).
ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE = 128

#: The three body-rate bits together: the attitude and the thrust alone.
_BODY_RATES_IGNORE = (
    ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
    | ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
    | ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
)

#: type_mask of each setpoint level that SET_ATTITUDE_TARGET can carry.
TYPE_MASKS = {"attitude": _BODY_RATES_IGNORE, "rates": 0}


def _read_only(matrix) -> np.ndarray:
    array = np.array(matrix, dtype=float)
    array.setflags(write=False)
    return array


#: (3, 3) the default ``world_to_ned``, R_ned_world: NED coordinates of a vector given in
#: flypar's world (north = x, east = −y, down = −z; a rotation of π about x).
WORLD_TO_NED = _read_only(np.diag([1.0, -1.0, -1.0]))
#: (3, 3) R_frd_flu: FRD coordinates of a vector given in the body's FLU frame (forward,
#: right = −left, down = −up; a rotation of π about the body's x).
FLU_TO_FRD = _read_only(np.diag([1.0, -1.0, -1.0]))

_ROTATION_TOLERANCE = 1e-6
_UNIT_TOLERANCE = 1e-6


@dataclass(frozen=True)
class ThrustCurve(TomlSettings):
    """How a drone's collective thrust (N) maps onto the normalised thrust u ∈ [0, 1].

    ``T(u) = max_thrust · (factor · u² + (1 − factor) · u)``: the model of PX4's
    THR_MDL_FAC (and ArduPilot's MOT_THST_EXPO), here between the normalised thrust the
    autopilot *receives* and the thrust it produces. An autopilot told its motors' curve
    (THR_MDL_FAC set to the measured factor) linearises it itself: then ``factor`` is 0.
    One that is not (PX4's default THR_MDL_FAC = 0) passes u on to the motors: then
    ``factor`` is the motors' own. :meth:`fit` finds both numbers from thrust-stand
    measurements (docs/mavlink.md). The curve holds exactly while the rotors share the
    thrust equally; a differential torque departs from it to second order in the rotors'
    differences (for ``factor`` > 0).
    """

    toml_title = "flypar thrust curve: collective thrust (N) of the normalised thrust"

    max_thrust: float = 48.0
    """Collective thrust (N) at full throttle, u = 1: every rotor at its maximum (four
    rotors of RobotParams.rotor_force_max = 12 N by default)."""
    factor: float = 0.0
    """Curvature (–) of the thrust in the normalised command, in [0, 1]: 0 linear, 1
    quadratic (PX4's THR_MDL_FAC; 0 when the autopilot linearises the curve itself)."""

    def __post_init__(self) -> None:
        for name in ("max_thrust", "factor"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(name, value, "must be a number")
            if not math.isfinite(value):
                raise ParameterError(name, value, "must be finite")
            object.__setattr__(self, name, float(value))
        if self.max_thrust <= 0.0:
            raise ParameterError("max_thrust", self.max_thrust, "must be positive (N)")
        if not 0.0 <= self.factor <= 1.0:
            raise ParameterError(
                "factor", self.factor, "must be in [0, 1] (0: linear, 1: quadratic)"
            )

    @classmethod
    def of(cls, params: RobotParams, factor: float = 0.0) -> ThrustCurve:
        """The curve of a drone of ``params``: four rotors of ``params.rotor_force_max`` (N)."""
        return cls(max_thrust=4.0 * params.rotor_force_max, factor=factor)

    @classmethod
    def fit(cls, commands: ArrayLike, thrusts: ArrayLike) -> ThrustCurve:
        """The curve of thrust-stand measurements, by least squares.

        Parameters
        ----------
        commands : (n,) array
            Normalised thrust commands u ∈ [0, 1], as the autopilot receives them; at least
            two distinct non-zero ones.
        thrusts : (n,) array
            The collective thrust (N) measured at each (four times one rotor's, when one
            motor and propeller were measured).

        Returns
        -------
        ThrustCurve
            ``T = a u² + b u`` fitted, then ``max_thrust = a + b`` and ``factor = a / (a +
            b)``, clipped to [0, 1] (noise on a nearly linear or quadratic curve can put it
            just outside).

        Raises
        ------
        InputError
            On arrays of different lengths, NaN, commands outside [0, 1] or too few of them.
        ParameterError
            If the fitted thrust at full throttle is not positive.
        """
        u = np.asarray(commands, dtype=float)
        t = np.asarray(thrusts, dtype=float)
        if u.ndim != 1 or t.shape != u.shape:
            raise InputError(
                f"commands and thrusts must be two (n,) arrays, got shapes {u.shape} and {t.shape}"
            )
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(t))):
            raise InputError("commands and thrusts must be finite")
        if np.any(u < 0.0) or np.any(u > 1.0):
            raise InputError("commands must be normalised thrusts in [0, 1]")
        if np.unique(u[u > 0.0]).size < 2:
            raise InputError("the fit needs at least two distinct non-zero commands")
        (a, b), *_ = np.linalg.lstsq(np.column_stack([u**2, u]), t, rcond=None)
        max_thrust = float(a + b)
        if not max_thrust > 0.0:
            raise ParameterError("max_thrust", max_thrust, "the fit's full-throttle thrust")
        return cls(max_thrust=max_thrust, factor=float(np.clip(a / max_thrust, 0.0, 1.0)))

    def normalised(self, thrust: float) -> float:
        """The normalised thrust u ∈ [0, 1] that produces ``thrust`` (N).

        Solves ``thrust / max_thrust = factor u² + (1 − factor) u`` for u. A thrust below 0
        or above ``max_thrust`` gives 0 or 1: the autopilot cannot do more and clamps the
        command to the same range itself.

        Raises
        ------
        InputError
            If ``thrust`` is not a number, or is NaN or infinite (a controller that
            produced it has failed: full or no throttle would not be a safe reading).
        """
        rel = _finite("thrust", thrust) / self.max_thrust
        rel = min(1.0, max(0.0, rel))
        if rel == 0.0:
            return 0.0
        f = self.factor
        # the positive root, in the form that stays exact as factor → 0
        return min(1.0, 2.0 * rel / ((1.0 - f) + math.sqrt((1.0 - f) ** 2 + 4.0 * f * rel)))

    def thrust(self, command: float) -> float:
        """The collective thrust (N) of the normalised thrust ``command``, clamped to
        [0, 1] as the autopilot does; the inverse of :meth:`normalised`.

        Raises
        ------
        InputError
            If ``command`` is not a number, or is NaN or infinite.
        """
        u = min(1.0, max(0.0, _finite("command", command)))
        return self.max_thrust * (self.factor * u * u + (1.0 - self.factor) * u)


#: The thrust curve of :func:`attitude_target_fields` by default: 48 N at full throttle, linear.
DEFAULT_THRUST_CURVE = ThrustCurve()


def _finite(name: str, value: object) -> float:
    """``value`` as a float if it is a finite real number (not a bool, not a string)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise InputError(f"{name} is {number}: it must be finite")
    return number


def check_world_to_ned(world_to_ned: ArrayLike | None) -> np.ndarray:
    """``world_to_ned`` (3, 3) as a float array once checked to be a rotation (orthonormal
    to 1e-6, determinant +1); :data:`WORLD_TO_NED` for ``None``.

    It is R_ned_world: ``v_ned = world_to_ned @ v_world``, its columns flypar's world axes
    in NED. It must be the rotation with which the poses the autopilot's estimator
    receives (motion capture) were turned into NED, or the yaw it flies is not the one sent.

    Raises
    ------
    InputError
        If it is not a (3, 3) array of finite numbers, or not a rotation (a reflection, a
        scaling).
    """
    if world_to_ned is None:
        return WORLD_TO_NED
    try:
        rotation = np.asarray(world_to_ned, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"world_to_ned must be a (3, 3) rotation, got {world_to_ned!r}") from exc
    if rotation.shape != (3, 3):
        raise InputError(f"world_to_ned must have shape (3, 3), got shape {rotation.shape}")
    if not np.all(np.isfinite(rotation)):
        raise InputError(f"world_to_ned must be finite, got {rotation.tolist()}")
    error = float(np.max(np.abs(rotation.T @ rotation - np.eye(3))))
    if error > _ROTATION_TOLERANCE:
        raise InputError(
            f"world_to_ned is not a rotation: its columns are not orthonormal (|RᵀR − I| = "
            f"{error:.3g}), got {rotation.tolist()}"
        )
    if np.linalg.det(rotation) < 0.0:
        raise InputError(
            "world_to_ned is a reflection (determinant −1), not a rotation: a right-handed "
            f"frame must map onto NED, also right-handed; got {rotation.tolist()}"
        )
    return rotation


def rotation_matrix(quaternion: np.ndarray) -> np.ndarray:
    """The rotation (3, 3) of a unit quaternion (4,) (w, x, y, z), Hamilton's convention."""
    w, x, y, z = quaternion
    return np.array(
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    )


def matrix_quaternion(rotation: np.ndarray) -> np.ndarray:
    """The unit quaternion (4,) (w, x, y, z), w ≥ 0, of a rotation (3, 3) (Shepperd's
    method: from the largest of 4w², 4x², 4y², 4z², accurate at every angle)."""
    r = rotation
    # the differences give 4w·(x, y, z), the sums 4·(xy, xz, yz)
    wx, wy, wz = r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]
    xy, xz, yz = r[0, 1] + r[1, 0], r[0, 2] + r[2, 0], r[1, 2] + r[2, 1]
    squares = (  # 4w², 4x², 4y², 4z², less 1
        r[0, 0] + r[1, 1] + r[2, 2],
        r[0, 0] - r[1, 1] - r[2, 2],
        r[1, 1] - r[0, 0] - r[2, 2],
        r[2, 2] - r[0, 0] - r[1, 1],
    )
    largest = int(np.argmax(squares))
    s = 2.0 * math.sqrt(max(0.0, 1.0 + squares[largest]))  # 4 c, c that component
    c4 = s * s / 4.0  # 4 c², so that c4 / s = c like the others
    rows = ((c4, wx, wy, wz), (wx, c4, xy, xz), (wy, xy, c4, yz), (wz, xz, yz, c4))
    q = np.array(rows[largest]) / s
    q = q / np.linalg.norm(q)
    return -q if q[0] < 0.0 else q


def _unit_quaternion(attitude: ArrayLike) -> np.ndarray:
    q = as_vector(attitude, 4, "setpoint.attitude")
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > _UNIT_TOLERANCE:
        raise InputError(
            f"setpoint.attitude must be a unit quaternion (w, x, y, z), got norm {norm:.9g}: "
            f"{q.tolist()}"
        )
    return q / norm


def ned_frd_attitude(attitude: ArrayLike, world_to_ned: ArrayLike | None = None) -> np.ndarray:
    """The autopilot's attitude quaternion (4,) (w, x, y, z), w ≥ 0, FRD body to NED, of
    flypar's ``attitude`` (4,) (w, x, y, z), FLU body to flypar's world.

    ``R_NED_FRD = world_to_ned · R_world_flu · FLU_TO_FRDᵀ`` (module docstring).

    Raises
    ------
    InputError
        If ``attitude`` is not a unit quaternion (to 1e-6), or ``world_to_ned`` not a
        rotation (:func:`check_world_to_ned`).
    """
    world_flu = rotation_matrix(_unit_quaternion(attitude))
    ned_frd = check_world_to_ned(world_to_ned) @ world_flu @ FLU_TO_FRD.T
    return matrix_quaternion(ned_frd)


def frd_body_rates(body_rates: ArrayLike) -> np.ndarray:
    """The body rates (3,) (rad/s) in FRD of flypar's ``body_rates`` (3,) (rad/s) in FLU:
    ``(p, q, r) → (p, −q, −r)``.

    Raises
    ------
    InputError
        If ``body_rates`` is not three finite numbers.
    """
    return FLU_TO_FRD @ as_vector(body_rates, 3, "setpoint.body_rates")


def _uint(name: str, value: object, bits: int) -> int:
    top = 2**bits - 1
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ParameterError(name, value, f"must be an integer in [0, {top}]")
    if not 0 <= value <= top:
        raise ParameterError(name, value, f"must fit MAVLink's uint{bits}_t: [0, {top}]")
    return int(value)


def attitude_target_fields(
    setpoint: Setpoint,
    *,
    thrust_curve: ThrustCurve = DEFAULT_THRUST_CURVE,
    world_to_ned: ArrayLike | None = None,
    time_boot_ms: int = 0,
    target_system: int = 1,
    target_component: int = 1,
) -> dict:
    """The fields of the SET_ATTITUDE_TARGET that carries ``setpoint`` to its autopilot.

    Parameters
    ----------
    setpoint : Setpoint
        One drone's setpoint in flypar's frames, at the ``"attitude"`` or ``"rates"`` level.
    thrust_curve : ThrustCurve
        The drone's thrust (N) to normalised thrust; default ``ThrustCurve()`` (48 N,
        linear).
    world_to_ned : (3, 3) array, optional
        R_ned_world, the rotation from flypar's world to the autopilot's local NED
        (:func:`check_world_to_ned`); default :data:`WORLD_TO_NED`.
    time_boot_ms : int
        Milliseconds since the sender started (uint32); PX4 times a setpoint at its arrival.
    target_system, target_component : int
        The drone's MAVLink system and component ids (uint8; 0 = broadcast).

    Returns
    -------
    dict
        MAVLink's field names and values: ``time_boot_ms``, ``target_system``,
        ``target_component`` (int); ``type_mask`` (int, :data:`TYPE_MASKS`); ``q`` (list of
        4 floats, w, x, y, z, FRD to NED, w ≥ 0); ``body_roll_rate``, ``body_pitch_rate``,
        ``body_yaw_rate`` (float, rad/s, FRD; 0.0 when ``type_mask`` ignores them);
        ``thrust`` (float in [0, 1], ``thrust_curve.normalised(setpoint.thrust)``).

    Raises
    ------
    InputError
        At the ``"torque"`` level (no SET_ATTITUDE_TARGET form: PX4's ROS 2 offboard
        interface takes it), at an unknown level, on an attitude that is not a unit
        quaternion, on NaN or infinite body rates (at either level) or thrust, or a
        ``world_to_ned`` that is not a rotation.
    ParameterError
        On ids or a time that do not fit their MAVLink integer types.
    """
    level = setpoint.level
    if level == "torque":
        raise InputError(
            "a 'torque' setpoint (collective thrust and body torques) has no "
            "SET_ATTITUDE_TARGET form: MAVLink carries the attitude and body rates only. "
            "Send it through PX4's ROS 2 offboard interface (px4_msgs VehicleThrustSetpoint "
            "and VehicleTorqueSetpoint, normalised, with OffboardControlMode."
            "thrust_and_torque), or fly the 'rates' or 'attitude' level"
        )
    if level not in TYPE_MASKS:
        raise InputError(
            f"setpoint.level {level!r} is not a level SET_ATTITUDE_TARGET carries: "
            f"one of {tuple(TYPE_MASKS)} ('torque' goes through PX4's ROS 2 interface)"
        )
    if not isinstance(thrust_curve, ThrustCurve):
        raise ParameterError("thrust_curve", thrust_curve, "must be a ThrustCurve")
    type_mask = TYPE_MASKS[level]
    q = ned_frd_attitude(setpoint.attitude, world_to_ned)
    rates = frd_body_rates(setpoint.body_rates)  # checked at every level: NaN is a failure
    if type_mask & _BODY_RATES_IGNORE:
        rates = np.zeros(3)
    return {
        "time_boot_ms": _uint("time_boot_ms", time_boot_ms, 32),
        "target_system": _uint("target_system", target_system, 8),
        "target_component": _uint("target_component", target_component, 8),
        "type_mask": type_mask,
        "q": [float(v) for v in q],
        "body_roll_rate": float(rates[0]),
        "body_pitch_rate": float(rates[1]),
        "body_yaw_rate": float(rates[2]),
        "thrust": thrust_curve.normalised(setpoint.thrust),
    }
