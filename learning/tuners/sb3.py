"""``sb3``: any stable-baselines3 algorithm, trained on the stride env, as a tuner.

A deep-RL baseline from a general library: the algorithm (``SAC``, ``PPO``, ``TD3``, ``A2C``,
``DDPG``, by its stable-baselines3 class name) learns on :class:`learning.KneeStrideEnv` (one
step per stride, reward ``-g(s, a)``, a fall ends the episode), built around the walker the
protocol gives, with actions normalised to ``[-1, 1]`` by default so that its policies cover
the whole box. Each :meth:`SB3Tuner.fit` call continues ``model.learn`` for that many strides
(``reset_num_timesteps=False``); every stride is logged in the agreed shape.
:meth:`SB3Tuner.evaluate` walks the deterministic policy (``predict(deterministic=True)``).

Needs the ``sb3`` extra (``pip install 'kneestudy[sb3]'``: stable-baselines3 and torch).
Determinism: the algorithm is seeded (``seed=``) from the tuner's generator and runs on the CPU
with one torch thread, so a seed gives the same run on one machine; stable-baselines3 itself
does not promise bit-identical results across machines or torch versions.

The env restarts the walker at every episode start (after a fall): back to its saved steady
state with a fresh noise stream drawn from the env's seed, so training strides after the first
fall do not share gait noise with other tuners' (evaluation does: a fresh walker per call).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from kneestudy.gait.targets import normative_knee_deg
from kneestudy.infra.errors import InputError
from kneestudy.learning.actions import check_phases
from kneestudy.learning.representation import check_target
from kneestudy.learning.tuners.base import (
    StrideWalker,
    TunerDiagnostics,
    check_common_params,
    set_checked_params,
)

__all__ = ["ALGORITHMS", "SB3Tuner"]

#: Naive strides before an evaluation and after a fall in it (the other tuners' warm-up).
EVAL_WARMUP_STRIDES = 6
#: The stable-baselines3 algorithms with a continuous (Box) action space.
ALGORITHMS: tuple[str, ...] = ("SAC", "PPO", "TD3", "A2C", "DDPG")


def _import_sb3() -> Any:
    try:
        import stable_baselines3
    except ModuleNotFoundError as error:
        raise ModuleNotFoundError(
            "tuner 'sb3' needs stable-baselines3 and torch: pip install 'kneestudy[sb3]'",
            name=error.name,
        ) from error
    return stable_baselines3


class SB3Tuner:
    """A stable-baselines3 algorithm on :class:`learning.KneeStrideEnv` (see the module).

    Args:
        algorithm: the stable-baselines3 class name, one of :data:`ALGORITHMS`.
        policy: its policy name (``MlpPolicy``).
        algorithm_kwargs: further keyword arguments of the algorithm (``learning_starts``, ...).
        normalize_actions: the env's ``[-1, 1]`` action space (the library's convention).
        phases, batch_size, representation, n_harmonics, target_deg, random_state: as for
            :class:`~learning.tuners.base.AskTellTuner` (``batch_size`` sets how often an
            iteration is logged; the algorithm keeps its own update schedule).
    """

    name = "sb3"
    #: No plain-data save (the library saves pickled zip files).
    supports_saving = False

    def __init__(
        self,
        *,
        algorithm: str = "SAC",
        policy: str = "MlpPolicy",
        algorithm_kwargs: dict[str, Any] | None = None,
        normalize_actions: bool = True,
        phases: Sequence[str] = ("swe",),
        batch_size: int = 100,
        representation: str = "fourier",
        n_harmonics: int = 6,
        target_deg: ArrayLike | None = None,
        random_state: int | np.random.SeedSequence | None = None,
    ) -> None:
        self.algorithm = algorithm
        self.policy = policy
        self.algorithm_kwargs = algorithm_kwargs
        self.normalize_actions = normalize_actions
        self.phases = phases
        self.batch_size = batch_size
        self.representation = representation
        self.n_harmonics = n_harmonics
        self.target_deg = target_deg
        self.random_state = random_state
        self.stride_log_: list[dict[str, Any]] = []
        self.iteration_log_: list[dict[str, Any]] = []
        self.model: Any = None
        self._env: Any = None
        self._walker: StrideWalker | None = None
        self.n_falls_ = 0
        self._check_params()

    # ------------------------------------------------------------------------------- parameters
    def get_params(self) -> dict[str, Any]:
        """The constructor's arguments exactly as given (or set)."""
        names = inspect.signature(type(self).__init__).parameters
        return {name: getattr(self, name) for name in names if name != "self"}

    def set_params(self, **params: Any) -> SB3Tuner:
        """Change constructor parameters, checked as the constructor checks them (a bad value
        is refused and the old ones kept); they apply from the next :meth:`fit` or
        :meth:`evaluate` (an algorithm already built keeps its own).

        Raises:
            InputError: an unknown parameter or a bad value.
        """
        set_checked_params(self, params, self._check_params)
        return self

    def _check_params(self) -> None:
        """Refuse a bad parameter: an ``InputError`` naming it, in one line; changes nothing."""
        if self.algorithm not in ALGORITHMS:
            raise InputError(
                f"must be one of {', '.join(ALGORITHMS)}, got {self.algorithm!r}",
                field="algorithm",
            )
        if self.algorithm_kwargs is not None and not isinstance(self.algorithm_kwargs, dict):
            raise InputError(
                f"must be a mapping of keyword arguments, got {self.algorithm_kwargs!r}",
                field="algorithm_kwargs",
            )
        if not isinstance(self.normalize_actions, bool | np.bool_):
            raise InputError(
                f"must be true or false, got {self.normalize_actions!r}",
                field="normalize_actions",
            )
        check_common_params(self)

    def _derive_params(self) -> None:
        """The derived attributes: ``phases_`` (a tuple), ``batch_size_``, ``n_harmonics_``
        (ints), ``normalize_actions_`` (a bool), ``target_deg_`` (the normative curve when
        None) and ``algorithm_kwargs_`` (the algorithm's keywords, :meth:`_algorithm_kwargs`)."""
        self.phases_ = check_phases(self.phases)
        self.batch_size_ = int(self.batch_size)
        self.n_harmonics_ = int(self.n_harmonics)
        self.normalize_actions_ = bool(self.normalize_actions)
        self.target_deg_ = check_target(
            normative_knee_deg() if self.target_deg is None else self.target_deg
        )
        self.algorithm_kwargs_ = self._algorithm_kwargs()

    def _fit_params(self) -> None:
        """Check the parameters, then derive from them (the start of a fit or evaluation)."""
        self._check_params()
        self._derive_params()

    @classmethod
    def check_available(cls) -> None:
        """stable-baselines3 must be installed (the ``sb3`` extra)."""
        _import_sb3()

    def _algorithm_kwargs(self) -> dict[str, Any]:
        """The algorithm's keywords; an on-policy algorithm's rollout is one batch of strides.

        ``PPO`` collects ``n_steps`` (2048 by default) steps per ``learn`` call whatever the
        total asked, and the protocols ask for one batch per call: its ``n_steps`` defaults
        to ``batch_size`` (and its minibatch to the largest divisor of the rollout up to 64),
        so that a batch is one rollout and one update.
        """
        kwargs = dict(self.algorithm_kwargs or {})
        if self.algorithm == "PPO":
            kwargs.setdefault("n_steps", int(self.batch_size))
            steps = int(kwargs["n_steps"])
            # the largest minibatch up to PPO's 64 that divides the rollout
            kwargs.setdefault("batch_size", max(b for b in range(1, 65) if steps % b == 0))
        return kwargs

    def _seed(self) -> int:
        seed = self.random_state
        parent = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        child = np.random.SeedSequence(parent.entropy, spawn_key=(*parent.spawn_key, 0))
        return int(child.generate_state(1, dtype=np.uint32)[0] >> 1)

    def _make_env(self, walker: StrideWalker) -> Any:
        from kneestudy.learning.env import KneeStrideEnv

        return KneeStrideEnv(
            getattr(walker, "subject", None),
            representation=self.representation,
            n_harmonics=self.n_harmonics_,
            phases=self.phases_,
            target_deg=self.target_deg_,
            walker_factory=lambda subject, seed, day: walker,
            normalize_actions=self.normalize_actions_,
        )

    def _callback(self) -> Any:
        from stable_baselines3.common.callbacks import BaseCallback

        tuner = self

        class _Record(BaseCallback):
            def _on_step(self) -> bool:
                info = self.locals["infos"][0]
                env = tuner._env
                tuner._record(info, env, exploring=True, index=len(tuner.stride_log_))
                return True

        return _Record()

    def _record(self, info: dict[str, Any], env: Any, *, exploring: bool, index: int) -> dict:
        fell = bool(info["fell"])
        state = (
            np.full(env.representation.state_dim, np.nan)
            if fell
            else env.representation.state(env._last_curve)
        )
        entry = {
            "stride": index,
            "knee_rmse_deg": float(info["knee_rmse_deg"]),
            "cost": float(
                info["cost_fall"] if fell else info["cost_tracking"] + info["cost_action"]
            ),
            "fell": fell,
            "speed_m_s": float(info["speed_m_s"]),
            "duration_s": float(info["duration_s"]),
            "exploring": exploring,
            "state": state,
            "action": np.asarray(info["action"], dtype=np.float64),
            "knee": info["knee"],
            "curve_deg": np.array(env._last_curve, dtype=np.float64),
        }
        if exploring:
            self.stride_log_.append(entry)
            self.n_falls_ += fell
        return entry

    def fit(self, walker: StrideWalker, n_strides: int) -> SB3Tuner:
        """Continue ``model.learn`` for ``n_strides`` strides on ``walker`` (a new env if new)."""
        sb3 = _import_sb3()
        import torch

        self._fit_params()
        torch.set_num_threads(1)
        if walker is not self._walker:
            self._walker = walker
            self._env = self._make_env(walker)
            self._env.reset(seed=self._seed())
            if self.model is None:
                cls = getattr(sb3, self.algorithm)
                self.model = cls(
                    self.policy,
                    self._env,
                    seed=self._seed(),
                    device="cpu",
                    verbose=0,
                    **self.algorithm_kwargs_,
                )
                # Without a logger of its own, every learn() call makes an empty
                # SB3-<date> folder in the temporary directory (SB3's configure_logger).
                from stable_baselines3.common.logger import Logger

                self.model.set_logger(Logger(folder=None, output_formats=[]))
            else:
                self.model.set_env(self._env)
        remaining = int(n_strides)
        while remaining > 0:
            size = min(self.batch_size_, remaining)
            before = len(self.stride_log_)
            self.model.learn(
                total_timesteps=size, reset_num_timesteps=False, callback=self._callback()
            )
            new = self.stride_log_[before:]
            rmse = [e["knee_rmse_deg"] for e in new if not e["fell"]]
            self.iteration_log_.append(
                {
                    "iteration": len(self.iteration_log_) + 1,
                    "strides_seen": len(self.stride_log_),
                    "mean_rmse_deg": float(np.mean(rmse)) if rmse else math.nan,
                    "falls": sum(e["fell"] for e in new),
                    "bellman_error": math.nan,
                }
            )
            remaining -= size
        return self

    def evaluate(self, walker: StrideWalker, n_strides: int) -> list[dict[str, Any]]:
        """Walk ``n_strides`` strides of the deterministic policy (naive before any fit).

        Walked like every tuner's evaluation: the walker as given (its own noise stream), a
        naive warm-up of :data:`EVAL_WARMUP_STRIDES` first and after a fall.
        """
        from kneestudy.learning.actions import ActionScaling
        from kneestudy.learning.strides import FALL_COST, walk_stride, warm_up

        self._fit_params()
        env = self._make_env(walker)  # its action mapping and representation only
        scaling = ActionScaling(self.phases_, float(walker.body.mass_kg))
        representation = env.representation
        state = warm_up(walker, representation, EVAL_WARMUP_STRIDES).state
        log = []
        for index in range(int(n_strides)):
            if self.model is None:
                scaled = np.zeros(scaling.dim)
            else:
                action, _ = self.model.predict(state, deterministic=True)
                scaled = env.scaled_action(action)
            outcome = walk_stride(
                walker, scaling, representation, state, scaled, fall_cost=FALL_COST
            )
            log.append(
                {
                    "stride": index,
                    "knee_rmse_deg": outcome.knee_rmse_deg,
                    "cost": outcome.cost,
                    "fell": outcome.fell,
                    "speed_m_s": outcome.speed_m_s,
                    "duration_s": outcome.duration_s,
                    "exploring": False,
                    "state": outcome.next_state,
                    "action": outcome.action,
                    "knee": outcome.knee,
                    "curve_deg": outcome.curve_deg,
                }
            )
            state = (
                warm_up(walker, representation, EVAL_WARMUP_STRIDES).state
                if outcome.fell
                else outcome.next_state
            )
        return log

    def diagnostics(self) -> TunerDiagnostics:
        """Strides, falls and the algorithm's step count."""
        last = self.iteration_log_[-1] if self.iteration_log_ else {}
        return TunerDiagnostics(
            tuner=f"sb3:{self.algorithm}",
            iterations=len(self.iteration_log_),
            strides=len(self.stride_log_),
            falls=self.n_falls_,
            settings_tried=len(self.stride_log_),
            converged=False,
            best_score_deg=float(last.get("mean_rmse_deg", math.nan)),
            details={"algorithm": self.algorithm, "policy": self.policy},
        )
