"""Tests of learning.tuners: every built-in improves a synthetic walker (or, naive and fixed,
leaves it alone), one seed gives one run, saving replays exactly, and the registry refuses bad
names, entry points and parameters with the field they concern."""

from __future__ import annotations

import uuid
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from kneestudy.gait.targets import normative_knee_deg
from kneestudy.infra.errors import InputError
from kneestudy.learning import HarmonicQAgent
from kneestudy.learning.actions import ActionScaling
from kneestudy.learning.tuners import (
    BUILTIN_TUNERS,
    AskTellTuner,
    Tuner,
    TunerContext,
    TunerDiagnostics,
    build_tuner,
    check_params,
    resolve_tuner,
    tuner_parameters,
)
from kneestudy.learning.tuners.base import STRIDE_LOG_KEYS
from kneestudy.learning.tuners.expert_rules import RULES, phase_error_deg
from tests.learning.fakes import FakeWalker

#: Per-sample gait noise of the synthetic walkers, deg (the per-stride RMSE floor).
NOISE_SD_DEG = 0.5


class SignedWalker:
    """A synthetic walker whose terminal swing responds to SWE as a knee does.

    ``curve = target + gain · (c · (u - u*)) · bump + noise``, the bump centred at 92 % of the
    cycle (SD 5 %) and ``c = (-1, +1, +1)``: a stiffer spring extends the knee more, a higher
    set-point flexes it, more damping keeps it flexed. Tracking is perfect (up to noise) on the
    plane ``c · u = c · u*``, so every tuner that drives the terminal-swing error to zero or
    minimises the RMSE improves on naive.
    """

    def __init__(self, seed: int, *, optimum=(0.4, 0.2, -0.3), gain_deg: float = 16.0) -> None:
        self.body = SimpleNamespace(mass_kg=75.0)
        self.scaling = ActionScaling(("swe",), 75.0)
        self.optimum = np.asarray(optimum)
        self.direction = np.array([-1.0, 1.0, 1.0])
        self.gain_deg = gain_deg
        self.target = normative_knee_deg()
        phase = np.linspace(0.0, 1.0, 101)
        self.bump = np.exp(-0.5 * ((phase - 0.92) / 0.05) ** 2)
        self.rng = np.random.default_rng(seed)
        self._start = self.rng.bit_generator.state
        self.n_strides = 0

    def restart(self, *, seed: int | None = None) -> None:
        if seed is None:
            self.rng.bit_generator.state = self._start
        else:
            self.rng = np.random.default_rng(seed)

    def step_stride(self, knee: dict[str, Any] | None = None) -> SimpleNamespace:
        knee = dict(knee or {})
        u = self.scaling.from_knee({"swe": knee.get("swe", self.scaling.naive["swe"])})
        self.n_strides += 1
        deviation = self.gain_deg * float(self.direction @ (u - self.optimum)) * self.bump
        curve = self.target + deviation + self.rng.normal(0.0, NOISE_SD_DEG, 101)
        return SimpleNamespace(
            prosthetic_knee_deg=curve, fell=False, speed_m_s=1.2, duration_s=1.1, diverged=False
        )


class FourPhaseWalker(SignedWalker):
    """A synthetic walker whose every phase moves its own window of the cycle.

    ``curve = target + Σ_p gain · (c · (u_p - u*_p)) · bump_p + noise``, one bump per phase
    (stf 12 %, ste 42 %, swf 66 %, swe 90 % of the cycle, SD 5 %), with ``c = (-1, +1, +1)`` as
    for :class:`SignedWalker`. The analytic optimum is every phase on its plane
    ``c · u_p = c · u*_p``, where the per-stride RMSE is the noise alone.
    """

    PHASES = ("stf", "ste", "swf", "swe")
    CENTRES = (0.12, 0.42, 0.66, 0.90)

    def __init__(self, seed: int, *, gain_deg: float = 12.0) -> None:
        super().__init__(seed, gain_deg=gain_deg)
        self.scaling = ActionScaling(self.PHASES, 75.0)
        # Reachable optima inside every phase's box.
        self.optimum = np.array([0.4, 0.2, -0.3, -0.3, 0.4, 0.2, 0.3, -0.2, 0.3, 0.4, 0.2, -0.3])
        self.direction = np.tile(self.direction, 4)
        phase = np.linspace(0.0, 1.0, 101)
        self.bumps = np.array([np.exp(-0.5 * ((phase - c) / 0.05) ** 2) for c in self.CENTRES])

    def step_stride(self, knee: dict[str, Any] | None = None) -> SimpleNamespace:
        knee = dict(knee or {})
        u = self.scaling.from_knee({p: knee.get(p, self.scaling.naive[p]) for p in self.PHASES})
        self.n_strides += 1
        error = (self.direction * (u - self.optimum)).reshape(4, 3).sum(axis=1)
        curve = self.target + self.gain_deg * error @ self.bumps
        curve = curve + self.rng.normal(0.0, NOISE_SD_DEG, 101)
        return SimpleNamespace(
            prosthetic_knee_deg=curve, fell=False, speed_m_s=1.2, duration_s=1.1, diverged=False
        )


def _rmse(log: list[dict[str, Any]]) -> float:
    return float(np.nanmean([entry["knee_rmse_deg"] for entry in log]))


def _tuner(name: str, params: dict[str, Any] | None = None, **context: Any) -> Any:
    defaults = {"batch_size": 50, "random_state": 11}
    return build_tuner(resolve_tuner(name), params, TunerContext(**{**defaults, **context}))


def _train_and_evaluate(tuner: Any, walker_class: type, strides: int) -> tuple[float, float]:
    """(naive RMSE, tuned RMSE), both evaluated on walkers with the same seed."""
    tuner.fit(walker_class(1), strides)
    tuned = _rmse(tuner.evaluate(walker_class(2), 60))
    naive = _rmse(_tuner("naive").evaluate(walker_class(2), 60))
    return naive, tuned


@pytest.mark.parametrize(
    ("name", "params", "strides"),
    [
        ("cmaes", {}, 1200),
        ("bayesopt", {"n_initial": 4}, 400),
        ("expert_rules", {}, 400),
        ("harmonic_q", {}, 1500),
    ],
)
def test_each_learning_tuner_improves_a_synthetic_walker(name, params, strides):
    pytest.importorskip("bayes_opt") if name == "bayesopt" else None
    naive, tuned = _train_and_evaluate(_tuner(name, params), SignedWalker, strides)
    # Naive sits 12·|c·u*| ≈ 10 deg off in terminal swing (RMSE ≈ 3 deg); the floor is the noise.
    assert naive > 2.0
    assert tuned < naive - 0.5 * (naive - NOISE_SD_DEG), (naive, tuned)


@pytest.mark.parametrize(("name", "strides"), [("harmonic_q", 3000), ("cmaes", 3000)])
def test_a_learner_tunes_all_four_phases_to_the_optimums_neighbourhood(name, strides):
    tuner = _tuner(name, phases=FourPhaseWalker.PHASES)
    naive, tuned = _train_and_evaluate(tuner, FourPhaseWalker, strides)
    # Naive is off in every phase's window (RMSE ≈ 4 deg); at the optimum only the noise is left.
    assert naive > 3.0
    assert tuned < NOISE_SD_DEG + 0.25 * (naive - NOISE_SD_DEG), (naive, tuned)
    assert len(tuner.stride_log_[-1]["action"]) == 12


def test_best_fixed_finds_the_synthetic_optimum():
    with pytest.raises(InputError, match="must be an integer >= 806") as caught:
        _tuner("best_fixed", {"search_strides": 600})
    assert caught.value.field == "params.search_strides"
    tuner = _tuner("best_fixed", {"search_strides": 1500})
    tuner.walker_factory = lambda subject, *, seed: SignedWalker(seed)
    naive, tuned = _train_and_evaluate(tuner, SignedWalker, 50)
    assert tuned < NOISE_SD_DEG + 0.3 < naive
    assert tuner.diagnostics().converged
    assert tuner.diagnostics().details["generations"] >= 2


@pytest.mark.parametrize("name", ["naive", "fixed"])
def test_naive_and_fixed_leave_the_walker_alone(name):
    tuner = _tuner(name)
    tuner.fit(SignedWalker(1), 100)
    assert all(np.array_equal(entry["action"], np.zeros(3)) for entry in tuner.stride_log_)
    assert _rmse(tuner.evaluate(SignedWalker(2), 30)) == _rmse(
        _tuner("naive").evaluate(SignedWalker(2), 30)
    )


def test_fixed_walks_the_given_setting_and_refuses_one_outside_the_box():
    tuner = _tuner("fixed", {"action": [0.5, 0.2, -0.3]})
    tuner.fit(SignedWalker(1), 20)
    np.testing.assert_allclose(tuner.stride_log_[-1]["action"], [0.5, 0.2, -0.3])
    with pytest.raises(InputError, match="outside"):
        _tuner("fixed", {"action": [5.0, 0.0, 0.0]}).fit(SignedWalker(1), 10)
    with pytest.raises(InputError, match="3 finite numbers"):
        _tuner("fixed", {"action": [0.1]})


@pytest.mark.parametrize("name", ["cmaes", "expert_rules", "naive"])
def test_one_seed_one_run_and_the_agreed_log_shape(name):
    logs = []
    for _ in range(2):
        tuner = _tuner(name)
        tuner.fit(FakeWalker(3), 120)
        logs.append([e["knee_rmse_deg"] for e in tuner.stride_log_])
        assert set(tuner.stride_log_[0]) == set(STRIDE_LOG_KEYS)
        assert len(tuner.iteration_log_) == 120 // 50 + 1
        assert tuner.iteration_log_[-1]["strides_seen"] == 120
        diagnostics = tuner.diagnostics()
        assert isinstance(diagnostics, TunerDiagnostics)
        assert diagnostics.strides == 120 and diagnostics.iterations == 3
    assert logs[0] == logs[1]


def test_cmaes_seeds_change_its_search():
    first, other = _tuner("cmaes"), _tuner("cmaes", random_state=12)
    first.fit(FakeWalker(3), 100)
    other.fit(FakeWalker(3), 100)
    assert first.stride_log_[30]["action"].tolist() != other.stride_log_[30]["action"].tolist()


@pytest.mark.parametrize("name", ["cmaes", "expert_rules", "bayesopt"])
def test_a_saved_tuner_replays_to_the_same_next_setting(name, tmp_path):
    pytest.importorskip("bayes_opt") if name == "bayesopt" else None
    tuner = _tuner(name, {"n_initial": 2} if name == "bayesopt" else {})
    tuner.fit(FakeWalker(3), 100)
    path = tuner.save(tmp_path / "tuner")
    assert path.suffix == ".json" and b"pickle" not in path.read_bytes()
    loaded = type(tuner).load(path)
    assert len(loaded.history) == len(tuner.history) == 10
    np.testing.assert_array_equal(loaded.recommend(), tuner.recommend())
    np.testing.assert_array_equal(loaded._ask_checked(), tuner._ask_checked())


@pytest.mark.parametrize("name", ["cmaes", "expert_rules"])
def test_a_tuner_saved_after_a_target_change_replays_each_result_on_its_own_target(name, tmp_path):
    """Each told result is replayed against the target it was scored on, not the final one
    (expert_rules' next setting follows the error against the target: it used to fail with
    "replays differently")."""
    tuner = _tuner(name)
    tuner.fit(FakeWalker(3), 50)
    tuner.set_params(target_deg=normative_knee_deg() + 3.0)
    tuner.fit(FakeWalker(3), 50)
    loaded = type(tuner).load(tuner.save(tmp_path / "tuner"))
    assert len(loaded.history) == len(tuner.history) == 10
    np.testing.assert_array_equal(loaded._ask_checked(), tuner._ask_checked())
    for (_, mine), (_, theirs) in zip(loaded.history, tuner.history, strict=True):
        np.testing.assert_array_equal(mine.target_deg, theirs.target_deg)


def test_every_builtin_is_a_tuner():
    for name in BUILTIN_TUNERS:
        if name == "sb3":
            continue
        assert isinstance(
            _tuner(name, {"search_strides": 1500} if name == "best_fixed" else {}), Tuner
        )
    assert issubclass(resolve_tuner("harmonic_q"), HarmonicQAgent)


def test_expert_rules_errors_read_the_right_window():
    target = normative_knee_deg()
    flexed = target.copy()
    flexed[55:86] += 4.0
    assert phase_error_deg(flexed, target, "swf") == pytest.approx(4.0)
    assert phase_error_deg(flexed, target, "swe") == pytest.approx(1.0 / 16.0 * 4.0)
    assert set(RULES) == {"stf", "ste", "swf", "swe"}


# ------------------------------------------------------------------------------- the registry
def test_an_unknown_name_suggests_the_closest():
    with pytest.raises(InputError, match="did you mean 'cmaes'") as caught:
        resolve_tuner("cmaess")
    assert caught.value.field == "name"


@pytest.mark.parametrize(
    ("entry_point", "message"),
    [
        ("no_such_module_xyz:Tuner", "no module named 'no_such_module_xyz'"),
        ("tests.learning.test_tuners:Missing", "has no attribute 'Missing'"),
        ("tests.learning.test_tuners:SignedWalker", "is not a tuner: it lacks fit, evaluate"),
        ("tests.learning.test_tuners:NOISE_SD_DEG", "is not a tuner: it is not a class"),
        ("just_a_module", "must be 'package.module:ClassName'"),
    ],
)
def test_bad_entry_points_name_what_is_wrong(entry_point, message):
    with pytest.raises(InputError, match=message) as caught:
        resolve_tuner(entry_point=entry_point)
    assert caught.value.field == "entry_point"


def test_name_and_entry_point_exclude_each_other():
    with pytest.raises(InputError, match="not both"):
        resolve_tuner("cmaes", "tests.learning.test_tuners:RandomSearch")


class RandomSearch(AskTellTuner):
    """A user tuner: random steps around the best setting so far."""

    def __init__(self, *, spread: float = 0.3, **common: Any) -> None:
        super().__init__(**common)
        if spread <= 0:
            raise InputError(f"must be > 0, got {spread}", field="spread")
        self.spread = spread

    def start(self) -> None:
        self.best, self.best_score = self.naive_action(), float("inf")

    def ask(self) -> np.ndarray:
        return self.clip(self.best + self.rng.normal(0.0, self.spread, self.best.shape))

    def tell(self, action: np.ndarray, result: Any) -> None:
        if result.score_deg < self.best_score:
            self.best, self.best_score = action, result.score_deg

    def recommend(self) -> np.ndarray:
        return self.best


def test_params_are_checked_by_name_and_by_value():
    cls = resolve_tuner(entry_point="tests.learning.test_tuners:RandomSearch")
    assert "spread" in tuner_parameters(cls) and "phases" not in tuner_parameters(cls)
    check_params(cls, {"spread": 0.2, "strides_per_setting": 5})
    with pytest.raises(InputError, match="did you mean 'spread'") as caught:
        check_params(cls, {"spraed": 0.2})
    assert caught.value.field == "params.spraed"
    with pytest.raises(InputError, match="must be > 0") as caught:
        check_params(cls, {"spread": -1.0})
    assert caught.value.field == "params.spread"
    with pytest.raises(InputError, match="set by the protocol") as caught:
        check_params(cls, {"phases": ["swf"]})
    assert caught.value.field == "params.phases"
    with pytest.raises(InputError, match="is not a parameter of tuner HarmonicQAgent"):
        check_params(resolve_tuner("harmonic_q"), {"sigma0": 0.3})
    check_params(resolve_tuner("harmonic_q"), {"representation": "time"})


def test_a_user_tuner_learns():
    tuner = build_tuner(RandomSearch, {"spread": 0.3}, TunerContext(batch_size=50, random_state=4))
    naive, tuned = _train_and_evaluate(tuner, SignedWalker, 600)
    assert tuned < naive - 1.0


def test_sb3_learns_in_the_agreed_shape_and_repeats_on_the_cpu():
    pytest.importorskip("stable_baselines3")
    params = {"algorithm": "SAC", "algorithm_kwargs": {"learning_starts": 50}}
    check_params(resolve_tuner("sb3"), params)
    logs = []
    for _ in range(2):
        tuner = _tuner("sb3", params)
        for _ in range(4):
            tuner.fit(SignedWalker(1), 50)
        assert set(tuner.stride_log_[0]) == set(STRIDE_LOG_KEYS)
        assert tuner.diagnostics().strides == 200 and len(tuner.iteration_log_) == 4
        evaluation = tuner.evaluate(SignedWalker(2), 20)
        assert not any(entry["exploring"] for entry in evaluation)
        logs.append([entry["knee_rmse_deg"] for entry in tuner.stride_log_ + evaluation])
    assert logs[0] == logs[1]


def test_sb3_leaves_no_log_folders_behind(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    # SB3 makes its default log folders under SB3_LOGDIR, else the temporary directory.
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3"))
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    params = {"algorithm": "SAC", "algorithm_kwargs": {"learning_starts": 20}}
    tuner = _tuner("sb3", params)
    for _ in range(2):
        tuner.fit(SignedWalker(1), 25)
    assert list(tmp_path.iterdir()) == []


def test_sb3_without_the_extra_names_it(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_sb3(name, *args, **kwargs):
        if name.startswith("stable_baselines3"):
            raise ModuleNotFoundError("No module named 'stable_baselines3'", name=name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_sb3)
    with pytest.raises(InputError, match=r"pip install 'kneestudy\[sb3\]'") as caught:
        check_params(resolve_tuner("sb3"), {})
    assert caught.value.field == "name"


def test_a_loaded_tuner_reseeds_and_takes_a_new_target(tmp_path):
    tuner = _tuner("cmaes")
    tuner.fit(FakeWalker(3), 140)  # two whole generations of 7 settings: the next ask draws
    path = tuner.save(tmp_path / "t.json")
    same, other = type(tuner).load(path), type(tuner).load(path).reseed(99)
    assert same._ask_checked().tolist() == tuner._ask_checked().tolist()
    assert other._ask_checked().tolist() != same._ask_checked().tolist()
    shifted = normative_knee_deg() + 1.0
    other.set_params(target_deg=shifted)
    np.testing.assert_array_equal(other.representation_.target_deg, shifted)
    with pytest.raises(InputError, match="unknown parameter"):
        other.set_params(sigma=1.0)


def test_an_on_policy_sb3_rollout_is_one_batch():
    tuner = _tuner("sb3", {"algorithm": "PPO"})
    assert tuner._algorithm_kwargs() == {"n_steps": 50, "batch_size": 50}
    assert _tuner(
        "sb3", {"algorithm": "PPO", "algorithm_kwargs": {"n_steps": 200}}
    )._algorithm_kwargs() == {
        "n_steps": 200,
        "batch_size": 50,
    }


def test_a_tuner_module_beside_another_protocol_is_its_own(tmp_path):
    """Two folders with a module of the same name: each resolves to its own folder's class, not
    to the one an earlier resolution left in ``sys.modules``."""
    name = f"beside_{uuid.uuid4().hex[:8]}"
    for label in (1, 2):
        (tmp_path / str(label)).mkdir()
        (tmp_path / str(label) / f"{name}.py").write_text(
            "from kneestudy.learning.tuners import AskTellTuner\n\n\n"
            f"class T(AskTellTuner):\n    LABEL = {label}\n"
            "    def start(self): pass\n"
            "    def ask(self): return self.naive_action()\n"
            "    def tell(self, action, result): pass\n"
            "    def recommend(self): return self.naive_action()\n",
            encoding="utf-8",
        )
    first = resolve_tuner(entry_point=f"{name}:T", search_path=tmp_path / "1")
    second = resolve_tuner(entry_point=f"{name}:T", search_path=tmp_path / "2")
    assert (first.LABEL, second.LABEL) == (1, 2)
