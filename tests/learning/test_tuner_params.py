"""Tests of the tuners' estimator contract: parameters are stored as given (``get_params`` and
clones), checked in one line when built, set (``set_params``) and fitted, and what the tuners
use is derived from them into trailing-underscore attributes at the start of tuning."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from kneestudy.gait.targets import normative_knee_deg
from kneestudy.infra.errors import InputError
from kneestudy.learning.tuners import (
    BUILTIN_TUNERS,
    AskTellTuner,
    StrideWalker,
    TunerContext,
    build_tuner,
    resolve_tuner,
)
from kneestudy.learning.tuners.cmaes import CMAESTuner
from tests.learning.fakes import FakeWalker

#: Non-default parameters of every built-in tuner (values of types a protocol does not give,
#: such as ints for floats, so that a conversion in the constructor would show).
GIVEN: dict[str, dict[str, Any]] = {
    "harmonic_q": {"representation": "time", "gamma": 0.6},
    "naive": {"strides_per_setting": 3, "settle_strides": 5, "warmup_strides": 2},
    "fixed": {"action": (0.2, 0, -0.1), "strides_per_setting": 4},
    "best_fixed": {"search_strides": 900, "walker_factory": None},
    "cmaes": {"sigma0": 1, "popsize": 4, "strides_per_setting": 5, "settle_strides": 7},
    "bayesopt": {"n_initial": 2, "kappa": 3, "noise_deg": 1},
    "expert_rules": {"gain": 2, "max_step": 1, "settle_strides": 0},
    "sb3": {"algorithm": "PPO", "algorithm_kwargs": {"n_steps": 40}, "normalize_actions": False},
}


def _context() -> TunerContext:
    return TunerContext(
        phases=["swe"],  # passed on as a tuple by TunerContext.common()
        batch_size=np.int64(20),  # a numpy int: kept as given
        target_deg=normative_knee_deg() + 0.25,  # an array: kept, not copied
        random_state=np.random.SeedSequence(3),
    )


def _build(name: str, params: dict[str, Any] | None = None, **context: Any) -> Any:
    defaults = {"batch_size": 20, "random_state": 3}
    return build_tuner(resolve_tuner(name), params, TunerContext(**{**defaults, **context}))


def test_every_builtin_is_listed_here():
    assert set(GIVEN) == set(BUILTIN_TUNERS)


@pytest.mark.parametrize("name", list(BUILTIN_TUNERS))
def test_get_params_returns_exactly_what_was_passed(name):
    context = _context()
    tuner = build_tuner(resolve_tuner(name), GIVEN[name], context)
    params = tuner.get_params()
    given = {**context.common(), **GIVEN[name]}
    assert params["phases"] == ("swe",)  # the context passes its phases as a tuple
    for key, value in given.items():
        if key != "phases":
            assert params[key] is value, (key, params[key], value)


@pytest.mark.parametrize("name", list(BUILTIN_TUNERS))
def test_a_clone_has_equal_params(name):
    tuner = build_tuner(resolve_tuner(name), GIVEN[name], _context())
    params = tuner.get_params()
    clone = type(tuner)(**params)
    again = clone.get_params()
    assert list(again) == list(params)
    assert all(again[key] is params[key] for key in params)


def test_the_old_rewrite_is_a_derived_attribute():
    tuner = CMAESTuner(strides_per_setting=5, settle_strides=7, batch_size=20, random_state=3)
    assert tuner.get_params()["settle_strides"] == 7
    assert not hasattr(tuner, "settle_strides_")  # derived at the start of tuning
    tuner.fit(FakeWalker(3), 20)
    assert tuner.settle_strides == 7 and tuner.settle_strides_ == 0
    assert {result.settle_strides for _, result in tuner.history} == {0}
    # ... and it tunes exactly as settle_strides=0 does.
    zero = CMAESTuner(strides_per_setting=5, settle_strides=0, batch_size=20, random_state=3)
    zero.fit(FakeWalker(3), 20)
    assert [e["action"].tolist() for e in tuner.stride_log_] == [
        e["action"].tolist() for e in zero.stride_log_
    ]
    assert [r.score_deg for _, r in tuner.history] == [r.score_deg for _, r in zero.history]


@pytest.mark.parametrize(
    ("strides_per_setting", "settle_strides", "derived"),
    [(5, 2, 2), (5, 4, 4), (5, 5, 0), (1, 1, 0), (1, 0, 0), (10, 1, 1)],
)
def test_settle_strides_is_derived_at_the_start_of_tuning(
    strides_per_setting, settle_strides, derived
):
    params = {"strides_per_setting": strides_per_setting, "settle_strides": settle_strides}
    tuner = _build("naive", params)
    tuner.fit(FakeWalker(3), 10)
    assert tuner.settle_strides_ == derived
    assert tuner.get_params()["settle_strides"] == settle_strides


def test_derived_attributes_and_set_params_once_started():
    target = normative_knee_deg() + 1.0
    tuner = _build("expert_rules", {"gain": 2, "strides_per_setting": 5})
    tuner.fit(FakeWalker(3), 10)
    assert tuner.phases_ == ("swe",) and tuner.batch_size_ == 20
    np.testing.assert_array_equal(tuner.target_deg_, normative_knee_deg())
    assert tuner.gain == 2 and isinstance(tuner.gain_, float) and tuner.gain_ == 2.0
    tuner.set_params(target_deg=target, settle_strides=9)
    assert tuner.get_params()["target_deg"] is target
    np.testing.assert_array_equal(tuner.target_deg_, target)
    np.testing.assert_array_equal(tuner.representation_.target_deg, target)
    assert tuner.settle_strides_ == 0  # at once: not below strides_per_setting
    tuner.set_params(strides_per_setting=12)
    assert tuner.settle_strides_ == 9


#: (tuner, parameter, bad value, the message's start).
BAD = [
    ("naive", "batch_size", 0, "must be an integer >= 1, got 0"),
    ("naive", "strides_per_setting", -3, "must be an integer >= 1, got -3"),
    ("naive", "settle_strides", -1, "must be an integer >= 0, got -1"),
    ("naive", "settle_strides", 1.5, "must be an integer >= 0, got 1.5"),
    ("naive", "representation", "freq", "must be 'fourier' or 'time', got 'freq'"),
    ("naive", "n_harmonics", 0, "must be an integer >= 1, got 0"),
    ("naive", "warmup_strides", True, "must be an integer >= 0, got True"),
    ("naive", "target_deg", [1.0, 2.0], "must be 101 finite knee angles"),
    ("naive", "phases", ["xyz"], "has unknown phase(s) ['xyz']"),
    ("naive", "random_state", -1, "must be an integer >= 0, a numpy.random.SeedSequence"),
    ("cmaes", "sigma0", 3, "must be in (0, 1], got 3"),
    ("cmaes", "popsize", 1, "must be an integer >= 2 or null, got 1"),
    ("bayesopt", "n_initial", 0, "must be an integer >= 1, got 0"),
    ("bayesopt", "kappa", 0, "must be a number > 0, got 0"),
    ("bayesopt", "noise_deg", -1.0, "must be a number > 0, got -1.0"),
    ("expert_rules", "gain", 0, "must be a number > 0, got 0"),
    ("expert_rules", "max_step", "big", "must be a number > 0, got 'big'"),
    ("fixed", "action", [0.1], "must be 3 finite numbers (3 per tuned phase ['swe'])"),
    ("fixed", "action", ["a", "b", "c"], "must be 3 finite numbers (3 per tuned phase"),
    ("best_fixed", "search_strides", 600, "must be an integer >= 806"),
    ("sb3", "algorithm", "XYZ", "must be one of SAC, PPO, TD3, A2C, DDPG, got 'XYZ'"),
    ("sb3", "algorithm_kwargs", 3, "must be a mapping of keyword arguments, got 3"),
    ("sb3", "batch_size", 0, "must be an integer >= 1, got 0"),
]


def _refused(call, field: str, message: str) -> InputError:
    with pytest.raises(InputError) as caught:
        call()
    error = caught.value
    assert error.field == field, (error.field, error.message)
    assert error.message.startswith(message), error.message
    assert "\n" not in str(error)
    return error


@pytest.mark.parametrize(("name", "param", "bad", "message"), BAD)
def test_set_params_refuses_a_bad_value_and_keeps_the_old(name, param, bad, message):
    tuner = _build(name, {"search_strides": 900} if name == "best_fixed" else {})
    before = tuner.get_params()
    _refused(lambda: tuner.set_params(**{param: bad}), param, message)
    after = tuner.get_params()
    assert all(after[key] is before[key] for key in before)


@pytest.mark.parametrize(("name", "param", "bad", "message"), BAD)
def test_a_bad_value_is_refused_when_built(name, param, bad, message):
    context = TunerContext(batch_size=20, random_state=3)
    if param in context.common():
        context = TunerContext(**{**context.common(), param: bad})
        params = {}
    else:
        params = {param: bad}
    _refused(lambda: build_tuner(resolve_tuner(name), params, context), f"params.{param}", message)


@pytest.mark.parametrize(
    ("param", "bad", "message"), [(p, b, m) for n, p, b, m in BAD if n in ("naive", "cmaes")]
)
def test_a_bad_value_set_by_hand_is_refused_at_fit_and_evaluate(param, bad, message):
    tuner = _build("cmaes")
    setattr(tuner, param, bad)
    _refused(lambda: tuner.fit(FakeWalker(3), 10), param, message)
    _refused(lambda: tuner.evaluate(FakeWalker(3), 5), param, message)
    assert tuner.stride_log_ == []


def test_several_bad_values_are_refused_together():
    tuner = _build("cmaes")
    _refused(
        lambda: tuner.set_params(batch_size=0, strides_per_setting=-3),
        "batch_size",
        "must be an integer >= 1, got 0",
    )
    assert tuner.batch_size == 20 and tuner.strides_per_setting == 10
    with pytest.raises(InputError, match="unknown parameter"):
        tuner.set_params(sigma=1.0)


def test_a_saved_tuner_keeps_its_params_as_given(tmp_path):
    tuner = CMAESTuner(
        strides_per_setting=5, settle_strides=7, sigma0=1, batch_size=20, random_state=3
    )
    tuner.fit(FakeWalker(3), 40)
    loaded = CMAESTuner.load(tuner.save(tmp_path / "t"))
    assert loaded.get_params()["settle_strides"] == 7 and loaded.settle_strides_ == 0
    assert loaded.get_params()["sigma0"] == 1 and loaded.sigma0_ == 1.0
    np.testing.assert_array_equal(loaded._ask_checked(), tuner._ask_checked())


def test_the_walkers_are_stride_walkers():
    assert isinstance(FakeWalker(1), StrideWalker)
    assert not isinstance(object(), StrideWalker)


class Spread(AskTellTuner):
    """A user tuner that checks its own parameter, stored before ``super().__init__``."""

    def __init__(self, *, spread: float = 0.3, **common: Any) -> None:
        self.spread = spread
        super().__init__(**common)

    def _check_params(self) -> None:
        super()._check_params()
        if not self.spread > 0:
            raise InputError(f"must be > 0, got {self.spread}", field="spread")

    def start(self) -> None:
        pass

    def ask(self) -> np.ndarray:
        return self.naive_action()

    def tell(self, action: np.ndarray, result: Any) -> None:
        pass

    def recommend(self) -> np.ndarray:
        return self.naive_action()


def test_a_user_tuner_extends_the_check():
    _refused(lambda: Spread(spread=-1.0), "spread", "must be > 0")
    _refused(lambda: Spread(batch_size=0), "batch_size", "must be an integer >= 1")
    tuner = Spread(spread=0.5)
    _refused(lambda: tuner.set_params(spread=0.0), "spread", "must be > 0")
    assert tuner.get_params()["spread"] == 0.5
