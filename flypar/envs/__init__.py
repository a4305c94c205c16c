"""Gymnasium environments: flypar's scenarios with a policy in the loop.

Registered as ``flypar/Square-v0``, ``flypar/Stabilise-v0`` and ``flypar/Push-v0`` by
``import flypar`` when Gymnasium is installed (``import flypar.envs`` does the same;
Gymnasium 1.x reads no entry points): ``import flypar, gymnasium;
gymnasium.make("flypar/Square-v0")``, or ``gymnasium.make("flypar.envs:flypar/Square-v0")``
without importing flypar first; ``gymnasium.make_vec(..., vectorization_mode=
"vector_entry_point")`` gives the batched :class:`FlyparVectorEnv`.

``env`` (:class:`FlyparEnv`: actions, observations, reward, termination) → ``episode``
(the loop it steps: Python's, or the kernel's) → ``vector`` (several robots in one kernel
call) ; ``render`` draws the frames.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - the test extra installs it
    raise ImportError("flypar.envs needs gymnasium: pip install -e '.[gym]'") from exc

from .env import ACTIONS, FRAME_SIZE, OPTIONS, SIMULATE_OPTIONS, FlyparEnv
from .vector import FlyparVectorEnv

#: The registered environments: id → scenario.
ENVIRONMENTS = {
    "flypar/Square-v0": "square",
    "flypar/Stabilise-v0": "stabilise",
    "flypar/Push-v0": "push",
}


def register_envs() -> None:
    """Register :data:`ENVIRONMENTS` with Gymnasium (done on import)."""
    for env_id, scenario in ENVIRONMENTS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                env_id,
                entry_point=FlyparEnv,
                vector_entry_point=FlyparVectorEnv,
                kwargs={"scenario": scenario},
            )


register_envs()

__all__ = [
    "ACTIONS",
    "ENVIRONMENTS",
    "FRAME_SIZE",
    "OPTIONS",
    "SIMULATE_OPTIONS",
    "FlyparEnv",
    "FlyparVectorEnv",
    "register_envs",
]
