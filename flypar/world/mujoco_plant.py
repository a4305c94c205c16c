"""MuJoCo as the plant: the same robot (flypar.robot.mjcf) in an engine no one here wrote.

:class:`MujocoPlant` has the methods of :class:`flypar.Plant` that the closed loop
uses, so ``simulate(..., plant="mujoco")`` runs the same controller against it. It
steps MuJoCo's RK4 ``substeps`` times per control period with the rotor forces held
(clipped to the limits, optionally lagged); external forces and the walls' contact
force are applied through ``xfrc_applied`` at the tool and the drones' CoMs. Its state
maps onto the paper's q9 and dq9/dt by :func:`flypar.robot.mjcf.q9_to_qpos`,
:func:`~flypar.robot.mjcf.qpos_to_q9`, :func:`~flypar.robot.mjcf.v9_to_qvel` and
:func:`~flypar.robot.mjcf.qvel_to_v9`.
Needs the optional ``mujoco`` package (``pip install -e '.[mujoco]'``; the test extra
has it).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError, ResourceError, SimulationError
from ..robot.allocation import Mixer, Saturation
from ..robot.mjcf import mjcf_string, q9_to_qpos, qpos_to_q9, qvel_to_v9, v9_to_qvel
from ..robot.robot import Robot
from ..validation import as_vector
from .contact import check_walls, contact_force
from .disturbances import RotorLag
from .plant import PaperState

#: MuJoCo steps per control period (its RK4 at 0.1 ms).
DEFAULT_SUBSTEPS = 10


def _mujoco():
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - the test extra installs it
        raise ResourceError(
            "plant='mujoco' needs the mujoco package: pip install -e '.[mujoco]'"
        ) from exc
    return mujoco


class MujocoPlant(PaperState):
    """The robot simulated by MuJoCo, driven by the eight rotor forces (see :class:`Plant`)."""

    def __init__(
        self,
        robot: Robot,
        dt: float = 1e-3,
        substeps: int = DEFAULT_SUBSTEPS,
        environment=None,
    ) -> None:
        mujoco = _mujoco()
        self._mj = mujoco
        self.robot = robot
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.model = mujoco.MjModel.from_xml_string(mjcf_string(robot.params, meshes=False))
        self.model.opt.timestep = self.dt / self.substeps
        self.data = mujoco.MjData(self.model)
        self.environment = check_walls(environment)
        self.rotor_lag = RotorLag.of(robot.params.rotor_time_constant, dt)
        self._mixer = Mixer(robot.params)
        body = self.model.body
        self._bodies = [body("tool").id, body("drone1").id, body("drone2").id]
        self._tool_site = self.model.site("tool").id
        self.saturations: list[Saturation] = []
        self.clipped_rotor_forces = np.zeros(8)
        self.applied_rotor_forces = np.zeros(8)
        self.constraint_residual = 0.0
        """A tree has no loop to open: always 0."""
        self.time = 0.0

    # -- state ----------------------------------------------------------------
    def reset(self, q9: ArrayLike, v9: ArrayLike | None = None, time: float = 0.0) -> None:
        """Start from the paper's ``q9`` (9,) and ``v9`` (9,) (at rest by default).

        MuJoCo's state is ``qpos = q9_to_qpos(q9)``, ``qvel = v9_to_qvel(q9, v9)``
        (:mod:`flypar.robot.mjcf`).
        """
        q9 = as_vector(q9, 9, "q9")
        v9 = np.zeros(9) if v9 is None else as_vector(v9, 9, "v9")
        d = self.data
        self._mj.mj_resetData(self.model, d)
        d.qpos[:] = q9_to_qpos(q9)
        d.qvel[:] = v9_to_qvel(q9, v9)
        self._mj.mj_forward(self.model, d)
        self.time = float(time)
        self.saturations = []
        if self.rotor_lag is not None:
            self.rotor_lag.reset()

    def paper_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q9, v9), each (9,): MuJoCo's state by :func:`~flypar.robot.mjcf.qpos_to_q9`
        and :func:`~flypar.robot.mjcf.qvel_to_v9`."""
        qpos, qvel = self.data.qpos, self.data.qvel
        return qpos_to_q9(qpos), qvel_to_v9(qpos, qvel)

    def contact_force(self) -> np.ndarray:
        """The walls' force (3,) on the tool in the current state (N, world)."""
        if not self.environment:
            return np.zeros(3)
        velocity = np.zeros(6)
        self._mj.mj_objectVelocity(
            self.model, self.data, self._mj.mjtObj.mjOBJ_SITE, self._tool_site, velocity, 0
        )
        return contact_force(self.environment, self.data.site_xpos[self._tool_site], velocity[3:])

    # -- stepping -------------------------------------------------------------
    def step(self, rotor_forces: ArrayLike, *, external_forces: ArrayLike | None = None):
        """Advance one control period with the rotor forces (8,) held; return a clipping."""
        applied, excess = self._mixer.clip(as_vector(rotor_forces, 8, "rotor_forces"))
        saturation = None
        if excess.any():
            saturation = Saturation(
                self.time, tuple(int(k) for k in np.flatnonzero(excess)), excess
            )
            self.saturations.append(saturation)
        self.clipped_rotor_forces = applied
        if self.rotor_lag is not None:
            applied = self.rotor_lag.step(applied)
        self.applied_rotor_forces = applied
        external = np.zeros((3, 3))
        if external_forces is not None:
            external = np.asarray(external_forces, dtype=float)
            if external.shape != (3, 3) or not np.all(np.isfinite(external)):
                raise InputError(
                    f"external_forces must be a finite (3, 3) array (N), got {external!r}"
                )
        d = self.data
        d.ctrl[:] = applied
        for _ in range(self.substeps):
            d.xfrc_applied[:] = 0.0
            for body, force in zip(self._bodies, external, strict=True):
                d.xfrc_applied[body, :3] = force
            if self.environment:
                d.xfrc_applied[self._bodies[0], :3] += self.contact_force()
            self._mj.mj_step(self.model, d)
        self.time += self.dt
        if not np.all(np.isfinite(d.qpos)):
            raise SimulationError("the plant's state became NaN or infinite", self.time)
        return saturation


__all__ = ["MujocoPlant"]
