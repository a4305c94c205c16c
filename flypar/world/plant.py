"""The plant: constrained forward dynamics of the cut chain, driven by the eight rotor forces.

It plays the role ADAMS played in the paper (§5.1): the robot's "truth".

Dynamics
    ``pin.constraintDynamics`` on the cut model: the tree's equations with the
    6D weld as a bilateral constraint, solved exactly (proximal settings with
    μ = 0 and one iteration: a Cholesky factorisation of the KKT system).
Loop closure
    Coordinate partitioning: B1's free-flyer, joints ①, ③ and ② are the
    independent coordinates (the 9 DoF, on SE(3) × R³); drone 2's free-flyer is
    dependent and is recomputed from them by forward kinematics at every stage
    (:meth:`Robot.close_loop`), so the weld holds to machine precision at all
    times and no Baumgarte stabilisation is needed (its gains are left at 0).
Integration
    Fixed step, on the Lie group: a Munthe-Kaas Runge–Kutta method (``"rk4"``,
    the default) whose stages move the configuration with ``pin.integrate`` and
    whose position increments are corrected by the inverse of the exponential's
    differential (``pin.dIntegrate``; on the free-flyer that is ``Jexp6(θ)``, solved
    by an LU factorisation: ``Jlog6(exp6(θ))``, its closed-form inverse, loses six
    digits for |θ| ≈ 1e-3, the size of one step). This keeps fourth order on the
    free-flyer's SE(3); combining RK4 stages directly with ``pin.integrate``
    (``"rk4-naive"``) is only second order. ``"rk2"`` (Munthe-Kaas midpoint) and
    ``"euler"`` (semi-implicit Euler) are there for comparison. See
    ``docs/plant.md`` for the accuracy/cost table behind the default.
Inputs
    Eight rotor forces (drone 1's f1..f4, then drone 2's), held over the control
    period (zero-order hold), clipped to the rotor limits with every clipping
    reported, then optionally lagged (:class:`~flypar.world.disturbances.RotorLag`); or the
    two body wrenches directly (no limits). External forces in the world frame at
    the tool and at the drones' CoMs (:mod:`flypar.world.disturbances`) can be added.
Contact
    Walls (:class:`~flypar.world.contact.Wall`) push on the tool by their contact law,
    evaluated at the tool's position and velocity at every Runge–Kutta stage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import eigenpy
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import InputError, SimulationError
from ..robot.allocation import Mixer, Saturation
from ..robot.robot import Robot
from ..validation import as_vector
from .contact import check_walls, contact_force
from .disturbances import EXTERNAL_FORCE_POINTS, RotorLag

#: Integration schemes: name → number of acceleration evaluations per substep.
SCHEMES = {"rk4": 4, "rk2": 2, "euler": 1, "rk4-naive": 4}
#: Default substeps per control period (see docs/plant.md for the measurements).
DEFAULT_SUBSTEPS = 1
#: Loop-closure residual (m, rad) above which the plant stops with a SimulationError.
RESIDUAL_BOUND = 1e-6

LOCAL = pin.ReferenceFrame.LOCAL
WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class PlantSettings:
    """How the plant integrates: ``dt`` (s) per :meth:`Plant.step`, split in ``substeps``."""

    dt: float = 1e-3
    substeps: int = DEFAULT_SUBSTEPS
    scheme: str = "rk4"

    def __post_init__(self) -> None:
        if not (isinstance(self.dt, (int, float)) and np.isfinite(self.dt) and self.dt > 0):
            raise InputError(f"dt must be a positive number of seconds, got {self.dt!r}")
        if not (isinstance(self.substeps, (int, np.integer)) and self.substeps >= 1):
            raise InputError(f"substeps must be a positive integer, got {self.substeps!r}")
        if self.scheme not in SCHEMES:
            raise InputError(f"scheme must be one of {sorted(SCHEMES)}, got {self.scheme!r}")


class PaperState:
    """``q9`` and ``v9`` of a plant's :meth:`paper_state` (shared by both engines' plants)."""

    def paper_state(self) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def q9(self) -> np.ndarray:
        """The paper's coordinates (9,) (m, rad)."""
        return self.paper_state()[0]

    @property
    def v9(self) -> np.ndarray:
        """Their time derivatives (9,) (m/s, rad/s)."""
        return self.paper_state()[1]


class Plant(PaperState):
    """Simulated robot: constrained forward dynamics on the same Pinocchio model.

    Parameters
    ----------
    robot : Robot
        The robot simulated; its ``params.rotor_time_constant`` (s) lags each rotor's
        force behind its clipped command (:class:`~flypar.world.disturbances.RotorLag`;
        0, the default: at once).
    dt : float
        Control period (s): one :meth:`step` advances the state by ``dt``.
    substeps : int
        Integration steps per control period.
    scheme : str
        One of :data:`SCHEMES`.
    environment : sequence of Wall, optional
        Walls the tool touches (:mod:`flypar.world.contact`); none by default.

    Examples
    --------
    >>> import flypar
    >>> robot = flypar.load_robot()
    >>> plant = flypar.Plant(robot)
    >>> plant.reset(flypar.default_configuration())
    >>> hover = flypar.hover_equilibrium(robot, [0.0, 1.5, 1.047, 1.047])
    >>> plant.step(hover.rotor_forces)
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
        self.rotor_lag = RotorLag.of(robot.params.rotor_time_constant, dt)
        self.robot = robot
        self.model = robot.model
        self.data = robot.data
        pin.initConstraintDynamics(
            self.model, self.data, robot.constraint_models, robot.constraint_datas
        )
        # μ = 0, one iteration: the exact solution of the (full-rank) constrained system.
        self._prox = pin.ProximalSettings(1e-12, 0.0, 1)
        i = robot.idx
        self._independent = np.r_[i.root_v : i.root_v + 6, [i.joint1_v, i.joint3_v, i.joint2_v]]
        self._ff2 = slice(i.drone2_v, i.drone2_v + 6)
        self._root = slice(0, 6)  # B1's free-flyer in the independent velocity (9,)
        self._drone1_frame = robot.frame_ids["drone1_com"]
        self._external_frames = [robot.frame_ids[name] for name in EXTERNAL_FORCE_POINTS]
        self._tool_frame = robot.frame_ids["tool"]
        self._mixer = Mixer(robot.params)
        self._step = np.zeros(self.model.nv)
        self.saturations: list[Saturation] = []
        self.clipped_rotor_forces = np.zeros(8)
        """(8,) the last step's command clipped to the rotor limits (N)."""
        self.applied_rotor_forces = np.zeros(8)
        """(8,) the rotor forces the last step applied (N): clipped, then lagged (their
        mean over the period)."""
        self._paper_state: tuple[np.ndarray, np.ndarray] | None = None
        self._residual = 0.0
        self.reset(_default_q9())

    # -- state ----------------------------------------------------------------
    def reset(self, q9: ArrayLike, v9: ArrayLike | None = None, time: float = 0.0) -> None:
        """Start from the paper's coordinates ``q9`` (9,) and ``v9`` (9,) (at rest by default)."""
        v9 = np.zeros(9) if v9 is None else v9
        self._set_state(*self.robot.to_pinocchio(q9, v9))
        self.time = float(time)
        self.saturations = []
        if self.rotor_lag is not None:
            self.rotor_lag.reset()

    def _set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        self._q, self._v = q, v
        self._paper_state = None
        self._residual = self.robot.unchecked_residual(q)

    def reset_pinocchio(self, q: ArrayLike, v: ArrayLike, time: float = 0.0) -> None:
        """Start from Pinocchio's ``q`` (17,), ``v`` (15,); drone 2's free-flyer is re-closed."""
        q = as_vector(q, self.model.nq, "q").copy()
        v = as_vector(v, self.model.nv, "v").copy()
        self._set_state(*self.robot.close_loop(q, v))
        self.time = float(time)
        self.saturations = []

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio's (q (17,), v (15,)), copies."""
        return self._q.copy(), self._v.copy()

    def paper_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q9, v9), each (9,): the paper's coordinates and their rates (copies)."""
        if self._paper_state is None:
            self._paper_state = self.robot.from_pinocchio(self._q, self._v)
        return self._paper_state[0].copy(), self._paper_state[1].copy()

    @property
    def constraint_residual(self) -> float:
        """Loop-closure error of the current state (m, rad)."""
        return self._residual

    def contact_force(self) -> np.ndarray:
        """The force (3,) (N, world) the walls apply to the tool in the current state."""
        if not self.environment:
            return np.zeros(3)
        pin.computeJointJacobians(self.model, self.data, self._q)
        return self._contact(self._v)[0]

    def _contact(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The walls' force (3,) on the tool and the tool's world-aligned linear Jacobian
        (3, 15); needs the joint Jacobians of the state in ``data``."""
        position = pin.updateFramePlacement(self.model, self.data, self._tool_frame).translation
        J = pin.getFrameJacobian(self.model, self.data, self._tool_frame, WORLD_ALIGNED)[:3]
        return contact_force(self.environment, position, J @ v), J

    @property
    def energy(self) -> float:
        """Total mechanical energy, kinetic plus gravitational (J)."""
        kinetic = pin.computeKineticEnergy(self.model, self.data, self._q, self._v)
        return float(kinetic + pin.computePotentialEnergy(self.model, self.data, self._q))

    # -- dynamics -------------------------------------------------------------
    def generalized_force(
        self,
        q: np.ndarray,
        wrenches: np.ndarray,
        external: np.ndarray | None = None,
        v: np.ndarray | None = None,
    ) -> np.ndarray:
        """τ (15,) of the drones' body wrenches (2, 6) at their CoMs, in their body frames,
        plus that of ``external`` (3, 3) world forces (N) at the tool and the drones' CoMs,
        plus that of the walls' contact force at the tool (at velocity ``v`` (15,))."""
        if external is None and not self.environment:
            J_G1 = pin.computeFrameJacobian(self.model, self.data, q, self._drone1_frame, LOCAL)
        else:
            pin.computeJointJacobians(self.model, self.data, q)
            J_G1 = pin.getFrameJacobian(self.model, self.data, self._drone1_frame, LOCAL)
        tau = J_G1.T @ wrenches[0]
        tau[self._ff2] += wrenches[1]  # drone 2's free-flyer frame is its CoM frame
        if self.environment:
            force, J = self._contact(v)
            if force.any():
                tau += J.T @ force
        if external is not None:
            for frame, force in zip(self._external_frames, external, strict=True):
                if force.any():
                    J = pin.getFrameJacobian(self.model, self.data, frame, WORLD_ALIGNED)
                    tau += J[:3].T @ force
        return tau

    def acceleration(
        self,
        q: np.ndarray,
        v: np.ndarray,
        wrenches: np.ndarray,
        external: np.ndarray | None = None,
    ) -> np.ndarray:
        """Pinocchio's constrained acceleration (15,) at (q, v) under ``wrenches`` (2, 6),
        ``external`` (3, 3) world forces and the walls' contact (see :meth:`generalized_force`)."""
        tau = self.generalized_force(q, wrenches, external, v)
        a = pin.constraintDynamics(
            self.model,
            self.data,
            q,
            v,
            tau,
            self.robot.constraint_models,
            self.robot.constraint_datas,
            self._prox,
        )
        return a

    def _stage(self, q0: np.ndarray, theta: np.ndarray, v_ind: np.ndarray):
        """Configuration q0 ⊕ θ and velocity of independent parts ``v_ind``, loop closed."""
        step = self._step
        step[self._independent] = theta
        q = pin.integrate(self.model, q0, step)
        v = np.zeros(self.model.nv)
        v[self._independent] = v_ind
        return self.robot.close_loop(q, v)

    def _dexp_inverse(self, theta: np.ndarray, v_ind: np.ndarray) -> np.ndarray:
        """θ̇ such that q0 ⊕ θ moves at body velocity ``v_ind``: dIntegrate(q0, θ)⁻¹ v.

        On the free-flyer ``dIntegrate`` is ``Jexp6(θ)``; on the revolute joints it
        is the identity. (``pin.Jlog6(pin.exp6(θ))`` would be its inverse in closed
        form, but loses about six digits at the small θ of one step.)
        """
        rate = v_ind.copy()
        root = self._root
        rate[root] = eigenpy.PartialPivLU(pin.Jexp6(theta[root])).solve(v_ind[root])
        return rate

    def _advance(self, h: float, wrenches: np.ndarray, external: np.ndarray | None) -> None:
        ind, scheme = self._independent, self.settings.scheme
        q0, v0 = self._q, self._v
        u0 = v0[ind]
        a1 = self.acceleration(q0, v0, wrenches, external)[ind]
        if scheme == "euler":  # semi-implicit: new velocity, then position
            u = u0 + h * a1
            theta = h * u
        elif scheme == "rk2":  # Munthe-Kaas midpoint
            half = 0.5 * h * u0
            q2, v2 = self._stage(q0, half, u0 + 0.5 * h * a1)
            a2 = self.acceleration(q2, v2, wrenches, external)[ind]
            theta = h * self._dexp_inverse(half, v2[ind])
            u = u0 + h * a2
        else:  # RK4, Munthe-Kaas (or naive: no dexp⁻¹ correction)
            naive = scheme == "rk4-naive"
            k1 = u0
            q2, v2 = self._stage(q0, 0.5 * h * k1, u0 + 0.5 * h * a1)
            a2 = self.acceleration(q2, v2, wrenches, external)[ind]
            k2 = v2[ind] if naive else self._dexp_inverse(0.5 * h * k1, v2[ind])
            q3, v3 = self._stage(q0, 0.5 * h * k2, u0 + 0.5 * h * a2)
            a3 = self.acceleration(q3, v3, wrenches, external)[ind]
            k3 = v3[ind] if naive else self._dexp_inverse(0.5 * h * k2, v3[ind])
            q4, v4 = self._stage(q0, h * k3, u0 + h * a3)
            a4 = self.acceleration(q4, v4, wrenches, external)[ind]
            k4 = v4[ind] if naive else self._dexp_inverse(h * k3, v4[ind])
            theta = h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            u = u0 + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        q, v = self._stage(q0, theta, u)
        if not math.isfinite(q.sum() + v.sum()):
            raise SimulationError("the plant's state became NaN or infinite", self.time)
        self._q, self._v = q, v
        self._paper_state = None
        self.time += h

    # -- stepping -------------------------------------------------------------
    def step(
        self,
        rotor_forces: ArrayLike | None = None,
        *,
        wrenches: ArrayLike | None = None,
        external_forces: ArrayLike | None = None,
    ) -> Saturation | None:
        """Advance one control period ``dt`` with inputs held constant.

        Parameters
        ----------
        rotor_forces : (8,) array, optional
            Commanded rotor forces (N), drone 1's f1..f4 then drone 2's. They are
            clipped to the rotor limits; a clipping is returned and appended to
            :attr:`saturations`.
        wrenches : (2, 6) array, optional
            Instead of rotor forces: each drone's body wrench at its CoM
            ``[fx, fy, fz, τx, τy, τz]`` (N, N·m), applied as given.
        external_forces : (3, 3) array, optional
            World-frame forces (N) held over the period, at the tool, drone 1's CoM
            and drone 2's CoM (rows, :data:`~flypar.world.disturbances.EXTERNAL_FORCE_POINTS`).

        Returns
        -------
        Saturation or None
            What was clipped this tick, if anything.
        """
        saturation = None
        if (rotor_forces is None) == (wrenches is None):
            raise InputError("give either rotor_forces (8,) or wrenches (2, 6), not both or none")
        if rotor_forces is not None:
            applied, excess = self._mixer.clip(as_vector(rotor_forces, 8, "rotor_forces"))
            if excess.any():
                rotors = tuple(int(k) for k in np.flatnonzero(excess))
                saturation = Saturation(self.time, rotors, excess)
                self.saturations.append(saturation)
            self.clipped_rotor_forces = applied
            if self.rotor_lag is not None:
                applied = self.rotor_lag.step(applied)
            self.applied_rotor_forces = applied
            w = self._mixer.wrenches(applied)
        else:
            w = np.asarray(wrenches, dtype=float)
            if w.shape != (2, 6) or not np.all(np.isfinite(w)):
                raise InputError(f"wrenches must be a finite (2, 6) array, got shape {w.shape}")
        external = None
        if external_forces is not None:
            external = np.asarray(external_forces, dtype=float)
            if external.shape != (3, 3) or not np.all(np.isfinite(external)):
                raise InputError(
                    f"external_forces must be a finite (3, 3) array (N), got {external_forces!r}"
                )
            if not external.any():
                external = None  # the path without Jacobians of the points, as with no forces
        h = self.settings.dt / self.settings.substeps
        for _ in range(self.settings.substeps):
            self._advance(h, w, external)
        self._residual = residual = self.robot.unchecked_residual(self._q)
        if residual > RESIDUAL_BOUND:
            raise SimulationError(
                f"loop-closure residual {residual:.3g} exceeds {RESIDUAL_BOUND:g}", self.time
            )
        return saturation


def _default_q9() -> np.ndarray:
    from ..robot.model import default_configuration

    return default_configuration()
