"""Tests of learning/safety.py and of the agent's safe exploration on a fake walker."""

from __future__ import annotations

import numpy as np
import pytest

from kneestudy.infra.errors import InputError
from kneestudy.learning.agent import DEFAULT_SAFETY, HarmonicQAgent
from kneestudy.learning.safety import SafetyRule, SafetyState

from .fakes import FakeWalker

RULE = SafetyRule(trust_radius=0.2, growth_per_100_strides=0.1, fall_setback_strides=300.0)


def test_the_radius_grows_with_evidence_and_a_fall_sets_it_back():
    assert RULE.radius(0) == 0.2
    assert RULE.radius(250) == pytest.approx(0.45)
    assert SafetyRule(max_radius=0.3).radius(10_000) == 0.3
    assert RULE.evidence_after(100.0, standing=100, falls=0) == 200.0
    assert RULE.evidence_after(400.0, standing=99, falls=1) == 199.0
    assert RULE.evidence_after(100.0, standing=98, falls=2) == 0.0  # never below none


def test_the_greedy_window_is_the_trust_box_around_the_anchor():
    low, high = np.array([-1.0, -0.5, -1.0]), np.array([1.0, 1.5, 0.585])
    state = SafetyState(0.0, np.array([0.15, -0.4, 0.0]))
    box_low, box_high = state.box(RULE, low, high)
    np.testing.assert_allclose(box_low, [-0.2, -0.2, -0.2])
    np.testing.assert_allclose(box_high, [0.2, 0.2, 0.2])
    win_low, win_high = state.greedy_window(RULE, low, high)
    # The anchor's -0.4 lies outside the box: it is first brought to its edge, -0.2.
    np.testing.assert_allclose(win_low, [0.05, -0.2, -0.1])
    np.testing.assert_allclose(win_high, [0.2, -0.1, 0.1])
    assert state.box(None, low, high) == (low, high)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("trust_radius", 0.0),
        ("max_step", -1.0),
        ("growth_per_100_strides", float("nan")),
        ("fall_setback_strides", -5.0),
        ("max_radius", 0.1),
    ],
)
def test_bad_rules_are_refused(field, value):
    with pytest.raises(InputError, match=f"safety.{field}"):
        SafetyRule(**{field: value})
    with pytest.raises(InputError, match="SafetyRule or None"):
        HarmonicQAgent(safety={"trust_radius": 0.3}).fit(FakeWalker(0), 10)


def batches(agent: HarmonicQAgent) -> list[np.ndarray]:
    actions = np.array([e["action"] for e in agent.stride_log_])
    return np.split(actions, np.cumsum([agent.batch_size] * (len(actions) // agent.batch_size)))


def test_walked_actions_never_leave_the_trust_box_and_it_grows_without_falls():
    agent = HarmonicQAgent(batch_size=50, random_state=0, safety=RULE, exploration_sd=0.5)
    agent.fit(FakeWalker(0), 400)
    radii = [row["trust_radius"] for row in agent.iteration_log_]
    np.testing.assert_allclose(radii, 0.2 + 0.05 * np.arange(8))  # +0.1 per 100 strides
    for radius, actions in zip(radii, batches(agent), strict=False):
        assert np.abs(actions).max() <= radius + 1e-12
        assert np.abs(actions).max() > 0.9 * radius  # the noise (SD 0.5) reaches the edge


def test_the_box_does_not_grow_while_the_walker_keeps_falling():
    agent = HarmonicQAgent(batch_size=50, random_state=0, safety=RULE)
    agent.fit(FakeWalker(0, fall_every=10), 300)  # every 10th stride, warm-ups included
    assert all(row["falls"] >= 5 for row in agent.iteration_log_)
    assert all(row["trust_radius"] == 0.2 for row in agent.iteration_log_)
    assert agent.safety_state_.evidence_strides == 0.0


def test_the_greedy_action_moves_at_most_max_step_per_batch():
    rule = SafetyRule(trust_radius=5.0, max_step=0.05)  # the box out of the way
    agent = HarmonicQAgent(batch_size=50, random_state=1, safety=rule)
    walker = FakeWalker(0)  # optimum (0.5, 0.3, -0.4): far away
    anchors = [np.zeros(3)]
    for _ in range(10):
        low, high = agent.greedy_window()
        np.testing.assert_allclose([low, high], [anchors[-1] - 0.05, anchors[-1] + 0.05])
        agent.partial_fit(walker)
        anchors.append(agent.safety_state_.anchor)
    steps = np.abs(np.diff(anchors, axis=0))
    assert steps.max() <= 0.05 + 1e-12
    assert np.abs(anchors[-1]).max() > 0.1  # it does move toward the optimum


def test_without_safety_the_whole_box_is_open_and_the_default_is_on():
    assert HarmonicQAgent().safety == DEFAULT_SAFETY
    agent = HarmonicQAgent(batch_size=50, random_state=0, safety=None, exploration_sd=1.0)
    agent.fit(FakeWalker(0), 100)
    actions = np.array([e["action"] for e in agent.stride_log_])
    np.testing.assert_allclose(actions.min(axis=0), agent._low)
    np.testing.assert_allclose(actions.max(axis=0), agent._high)
    assert all(row["trust_radius"] == float("inf") for row in agent.iteration_log_)


def test_evaluation_walks_the_safe_greedy_policy():
    agent = HarmonicQAgent(batch_size=50, random_state=2, safety=RULE).fit(FakeWalker(0), 200)
    low, high = agent.greedy_window()
    log = agent.evaluate(FakeWalker(3), 20)
    actions = np.array([e["action"] for e in log])
    assert np.all((actions >= low - 1e-12) & (actions <= high + 1e-12))
