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

The search runs generations until it has converged (the median score of a generation improved
on the earlier generations' best median by less than :data:`STALL_TOLERANCE_DEG` for
:data:`STALL_GENERATIONS` generations in a row, or CMA-ES stopped by itself) or its budget is
spent; the default budget holds :data:`GENERATIONS_PER_PHASE`
generations per tuned phase, at least :data:`MIN_BUDGET_GENERATIONS` (the search space grows
with the phases, and so does the number of generations CMA-ES needs). ``stop_reason`` says which
ended it.

The search's best score is optimistic (it is the minimum of many noisy scores), and so is a stall
rule on it: a lucky draw early on holds the best still while the search is still improving
(measured: learners that recommend a CMA-ES mean beat a best-candidate ceiling by up to 0.9° on
the same strides). So convergence is judged on the generation's median, and the setting returned
is chosen between two on a selection stream: the best-scored candidate and the distribution's
mean (``xfavorite``, what a noisy CMA-ES estimates the optimum by), each walked as a learner's
evaluation walks (a fall counts against it first, then the mean RMSE). The returned ``rmse_deg``
and ``rmse_naive_deg`` come from a re-evaluation of the chosen and the naive setting on another
fresh noise stream (``walker.restart(seed=...)``, the same one for both), so the choice does not
flatter the reported figure. Each re-evaluation
walks the naive warm-up every learner's evaluation walks (:data:`EVAL_WARMUP_STRIDES`), then as
many scored strides as give each mean a standard error of about :data:`TARGET_SE_DEG` (sized from
the naive setting's per-stride SD in the search, within ``eval_strides`` and
:data:`MAX_FINAL_STRIDES`).

:func:`gain_fraction` is the fraction of this ceiling a learner reached, with a paired bootstrap
CI over evaluation strides walked under common random numbers.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kneestudy.gait.knee_bounds import BOUNDS_REFERENCE_MASS_KG, PARAMETERS, bound_basis
from kneestudy.gait.metrics import knee_rmse_deg
from kneestudy.gait.prosthesis import KneeImpedance
from kneestudy.gait.targets import normative_knee_deg
from kneestudy.gait.walker import WARMUP_STRIDES, Walker
from kneestudy.infra.errors import InputError
from kneestudy.infra.messages import counted
from kneestudy.learning.actions import ActionScaling, check_phases
from kneestudy.learning.representation import check_target
from kneestudy.learning.seeds import seed_word
from kneestudy.learning.strides import stride_fell, warm_up
from kneestudy.learning.walking import RestartableWalker, StrideWalker

__all__ = [
    "DEFAULT_EVAL_STRIDES",
    "EVAL_WARMUP_STRIDES",
    "FALL_PENALTY_DEG",
    "SETTLE_STRIDES",
    "SIGMA0_BOX_FRACTION",
    "BestFixed",
    "GainFraction",
    "WalkedSetting",
    "best_fixed",
    "default_budget_strides",
    "gain_fraction",
    "minimum_budget_strides",
    "walk_setting",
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
#: (``sigma0`` with ``CMA_stds`` = the sides). The landscape has more than one basin: on the
#: default subject (four phases, seed 11, the learners' evaluation strides) a search from naive
#: at 0.25 stalled in a soft-swing-extension basin at 6.51° (11 generations), below which a
#: CMA-ES *learner* found 5.59° in a stiff, damped one; at 0.5 the search reached 5.55° there.
SIGMA0_BOX_FRACTION = 0.5

#: A coordinate within this fraction of the box's side from a bound sits on it
#: (:meth:`BestFixed.on_bounds`).
BOUND_TOLERANCE = 0.02

#: Generations of CMA-ES the budget must hold at least.
MIN_GENERATIONS = 2

#: The search has converged when a generation's median score improved on the best median of the
#: earlier generations by less than this, deg (the median of 11 scores, each with the 0.077° SD
#: of a 40-stride mean, moves about 0.03° by chance) ...
STALL_TOLERANCE_DEG = 0.05
#: ... over this many generations in a row (4 stopped a search of the quadratic test walker on
#: a plateau 0.13° above its floor; 6 did not, on three seeds).
STALL_GENERATIONS = 6
#: Generations per tuned phase that :func:`default_budget_strides` holds, and the fewest it holds
#: for any phase set. Measured on four bodies (``benchmarks/ceiling_table.py``): with 6 per
#: phase, the four-phase searches stalled after 9-18 generations, while 2 of 4 one-phase (7
#: generations) and 3 of 4 two-phase searches (12-13) were still improving when the budget
#: ended them.
GENERATIONS_PER_PHASE = 6
MIN_BUDGET_GENERATIONS = 16

#: Naive strides each re-evaluation walks before it scores: the warm-up of every learner's
#: evaluation (``HarmonicQAgent.evaluate`` and ``AskTellTuner.evaluate``, ``warmup_strides=6``),
#: so the ceiling and the learners it is set against are scored after the same strides.
EVAL_WARMUP_STRIDES = 6
#: Standard error sought for each re-evaluated mean RMSE, deg.
TARGET_SE_DEG = 0.05
#: Most scored strides of each setting in the re-evaluation (the per-stride SD of the default
#: subject, 0.75°, needs 225 for :data:`TARGET_SE_DEG`).
MAX_FINAL_STRIDES = 400
#: Settings walked after the search: the best candidate and the distribution's mean on the
#: selection stream, then the chosen and the naive setting on the reporting stream.
FINAL_WALKS = 4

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
        improvement_se_deg: standard error of :attr:`improvement_deg` from the per-stride
            differences of the two re-evaluations (paired by stride: the same noise stream), deg.
        search_rmse_deg: the best candidate's score in the search, deg (optimistic: the lowest
            of many noisy scores).
        solution: which setting was chosen on the selection stream: ``"mean"`` (the CMA-ES
            distribution's mean) or ``"best candidate"`` (the best-scored one; also when the
            search ran no generation).
        eval_strides: scored strides per candidate in the search.
        final_strides: scored strides of each setting in the re-evaluation (after
            ``final_warmup_strides`` naive ones).
        final_warmup_strides: naive warm-up strides of the best setting's re-evaluation
            (:data:`EVAL_WARMUP_STRIDES`; more after a fall).
        evaluations: candidates scored in the search, the naive setting included.
        generations: CMA-ES generations.
        stop_reason: what ended the search: ``"stall"`` (converged: no generation's median
            score beat the earlier best median by :data:`STALL_TOLERANCE_DEG` in
            :data:`STALL_GENERATIONS` generations),
            ``"cma:<criterion>"`` (CMA-ES stopped by itself) or ``"budget"`` (not converged).
        falls: candidates that fell in the search plus strides that fell in the selection and
            the re-evaluation.
        strides_spent: every stride walked: the walker's warm-up, the search, the selection and
            the re-evaluation (settling strides included).
        budget_strides: the budget it was given (or the default for the phases).
        seed: the seed it was given.
        day: the session day its walker walked (``gait.days``).
    """

    phases: tuple[str, ...]
    action: FloatArray
    knee: Mapping[str, KneeImpedance]
    rmse_deg: float
    rmse_naive_deg: float
    rmse_se_deg: float
    rmse_naive_se_deg: float
    improvement_se_deg: float
    search_rmse_deg: float
    solution: str
    eval_strides: int
    final_strides: int
    final_warmup_strides: int
    evaluations: int
    generations: int
    stop_reason: str
    falls: int
    strides_spent: int
    budget_strides: int
    seed: int
    day: int

    @property
    def converged(self) -> bool:
        """Whether the search stopped by its convergence rule, not by its budget."""
        return self.stop_reason != "budget"

    def on_bounds(self, *, tolerance: float = BOUND_TOLERANCE) -> list[dict[str, str]]:
        """The coordinates of the best setting that sit on a bound of the action box.

        Args:
            tolerance: how close to a side counts as on it, as a fraction of the box's side.

        Returns:
            One ``{"phase", "parameter", "side", "basis"}`` per such coordinate; ``basis`` is
            what the bound rests on (``gait.knee_bounds``: ``published``, ``safety``,
            ``physical`` or ``project``): on a ``project`` bound, the project's choice caps
            the ceiling.
        """
        scaling = ActionScaling(self.phases, BOUNDS_REFERENCE_MASS_KG)
        width = scaling.high - scaling.low
        contacts = []
        for k, value in enumerate(self.action):
            phase, parameter = self.phases[k // 3], PARAMETERS[k % 3]
            for side, edge in (("low", scaling.low[k]), ("high", scaling.high[k])):
                if abs(value - edge) <= tolerance * width[k]:
                    contacts.append(
                        {
                            "phase": phase,
                            "parameter": parameter,
                            "side": side,
                            "basis": bound_basis(phase, parameter, side),
                        }
                    )
        return contacts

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
            "improvement_se_deg": self.improvement_se_deg,
            "search_rmse_deg": self.search_rmse_deg,
            "solution": self.solution,
            "eval_strides": self.eval_strides,
            "final_strides": self.final_strides,
            "final_warmup_strides": self.final_warmup_strides,
            "evaluations": self.evaluations,
            "generations": self.generations,
            "stop_reason": self.stop_reason,
            "converged": self.converged,
            "falls": self.falls,
            "strides_spent": self.strides_spent,
            "budget_strides": self.budget_strides,
            "seed": self.seed,
            "day": self.day,
            "on_bounds": self.on_bounds(),
        }

    def summary(self) -> str:
        """A few lines for a report: the setting, both RMSEs and the cost."""
        lines = [
            f"best fixed {'+'.join(self.phases)} (CMA-ES, seed {self.seed}): "
            f"knee RMSE {self.rmse_deg:.2f} ± {self.rmse_se_deg:.2f} deg vs naive "
            f"{self.rmse_naive_deg:.2f} ± {self.rmse_naive_se_deg:.2f} deg "
            f"({self.final_strides} strides each after {self.final_warmup_strides} naive, one "
            f"fresh noise stream); improvement {self.improvement_deg:.2f} ± "
            f"{self.improvement_se_deg:.2f} deg",
        ]
        for phase, imp in self.knee.items():
            lines.append(
                f"  {phase}: K {imp.stiffness_nm_per_rad:.3g} N·m/rad, "
                f"θ {imp.equilibrium_deg:.3g} deg, C {imp.damping_nms_per_rad:.3g} N·m·s/rad"
            )
        lines.append(
            f"  {self.evaluations} candidates x {self.eval_strides} strides in "
            f"{self.generations} generations (stopped: {self.stop_reason}; chosen: the "
            f"{self.solution}), {counted(self.falls, 'fall')}, "
            f"{self.strides_spent}/{self.budget_strides} strides"
        )
        for contact in self.on_bounds():
            lines.append(
                f"  on the {contact['side']} bound of {contact['phase']} {contact['parameter']} "
                f"({contact['basis']})"
            )
        return "\n".join(lines)


def _check_count(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise InputError(f"must be an integer >= {minimum}, got {value!r}", field=name)
    return int(value)


def _popsize(dim: int) -> int:
    """CMA-ES's default population for ``dim`` coordinates, ``4 + ⌊3 ln dim⌋``."""
    return 4 + int(3 * math.log(dim))


def minimum_budget_strides(
    phases: Sequence[str] = ("swe",),
    *,
    eval_strides: int = DEFAULT_EVAL_STRIDES,
    warmup_strides: int = 1 + WARMUP_STRIDES,
) -> int:
    """The smallest ``budget_strides`` :func:`best_fixed` accepts (checkable before any walking):
    the walker's warm-up, the naive score, :data:`MIN_GENERATIONS` generations, the selection
    between two settings and the re-evaluation of two, at ``eval_strides`` scored strides each.

    Args:
        phases: the tuned phases.
        eval_strides: scored strides per candidate.
        warmup_strides: the walker's warm-up (a ``gait.Walker``'s by default).
    """
    popsize = _popsize(3 * len(check_phases(phases)))
    per_candidate = SETTLE_STRIDES + int(eval_strides)
    final = FINAL_WALKS * (EVAL_WARMUP_STRIDES + int(eval_strides))
    return warmup_strides + per_candidate * (1 + MIN_GENERATIONS * popsize) + final


def default_budget_strides(
    phases: Sequence[str] = ("swe",),
    *,
    eval_strides: int = DEFAULT_EVAL_STRIDES,
    warmup_strides: int = 1 + WARMUP_STRIDES,
) -> int:
    """The budget :func:`best_fixed` gets by default: the walker's warm-up, the naive score,
    :data:`GENERATIONS_PER_PHASE` generations per tuned phase (at least
    :data:`MIN_BUDGET_GENERATIONS`) and the largest selection and re-evaluation
    (:data:`FINAL_WALKS` x (:data:`EVAL_WARMUP_STRIDES` + :data:`MAX_FINAL_STRIDES`)): 6,264
    strides for one phase, 7,576 for two, 12,496 for four (at most: a converged search stops
    sooner).
    """
    tuned = check_phases(phases)
    popsize = _popsize(3 * len(tuned))
    per_candidate = SETTLE_STRIDES + int(eval_strides)
    generations = max(MIN_BUDGET_GENERATIONS, GENERATIONS_PER_PHASE * len(tuned))
    final = FINAL_WALKS * (EVAL_WARMUP_STRIDES + max(MAX_FINAL_STRIDES, int(eval_strides)))
    return warmup_strides + per_candidate * (1 + generations * popsize) + final


def _warmup_strides(walker: StrideWalker) -> int:
    # A gait.Walker walks one stride to its first prosthetic heel strike, then its warm-up; it
    # does not report a warm-up attempt that fell, and neither is counted here.
    return 1 + WARMUP_STRIDES if isinstance(walker, Walker) else 0


class _Scorer:
    """Walks settings on the walker and counts every stride."""

    def __init__(
        self, walker: RestartableWalker, scaling: ActionScaling, target: FloatArray
    ) -> None:
        self.walker, self.scaling, self.target = walker, scaling, target
        self.strides = 0
        #: Per-stride RMSEs, deg, of the last :meth:`search_score` (those walked).
        self.last_rmse: list[float] = []

    def _stride(self, knee: Mapping[str, KneeImpedance] | None) -> tuple[float, bool]:
        record = self.walker.step_stride(knee)
        self.strides += 1
        fell = stride_fell(record)
        curve = np.asarray(record.prosthetic_knee_deg, dtype=float)
        return (math.nan if fell else float(knee_rmse_deg(curve, self.target))), fell

    def search_score(self, action: FloatArray, n_strides: int) -> tuple[float, bool]:
        """Score on the saved noise stream: mean RMSE, deg, or the fall penalty; and if it fell."""
        knee = self.scaling.to_knee(action)
        self.walker.restart()
        self.last_rmse = []
        for _ in range(SETTLE_STRIDES):
            if self._stride(knee)[1]:
                return 2.0 * FALL_PENALTY_DEG, True
        for k in range(n_strides):
            rmse, fell = self._stride(knee)
            if fell:
                return FALL_PENALTY_DEG * (2.0 - k / n_strides), True
            self.last_rmse.append(rmse)
        return float(np.mean(self.last_rmse)), False

    def final_rmse(self, action: FloatArray, n_strides: int, seed: int) -> tuple[FloatArray, int]:
        """Per-stride RMSE, deg, on stream ``seed`` as :func:`walk_setting` walks it, shape
        ``(n_strides,)``; and the naive warm-up strides walked."""
        self.walker.restart(seed=seed)
        walked = walk_setting(
            self.walker, self.scaling.to_knee(action), n_strides, target_deg=self.target
        )
        self.strides += walked.strides_walked
        return walked.rmse_deg, walked.strides_walked - n_strides


@dataclass(frozen=True, slots=True, eq=False)
class WalkedSetting:
    """What :func:`walk_setting` walked.

    Attributes:
        rmse_deg: per-stride knee RMSE of the scored strides, shape ``(n,)``, deg (NaN where the
            stride fell).
        strides_walked: every stride, the naive warm-ups included.
    """

    rmse_deg: FloatArray
    strides_walked: int


def walk_setting(
    walker: RestartableWalker,
    knee: Mapping[str, KneeImpedance],
    n_strides: int,
    *,
    target_deg: ArrayLike | None = None,
    warmup_strides: int = EVAL_WARMUP_STRIDES,
) -> WalkedSetting:
    """Walk one fixed setting as every learner's evaluation walks its controller.

    The naive warm-up first (:func:`learning.strides.warm_up`: ``warmup_strides`` standing
    naive strides in a row), then ``n_strides`` scored strides of ``knee``, warming up again
    after a fall, as ``HarmonicQAgent.evaluate`` and ``AskTellTuner.evaluate`` do: a ceiling
    walked this way and a learner's evaluation on a walker of the same seed and day meet the
    same strides (common random numbers).

    Args:
        walker: the walker (``step_stride(knee)``; it restarts itself after a fall).
        knee: the impedance of the tuned phases (the others run naive).
        n_strides: scored strides.
        target_deg: target knee curve, shape ``(101,)``, deg; default Winter's.
        warmup_strides: naive strides before scoring.
    """
    target = check_target(normative_knee_deg() if target_deg is None else target_deg)
    walked = warm_up(walker, None, warmup_strides).n_strides
    rmse = np.empty(int(n_strides))
    for index in range(int(n_strides)):
        record = walker.step_stride(knee)
        walked += 1
        if stride_fell(record):
            rmse[index] = math.nan
            walked += warm_up(walker, None, warmup_strides).n_strides
        else:
            curve = np.asarray(record.prosthetic_knee_deg, dtype=float)
            rmse[index] = float(knee_rmse_deg(curve, target))
    return WalkedSetting(rmse, walked)


def _mean_and_se(rmse: FloatArray) -> tuple[float, float]:
    rmse = rmse[np.isfinite(rmse)]
    if len(rmse) == 0:
        return math.nan, math.nan
    se = float(np.std(rmse, ddof=1) / math.sqrt(len(rmse))) if len(rmse) > 1 else math.nan
    return float(np.mean(rmse)), se


def _final_strides_for(per_stride_rmse: Sequence[float], n_eval: int) -> int:
    """Scored strides per setting that give a mean the SE :data:`TARGET_SE_DEG`, within
    ``[n_eval, max(n_eval, MAX_FINAL_STRIDES)]``, from a sample of per-stride RMSEs."""
    cap = max(n_eval, MAX_FINAL_STRIDES)
    if len(per_stride_rmse) < 2:
        return cap
    sd = float(np.std(per_stride_rmse, ddof=1))
    return int(min(cap, max(n_eval, math.ceil((sd / TARGET_SE_DEG) ** 2))))


def best_fixed(
    subject: Any,
    *,
    phases: Sequence[str] = ("swe",),
    seed: int,
    day: int = 0,
    budget_strides: int | None = None,
    eval_strides: int = DEFAULT_EVAL_STRIDES,
    target_deg: ArrayLike | None = None,
    walker_factory: Callable[..., RestartableWalker] | None = None,
    on_generation: Callable[[int, int, float], None] | None = None,
    within: tuple[ArrayLike, ArrayLike] | None = None,
) -> BestFixed:
    """The best fixed impedance of ``phases`` for ``subject``, by CMA-ES under CRN.

    The search starts at the naive setting (``x0 = 0``, scored first), within the bounds of the
    scaled action box, with an initial SD of :data:`SIGMA0_BOX_FRACTION` of the box's side in
    each coordinate and CMA-ES's default population ``4 + ⌊3 ln m⌋`` (7 for one phase, 11 for
    four). It runs generations until the search converges (see the module docstring), CMA-ES
    stops by itself, or one more generation, scored in full, would leave no room for the
    selection and the re-evaluation. The best-scored candidate (possibly the naive one) and the
    distribution's mean are walked on a selection stream and the better kept (fewer falls, then
    the lower mean RMSE); it is then re-evaluated, together with the naive setting, on another
    fresh noise stream. Every such walk starts with the naive evaluation warm-up and scores the
    strides that give its mean a standard error of about :data:`TARGET_SE_DEG` (at least
    ``eval_strides``; fewer if the budget runs out).

    Randomness: ``numpy.random.SeedSequence(seed)`` spawns four children: the walker's seed,
    the generator behind CMA-ES's normal draws (passed as its ``randn`` option, so CMA-ES never
    seeds numpy's global generator), the re-evaluation stream's seed and the selection
    stream's. The same arguments give the same result.

    Args:
        subject: a ``cohort.Subject`` (or what ``walker_factory`` takes).
        phases: the tuned phases, a subset of :data:`gait.PHASES`; the others run naive.
        seed: non-negative integer seed of the walker, the search and the re-evaluation.
        day: the session day the walker walks (its speed offset follows ``(subject, day)``,
            :mod:`gait.days`; the same day as the learners it is compared with).
        budget_strides: every stride this may walk: warm-up, search and re-evaluation; default
            :func:`default_budget_strides` of the phases.
        eval_strides: scored strides per candidate (see :data:`DEFAULT_EVAL_STRIDES`).
        target_deg: target knee curve, shape ``(101,)``, deg; default Winter's normative curve.
        walker_factory: builds the walker as ``walker_factory(subject, seed=...)`` (it walks its
            own day); default :class:`gait.Walker` on ``day``. The walker needs
            ``step_stride(knee)``, ``restart(*, seed=None)`` and ``body.mass_kg``; only a
            ``gait.Walker``'s warm-up is counted.
        on_generation: called after each generation as ``on_generation(strides_spent,
            budget_strides, best_score_deg)`` (a progress display).
        within: ``(low, high)``, a box of scaled actions inside the action box that holds the
            naive setting 0, shape ``(m,)`` each (``gait.scaled_bounds`` units, phases in
            ``gait.PHASES`` order): the search and its answer stay in it (e.g. a learner's
            safe-exploration trust box at a budget, :meth:`learning.SafetyRule.radius`, for
            the best that learner could reach there). Default: the whole action box.

    Returns:
        The best setting, its and the naive setting's RMSE, and the cost (:class:`BestFixed`).

    Raises:
        InputError: bad phases, seed, day, stride counts or target, or a budget that cannot hold
            the warm-up, the naive score, 2 generations and the re-evaluation.
        gait.WalkerError: the subject cannot walk at all.
    """
    # Imported here: cma pulls in scipy.stats and matplotlib.pyplot (about 0.8 s on top of the
    # learning package's imports), which no other learning code needs.
    import cma

    tuned = check_phases(phases)
    seed = _check_count(seed, "seed", 0)
    day = _check_count(day, "day", 0)
    n_eval = _check_count(eval_strides, "eval_strides", 1)
    if budget_strides is None:
        budget_strides = default_budget_strides(tuned, eval_strides=n_eval)
    budget = _check_count(budget_strides, "budget_strides", 1)
    target = check_target(normative_knee_deg() if target_deg is None else target_deg)

    # spawn(4)'s first three children are spawn(3)'s: the walker, the search and the reporting
    # stream are those of a search that chose no solution; the fourth is the selection stream.
    walker_seq, cma_seq, final_seq, select_seq = np.random.SeedSequence(seed).spawn(4)
    if walker_factory is None:
        walker = Walker(subject, seed=seed_word(walker_seq, bits=32), day=day)
    else:
        walker = walker_factory(subject, seed=seed_word(walker_seq, bits=32))
    scaling = ActionScaling(tuned, walker.body.mass_kg)
    popsize = _popsize(scaling.dim)
    per_candidate = SETTLE_STRIDES + n_eval
    warmup = _warmup_strides(walker)
    needed = minimum_budget_strides(tuned, eval_strides=n_eval, warmup_strides=warmup)
    if budget < needed:
        raise InputError(
            f"= {budget} cannot hold the warm-up ({warmup}), the naive score, {MIN_GENERATIONS} "
            f"CMA-ES generations of {popsize} candidates, and the selection and the re-evaluation "
            f"of 2 settings each at {EVAL_WARMUP_STRIDES} + {n_eval} strides a walk; expected at "
            f"least {needed} "
            "(or fewer eval_strides)",
            field="budget_strides",
        )

    low, high = (
        (scaling.low, scaling.high)
        if within is None
        else scaling.sub_box(within, field="within", holds_naive=True)
    )
    scorer = _Scorer(walker, scaling, target)
    rng = np.random.default_rng(cma_seq)
    options = {
        "bounds": [low.tolist(), high.tolist()],
        "CMA_stds": (high - low).tolist(),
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
    # The re-evaluation is sized now, from the naive setting's stride-to-stride spread, so that
    # the search knows what to leave for it; the minimum budget always leaves ``n_eval``.
    room = (
        budget - warmup - scorer.strides - MIN_GENERATIONS * popsize * per_candidate
    ) // FINAL_WALKS
    final_strides = max(
        n_eval, min(_final_strides_for(scorer.last_rmse, n_eval), room - EVAL_WARMUP_STRIDES)
    )
    reserve = FINAL_WALKS * (EVAL_WARMUP_STRIDES + final_strides)
    falls, evaluations, generations = int(fell), 1, 0
    medians: list[float] = []
    stop_reason = "budget"
    while warmup + scorer.strides + popsize * per_candidate + reserve <= budget:
        if es.stop():
            stop_reason = "cma:" + ",".join(sorted(es.stop()))
            break
        candidates = es.ask()
        scores = []
        for x in candidates:
            action = np.clip(x, low, high)
            score, fell = scorer.search_score(action, n_eval)
            scores.append(score)
            falls += fell
            if score < best_score:
                best_score, best_action = score, action
        es.tell(candidates, scores)
        evaluations += len(candidates)
        generations += 1
        medians.append(float(np.median(scores)))
        if on_generation is not None:
            on_generation(warmup + scorer.strides, budget, float(best_score))
        if (
            generations > max(MIN_GENERATIONS, STALL_GENERATIONS)
            and min(medians[:-STALL_GENERATIONS]) - min(medians[-STALL_GENERATIONS:])
            < STALL_TOLERANCE_DEG
        ):
            stop_reason = "stall"
            break

    chosen, solution = best_action, "best candidate"
    if generations:
        mean_action = np.clip(np.asarray(es.result.xfavorite, dtype=float), low, high)
        select_seed = seed_word(select_seq, bits=32)
        ranks = []
        for action in (best_action, mean_action):
            walked, _ = scorer.final_rmse(action, final_strides, select_seed)
            fallen = int(np.sum(~np.isfinite(walked)))
            falls += fallen
            ranks.append((fallen, _mean_and_se(walked)[0]))
        if ranks[1] <= ranks[0]:
            chosen, solution = mean_action, "mean"
    best_action = chosen

    final_seed = seed_word(final_seq, bits=32)
    best_rmse, best_warmup = scorer.final_rmse(best_action, final_strides, final_seed)
    naive_rmse, _ = scorer.final_rmse(naive, final_strides, final_seed)
    rmse, rmse_se = _mean_and_se(best_rmse)
    rmse_naive, rmse_naive_se = _mean_and_se(naive_rmse)
    _, improvement_se = _mean_and_se(naive_rmse - best_rmse)
    final_falls = int(np.sum(~np.isfinite(best_rmse)) + np.sum(~np.isfinite(naive_rmse)))
    return BestFixed(
        phases=tuned,
        action=np.array(best_action, dtype=np.float64),
        knee=scaling.to_knee(best_action),
        rmse_deg=rmse,
        rmse_naive_deg=rmse_naive,
        rmse_se_deg=rmse_se,
        rmse_naive_se_deg=rmse_naive_se,
        improvement_se_deg=improvement_se,
        search_rmse_deg=float(best_score),
        solution=solution,
        eval_strides=n_eval,
        final_strides=final_strides,
        final_warmup_strides=best_warmup,
        evaluations=evaluations,
        generations=generations,
        stop_reason=stop_reason,
        falls=falls + final_falls,
        strides_spent=warmup + scorer.strides,
        budget_strides=budget,
        seed=seed,
        day=day,
    )


@dataclass(frozen=True, slots=True)
class GainFraction:
    """The fraction of the ceiling's gain a learner reached, with its bootstrap CI.

    Attributes:
        estimate: ``(naive - learned) / (naive - best)`` of the mean RMSEs (1: as good as the
            best fixed setting; above 1: better, it adapts; 0: no better than naive); NaN when
            the best fixed setting is no better than naive on these strides.
        ci_low, ci_high: 95 % percentile bootstrap interval (NaN when not estimable).
        n_strides: the strides all three controllers stood on (the resampled units).
    """

    estimate: float
    ci_low: float
    ci_high: float
    n_strides: int

    def to_dict(self) -> dict[str, float | int]:
        """Plain values (``gain_fraction_of_ceiling`` and its CI in ``kneestudy train``)."""
        return {
            "estimate": self.estimate,
            "ci_low": self.ci_low,
            "ci_high": self.ci_high,
            "n_strides": self.n_strides,
        }


#: Bootstrap resamples of :func:`gain_fraction`.
GAIN_BOOTSTRAP_RESAMPLES = 2000


def _fraction(naive: Any, learned: Any, best: Any, axis: int = -1) -> Any:
    # The raw ratio: a resample with little or no room gives a large or negative one, which
    # widens the interval, as it should when the ceiling itself is uncertain.
    room = np.mean(naive, axis=axis) - np.mean(best, axis=axis)
    gain = np.mean(naive, axis=axis) - np.mean(learned, axis=axis)
    with np.errstate(divide="ignore", invalid="ignore"):
        return gain / room


def gain_fraction(
    naive_rmse_deg: ArrayLike,
    learned_rmse_deg: ArrayLike,
    best_rmse_deg: ArrayLike,
    *,
    seed: int = 0,
) -> GainFraction:
    """The fraction of the best fixed setting's gain a learner reached, with a 95 % CI.

    The three controllers walked the same evaluation strides (the same walker seed and day:
    common random numbers), so stride ``i`` of each is one unit: the CI resamples strides
    jointly (a paired percentile bootstrap, ``scipy.stats.bootstrap``). A stride on which any of
    the three fell is left out of all three.

    Args:
        naive_rmse_deg, learned_rmse_deg, best_rmse_deg: per-stride knee RMSEs, deg, shape
            ``(n,)`` each, NaN where the stride fell.
        seed: seed of the resampling.

    Returns:
        The estimate and its CI (:class:`GainFraction`).

    Raises:
        ValueError: the three have different lengths.
    """
    import scipy.stats

    arrays = [
        np.asarray(a, dtype=np.float64).ravel()
        for a in (naive_rmse_deg, learned_rmse_deg, best_rmse_deg)
    ]
    if len({len(a) for a in arrays}) != 1:
        raise ValueError(
            f"expected per-stride RMSEs of equal length, got {[len(a) for a in arrays]}"
        )
    standing = np.logical_and.reduce([np.isfinite(a) for a in arrays])
    naive, learned, best = (a[standing] for a in arrays)
    n = int(standing.sum())
    room = float(np.mean(naive) - np.mean(best)) if n else math.nan
    estimate = float(_fraction(naive, learned, best)) if room > 0 else math.nan
    if n < 2 or not math.isfinite(estimate):
        return GainFraction(estimate, math.nan, math.nan, n)
    result = scipy.stats.bootstrap(
        (naive, learned, best),
        _fraction,
        paired=True,
        vectorized=True,
        n_resamples=GAIN_BOOTSTRAP_RESAMPLES,
        method="percentile",
        random_state=np.random.default_rng(seed),
    )
    low, high = result.confidence_interval
    return GainFraction(estimate, float(low), float(high), n)
