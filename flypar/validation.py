"""Checks of the arrays handed to the public API: shape and finiteness."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .errors import InputError, ParameterError


def check_non_negative(name: str, value: object) -> float:
    """``value`` as a float if it is a finite number ≥ 0; else a :class:`ParameterError`."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, value, "must be a number")
    if not (math.isfinite(value) and value >= 0.0):
        raise ParameterError(name, value, "must be a finite number >= 0")
    return float(value)


def check_positive(name: str, value: object) -> float:
    """``value`` as a float if it is a finite number > 0; else a :class:`ParameterError`."""
    value = check_non_negative(name, value)
    if value == 0.0:
        raise ParameterError(name, value, "must be positive")
    return value


#: The largest angle (rad) a trajectory's φ or q21 may take: unwrapped, q21 in (π, 2π) is
#: the other assembly mode; beyond, a value in degrees by mistake.
ANGLE_LIMIT = 2.0 * math.pi


def degrees_mistake(angle: float) -> str | None:
    """Why ``angle`` (rad) looks like degrees by mistake (it lies outside ±:data:`ANGLE_LIMIT`),
    in words with the radians it would be; None when it does not."""
    if abs(angle) <= ANGLE_LIMIT:
        return None
    return (
        f"outside [−2π, 2π]: angles are in radians (did you mean "
        f"{math.radians(angle):.4g} rad = {angle:g}°?)"
    )


def as_vector(value: ArrayLike, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a float array of shape ``(size,)``, or raise :class:`InputError`.

    The message names the argument, the expected and the actual shape, or the
    index of the first NaN or inf.
    """
    if (
        type(value) is np.ndarray
        and value.shape == (size,)
        and value.dtype == np.float64
        and math.isfinite(value.sum())  # NaN and inf propagate to the sum
    ):
        return value  # the common case, cheaply
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be an array of {size} numbers, got {value!r}") from exc
    if array.shape != (size,):
        raise InputError(f"{name} must have shape ({size},), got shape {array.shape}")
    if not np.isfinite(array).all():
        bad = int(np.flatnonzero(~np.isfinite(array))[0])
        raise InputError(f"{name}[{bad}] is {array[bad]}: every entry must be finite")
    if not math.isfinite(array.sum()):
        raise InputError(f"{name} holds values too large to add up: {array}")
    return array
