"""Rotor allocation (paper §3.1): the mixer of docs/model.md, its inverse, and the rotor limits.

Each drone has four rotors in a "+" layout: rotor k at angle (k − 1)·90° from the
body +x axis, at distance L (``arm_length``); rotors 1 and 3 spin one way, 2 and
4 the other. Its body wrench at the CoM, in its body frame, is (eq. 3)::

    w = [0, 0, f_z, τx, τy, τz]
    f_z = f1 + f2 + f3 + f4        τx = L (f2 − f4)
    τy  = L (f3 − f1)              τz = c_tau (f1 − f2 + f3 − f4)

The map (f1..f4) ↦ (f_z, τx, τy, τz) is invertible: the paper's "bijection".
Eight rotor forces are ordered drone 1's f1..f4, then drone 2's f1..f4 (N).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..validation import as_vector
from .params import RobotParams


def mixer_matrix(params: RobotParams) -> np.ndarray:
    """A (4, 4) with ``[f_z, τx, τy, τz] = A [f1, f2, f3, f4]`` (N, N·m)."""
    L, c = params.arm_length, params.yaw_moment_coefficient
    return np.array(
        [
            [1.0, 1.0, 1.0, 1.0],
            [0.0, L, 0.0, -L],
            [-L, 0.0, L, 0.0],
            [c, -c, c, -c],
        ]
    )


class Mixer:
    """The mixer of one robot, its inverse and its rotor limits, for the hot paths.

    Its methods take arrays of the right shape and do not check them; the module's
    functions below check their input and call these.
    """

    def __init__(self, params: RobotParams) -> None:
        self.matrix = mixer_matrix(params)
        self.inverse = np.linalg.inv(self.matrix)
        self.limits = (params.rotor_force_min, params.rotor_force_max)

    def wrenches(self, rotor_forces: np.ndarray) -> np.ndarray:
        """Body wrenches (2, 6) ``[fx, fy, fz, τx, τy, τz]`` of 8 rotor forces (8,) (N)."""
        wrenches = np.zeros((2, 6))
        wrenches[:, 2:] = rotor_forces.reshape(2, 4) @ self.matrix.T
        return wrenches

    def rotor_forces(self, thrusts: np.ndarray, torques: np.ndarray) -> np.ndarray:
        """The 8 rotor forces (N) of thrusts [f1z, f2z] (2,) and torques τ (6,) (N·m)."""
        f, tau = thrusts, torques
        body = np.array([[f[0], tau[0], tau[1], tau[2]], [f[1], tau[3], tau[4], tau[5]]])
        return (body @ self.inverse.T).ravel()

    def keep_torques(self, rotor_forces: np.ndarray) -> np.ndarray:
        """The rotor forces (8,) with each drone's four shifted by one amount so that they
        fit the limits if they can: the torques are kept, the thrust gives way.

        A drone whose four forces span more than the limits' range keeps the shift
        that centres them (the clipping then cuts both ends).
        """
        low, high = self.limits
        shifted = np.array(rotor_forces, dtype=float)
        for drone in (slice(0, 4), slice(4, 8)):
            f = shifted[drone]
            top, bottom = f.max(), f.min()
            if top - bottom > high - low:
                f += 0.5 * (high + low) - 0.5 * (top + bottom)
            elif top > high:
                f -= top - high
            elif bottom < low:
                f += low - bottom
        return shifted

    def yaw_gives_way(self, rotor_forces: np.ndarray) -> np.ndarray:
        """The rotor forces (8,) with each drone's yaw moment scaled down, as little as
        possible, until its four fit the limits; thrust and roll and pitch torques kept.

        A drone's forces are ``g + y`` with ``g`` those of its thrust, τx and τy and ``y``
        those of its τz (±τz/(4c) on the rotors that spin each way); the largest
        ``s`` in [0, 1] with ``g + s y`` within the limits is kept. When ``g`` alone does
        not fit, the yaw gets nothing (``s = 0``) and the clipping cuts the rest.
        """
        low, high = self.limits
        out = np.array(rotor_forces, dtype=float)
        yaw_column = self.inverse[:, 3]
        for drone in (slice(0, 4), slice(4, 8)):
            f = out[drone]
            if f.min() >= low and f.max() <= high:
                continue  # it fits: unchanged
            yaw = yaw_column * (self.matrix[3] @ f)  # the τz part of the four forces
            g = f - yaw
            scale = 0.0
            if g.min() >= low and g.max() <= high:
                scale = 1.0
                for g_k, y_k in zip(g, yaw, strict=True):
                    if y_k > 0.0:
                        scale = min(scale, (high - g_k) / y_k)
                    elif y_k < 0.0:
                        scale = min(scale, (low - g_k) / y_k)
            # on the limit, not a rounding beyond it
            out[drone] = np.clip(g + scale * yaw, low, high) if scale > 0.0 else g
        return out

    def clip(self, rotor_forces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(applied, excess) (8,) each: the forces clipped to the limits, and what was cut."""
        applied = np.clip(rotor_forces, *self.limits)
        return applied, rotor_forces - applied


def rotor_forces_to_wrenches(params: RobotParams, rotor_forces: ArrayLike) -> np.ndarray:
    """Body wrenches (2, 6) ``[fx, fy, fz, τx, τy, τz]`` of both drones from 8 rotor forces (N)."""
    return Mixer(params).wrenches(as_vector(rotor_forces, 8, "rotor_forces"))


def wrenches_to_rotor_forces(
    params: RobotParams, thrusts: ArrayLike, torques: ArrayLike
) -> np.ndarray:
    """The 8 rotor forces (N) that give ``thrusts`` [f1z, f2z] (2,) and ``torques`` (6,).

    ``torques`` is τ = [τ1x, τ1y, τ1z, τ2x, τ2y, τ2z] (N·m), as in eq. (17).
    No limit is applied: see :func:`clip_rotor_forces`.
    """
    f = as_vector(thrusts, 2, "thrusts")
    return Mixer(params).rotor_forces(f, as_vector(torques, 6, "torques"))


@dataclass(frozen=True)
class Saturation:
    """What clipping the rotor forces to their limits did at one instant.

    Attributes
    ----------
    time : float
        When (s).
    rotors : tuple of int
        The clipped rotors, 0–7 (drone 1's rotors 0–3, drone 2's 4–7).
    excess : numpy.ndarray
        (8,) commanded minus applied force (N): > 0 above the upper limit, < 0 below the lower.
    """

    time: float
    rotors: tuple[int, ...]
    excess: np.ndarray

    @property
    def worst(self) -> float:
        """Largest |excess| (N)."""
        return float(np.abs(self.excess).max())

    def __str__(self) -> str:
        parts = ", ".join(f"rotor {k} by {self.excess[k]:+.3g} N" for k in self.rotors)
        return f"t = {self.time:.4f} s: clipped {parts}"


def clip_rotor_forces(
    params: RobotParams, rotor_forces: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Clip 8 rotor forces to [rotor_force_min, rotor_force_max]; return (applied, excess) (N)."""
    return Mixer(params).clip(as_vector(rotor_forces, 8, "rotor_forces"))
