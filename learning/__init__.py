"""learning layer: state representations, stage costs, the linear Q-function, the agent, the env.

``learning.features`` holds the Fourier and extrema states of a stride's knee curve and the paper's
stage costs; ``learning.qfunction`` the quadratic Q-function fitted by the projected Bellman
equation; ``learning.actions`` the scaled impedance actions; ``learning.representation`` the chosen
state and cost of a stride; ``learning.strides`` one learning stride, the naive warm-up and the
rule of a stride that fell (``stride_fell``); ``learning.agent`` the online
:class:`HarmonicQAgent`, with safe exploration from ``learning.safety`` (:class:`SafetyRule`) and
the held-out Bellman-error metric against a no-control baseline from ``learning.bellman``;
``learning.ceiling`` the best fixed setting a learner is measured against (:func:`best_fixed`);
``learning.session`` the train-then-evaluate session (``train_and_evaluate``) and its batched
training loop; ``learning.seeds`` the seed word of a ``SeedSequence`` child; ``learning.threads``
the one-BLAS-thread limit; ``learning.env`` the Gymnasium :class:`KneeStrideEnv`.

Importing this package registers ``kneestudy/KneeStride-v0`` with Gymnasium when gymnasium (the
``rl`` extra) is installed; without it everything but :class:`KneeStrideEnv` works, and
``learning.KneeStrideEnv`` raises ``ImportError`` naming the extra.
"""

from __future__ import annotations

if __name__ != "kneestudy.learning":  # one module, one name (pyproject.toml's package-dir)
    raise ImportError(
        f"import kneestudy.learning, not {__name__}: learning/ installs as kneestudy.learning"
    )

from typing import Any

from kneestudy.learning.agent import HarmonicQAgent
from kneestudy.learning.ceiling import BestFixed, best_fixed
from kneestudy.learning.features import extrema_state, fourier_state
from kneestudy.learning.qfunction import LinearQ
from kneestudy.learning.safety import SafetyRule

__all__ = [
    "BestFixed",
    "HarmonicQAgent",
    "KneeStrideEnv",
    "LinearQ",
    "SafetyRule",
    "best_fixed",
    "extrema_state",
    "fourier_state",
]

try:
    from kneestudy.learning.env import KneeStrideEnv, register
except ModuleNotFoundError as error:  # gymnasium missing: the rl extra is not installed
    if error.name != "gymnasium":
        raise
    _GYMNASIUM_ERROR: ModuleNotFoundError | None = error
else:
    _GYMNASIUM_ERROR = None
    register()


def __getattr__(name: str) -> Any:
    if name == "KneeStrideEnv" and _GYMNASIUM_ERROR is not None:
        raise ImportError(
            "kneestudy.learning.KneeStrideEnv needs gymnasium: pip install 'kneestudy[rl]'"
        ) from _GYMNASIUM_ERROR
    raise AttributeError(f"module 'kneestudy.learning' has no attribute {name!r}")
