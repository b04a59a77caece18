"""The ceiling of a learner: the best *fixed* impedance of the tuned phases for one subject.

:func:`best_fixed` searches the scaled action box of :class:`learning.actions.ActionScaling` with
CMA-ES (the ``cma`` package, ask-tell) for the fixed setting whose strides track the target knee
curve best, i.e. the lowest mean per-stride :func:`gait.metrics.knee_rmse_deg`. A learner that
adapts the impedances stride by stride is measured against it: the naive controller is the floor,
this is the best a single setting reaches within the same stride budget.

Objective, under common random numbers (CRN): one walker is built (and warmed up) once; every
candidate is scored by ``walker.restart()`` (back to the steady state saved after warm-up, with
the same noise stream), :data:`SETTLE_STRIDES` unscored strides, then ``eval_strides`` scored
strides with the candidate's impedances. A candidate that falls is scored
``FALL_PENALTY_DEG * (2 - k / eval_strides)`` with ``k`` its scored strides before the fall: worse
than any standing candidate, and less bad the longer it stood, which points CMA-ES back to the
standing region. Its evaluation ends at the fall.

The CRN of ``gait.Walker`` are weak: the walker draws its measurement noise per 200 Hz sample, so
a stride one tick longer shifts the rest of the stream, and two settings share their noise only
for the first stride or so. They make the objective deterministic (the same candidate always
scores the same), not much less noisy: on the default subject the SD of the difference of two
nearby settings' 40-stride scores is 0.096° under CRN and 0.107° without
(``benchmarks/ceiling_noise.py``).

The search's best score is optimistic (it is the minimum of noisy scores), so the returned
``rmse_deg`` and ``rmse_naive_deg`` come from a re-evaluation of the best and the naive setting on
a fresh noise stream (``walker.restart(seed=...)``, the same one for both), with every stride the
search left over.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gait.metrics import knee_rmse_deg
from gait.prosthesis import KneeImpedance
from gait.targets import normative_knee_deg
from gait.walker import WARMUP_STRIDES, Walker
from infra.errors import InputError
from learning.actions import ActionScaling, check_phases
from learning.representation import check_target
from learning.seeds import seed_word
from learning.strides import stride_fell

__all__ = [
    "DEFAULT_EVAL_STRIDES",
    "FALL_PENALTY_DEG",
    "SETTLE_STRIDES",
    "SIGMA0_BOX_FRACTION",
    "BestFixed",
    "best_fixed",
    "minimum_budget_strides",
]

#: Scored strides per candidate. Measured on the default subject (1.75 m, 75 kg, male; 24 noise
#: streams, ``benchmarks/ceiling_noise.py``): the per-stride knee RMSE has an SD of 0.75°; the SD
#: of a 40-stride mean is 0.077° (0.035° at 160: below the i.i.d. 0.75/√N), and that of the
#: difference of two nearby settings' means is 0.096° under CRN (0.107° without). So two
#: candidates 0.1° apart are ranked right about 85 % of the time, which CMA-ES's rank-based
#: update tolerates, and a 1500-stride budget holds 4 generations. Resolving 0.1° at two SDs
#: would take about 160 strides, and fewer than 2 generations would fit.
DEFAULT_EVAL_STRIDES = 40

#: Strides walked after each restart before scoring starts. The first stride of a new setting
#: starts from the naive steady state and shows about half of the setting's steady effect
#: (measured: +0.40° against +0.73° from the second stride on, 0.5 scaled units from naive).
SETTLE_STRIDES = 1

#: A candidate that falls scores from this (a fall on its last scored stride) to twice this (a
#: fall at once), deg: more than the knee RMSE of any standing stride.
FALL_PENALTY_DEG = 100.0

#: CMA-ES's initial SD in every coordinate, as a fraction of the box's side in that coordinate
#: (``sigma0`` with ``CMA_stds`` = the sides): wide enough to reach the box's far side in a few
#: generations from naive, narrow enough that few first candidates land on a bound.
SIGMA0_BOX_FRACTION = 0.25

#: Generations of CMA-ES the budget must hold at least.
MIN_GENERATIONS = 2

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, eq=False)
class BestFixed:
    """The best fixed setting :func:`best_fixed` found, and what it cost.

    Attributes:
        phases: the tuned phases, in action order.
        action: the best setting as a scaled action ``u``, shape ``(3 * len(phases),)``.
        knee: its impedance of each tuned phase (phase -> :class:`gait.KneeImpedance`).
        rmse_deg: mean per-stride knee RMSE of the best setting on the re-evaluation stream, deg.
        rmse_naive_deg: the same for the naive setting, on the same noise stream, deg.
        rmse_se_deg: standard error of ``rmse_deg`` as the per-stride SD / √n, deg (conservative:
            on the default subject the mean's SD is about 0.6 times that).
        rmse_naive_se_deg: the same for ``rmse_naive_deg``, deg.
        search_rmse_deg: the best setting's score in the search, deg (optimistic: the lowest of
            many noisy scores).
        eval_strides: scored strides per candidate in the search.
        final_strides: scored strides of each setting in the re-evaluation.
        evaluations: candidates scored in the search, the naive setting included.
        generations: CMA-ES generations.
        falls: candidates that fell in the search plus strides that fell in the re-evaluation.
        strides_spent: every stride walked: the walker's warm-up, the search and the
            re-evaluation (settling strides included).
        budget_strides: the budget it was given.
        seed: the seed it was given.
    """

    phases: tuple[str, ...]
    action: FloatArray
    knee: Mapping[str, KneeImpedance]
    rmse_deg: float
    rmse_naive_deg: float
    rmse_se_deg: float
    rmse_naive_se_deg: float
    search_rmse_deg: float
    eval_strides: int
    final_strides: int
    evaluations: int
    generations: int
    falls: int
    strides_spent: int
    budget_strides: int
    seed: int

    @property
    def improvement_deg(self) -> float:
        """``rmse_naive_deg - rmse_deg``, deg (positive: the best setting tracks better)."""
        return self.rmse_naive_deg - self.rmse_deg

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON-ready plain values (``action`` a list, ``knee`` nested dicts)."""
        return {
            "phases": list(self.phases),
            "action": [float(v) for v in self.action],
            "knee": {phase: asdict(imp) for phase, imp in self.knee.items()},
            "rmse_deg": self.rmse_deg,
            "rmse_naive_deg": self.rmse_naive_deg,
            "improvement_deg": self.improvement_deg,
            "rmse_se_deg": self.rmse_se_deg,
            "rmse_naive_se_deg": self.rmse_naive_se_deg,
            "search_rmse_deg": self.search_rmse_deg,
            "eval_strides": self.eval_strides,
            "final_strides": self.final_strides,
            "evaluations": self.evaluations,
            "generations": self.generations,
            "falls": self.falls,
            "strides_spent": self.strides_spent,
            "budget_strides": self.budget_strides,
            "seed": self.seed,
        }

    def summary(self) -> str:
        """A few lines for a report: the setting, both RMSEs and the cost."""
        lines = [
            f"best fixed {'+'.join(self.phases)} (CMA-ES, seed {self.seed}): "
            f"knee RMSE {self.rmse_deg:.2f} ± {self.rmse_se_deg:.2f} deg vs naive "
            f"{self.rmse_naive_deg:.2f} ± {self.rmse_naive_se_deg:.2f} deg "
            f"({self.final_strides} strides each, one fresh noise stream)",
        ]
        for phase, imp in self.knee.items():
            lines.append(
                f"  {phase}: K {imp.stiffness_nm_per_rad:.3g} N·m/rad, "
                f"θ {imp.equilibrium_deg:.3g} deg, C {imp.damping_nms_per_rad:.3g} N·m·s/rad"
            )
        lines.append(
            f"  {self.evaluations} candidates x {self.eval_strides} strides in "
            f"{self.generations} generations, {self.falls} falls, "
            f"{self.strides_spent}/{self.budget_strides} strides"
        )
        return "\n".join(lines)


def _check_count(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise InputError(f"must be an integer >= {minimum}, got {value!r}", field=name)
    return int(value)


def minimum_budget_strides(
    phases: Sequence[str] = ("swe",),
    *,
    eval_strides: int = DEFAULT_EVAL_STRIDES,
    warmup_strides: int = 1 + WARMUP_STRIDES,
) -> int:
    """The smallest ``budget_strides`` :func:`best_fixed` accepts (checkable before any walking).

    Args:
        phases: the tuned phases.
        eval_strides: scored strides per candidate.
        warmup_strides: the walker's warm-up (a ``gait.Walker``'s by default).
    """
    dim = 3 * len(check_phases(phases))
    popsize = 4 + int(3 * math.log(dim))
    per_candidate = SETTLE_STRIDES + int(eval_strides)
    return warmup_strides + per_candidate * (1 + MIN_GENERATIONS * popsize + 2)


def _warmup_strides(walker: Any) -> int:
    # A gait.Walker walks one stride to its first prosthetic heel strike, then its warm-up; it
    # does not report a warm-up attempt that fell, and neither is counted here.
    return 1 + WARMUP_STRIDES if isinstance(walker, Walker) else 0


class _Scorer:
    """Walks settings on the walker and counts every stride."""

    def __init__(self, walker: Any, scaling: ActionScaling, target: FloatArray) -> None:
        self.walker, self.scaling, self.target = walker, scaling, target
        self.strides = 0

    def _stride(self, knee: Mapping[str, KneeImpedance]) -> tuple[float, bool]:
        record = self.walker.step_stride(knee)
        self.strides += 1
        fell = stride_fell(record)
        curve = np.asarray(record.prosthetic_knee_deg, dtype=float)
        return (math.nan if fell else float(knee_rmse_deg(curve, self.target))), fell

    def search_score(self, action: FloatArray, n_strides: int) -> tuple[float, bool]:
        """Score on the saved noise stream: mean RMSE, deg, or the fall penalty; and if it fell."""
        knee = self.scaling.to_knee(action)
        self.walker.restart()
        for _ in range(SETTLE_STRIDES):
            if self._stride(knee)[1]:
                return 2.0 * FALL_PENALTY_DEG, True
        total = 0.0
        for k in range(n_strides):
            rmse, fell = self._stride(knee)
            if fell:
                return FALL_PENALTY_DEG * (2.0 - k / n_strides), True
            total += rmse
        return total / n_strides, False

    def final_rmse(self, action: FloatArray, n_strides: int, seed: int) -> tuple[FloatArray, int]:
        """Per-stride RMSE, deg, of the standing strides on stream ``seed``; and the falls."""
        knee = self.scaling.to_knee(action)
        self.walker.restart(seed=seed)
        for _ in range(SETTLE_STRIDES):
            self._stride(knee)
        rmse = np.array([self._stride(knee)[0] for _ in range(n_strides)])
        # The walker restarts itself after a fall, so the stream goes on; the fallen strides are
        # counted, not scored.
        return rmse[np.isfinite(rmse)], int(np.sum(~np.isfinite(rmse)))


def _mean_and_se(rmse: FloatArray) -> tuple[float, float]:
    if len(rmse) == 0:
        return math.nan, math.nan
    se = float(np.std(rmse, ddof=1) / math.sqrt(len(rmse))) if len(rmse) > 1 else math.nan
    return float(np.mean(rmse)), se


def best_fixed(
    subject: Any,
    *,
    phases: Sequence[str] = ("swe",),
    seed: int,
    budget_strides: int = 1500,
    eval_strides: int = DEFAULT_EVAL_STRIDES,
    target_deg: ArrayLike | None = None,
    walker_factory: Callable[..., Any] | None = None,
) -> BestFixed:
    """The best fixed impedance of ``phases`` for ``subject``, by CMA-ES under CRN.

    The search starts at the naive setting (``x0 = 0``, scored first), within the bounds of the
    scaled action box, with an initial SD of :data:`SIGMA0_BOX_FRACTION` of the box's side in
    each coordinate and CMA-ES's default population ``4 + ⌊3 ln m⌋`` (7 for one phase). It runs
    generations while one more, scored in full, still leaves room for the re-evaluation (two
    settings of ``SETTLE_STRIDES + eval_strides`` strides), or until CMA-ES stops by itself. The
    best-scored candidate (possibly the naive one) is then re-evaluated, together with the naive
    setting, on one fresh noise stream, each for half the strides left (at least
    ``eval_strides`` scored). See the module docstring for the objective and the fall penalty.

    Randomness: ``numpy.random.SeedSequence(seed)`` spawns three children: the walker's seed,
    the generator behind CMA-ES's normal draws (passed as its ``randn`` option, so CMA-ES never
    seeds numpy's global generator) and the re-evaluation stream's seed. The same arguments
    give the same result.

    Args:
        subject: a ``cohort.Subject`` (or what ``walker_factory`` takes).
        phases: the tuned phases, a subset of :data:`gait.PHASES`; the others run naive.
        seed: non-negative integer seed of the walker, the search and the re-evaluation.
        budget_strides: every stride this may walk: warm-up, search and re-evaluation.
        eval_strides: scored strides per candidate (see :data:`DEFAULT_EVAL_STRIDES`).
        target_deg: target knee curve, shape ``(101,)``, deg; default Winter's normative curve.
        walker_factory: builds the walker as ``walker_factory(subject, seed=...)``; default
            :class:`gait.Walker`. The walker needs ``step_stride(knee)``, ``restart(*,
            seed=None)`` and ``body.mass_kg``; only a ``gait.Walker``'s warm-up is counted.

    Returns:
        The best setting, its and the naive setting's RMSE, and the cost (:class:`BestFixed`).

    Raises:
        InputError: bad phases, seed, stride counts or target, or a budget that cannot hold
            the warm-up, the naive score, 2 generations and the re-evaluation.
        gait.WalkerError: the subject cannot walk at all.
    """
    # Imported here: cma pulls in scipy.stats and matplotlib.pyplot (about 0.8 s on top of the
    # learning package's imports), which no other learning code needs.
    import cma

    tuned = check_phases(phases)
    seed = _check_count(seed, "seed", 0)
    budget = _check_count(budget_strides, "budget_strides", 1)
    n_eval = _check_count(eval_strides, "eval_strides", 1)
    target = check_target(normative_knee_deg() if target_deg is None else target_deg)

    walker_seq, cma_seq, final_seq = np.random.SeedSequence(seed).spawn(3)
    make_walker = Walker if walker_factory is None else walker_factory
    walker = make_walker(subject, seed=seed_word(walker_seq, bits=32))
    scaling = ActionScaling(tuned, walker.body.mass_kg)
    popsize = 4 + int(3 * math.log(scaling.dim))
    per_candidate = SETTLE_STRIDES + n_eval
    reserve = 2 * per_candidate
    warmup = _warmup_strides(walker)
    needed = minimum_budget_strides(tuned, eval_strides=n_eval, warmup_strides=warmup)
    if budget < needed:
        raise InputError(
            f"= {budget} cannot hold the warm-up ({warmup}), the naive score, {MIN_GENERATIONS} "
            f"CMA-ES generations of {popsize} candidates and the re-evaluation of 2 settings at "
            f"{SETTLE_STRIDES} + {n_eval} strides each; expected at least {needed} "
            "(or fewer eval_strides)",
            field="budget_strides",
        )

    scorer = _Scorer(walker, scaling, target)
    rng = np.random.default_rng(cma_seq)
    options = {
        "bounds": [scaling.low.tolist(), scaling.high.tolist()],
        "CMA_stds": (scaling.high - scaling.low).tolist(),
        "popsize": popsize,
        "randn": lambda *shape: rng.standard_normal(shape),
        "seed": math.nan,  # "do not seed": the draws come from ``randn`` above
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
    }
    es = cma.CMAEvolutionStrategy(np.zeros(scaling.dim), SIGMA0_BOX_FRACTION, options)

    naive = np.zeros(scaling.dim)
    best_action = naive
    best_score, fell = scorer.search_score(naive, n_eval)
    falls, evaluations, generations = int(fell), 1, 0
    while not es.stop() and warmup + scorer.strides + popsize * per_candidate + reserve <= budget:
        candidates = es.ask()
        scores = []
        for x in candidates:
            action = scaling.clip(x)
            score, fell = scorer.search_score(action, n_eval)
            scores.append(score)
            falls += fell
            if score < best_score:
                best_score, best_action = score, action
        es.tell(candidates, scores)
        evaluations += len(candidates)
        generations += 1

    final_strides = (budget - warmup - scorer.strides) // 2 - SETTLE_STRIDES
    final_seed = seed_word(final_seq, bits=32)
    best_rmse, best_falls = scorer.final_rmse(best_action, final_strides, final_seed)
    naive_rmse, naive_falls = scorer.final_rmse(naive, final_strides, final_seed)
    rmse, rmse_se = _mean_and_se(best_rmse)
    rmse_naive, rmse_naive_se = _mean_and_se(naive_rmse)
    return BestFixed(
        phases=tuned,
        action=np.array(best_action, dtype=np.float64),
        knee=scaling.to_knee(best_action),
        rmse_deg=rmse,
        rmse_naive_deg=rmse_naive,
        rmse_se_deg=rmse_se,
        rmse_naive_se_deg=rmse_naive_se,
        search_rmse_deg=float(best_score),
        eval_strides=n_eval,
        final_strides=final_strides,
        evaluations=evaluations,
        generations=generations,
        falls=falls + best_falls + naive_falls,
        strides_spent=warmup + scorer.strides,
        budget_strides=budget,
        seed=seed,
    )
