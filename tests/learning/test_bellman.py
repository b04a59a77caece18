"""Tests of learning/bellman.py: the no-control baseline scores 0, an LQ oracle scores high."""

from __future__ import annotations

import numpy as np
import pytest

from kneestudy.infra.errors import InputError
from kneestudy.learning.bellman import Transitions, bellman_error, delta_be_pct, no_control_q
from kneestudy.learning.qfunction import LinearQ, naive_q_matrix
from tests.learning.test_qfunction import ACTION_BOX, GAMMA, LQ_PROBLEMS


def lq_transitions(problem, n_samples: int, seed: int) -> Transitions:
    states, actions, costs, next_states = problem.data(n_samples, seed)
    return Transitions(states, actions, costs, next_states, np.zeros(n_samples, dtype=bool))


def template(problem, h: np.ndarray | None = None) -> LinearQ:
    n, m = problem.dims
    return LinearQ(
        n, m, gamma=GAMMA, action_low=-ACTION_BOX, action_high=ACTION_BOX, initial_q_matrix=h
    )


@pytest.mark.parametrize("name", list(LQ_PROBLEMS))
def test_a_no_control_q_fitted_on_other_data_scores_zero(name):
    problem = LQ_PROBLEMS[name]
    training, other, heldout = (lq_transitions(problem, 2000, seed) for seed in (1, 2, 3))
    baseline = no_control_q(template(problem), problem.q, problem.r, training)
    no_knowledge = no_control_q(template(problem), problem.q, problem.r, other)
    assert delta_be_pct(baseline, baseline, heldout) == 0.0
    assert abs(delta_be_pct(no_knowledge, baseline, heldout)) < 2.0


@pytest.mark.parametrize("name", list(LQ_PROBLEMS))
def test_the_optimal_q_of_an_lq_system_scores_high(name):
    problem = LQ_PROBLEMS[name]
    training, heldout = lq_transitions(problem, 2000, 1), lq_transitions(problem, 2000, 2)
    baseline = no_control_q(template(problem), problem.q, problem.r, training)
    oracle = template(problem, problem.q_matrix())
    score = delta_be_pct(oracle, baseline, heldout)
    print(name, f"oracle ΔBE {score:.1f}%")
    assert score > 50.0


def test_the_paper_initial_weights_score_below_the_baseline():
    """The naive initial Q (|u|² on the action block) knows less than "no control"."""
    problem = LQ_PROBLEMS["3 states, 2 actions"]
    training, heldout = lq_transitions(problem, 2000, 1), lq_transitions(problem, 2000, 2)
    baseline = no_control_q(template(problem), problem.q, problem.r, training)
    naive = template(problem, naive_q_matrix(problem.q, problem.r, gamma=GAMMA))
    assert delta_be_pct(naive, baseline, heldout) < 0.0


def test_the_constant_minimises_the_training_error():
    problem = LQ_PROBLEMS["2 states, 1 action"]
    training = lq_transitions(problem, 500, 4)
    baseline = no_control_q(template(problem), problem.q, problem.r, training)
    best = bellman_error(baseline, training)
    for shift in (-0.05, 0.05):
        moved = template(problem, baseline.q_matrix())
        h = moved.q_matrix()
        h[-1, -1] += shift
        moved.initial_q_matrix = h
        assert bellman_error(moved, training) > best


@pytest.mark.parametrize("cost", [30.0, 0.0])  # 0: a negative constant, found by the search
def test_terminal_transitions_price_the_fall_cost(cost):
    """All-terminal data: δ = g(s, u) + c - cost, so c is the mean of cost - g(s, u)."""
    problem = LQ_PROBLEMS["2 states, 1 action"]
    states, actions, _, next_states = problem.data(200, 5)
    g = np.einsum("ki,ij,kj->k", states, problem.q, states) + np.einsum(
        "ki,ij,kj->k", actions, problem.r, actions
    )
    fall_cost = np.full(200, cost)
    falls = Transitions(states, actions, fall_cost, next_states, np.ones(200, dtype=bool))
    baseline = no_control_q(template(problem), problem.q, problem.r, falls)
    assert baseline.q_matrix()[-1, -1] == pytest.approx(np.mean(fall_cost - g), abs=1e-6)


def test_bad_inputs_are_refused():
    problem = LQ_PROBLEMS["2 states, 1 action"]
    empty = lq_transitions(problem, 0, 1)
    with pytest.raises(InputError, match="at least one transition"):
        no_control_q(template(problem), problem.q, problem.r, empty)
    with pytest.raises(InputError, match="shapes"):
        no_control_q(template(problem), np.eye(3), problem.r, lq_transitions(problem, 5, 1))
