"""The Gymnasium ids of the stride environment, registered from a leaf (no MuJoCo import).

``kneestudy/KneeStride-v0`` is the first version (the action box in physical scaled units,
asymmetric); ``kneestudy/KneeStride-v1`` is the same environment with the symmetric
``Box(-1, 1)`` action space (``normalize_actions=True``) that RL libraries expect. Both have the
entry point ``learning.env:KneeStrideEnv``, so registering them imports only Gymnasium: ``import
kneestudy`` (or ``import learning``) registers them, and ``gymnasium.make`` imports the
environment's module when it builds one.
"""

from __future__ import annotations

from typing import Any

__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "register_envs"]

#: Strides per episode before Gymnasium's ``TimeLimit`` truncates it.
MAX_EPISODE_STEPS = 200
#: Every registered id and the keyword arguments it fixes.
ENV_IDS: dict[str, dict[str, Any]] = {
    "kneestudy/KneeStride-v0": {},
    "kneestudy/KneeStride-v1": {"normalize_actions": True},
}


def register_envs(gymnasium: Any) -> None:
    """Register :data:`ENV_IDS` with the ``gymnasium`` module given (once).

    The caller imports Gymnasium (an optional dependency; this leaf imports only the standard
    library).
    """
    for env_id, kwargs in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="kneestudy.learning.env:KneeStrideEnv",
                max_episode_steps=MAX_EPISODE_STEPS,
                kwargs=dict(kwargs),
            )
