"""Tests of learning/agent.py: the online HarmonicQAgent on a fake and on the MuJoCo walker."""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest

from kneestudy.cohort import Subject
from kneestudy.gait import PHASES, KneeImpedance, Walker
from kneestudy.infra.errors import InputError
from kneestudy.learning.agent import (
    ITERATION_LOG_KEYS,
    STRIDE_LOG_KEYS,
    HarmonicQAgent,
    iterations_to_convergence,
)
from kneestudy.learning.qfunction import naive_q_matrix
from kneestudy.learning.representation import StrideRepresentation

from .fakes import FakeWalker, bumps


@pytest.fixture(scope="module")
def subject() -> Subject:
    return Subject.from_anthropometry(1.75, 75.0, "male")


def mean_rmse(log):
    return float(np.mean([e["knee_rmse_deg"] for e in log if not e["fell"]]))


# --------------------------------------------------------------------------------------------------
# The naive start
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("representation", "phases"),
    [("fourier", ("swe",)), ("time", ("swe",)), ("fourier", PHASES), ("time", ("swf", "swe"))],
)
def test_initial_agent_is_greedy_at_zero(representation, phases):
    agent = HarmonicQAgent(representation, phases=phases)
    rep = StrideRepresentation(representation, action_dim=3 * len(phases))
    states = np.random.default_rng(0).normal(0.0, 2.0, (50, rep.state_dim))
    np.testing.assert_array_equal(agent.act(states), np.zeros((50, 3 * len(phases))))
    # The naive controller is what it walks, and its Q is naive_q_matrix.
    walker = FakeWalker(0)
    log = agent.evaluate(walker, 3)
    assert all(np.array_equal(e["action"], np.zeros(3 * len(phases))) for e in log)
    h0 = naive_q_matrix(rep.state_cost_matrix, rep.r_u_matrix, gamma=0.7)
    np.testing.assert_allclose(agent._model().q_matrix(), h0, atol=1e-15)


def test_knee_for_needs_a_walker_then_maps_the_action():
    agent = HarmonicQAgent()
    with pytest.raises(RuntimeError, match="needs the user's body mass"):
        agent.knee_for(np.zeros(3))
    agent.evaluate(FakeWalker(0, mass_kg=90.0), 1)
    knee = agent.knee_for(np.array([1.0, 0.0, 0.0]))
    assert set(knee) == {"swe"}
    assert knee["swe"].stiffness_nm_per_rad == pytest.approx(2 * 15.899 * 90 / 60)


# --------------------------------------------------------------------------------------------------
# Learning a known optimum
# --------------------------------------------------------------------------------------------------


def fake_optimum(walker: FakeWalker, gamma: float = 0.7, r_u: float = 0.01) -> np.ndarray:
    """The exact optimal action of the fake walker without carry-over, Fourier representation.

    ``s⁺ = A (u - u*) + w`` does not depend on ``s``, so ``Q*(s, u) = sᵀSs + uᵀRu +
    γ (u - u*)ᵀ AᵀSA (u - u*) + const`` and ``u_opt = (R + γ M)⁻¹ γ M u*`` with ``M = AᵀSA``.
    """
    rep = StrideRepresentation("fourier", action_dim=3, r_u=r_u)
    a = np.stack([rep.state(walker.target + walker.gain_deg * b) for b in bumps()], axis=1)
    m = a.T @ rep.state_cost_matrix @ a
    return np.linalg.solve(rep.r_u_matrix + gamma * m, gamma * m @ walker.optimum)


def test_fourier_agent_approaches_the_known_optimum():
    walker = FakeWalker(0)
    u_opt = fake_optimum(walker)
    agent = HarmonicQAgent("fourier", random_state=1).fit(walker, 1000)
    greedy = agent.act(np.array([e["state"] for e in agent.stride_log_[-100:]]))
    # From u = 0 (error |u_opt| = 0.63) to within a quarter of that on average and 40 % in every
    # recent state. The prior toward the naive Q (PRIOR_STRENGTH) is what keeps it from closer:
    # it fades as 1/K (see the slow test below).
    size = np.linalg.norm(u_opt)
    assert np.linalg.norm(greedy.mean(axis=0) - u_opt) < 0.25 * size
    assert np.max(np.linalg.norm(greedy - u_opt, axis=1)) < 0.4 * size
    naive = HarmonicQAgent("fourier").evaluate(FakeWalker(5), 50)
    learned = agent.evaluate(FakeWalker(5), 50)
    assert mean_rmse(learned) < 0.5 * mean_rmse(naive)
    # The learned Q explains held-out transitions better than "no control" does (≈ 20 % here,
    # ≈ 60 % after 3000 strides: see the slow test below).
    assert agent.delta_be_pct_ > 10.0


@pytest.mark.slow
def test_fourier_agent_converges_to_the_known_optimum():
    walker = FakeWalker(0)
    u_opt = fake_optimum(walker)
    agent = HarmonicQAgent("fourier", random_state=1).fit(walker, 3000)
    greedy = agent.act(np.array([e["state"] for e in agent.stride_log_[-100:]]))
    assert np.linalg.norm(greedy.mean(axis=0) - u_opt) < 0.1 * np.linalg.norm(u_opt)
    assert agent.delta_be_pct_ > 50.0


def test_time_agent_improves_tracking():
    agent = HarmonicQAgent("time", random_state=2).fit(FakeWalker(1), 600)
    naive = HarmonicQAgent("time").evaluate(FakeWalker(6), 50)
    learned = agent.evaluate(FakeWalker(6), 50)
    assert mean_rmse(learned) < 0.6 * mean_rmse(naive)


# --------------------------------------------------------------------------------------------------
# Logs, bookkeeping, falls
# --------------------------------------------------------------------------------------------------


def test_logs_and_bellman_bookkeeping():
    agent = HarmonicQAgent("fourier", batch_size=50, random_state=3).fit(FakeWalker(2), 120)
    assert [row["strides_seen"] for row in agent.iteration_log_] == [50, 100, 120]
    assert agent.n_iterations_ == 3 and agent.n_strides_seen_ == 120
    assert all(set(row) == set(ITERATION_LOG_KEYS) for row in agent.iteration_log_)
    assert all(set(e) == set(STRIDE_LOG_KEYS) for e in agent.stride_log_)
    assert [e["stride"] for e in agent.stride_log_] == list(range(120))
    assert all(e["exploring"] for e in agent.stride_log_)
    entry = agent.stride_log_[7]
    assert entry["state"].shape == (13,) and entry["curve_deg"].shape == (101,)
    assert set(entry["knee"]) == set(PHASES)
    assert all(isinstance(v, KneeImpedance) for v in entry["knee"].values())
    assert entry["speed_m_s"] == 1.2 and entry["duration_s"] == 1.1

    # The BEs of eq. (18) recomputed from the dataset: initial weights on the first batch, final
    # weights on the final data.
    initial = agent._new_q(agent.representation_, agent._low, agent._high)
    data = agent._data
    first = slice(0, 50)
    be_i = initial.bellman_error(
        data["states"][first],
        data["actions"][first],
        data["costs"][first],
        data["next_states"][first],
        terminal=data["terminal"][first],
    )
    assert agent.be_initial_ == pytest.approx(be_i, rel=1e-12)
    args = (data["states"], data["actions"], data["costs"], data["next_states"])
    be_f = agent.q_.bellman_error(*args, terminal=data["terminal"])
    assert agent.be_final_ == pytest.approx(be_f, rel=1e-9)
    assert agent.delta_be_paper_pct_ == pytest.approx(100 * (be_i - be_f) / be_i, rel=1e-9)
    # The held-out metric: none at the first iteration (nothing learned from yet), then the batch
    # scored before it is learned from, against the no-control baseline.
    first_row, *rows = agent.iteration_log_
    assert np.isnan(first_row["delta_be_pct"]) and np.isnan(first_row["bellman_error_heldout"])
    for row in rows:
        be_nc, be_h = row["bellman_error_no_control_heldout"], row["bellman_error_heldout"]
        assert row["delta_be_pct"] == pytest.approx(100 * (be_nc - be_h) / be_nc, rel=1e-12)
    # The headline pools the scored batches (here the last two, of 50 and 20 transitions).
    weights = np.array([50.0, 20.0])
    be_h = weights @ [r["bellman_error_heldout"] for r in rows] / 70
    be_nc = weights @ [r["bellman_error_no_control_heldout"] for r in rows] / 70
    assert (agent.be_heldout_, agent.be_no_control_heldout_) == pytest.approx((be_h, be_nc))
    assert agent.delta_be_pct_ == pytest.approx(100 * (be_nc - be_h) / be_nc)
    # Costs are eq. (9) of the state the action was chosen in.
    s, u = data["states"][10], data["actions"][10]
    assert data["costs"][10] == pytest.approx(agent.representation_.cost(s, u))
    np.testing.assert_array_equal(data["next_states"][10], agent.stride_log_[10]["state"])
    np.testing.assert_array_equal(data["states"][11], agent.stride_log_[10]["state"])


def test_iterations_to_convergence():
    assert iterations_to_convergence([]) == 0
    assert iterations_to_convergence([1.0]) == 1
    assert iterations_to_convergence([5.0, 2.0, 1.03, 0.97, 1.0]) == 3
    assert iterations_to_convergence([5.0, 1.0, 1.0, 2.0, 1.0]) == 5


def test_falls_end_the_transition_and_are_followed_by_naive_warm_up():
    walker = FakeWalker(3, fall_every=10)
    agent = HarmonicQAgent("fourier", batch_size=40, warmup_strides=3, fall_cost=25.0)
    agent.set_params(random_state=4).fit(walker, 80)
    fell = [e for e in agent.stride_log_ if e["fell"]]
    assert len(fell) == agent.n_falls_ >= 5
    for entry in fell:
        assert entry["cost"] == 25.0
        assert np.isnan(entry["knee_rmse_deg"]) and np.all(np.isnan(entry["state"]))
    terminal = agent._data["terminal"]
    assert terminal.sum() == len(fell)
    np.testing.assert_array_equal(agent._data["costs"][terminal], 25.0)
    # Warm-ups: 3 naive strides at the start and after every fall; a warm-up stride may fall too,
    # which restarts the count. None of them is learned from or logged.
    assert walker.n_strides == 80 + agent.n_warmup_strides_
    assert walker.naive_strides == agent.n_warmup_strides_ >= 3 * (1 + len(fell))
    assert len(agent.stride_log_) == len(agent._data["costs"]) == 80
    # The terminal target is the cost itself: the TD residual there is Q(s, u) - fall_cost.
    q = agent.q_
    states, actions = agent._data["states"][terminal], agent._data["actions"][terminal]
    residual = q.td_residuals(
        states,
        actions,
        agent._data["costs"][terminal],
        agent._data["next_states"][terminal],
        terminal=terminal[terminal],
    )
    np.testing.assert_allclose(residual, q.value(states, actions) - 25.0)


def test_walker_that_cannot_walk_naively_raises():
    with pytest.raises(RuntimeError, match="cannot walk with the naive controller"):
        HarmonicQAgent().fit(FakeWalker(0, fall_every=1), 10)


# --------------------------------------------------------------------------------------------------
# Determinism, continuation, evaluation
# --------------------------------------------------------------------------------------------------


def test_same_seeds_same_run_and_a_second_fit_continues():
    one = HarmonicQAgent(batch_size=30, random_state=7).fit(FakeWalker(1), 60)
    two = HarmonicQAgent(batch_size=30, random_state=7)
    walker = FakeWalker(1)
    two.fit(walker, 30).fit(walker, 30)
    np.testing.assert_array_equal(one.q_.weights_, two.q_.weights_)
    actions = [e["action"] for e in one.stride_log_]
    np.testing.assert_array_equal(actions, [e["action"] for e in two.stride_log_])
    other = HarmonicQAgent(batch_size=30, random_state=8).fit(FakeWalker(1), 60)
    assert not np.array_equal(one.q_.weights_, other.q_.weights_)
    # A SeedSequence works the same and is not consumed.
    sequence = np.random.SeedSequence(7)
    three = HarmonicQAgent(batch_size=30, random_state=sequence).fit(FakeWalker(1), 60)
    np.testing.assert_array_equal(one.q_.weights_, three.q_.weights_)
    assert sequence.n_children_spawned == 0


def test_evaluate_is_greedy_learns_nothing_and_uses_common_random_numbers():
    agent = HarmonicQAgent(batch_size=50, random_state=1).fit(FakeWalker(0), 100)
    weights = agent.q_.weights_.copy()
    rng_state = agent._rng.bit_generator.state
    log = agent.evaluate(FakeWalker(9), 20)
    assert [e["stride"] for e in log] == list(range(20))
    assert all(set(e) == set(STRIDE_LOG_KEYS) and not e["exploring"] for e in log)
    np.testing.assert_array_equal(agent.q_.weights_, weights)
    assert agent._rng.bit_generator.state == rng_state
    assert len(agent.stride_log_) == 100
    for before, after in itertools.pairwise(log):  # greedy in the previous stride's state
        np.testing.assert_array_equal(after["action"], agent.act(before["state"]))
    again = agent.evaluate(FakeWalker(9), 20)
    for a, b in zip(log, again, strict=True):
        np.testing.assert_array_equal(a["curve_deg"], b["curve_deg"])


def test_save_load_gives_identical_actions_and_warm_start_continues(tmp_path):
    agent = HarmonicQAgent("time", batch_size=40, phases=("swf", "swe"), random_state=5)
    agent.fit(FakeWalker(4), 80)
    path = agent.save(tmp_path / "agent")
    assert path.name == "agent.npz"
    loaded = HarmonicQAgent.load(path)
    states = np.random.default_rng(1).normal(0.0, 1.0, (30, 8))
    np.testing.assert_array_equal(loaded.act(states), agent.act(states))
    u = agent.act(states[0])
    assert loaded.knee_for(u) == agent.knee_for(u)
    assert loaded.get_params()["phases"] == ("swf", "swe")
    np.testing.assert_equal(loaded.iteration_log_, agent.iteration_log_)  # NaN == NaN
    for a, b in zip(agent.stride_log_, loaded.stride_log_, strict=True):
        assert a["knee"] == b["knee"]
        np.testing.assert_array_equal(a["curve_deg"], b["curve_deg"])
        assert a["cost"] == b["cost"] and a["fell"] == b["fell"]
    for name in ("be_initial_", "be_final_", "delta_be_pct_", "n_strides_seen_"):
        assert getattr(loaded, name) == getattr(agent, name)

    # warm_start: fitting continues from the saved learner (weights, data, logs, exploration).
    resumed = HarmonicQAgent.load(path, warm_start=True)
    assert resumed._rng.bit_generator.state == agent._rng.bit_generator.state
    resumed.fit(FakeWalker(5), 40)
    assert resumed.n_iterations_ == 3 and resumed.n_strides_seen_ == 120
    assert len(resumed._data["costs"]) == 120
    assert resumed.be_initial_ == agent.be_initial_
    # Without it, fitting a loaded agent starts from the naive weights.
    fresh = HarmonicQAgent.load(path).fit(FakeWalker(5), 40)
    assert fresh.n_iterations_ == 1 and len(fresh.stride_log_) == 40


def test_load_can_reseed_the_exploration_noise(tmp_path):
    """Agents loaded from one file explore alike unless ``random_state`` reseeds them."""
    pretrained = HarmonicQAgent(batch_size=30, random_state=3).fit(FakeWalker(2), 60)
    path = pretrained.save(tmp_path / "pretrained")
    runs = {}
    for name, seed in (("a", 11), ("a_again", 11), ("b", 12), ("saved_1", None), ("saved_2", None)):
        agent = HarmonicQAgent.load(path, warm_start=True, random_state=seed)
        if seed is not None:
            assert agent.random_state == seed
        runs[name] = agent.fit(FakeWalker(5), 30)  # the same walker noise for every run
    # Without reseeding, two continuations (e.g. two subjects) draw the same noise.
    first = [np.array(e["action"]) for e in runs["saved_1"].stride_log_[60:]]
    np.testing.assert_array_equal(first, [e["action"] for e in runs["saved_2"].stride_log_[60:]])
    # Different seeds explore differently; the same seed reproduces the run exactly.
    a, b = runs["a"].stride_log_[60:], runs["b"].stride_log_[60:]
    assert not np.allclose([e["action"] for e in a], [e["action"] for e in b])
    np.testing.assert_array_equal(
        [e["action"] for e in a], [e["action"] for e in runs["a_again"].stride_log_[60:]]
    )
    np.testing.assert_array_equal(runs["a"].q_.weights_, runs["a_again"].q_.weights_)
    # A reseeded agent draws what a fresh agent with that random_state draws.
    fresh = HarmonicQAgent(batch_size=30, random_state=11)
    fresh._reset()
    reseeded = HarmonicQAgent.load(path, random_state=11)
    np.testing.assert_array_equal(fresh._rng.normal(size=8), reseeded._rng.normal(size=8))
    # A SeedSequence is accepted and not consumed; bad seeds are refused.
    sequence = np.random.SeedSequence(11)
    by_sequence = HarmonicQAgent.load(path, random_state=sequence)
    assert by_sequence._rng.bit_generator.state == fresh_state(11)
    assert sequence.n_children_spawned == 0
    for bad in (-1, 1.5, True, "1"):
        with pytest.raises(InputError, match="random_state must be an integer >= 0"):
            HarmonicQAgent.load(path, random_state=bad)
    # The reseed survives a save/load round trip.
    again = HarmonicQAgent.load(runs["a"].save(tmp_path / "a"))
    assert again.random_state == 11
    assert again._rng.bit_generator.state == runs["a"]._rng.bit_generator.state


def fresh_state(seed):
    agent = HarmonicQAgent(random_state=seed)
    agent._reset()
    return agent._rng.bit_generator.state


def test_load_refuses_other_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        HarmonicQAgent.load(tmp_path / "missing.npz")
    bogus = tmp_path / "bogus.npz"
    np.savez(bogus, metadata=np.array('{"type": "Other"}'))
    with pytest.raises(InputError, match="is not a HarmonicQAgent file"):
        HarmonicQAgent.load(bogus)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"representation": "wavelet"}, "representation must be one of"),
        ({"phases": ("swx",)}, "unknown phase"),
        ({"batch_size": 0}, "batch_size must be a positive integer"),
        ({"target_samples": 50}, "target_samples must be >= batch_size = 100"),
        ({"gamma": 1.0}, r"gamma must lie in \[0, 1\)"),
        ({"exploration_sd": -0.1}, "exploration_sd must be a finite number >= 0"),
        ({"action_bounds": ([-2, 0, 0], [1, 1, 1])}, "action_bounds must satisfy"),
        ({"action_bounds": ([0, 0], [1, 1])}, "length-3 sequences"),
    ],
)
def test_bad_parameters(params, message):
    with pytest.raises(InputError, match=message):
        HarmonicQAgent(**params).fit(FakeWalker(0), 10)


def test_tighter_action_bounds_are_respected():
    agent = HarmonicQAgent(action_bounds=([-0.1, -0.1, -0.1], [0.1, 0.1, 0.1]), random_state=0)
    agent.fit(FakeWalker(0), 100)
    actions = np.array([e["action"] for e in agent.stride_log_])
    assert np.all(np.abs(actions) <= 0.1 + 1e-12) and np.any(np.abs(actions) > 0.09)


# --------------------------------------------------------------------------------------------------
# On the MuJoCo walker
# --------------------------------------------------------------------------------------------------


def test_short_fit_on_the_walker(subject):
    walker = Walker(subject, seed=11)
    agent = HarmonicQAgent("fourier", batch_size=15, warmup_strides=2, random_state=0)
    agent.fit(walker, 30)
    assert len(agent.stride_log_) == 30 and agent.n_iterations_ == 2
    standing = [e for e in agent.stride_log_ if not e["fell"]]
    assert standing, "the default subject should walk"
    for e in standing:
        assert 5.0 < e["knee_rmse_deg"] < 40.0
        assert 0.3 < e["speed_m_s"] < 2.5 and 0.6 < e["duration_s"] < 2.0
    assert np.isfinite(agent.be_final_) and agent.be_initial_ > 0
    u = agent.act(agent.stride_log_[-1]["state"])
    assert agent.knee_for(u)["swe"] == agent.scaling_.to_knee(u)["swe"]


def old_metadata(arrays):
    """An agent file's metadata as formats 1-3 held it: NaN floats in place, no nonfinite list."""
    import json

    from kneestudy.infra import jsontext

    metadata = json.loads(str(arrays["metadata"]))
    return jsontext.restore_nonfinite(metadata, metadata.pop("nonfinite"))


def saved_agent(tmp_path, strides=40, **params):
    """A fitted agent on the fake walker and the arrays of the file it saved."""
    agent = HarmonicQAgent(**{"batch_size": 40, "random_state": 5, **params})
    agent.fit(FakeWalker(4), strides)
    with np.load(agent.save(tmp_path / "agent.npz")) as archive:
        return agent, {key: archive[key] for key in archive.files}


def write_arrays(path, arrays):
    np.savez_compressed(path, **arrays)
    return path


def test_agent_files_hold_strict_json_and_restore_their_nans(tmp_path):
    """One batch: the held-out ΔBE is NaN; the file says null and lists it, loading restores it."""
    import json

    agent = HarmonicQAgent("fourier", batch_size=40, random_state=5)
    agent.fit(FakeWalker(4), 40)
    assert np.isnan(agent.delta_be_pct_)
    path = agent.save(tmp_path / "agent.npz")
    with np.load(path) as archive:
        text = str(archive["metadata"])
    assert "NaN" not in text and "Infinity" not in text
    assert ["fitted", "delta_be_pct", "nan"] in json.loads(text)["nonfinite"]
    loaded = HarmonicQAgent.load(path)
    assert np.isnan(loaded.delta_be_pct_)
    for mine, theirs in zip(loaded.iteration_log_, agent.iteration_log_, strict=True):
        np.testing.assert_equal(mine, theirs)  # NaN where NaN was


def test_a_strict_agent_file_with_a_nan_token_is_refused_in_one_line(tmp_path):
    _, arrays = saved_agent(tmp_path)
    arrays["metadata"] = np.array(str(arrays["metadata"]).replace('"gamma":', '"gamma": NaN, "g":'))
    bad = write_arrays(tmp_path / "bad.npz", arrays)
    with pytest.raises(InputError, match=r"is not a HarmonicQAgent file .*NaN") as error:
        HarmonicQAgent.load(bad)
    assert "\n" not in str(error.value)


def test_a_format_3_file_with_nan_tokens_still_loads(tmp_path):
    import json

    agent, arrays = saved_agent(tmp_path)
    metadata = old_metadata(arrays)
    metadata["format"] = 3
    arrays["metadata"] = np.array(json.dumps(metadata))
    assert "NaN" in str(arrays["metadata"])
    loaded = HarmonicQAgent.load(write_arrays(tmp_path / "old.npz", arrays))
    assert np.isnan(loaded.delta_be_pct_)
    states = np.random.default_rng(2).normal(0.0, 1.0, (20, 13))
    np.testing.assert_array_equal(loaded.act(states), agent.act(states))


def test_a_format_1_file_still_loads_as_an_agent_without_safety(tmp_path):
    """Files written before safe exploration: their eq.-18 ΔBE moves to delta_be_paper_pct_."""
    import json

    agent, arrays = saved_agent(tmp_path, 80, representation="time", safety=None)
    metadata = old_metadata(arrays)
    metadata["format"] = 1
    del metadata["params"]["safety"]
    fitted = metadata["fitted"]
    fitted["delta_be_pct"] = fitted.pop("delta_be_paper_pct")
    fitted["delta_be_same_data_pct"] = 50.0
    for key in ("be_heldout", "be_no_control_heldout", "safety_evidence_strides", "safety_anchor"):
        del fitted[key]
    arrays["metadata"] = np.array(json.dumps(metadata))
    old = tmp_path / "old.npz"
    np.savez_compressed(old, **arrays)
    loaded = HarmonicQAgent.load(old)
    assert loaded.safety is None
    assert loaded.delta_be_paper_pct_ == agent.delta_be_paper_pct_
    assert np.isnan(loaded.delta_be_pct_)
    states = np.random.default_rng(2).normal(0.0, 1.0, (20, 8))
    np.testing.assert_array_equal(loaded.act(states), agent.act(states))


def test_a_format_2_time_file_is_re_priced_with_the_current_cost_weights(tmp_path):
    """Its transitions were priced with the earlier R_s; loading re-prices the live ones."""
    import json

    agent, arrays = saved_agent(tmp_path, 80, representation="time")
    metadata = old_metadata(arrays)
    metadata["format"] = 2
    arrays["metadata"] = np.array(json.dumps(metadata))
    terminal = arrays["data_terminal"].astype(bool)
    arrays["data_costs"] = np.where(terminal, arrays["data_costs"], 123.0)  # the old prices
    old = tmp_path / "old.npz"
    np.savez_compressed(old, **arrays)
    loaded = HarmonicQAgent.load(old)
    np.testing.assert_allclose(loaded._data["costs"], agent._data["costs"])


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("batch_size", 0, "must be a positive integer"),
        ("gamma", 1.0, "must lie in [0, 1)"),
        ("gamma", "0.5", "must be a number"),
        ("learning_rate", None, "must be a number"),
        ("phases", ["stf", "knee"], "knee"),
        ("representation", "wavelet", "must be one of"),
    ],
)
def test_set_params_refuses_a_bad_value_and_keeps_the_old_one(name, value, message):
    agent = HarmonicQAgent(phases=("stf", "ste", "swf", "swe"))
    before = agent.get_params()
    with pytest.raises(InputError, match=re.escape(message)):
        agent.set_params(**{name: value})
    assert agent.get_params() == before


def test_reset_trust_starts_the_evidence_over_and_keeps_what_was_learned():
    agent = HarmonicQAgent("fourier", batch_size=40, random_state=5)
    agent.reset_trust()  # before fitting: nothing to reset
    agent.fit(FakeWalker(4), 120)
    weights, anchor = agent.q_.to_dict(), agent.safety_state_.anchor.copy()
    data = {key: value.copy() for key, value in agent._data.items()}
    assert agent.safety_state_.evidence_strides > 0
    wide = agent.trust_box()[1].max()
    assert agent.reset_trust() is agent
    assert agent.safety_state_.evidence_strides == 0.0
    assert agent.trust_box()[1].max() == agent.safety.trust_radius < wide
    np.testing.assert_array_equal(agent.safety_state_.anchor, anchor)
    assert agent.q_.to_dict() == weights
    for key, value in data.items():
        np.testing.assert_array_equal(agent._data[key], value)


def test_reset_trust_credits_evidence_up_to_what_was_earned():
    agent = HarmonicQAgent("fourier", batch_size=40, random_state=5)
    agent.fit(FakeWalker(4), 120)
    earned = agent.safety_state_.evidence_strides
    rule = agent.safety
    agent.reset_trust(credit_strides=60)
    assert agent.safety_state_.evidence_strides == 60.0
    assert agent.trust_box()[1].max() == pytest.approx(rule.radius(60))
    agent.reset_trust(credit_strides=10 * earned)  # a credit never widens the box
    assert agent.safety_state_.evidence_strides == 60.0


@pytest.mark.parametrize("credit", [-1, math.nan, math.inf])
def test_reset_trust_refuses_a_bad_credit(credit):
    with pytest.raises(InputError, match="credit_strides must be a finite number"):
        HarmonicQAgent().reset_trust(credit_strides=credit)
