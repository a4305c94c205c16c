"""Shared fixtures: the default robot, seeded random states and hand-written rotations."""

from __future__ import annotations

import numpy as np
import pytest

import flypar


@pytest.fixture(scope="session")
def robot() -> flypar.Robot:
    return flypar.load_robot()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20170709)


def random_q9(rng: np.random.Generator, planar: bool = False) -> np.ndarray:
    """A random configuration away from singularities (|sin q21| > 0.3)."""
    q9 = np.concatenate(
        [
            rng.uniform(-1.0, 1.0, 3),  # x, y, z
            rng.uniform(-0.6, 0.6, 2),  # ψ, θ
            rng.uniform(0.2, 1.4, 1),  # φ
            rng.uniform(0.4, 2.6, 1) * rng.choice([-1.0, 1.0]),  # q21
            rng.uniform(-0.8, 0.8, 2),  # φ1, φ2
        ]
    )
    if planar:
        q9[[0, 3, 4]] = 0.0
    return q9


def Rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def Ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def Rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def hand_poses(q9: np.ndarray, l: float, d: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The closed forms of docs/model.md: rotation and position of F', joints and CoMs."""
    x, y, z, psi, theta, phi, q21, phi1, phi2 = q9
    R = Rz(psi) @ Ry(theta) @ Rx(phi)
    p3 = np.array([x, y, z])
    e_y = np.array([0.0, 1.0, 0.0])
    r1 = p3 + l * R @ e_y
    r2 = p3 + l * R @ Rx(q21) @ e_y
    R1 = Rz(psi) @ Ry(theta) @ Rx(phi1)
    R2 = Rz(psi) @ Ry(theta) @ Rx(phi2)
    return {
        "r3": (R, p3),
        "r1": (R, r1),
        "r2": (R @ Rx(q21), r2),
        "G1": (R1, r1 + d * R1 @ e_y),
        "G2": (R2, r2 - d * R2 @ e_y),
    }
