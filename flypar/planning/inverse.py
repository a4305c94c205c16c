"""What a chain reference asks of the drones: the open-loop inverse dynamics along it.

Along a desired chain motion q_p^d(t) the drones' exact rolls come from the roll condition
(:mod:`flypar.control.rolls`), their thrusts from eq. (22) with eq. (29), and their torques
from eq. (28) with the rolls' exact accelerations::

    τ = A_τ⁺ (q̈_a + M_inv,a (c − J_fᵀ f)),    q̈_a = [0, 0, φ̈_1, φ̈_2]

at the full state q9 = [0, y, z, 0, 0, φ, q21, φ_1, φ_2] and its rate, Pinocchio's terms
(:func:`flypar.robot.dynamics.tick_terms`, or the kernel's). The mixer's inverse turns (f, τ)
into the eight rotor forces. This is the feedforward a perfect cascade would command: the
planner (:mod:`flypar.planning.planner`) bounds it, and a test flies it open loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.rolls import ChainForces, RollProfile, python_chain_forces, roll_profile
from ..engine import available, compiled_chain_forces, compiled_robot, kernel
from ..robot.allocation import Mixer
from ..robot.dynamics import tick_terms
from ..robot.model import PHI1, PHI2, Q_P
from ..robot.robot import Robot

#: The longest sampling period (s) of a plan's inverse dynamics.
PLAN_PERIOD = 0.05
#: Every how many samples the drones' distance is computed (linear between).
DISTANCE_STRIDE = 4


@dataclass(frozen=True)
class Demand:
    """The open-loop inverse along a reference, sampled at ``rolls.t``.

    Attributes
    ----------
    rolls : RollProfile
        The exact rolls, their rates and accelerations, the joint forces F and thrusts.
    q9, v9 : (N, 9) the full state along the motion (x = ψ = θ = 0).
    torques : (N, 6) τ (N·m), eq. (28) with the exact roll accelerations.
    rotor_forces : (N, 8) the mixer's inverse of (f, τ) (N).
    drone_distance : (N,) |G1 − G2| (m), the drones' CoMs apart.
    """

    rolls: RollProfile
    q9: np.ndarray
    v9: np.ndarray
    torques: np.ndarray
    rotor_forces: np.ndarray
    drone_distance: np.ndarray

    @property
    def t(self) -> np.ndarray:
        """(N,) the sample times (s)."""
        return self.rolls.t

    def rotor_margin(self, low: float, high: float) -> np.ndarray:
        """(N,) the smallest distance (N) of any rotor force to ``low`` or ``high``."""
        f = self.rotor_forces
        return np.minimum(f - low, high - f).min(axis=1)


class DemandEvaluator:
    """Computes :class:`Demand` along references of one robot, in the kernel when it is built
    (the same Pinocchio terms as the Python reference's, tested equal), else in Python."""

    def __init__(self, robot: Robot, engine: str | None = None) -> None:
        self.robot = robot
        self.mixer = Mixer(robot.params)
        if engine is None:
            engine = "compiled" if available() else "python"
        self.engine = engine
        self.chain_forces: ChainForces
        if engine == "compiled":
            self.chain_forces = compiled_chain_forces(robot)
            evaluator = kernel().TermsEvaluator(compiled_robot(robot))
            self._terms = evaluator.tick_terms
        else:
            self.chain_forces = python_chain_forces(robot)
            self._terms = lambda q9, v9: tick_terms(robot, q9, v9)

    def __call__(self, trajectory, t: np.ndarray | None = None, dt: float = PLAN_PERIOD) -> Demand:
        """The :class:`Demand` of ``trajectory`` at the evenly spaced ``t`` (s; default: its
        motion, every ``dt``)."""
        if t is None:
            t = np.arange(trajectory.start, trajectory.end + 0.5 * dt, dt)
        rolls = roll_profile(self.robot, trajectory, t, self.chain_forces)
        q_p, qd_p, _ = trajectory.evaluate(rolls.t)
        n = len(rolls.t)
        q9, v9 = np.zeros((n, 9)), np.zeros((n, 9))
        q9[:, list(Q_P)], v9[:, list(Q_P)] = q_p, qd_p
        q9[:, [PHI1, PHI2]], v9[:, [PHI1, PHI2]] = rolls.roll, rolls.roll_rate
        torques = np.empty((n, 6))
        rotors = np.empty((n, 8))
        attitude = np.zeros(4)
        for k in range(n):
            terms = self._terms(q9[k], v9[k])
            f = rolls.thrust[k]
            attitude[2:] = rolls.roll_acceleration[k]
            torques[k] = terms.A_tau_pinv @ (attitude + terms.M_inv_a @ (terms.c - terms.J_f.T @ f))
            rotors[k] = self.mixer.rotor_forces(f, torques[k])  # eq. (28), the mixer's inverse
        distance = self._drone_distance(q9)
        return Demand(rolls, q9, v9, torques, rotors, distance)

    def _drone_distance(self, q9: np.ndarray) -> np.ndarray:
        """|G1 − G2| (N,) (m) at each configuration: Pinocchio's at every
        :data:`DISTANCE_STRIDE`-th and the last, linear between them (the discs' clearance
        varies slowly: a few mm off at the planner's sampling)."""
        n = len(q9)
        at = np.unique(np.append(np.arange(0, n, DISTANCE_STRIDE), n - 1))
        distance = np.empty(len(at))
        for j, k in enumerate(at):
            positions = self.robot.joint_positions(q9[k])
            distance[j] = np.linalg.norm(positions["G1"] - positions["G2"])
        return np.interp(np.arange(n), at, distance)


__all__ = ["PLAN_PERIOD", "Demand", "DemandEvaluator"]
