"""Tests of learning/session.py: the batched training loop and the train-and-evaluate session."""

from __future__ import annotations

import numpy as np
import pytest

from kneestudy.gait import WalkerError
from kneestudy.learning.agent import HarmonicQAgent
from kneestudy.learning.session import agent_call, train_and_evaluate, train_in_batches

from .fakes import FakeWalker


def fake_walker(subject, *, seed):
    return FakeWalker(seed)


def curves(log):
    return np.array([entry["curve_deg"] for entry in log])


def test_batches_are_the_agents_with_a_shorter_last_one_as_one_fit_walks_them():
    agent = HarmonicQAgent(batch_size=30, random_state=7)
    seen = []
    iterations, reason = train_in_batches(agent, FakeWalker(1), 70, on_batch=seen.append)
    assert reason == ""
    assert [b.strides_done for b in seen] == [30, 60, 70]
    assert [len(b.strides) for b in seen] == [30, 30, 10]
    assert all(b.strides_total == 70 and b.failure == "" for b in seen)
    assert [b.iteration for b in seen] == list(iterations) == agent.iteration_log_
    # The oracle: one fit of all the strides runs the same iterations.
    one = HarmonicQAgent(batch_size=30, random_state=7).fit(FakeWalker(1), 70)
    np.testing.assert_array_equal(one.q_.weights_, agent.q_.weights_)
    assert [b.strides for b in seen] == [
        agent.stride_log_[:30],
        agent.stride_log_[30:60],
        agent.stride_log_[60:],
    ]


def test_a_continued_training_shows_only_its_own_strides_and_iterations():
    agent = HarmonicQAgent(batch_size=20, random_state=3)
    walker = FakeWalker(2)
    train_in_batches(agent, walker, 40)
    seen = []
    iterations, _ = train_in_batches(agent, walker, 20, on_batch=seen.append)
    assert [e["stride"] for e in seen[0].strides] == list(range(40, 60))
    assert [i["iteration"] for i in iterations] == [3]


def test_the_hooks_reason_stops_the_training():
    agent = HarmonicQAgent(batch_size=20, random_state=0)

    def stop_after_two(batch):
        return "enough" if batch.strides_done >= 40 else None

    iterations, reason = train_in_batches(agent, FakeWalker(0), 100, on_batch=stop_after_two)
    assert reason == "enough" and len(iterations) == 2 and agent.n_strides_seen_ == 40


def test_a_documented_failure_stops_after_the_hook_saw_the_batch():
    seen = []
    agent = HarmonicQAgent(batch_size=10)
    iterations, reason = train_in_batches(
        agent, FakeWalker(0, fall_every=1), 30, on_batch=lambda b: seen.append(b) or "ignored"
    )
    assert reason.startswith("cannot walk: the walker did not walk")
    assert iterations == () and len(seen) == 1
    assert seen[0].failure == reason and seen[0].iteration is None and seen[0].strides == []


def test_agent_call_turns_documented_failures_into_reasons_and_lets_bugs_through():
    def raises(error):
        def method():
            raise error

        return method

    assert agent_call(lambda: None) == ""
    assert agent_call(raises(FloatingPointError("overflow"))) == (
        "the agent's weights diverged (overflow)"
    )
    assert agent_call(raises(RuntimeError("no"))) == "cannot walk: no"
    assert agent_call(raises(WalkerError("falls", 0.0))) == "cannot walk: falls"
    with pytest.raises(ValueError):
        agent_call(raises(ValueError("a bug")))

    class OtherError(RuntimeError):
        pass

    with pytest.raises(OtherError):
        agent_call(raises(OtherError("a bug")))


def test_the_session_evaluates_learned_and_naive_on_the_same_noise():
    agent = HarmonicQAgent(batch_size=20, random_state=5)
    session = train_and_evaluate(
        agent,
        None,
        strides=40,
        eval_strides=6,
        train_seed=1,
        eval_seed=2,
        walker_factory=fake_walker,
    )
    assert session.reason == "" and session.naive_error == ""
    assert len(session.iterations) == 2 and agent.n_strides_seen_ == 40
    assert session.train_s > 0.0
    np.testing.assert_array_equal(curves(session.learned), curves(agent.evaluate(FakeWalker(2), 6)))
    naive = HarmonicQAgent(representation=agent.representation, phases=agent.phases)
    np.testing.assert_array_equal(curves(session.naive), curves(naive.evaluate(FakeWalker(2), 6)))
    assert all(np.array_equal(e["action"], np.zeros(3)) for e in session.naive)


def test_a_stopped_session_is_not_evaluated_but_still_walks_the_naive_reference():
    walked = []
    session = train_and_evaluate(
        HarmonicQAgent(batch_size=20),
        None,
        strides=60,
        eval_strides=4,
        train_seed=1,
        eval_seed=2,
        on_batch=lambda batch: "stop",
        naive=lambda walker, n: walked.append(n) or "naive log",
        walker_factory=fake_walker,
    )
    assert session.reason == "stop" and session.learned is None
    assert session.naive == "naive log" and walked == [4]


def test_walkers_that_cannot_walk():
    def only_training(subject, *, seed):
        if seed == 2:
            raise WalkerError("falls in every warm-up", 1.5)
        return FakeWalker(seed)

    session = train_and_evaluate(
        HarmonicQAgent(batch_size=20),
        None,
        strides=20,
        eval_strides=4,
        train_seed=1,
        eval_seed=2,
        walker_factory=only_training,
    )
    assert session.reason == "cannot walk for the evaluation: falls in every warm-up"
    assert session.learned is None and session.naive is None
    assert session.naive_error == "cannot walk for the naive evaluation: falls in every warm-up"
    with pytest.raises(WalkerError, match="falls in every warm-up"):
        train_and_evaluate(
            HarmonicQAgent(),
            None,
            strides=20,
            eval_strides=4,
            train_seed=2,
            eval_seed=1,
            walker_factory=only_training,
        )
