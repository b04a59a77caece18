"""Knee tuners: the interface (:class:`Tuner`), the ask/tell base most methods use
(:class:`AskTellTuner`), the walker they drive (:class:`StrideWalker`), the built-in tuners and
the registry that finds a tuner by name or by a user's entry point.

Built-in (:data:`BUILTIN_TUNERS`): ``harmonic_q`` (:class:`learning.HarmonicQAgent`, the paper's
Harmonic RL, ``representation: fourier | time``), ``naive``, ``fixed``, ``best_fixed`` (the offline
ceiling), ``cmaes``, ``bayesopt`` (the ``bayesopt`` extra), ``expert_rules`` and ``sb3`` (any
stable-baselines3 algorithm on the stride env; the ``sb3`` extra).
"""

from __future__ import annotations

from kneestudy.learning.tuners.base import (
    FALL_SCORE_DEG,
    ITERATION_LOG_KEYS,
    STRIDE_LOG_KEYS,
    AskTellTuner,
    SettingResult,
    StrideWalker,
    Tuner,
    TunerDiagnostics,
    is_tuner_class,
)
from kneestudy.learning.tuners.registry import (
    BUILTIN_TUNERS,
    CONTEXT_PARAMETERS,
    TunerContext,
    build_tuner,
    check_params,
    resolve_tuner,
    tuner_parameters,
    user_code,
)

__all__ = [
    "BUILTIN_TUNERS",
    "CONTEXT_PARAMETERS",
    "FALL_SCORE_DEG",
    "ITERATION_LOG_KEYS",
    "STRIDE_LOG_KEYS",
    "AskTellTuner",
    "SettingResult",
    "StrideWalker",
    "Tuner",
    "TunerContext",
    "TunerDiagnostics",
    "build_tuner",
    "check_params",
    "is_tuner_class",
    "resolve_tuner",
    "tuner_parameters",
    "user_code",
]
