"""Planar Euler-Lagrange models derived with sympy: the hand derivations the tests compare to.

Coordinates: the chain's q_p = [y, z, φ, q21], and with the drones also φ1, φ2
(the planar closed forms of docs/model.md). Returns numeric functions M(q) and c(q, q̇).
"""

from __future__ import annotations

import functools

import numpy as np
import sympy as sp

from flypar import RobotParams


@functools.lru_cache(maxsize=4)
def planar_model(p: RobotParams, with_drones: bool):
    """(M, c) as functions of numpy arrays, from the Lagrangian of the planar robot."""
    t = sp.symbols("t")
    names = ["y", "z", "phi", "q21"] + (["phi1", "phi2"] if with_drones else [])
    q = [sp.Function(n)(t) for n in names]
    qd = [sp.diff(x, t) for x in q]
    y, z, phi, q21 = q[:4]
    l, m_l, m_e, g = p.link_length, p.link_mass, p.effector_mass, p.gravity
    I_link, I_tool = m_l * l**2 / 12, p.effector_inertia
    u1 = sp.Matrix([sp.cos(phi), sp.sin(phi)])
    u2 = sp.Matrix([sp.cos(phi + q21), sp.sin(phi + q21)])
    p3 = sp.Matrix([y, z])
    # (mass, CoM position, rotational inertia about x, absolute angle) of each body
    bodies = [
        (m_e, p3, I_tool, phi),
        (m_l, p3 + l / 2 * u1, I_link, phi),
        (m_l, p3 + l / 2 * u2, I_link, phi + q21),
    ]
    if with_drones:
        phi1, phi2 = q[4:]
        I_drone = p.drone_inertia_matrix[0, 0]
        d1, d2 = p.offsets
        m_d = p.drone_mass
        G1 = p3 + l * u1 + d1 * sp.Matrix([sp.cos(phi1), sp.sin(phi1)])
        G2 = p3 + l * u2 + d2 * sp.Matrix([sp.cos(phi2), sp.sin(phi2)])
        bodies += [(m_d, G1, I_drone, phi1), (m_d, G2, I_drone, phi2)]
    kinetic = sum(
        (m * (sp.diff(pos, t).T @ sp.diff(pos, t))[0] + I * sp.diff(angle, t) ** 2) / 2
        for m, pos, I, angle in bodies
    )
    potential = sum(m * g * pos[1] for m, pos, _, _ in bodies)
    # plain symbols for positions, velocities, accelerations
    qs = sp.symbols(" ".join(names))
    vs = sp.symbols(" ".join(n + "_d" for n in names))
    acc = sp.symbols(" ".join(n + "_dd" for n in names))
    subs = {}
    for x, xs, vx, ax in zip(q, qs, vs, acc, strict=True):
        subs[sp.diff(x, t, 2)] = ax
        subs[sp.diff(x, t)] = vx
        subs[x] = xs
    lagrangian = kinetic - potential
    equations = [
        (sp.diff(sp.diff(lagrangian, v), t) - sp.diff(lagrangian, x)).subs(subs)
        for x, v in zip(q, qd, strict=True)
    ]
    equations = [sp.expand(e) for e in equations]
    M = sp.Matrix([[e.coeff(a) for a in acc] for e in equations])
    c = sp.Matrix([e.subs({a: 0 for a in acc}) for e in equations])
    M_fn = sp.lambdify([qs], M, "numpy")
    c_fn = sp.lambdify([qs, vs], c, "numpy")
    return (
        lambda qn: np.array(M_fn(tuple(qn)), dtype=float),
        lambda qn, vn: np.array(c_fn(tuple(qn), tuple(vn)), dtype=float).ravel(),
    )
