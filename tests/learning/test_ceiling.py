"""Tests of learning.ceiling.best_fixed: a known optimum, the budget, determinism, falls, inputs."""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from kneestudy.cohort import Subject
from kneestudy.gait.prosthesis import PHASES, KneeImpedance
from kneestudy.gait.targets import normative_knee_deg
from kneestudy.infra.errors import InputError
from kneestudy.learning import BestFixed, best_fixed
from kneestudy.learning.actions import ActionScaling
from kneestudy.learning.ceiling import (
    EVAL_WARMUP_STRIDES,
    FINAL_WALKS,
    MAX_FINAL_STRIDES,
    SETTLE_STRIDES,
    STALL_GENERATIONS,
    _final_strides_for,
    default_budget_strides,
    gain_fraction,
    minimum_budget_strides,
)
from tests.learning.fakes import bumps

#: The quadratic walker's optimum, scaled SWE action (inside the box [-1, 1] x [-0.5, 1.5] x
#: [-1, 0.585]).
OPTIMUM = (0.5, 0.3, -0.4)
NOISE_SD_DEG = 1.0


class QuadraticWalker:
    """A walker whose knee curve is the target plus a deviation linear in the SWE action.

    ``curve = target + gain · Σ_j (u_j - u*_j) bump_j + N(0, noise_sd)`` per sample, so the
    per-stride RMSE is about ``sqrt(noise_sd² + gain² Δuᵀ G Δu)`` (``G`` the bumps' Gram matrix
    over the cycle), lowest (≈ ``noise_sd``) at ``u*``. Every stride draws the same number of
    normals, so ``restart()`` replays exactly the same noise (exact common random numbers). A
    stride whose action satisfies ``falls_where(u)`` falls.
    """

    def __init__(
        self,
        seed: int,
        *,
        optimum: tuple[float, float, float] = OPTIMUM,
        gain_deg: float = 12.0,
        noise_sd_deg: float = NOISE_SD_DEG,
        falls_where: Callable[[np.ndarray], bool] | None = None,
    ) -> None:
        self.body = SimpleNamespace(mass_kg=75.0)
        self.scaling = ActionScaling(("swe",), 75.0)
        self.optimum = np.asarray(optimum)
        self.gain_deg, self.noise_sd_deg, self.falls_where = gain_deg, noise_sd_deg, falls_where
        self.target, self.bumps = normative_knee_deg(), bumps()
        self.rng = np.random.default_rng(seed)
        self._saved_rng_state = self.rng.bit_generator.state
        self.n_strides = 0
        self.n_restarts = 0

    def restart(self, *, seed: int | None = None) -> None:
        if seed is None:
            self.rng.bit_generator.state = self._saved_rng_state
        else:
            self.rng = np.random.default_rng(seed)
        self.n_restarts += 1

    def step_stride(self, knee: dict[str, KneeImpedance] | None = None) -> SimpleNamespace:
        knee = dict(knee or {})
        u = self.scaling.from_knee({"swe": knee.get("swe", self.scaling.naive["swe"])})
        self.n_strides += 1
        fell = self.falls_where is not None and bool(self.falls_where(u))
        deviation = self.gain_deg * (u - self.optimum) @ self.bumps
        curve = self.target + deviation + self.rng.normal(0.0, self.noise_sd_deg, 101)
        return SimpleNamespace(prosthetic_knee_deg=curve, fell=fell)


def run(**kwargs: Any) -> tuple[BestFixed, list[QuadraticWalker]]:
    """``best_fixed`` on quadratic walkers (built with ``walker_kwargs``); also the walkers."""
    walker_kwargs = kwargs.pop("walker_kwargs", {})
    made: list[QuadraticWalker] = []

    def factory(subject: Any, *, seed: int) -> QuadraticWalker:
        made.append(QuadraticWalker(seed, **walker_kwargs))
        return made[-1]

    kwargs.setdefault("seed", 0)
    # The search starts wide (half the box's side): it needs about 30 generations here.
    kwargs.setdefault("budget_strides", 2500)
    kwargs.setdefault("eval_strides", 10)
    return best_fixed(None, walker_factory=factory, **kwargs), made


def test_finds_the_known_optimum_and_the_noise_floor() -> None:
    result, _ = run()
    # The optimum is within 0.1 scaled units (0.07 log2 in stiffness, 1 deg in set-point); the
    # common-random-number noise moves the sampled optimum by about 0.01.
    np.testing.assert_allclose(result.action, OPTIMUM, atol=0.1)
    # The RMSE of pure noise over 100 samples is about the noise SD, 1 deg, known here to about
    # 0.02 deg (12 re-evaluation strides); naive is about 2.7 deg.
    assert result.rmse_deg < NOISE_SD_DEG + 0.05
    assert result.rmse_naive_deg > result.rmse_deg + 1.0
    assert result.improvement_deg == pytest.approx(result.rmse_naive_deg - result.rmse_deg)
    assert result.falls == 0
    assert result.phases == ("swe",)
    assert set(result.knee) == {"swe"}
    np.testing.assert_allclose(
        ActionScaling(("swe",), 75.0).from_knee(result.knee), result.action, atol=1e-12
    )


def test_spends_at_most_the_budget_and_counts_every_stride() -> None:
    result, (walker,) = run(budget_strides=800)
    assert result.strides_spent == walker.n_strides <= 800
    assert result.budget_strides == 800
    # Every candidate, both selection walks and both re-evaluations start with a restart.
    assert walker.n_restarts == result.evaluations + FINAL_WALKS == result.evaluations + 4
    assert result.evaluations == 1 + 7 * result.generations
    # Each of those walks starts with the naive warm-up of a learner's evaluation.
    assert result.final_warmup_strides == EVAL_WARMUP_STRIDES
    search = result.evaluations * (SETTLE_STRIDES + result.eval_strides)
    final = FINAL_WALKS * (EVAL_WARMUP_STRIDES + result.final_strides)
    assert result.strides_spent == search + final
    assert result.final_strides >= result.eval_strides
    # 800 strides end the search before it converges: less than one more generation is left.
    assert result.stop_reason == "budget" and not result.converged
    assert 800 - result.strides_spent < 7 * 11


def test_stops_when_the_median_stalls() -> None:
    result, (walker,) = run(budget_strides=20_000)
    assert result.stop_reason == "stall" and result.converged
    assert result.generations > STALL_GENERATIONS
    assert walker.n_strides == result.strides_spent < 20_000
    np.testing.assert_allclose(result.action, OPTIMUM, atol=0.1)


def test_the_default_budget_grows_with_the_phases() -> None:
    one, four = default_budget_strides(("swe",)), default_budget_strides(PHASES)
    assert minimum_budget_strides(("swe",)) < one < four
    # 7 + 41 x (1 + 16 x 7) + 4 x (6 + 400) and 7 + 41 x (1 + 24 x 11) + 4 x (6 + 400).
    assert (one, four) == (6264, 12496)


def test_the_re_evaluation_is_sized_for_its_standard_error() -> None:
    rng = np.random.default_rng(0)
    # 0.75 deg per stride (the default subject's) needs (0.75 / 0.05)^2 = 225 strides.
    spread = 0.75 * rng.standard_normal(10_000)
    assert _final_strides_for(spread, 40) == pytest.approx(225, rel=0.05)
    assert _final_strides_for(0.01 * spread, 40) == 40
    assert _final_strides_for(10.0 * spread, 40) == MAX_FINAL_STRIDES
    assert _final_strides_for([], 40) == MAX_FINAL_STRIDES


def test_gain_fraction_scores_no_knowledge_zero_and_the_oracle_one() -> None:
    rng = np.random.default_rng(1)
    noise = rng.normal(0.0, 0.7, 300)  # the same strides for all three (common random numbers)
    naive, best = 10.0 + noise, 8.0 + noise + rng.normal(0.0, 0.1, 300)
    halfway = 9.0 + noise + rng.normal(0.0, 0.1, 300)
    none = gain_fraction(naive, naive + rng.normal(0.0, 0.1, 300), best)
    oracle = gain_fraction(naive, best, best)
    half = gain_fraction(naive, halfway, best)
    assert abs(none.estimate) < 0.05 and none.ci_low < 0.0 < none.ci_high
    assert oracle.estimate == 1.0
    assert half.ci_low < 0.5 < half.ci_high and half.ci_high - half.ci_low < 0.1
    assert half.n_strides == 300
    # A fallen stride (NaN) drops out of all three; no room gives no fraction.
    naive[0] = np.nan
    assert gain_fraction(naive, halfway, best).n_strides == 299
    assert np.isnan(gain_fraction(best, halfway, naive).estimate)
    with pytest.raises(ValueError, match="equal length"):
        gain_fraction(naive[:10], halfway, best)


def test_gain_fraction_is_reproducible() -> None:
    rng = np.random.default_rng(2)
    a, b, c = (rng.normal(m, 0.5, 50) for m in (10.0, 9.5, 9.0))
    assert gain_fraction(a, b, c, seed=3) == gain_fraction(a, b, c, seed=3)


def test_same_seed_same_result_other_seed_other_search() -> None:
    first, _ = run(seed=3, budget_strides=600)
    again, _ = run(seed=3, budget_strides=600)
    other, _ = run(seed=4, budget_strides=600)
    assert first.to_dict() == again.to_dict()
    assert not np.array_equal(first.action, other.action)


def test_stays_in_the_standing_region() -> None:
    # The unconstrained optimum (stiffness 0.5) lies where the walker falls.
    def stiff(u: np.ndarray) -> bool:
        return u[0] > 0.2

    result, _ = run(walker_kwargs={"falls_where": stiff})
    assert result.action[0] <= 0.2
    assert result.falls > 0
    assert np.isfinite(result.rmse_deg)
    assert result.rmse_deg < result.rmse_naive_deg


def test_summary_and_dict() -> None:
    result, _ = run(budget_strides=600)
    data = result.to_dict()
    assert data["knee"]["swe"]["equilibrium_deg"] == result.knee["swe"].equilibrium_deg
    assert data["rmse_deg"] == result.rmse_deg
    assert "best fixed swe" in result.summary()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"phases": ("xyz",)}, "phases has unknown phase(s) ['xyz']"),
        ({"phases": "swe"}, "phases must be a sequence of phase names"),
        ({"phases": ()}, "phases must name at least one"),
        ({"seed": -1}, "seed must be an integer >= 0, got -1"),
        ({"seed": 1.5}, "seed must be an integer >= 0, got 1.5"),
        ({"eval_strides": 0}, "eval_strides must be an integer >= 1, got 0"),
        ({"budget_strides": 0}, "budget_strides must be an integer >= 1, got 0"),
        ({"target_deg": np.zeros(100)}, "target_deg must be 101 finite knee angles"),
        # naive 11 + 2 generations x 7 x 11 + selection and re-evaluation 4 x (6 warm-up + 10)
        # = 229 strides.
        ({"budget_strides": 228}, "expected at least 229"),
        ({"day": -1}, "day must be an integer >= 0, got -1"),
        ({"within": ([0.0, 0.0], [0.1, 0.1])}, "within must be a pair (low, high) of length-3"),
        ({"within": ([0.1, -0.1, -0.1], [0.2, 0.1, 0.1])}, "within must satisfy"),
        ({"within": ([-2.0, -0.1, -0.1], [0.2, 0.1, 0.1])}, "within must satisfy"),
        ({"within": ([-0.1, -0.1, -0.1], [0.1, np.nan, 0.1])}, "within must satisfy"),
        ({"within": "box"}, "within must be a pair (low, high)"),
    ],
)
def test_bad_inputs(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(InputError) as error:
        run(**kwargs)
    assert message in str(error.value)


def test_within_a_box_the_answer_stays_inside_and_is_worse_than_the_open_optimum() -> None:
    """A trust box of radius 0.2 leaves out the optimum (0.5, 0.3, -0.4): the search's answer
    lies inside it, on its edge towards the optimum, better than naive and worse than the
    open search's (the deviation is linear in the action, so the loss is the box's distance)."""
    radius = 0.2
    low, high = np.full(3, -radius), np.full(3, radius)
    boxed, (walker,) = run(within=(low, high), budget_strides=1500)
    open_search, _ = run(budget_strides=1500)
    action = np.asarray(boxed.action)
    assert np.all(action >= low - 1e-12) and np.all(action <= high + 1e-12)
    assert action[0] > radius - 0.03 and action[2] < -radius + 0.03
    assert open_search.rmse_deg + 0.3 < boxed.rmse_deg < boxed.rmse_naive_deg - 0.3
    assert walker.n_strides == boxed.strides_spent


def test_a_bad_box_is_refused_before_any_stride() -> None:
    made: list[QuadraticWalker] = []

    def factory(subject: Any, *, seed: int) -> QuadraticWalker:
        made.append(QuadraticWalker(seed))
        return made[-1]

    with pytest.raises(InputError, match="within must satisfy"):
        best_fixed(None, walker_factory=factory, seed=0, within=([0.1] * 3, [0.2] * 3))
    assert all(walker.n_strides == 0 for walker in made)


@pytest.mark.slow
def test_real_walker_smoke() -> None:
    subject = Subject.from_anthropometry(1.75, 75.0, "male")
    result = best_fixed(subject, seed=0, budget_strides=180, eval_strides=5)
    assert result.strides_spent <= 180
    assert result.final_warmup_strides >= EVAL_WARMUP_STRIDES
    assert result.generations >= 2
    assert set(result.knee) == {"swe"}
    assert np.isfinite(result.rmse_deg) and np.isfinite(result.rmse_naive_deg)


def test_a_setting_on_a_bound_is_reported_with_the_bounds_basis() -> None:
    # An optimum beyond the stiffness cap: the search ends on it, a project bound for swe.
    result, _ = run(walker_kwargs={"optimum": (3.0, 0.3, -0.4)}, budget_strides=3000)
    contacts = {(c["parameter"], c["side"]): c["basis"] for c in result.on_bounds()}
    assert contacts == {("stiffness_nm_per_rad", "high"): "project"}
    assert result.to_dict()["on_bounds"] == result.on_bounds()
    assert "on the high bound of swe stiffness_nm_per_rad" in result.summary()
    inside, _ = run(budget_strides=3000)
    assert inside.on_bounds() == []


def test_the_solution_is_the_better_of_the_mean_and_the_best_candidate() -> None:
    # Noisier strides than the default: the best candidate is a lucky draw, the mean is not.
    result, _ = run(walker_kwargs={"noise_sd_deg": 3.0}, budget_strides=3000)
    assert result.solution in ("mean", "best candidate")
    np.testing.assert_allclose(result.action, OPTIMUM, atol=0.15)
    # A search with no generation has no mean to offer.
    first = run(budget_strides=minimum_budget_strides(("swe",), eval_strides=10))[0]
    assert first.generations >= 2
