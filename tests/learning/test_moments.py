"""The fit from sufficient statistics against the obvious fit on explicit features."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import lsq_linear

from kneestudy.infra.errors import InputError
from kneestudy.learning.agent import HarmonicQAgent
from kneestudy.learning.moments import BellmanMoments, quadratic_features, triangle_weights
from kneestudy.learning.persistence import DATA_KEYS
from kneestudy.learning.qfunction import LinearQ
from tests.learning.fakes import FakeWalker

N_STATE, N_ACTION = 3, 2
BOX = 1.0


def _transitions(seed: int, k: int = 40):
    rng = np.random.default_rng(seed)
    s = rng.normal(0.0, 1.0, (k, N_STATE))
    u = rng.uniform(-1.0, 1.0, (k, N_ACTION))
    g = np.sum(s**2, axis=1) + 0.1 * np.sum(u**2, axis=1) + rng.normal(0.0, 0.05, k)
    s_next = 0.8 * s + 0.3 * np.repeat(u, 2, axis=1)[:, :N_STATE] + rng.normal(0.0, 0.3, s.shape)
    terminal = rng.random(k) < 0.1
    return s, u, g, s_next, terminal


def _model(**options) -> LinearQ:
    # A narrow box and an initial Q that couples state and action, so that the box binds on some
    # next states and not on others, and the clip at 0 on a few.
    d = N_STATE + N_ACTION + 1
    h = np.eye(d)
    h[:N_STATE, N_STATE : N_STATE + N_ACTION] = 0.6
    h[N_STATE : N_STATE + N_ACTION, :N_STATE] = 0.6
    h[-1, -1] = -0.5
    return LinearQ(
        N_STATE,
        N_ACTION,
        gamma=0.7,
        action_low=-BOX,
        action_high=BOX,
        initial_q_matrix=h,
        **options,
    )


def _min_by_bvls(model: LinearQ, weights: np.ndarray, next_states: np.ndarray) -> np.ndarray:
    """min over the box of the floored Q, row by row by bounded least squares."""
    n, m = model.state_dim, model.action_dim
    h = model.q_matrix(weights)
    eigenvalues, vectors = np.linalg.eigh(h[n : n + m, n : n + m])
    floored = (vectors * np.maximum(eigenvalues, model.curvature_floor)) @ vectors.T
    lower = scipy.linalg.cholesky(floored, lower=True)
    keep = [*range(n), n + m]
    values = []
    for s in next_states:
        y = np.append(s, 1.0)
        linear = h[n : n + m][:, keep] @ y  # Q = yᵀH_yy y + 2 uᵀ linear + uᵀ F u
        target = -scipy.linalg.solve_triangular(lower, linear, lower=True)
        u = lsq_linear(
            lower.T, target, bounds=(-model.action_high, model.action_high), method="bvls"
        ).x
        values.append(y @ h[np.ix_(keep, keep)] @ y + 2.0 * u @ linear + u @ floored @ u)
    return np.array(values)


def _reference_fit(model: LinearQ, s, u, g, s_next, terminal, n_iter: int):
    """The projected-Bellman fit written the obvious way: explicit Ψ, per-row minima."""
    psi = quadratic_features(np.concatenate([s, u, np.ones((len(g), 1))], axis=1))
    live = ~terminal
    initial = model._initial_weights()
    r = initial.copy()
    gram = psi.T @ psi / len(g)
    diagonal = np.diag(gram).copy()
    damped = gram + np.diag(model.damping * diagonal + model.ridge + 1e-12 * diagonal.mean())
    velocity = np.zeros_like(r)
    errors = []
    for i in range(1, n_iter + 1):
        bootstrap = np.zeros(len(g))
        bootstrap[live] = np.maximum(_min_by_bvls(model, r, s_next[live]), 0.0)
        residual = psi @ r - g - model.gamma * bootstrap
        errors.append(np.mean(residual**2))
        gradient = psi.T @ residual / len(g) + model.ridge * (r - initial)
        direction = np.linalg.solve(damped, gradient)
        if direction @ velocity > 0.0:
            velocity = np.zeros_like(r)
        step = 0.7 / (1.0 + (i - 1) / model.decay_steps)
        velocity = 0.9 * velocity - 0.1 * step * direction
        r = r + velocity
    bootstrap = np.zeros(len(g))
    bootstrap[live] = np.maximum(_min_by_bvls(model, r, s_next[live]), 0.0)
    errors.append(np.mean((psi @ r - g - model.gamma * bootstrap) ** 2))
    return r, np.array(errors)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_fit_from_sums_is_the_fit_on_explicit_features(seed):
    s, u, g, s_next, terminal = _transitions(seed)
    model = _model(ridge=1e-3, clip_target=True, curvature_floor=0.01)
    expected, errors = _reference_fit(model, s, u, g, s_next, terminal, n_iter=15)
    # The rows where the bootstrap is not the closed-form quadratic: both kinds occur.
    final = _model(ridge=1e-3, clip_target=True, curvature_floor=0.01)
    final.weights_ = expected
    y = np.concatenate([s_next, np.ones((len(g), 1))], axis=1)[~terminal]
    low, high = final._validate()
    u_min, minima, _, _ = final._minimum(y, final._closed_form(final.weights_), low, high)
    on_box = np.any(np.abs(np.abs(u_min) - BOX) < 1e-12, axis=1)
    assert 0 < on_box.sum() < len(y)
    assert 0 < np.sum(minima < 0.0) < len(y)  # the clip at 0 binds on some rows
    moments = BellmanMoments.of(s, u, g, s_next, terminal=terminal)
    for given in (moments, None):
        model.fit(
            s,
            u,
            g,
            s_next,
            terminal=terminal,
            n_iter=15,
            learning_rate=0.7,
            momentum=0.9,
            moments=given,
        )
        np.testing.assert_allclose(model.weights_, expected, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(model.bellman_errors_, errors, rtol=1e-7, atol=1e-12)


def test_the_quadratic_form_of_the_minimum_is_what_the_sums_use():
    """Where the box does not bind, min_u Q(s, u) = ⟨φ(y), m⟩ with m the weights of M."""
    model = _model(curvature_floor=0.01)
    rng = np.random.default_rng(3)
    model.weights_ = model._initial_weights() + rng.normal(0.0, 0.01, model.n_features)
    y = np.concatenate([rng.normal(0.0, 0.1, (20, N_STATE)), np.ones((20, 1))], axis=1)
    form = model._closed_form(model.weights_)
    _, minima, unconstrained, reduced = model._minimum(y, form, -10.0, 10.0)
    np.testing.assert_allclose(minima, unconstrained, rtol=1e-12)
    np.testing.assert_allclose(quadratic_features(y) @ reduced, minima, rtol=1e-10)
    np.testing.assert_allclose(
        minima,
        _min_by_bvls(
            LinearQ(**{**model.get_params(), "action_low": -10.0, "action_high": 10.0}),
            model.weights_,
            y[:, :-1],
        ),
        rtol=1e-9,
    )
    np.testing.assert_array_equal(triangle_weights(np.eye(2)), [1.0, 0.0, 1.0])


def test_running_sums_over_a_sliding_window_match_the_sums_of_the_window():
    s, u, g, s_next, terminal = _transitions(4, k=500)
    window = 120
    running = BellmanMoments(N_STATE, N_ACTION)
    held = 0
    for start in range(0, 500, 50):
        rows = slice(start, start + 50)
        running.add(s[rows], u[rows], g[rows], s_next[rows], terminal=terminal[rows])
        held += 50
        if held > window:
            out = slice(start + 50 - held, start + 50 - window)
            running.remove(s[out], u[out], g[out], s_next[out], terminal=terminal[out])
            held = window
    rows = slice(500 - window, 500)
    fresh = BellmanMoments.of(s[rows], u[rows], g[rows], s_next[rows], terminal=terminal[rows])
    assert running.n_transitions == fresh.n_transitions == window
    for name in ("gram", "cost_features", "next_cross"):
        np.testing.assert_allclose(getattr(running, name), getattr(fresh, name), atol=1e-9)
    assert running.cost_squares == pytest.approx(fresh.cost_squares, rel=1e-12)
    with pytest.raises(InputError, match="cannot remove 121 transitions from 120"):
        running.remove(*(np.zeros((121, w)) for w in (3, 2)), np.zeros(121), np.zeros((121, 3)))


def test_moments_that_are_not_of_the_batch_are_refused():
    s, u, g, s_next, terminal = _transitions(5)
    model = _model()
    fit = dict(n_iter=2, learning_rate=0.7, momentum=0.9, terminal=terminal)
    with pytest.raises(InputError, match="sum 39 transitions, but the batch has 40"):
        model.fit(
            s, u, g, s_next, **fit, moments=BellmanMoments.of(s[1:], u[1:], g[1:], s_next[1:])
        )
    with pytest.raises(InputError, match="state_dim=2, action_dim=2; this Q has 3 and 2"):
        model.fit(s, u, g, s_next, **fit, moments=BellmanMoments(2, 2))
    with pytest.raises(InputError, match="must be a BellmanMoments, got dict"):
        model.fit(s, u, g, s_next, **fit, moments={})


def test_the_agent_keeps_the_sums_of_its_window_and_saves_them(tmp_path):
    agent = HarmonicQAgent(batch_size=30, target_samples=50, random_state=2)
    agent.fit(FakeWalker(3), 120)
    data = agent._data
    assert data["costs"].shape[0] == 50
    fresh = BellmanMoments.of(*(data[key] for key in DATA_KEYS[:4]), terminal=data["terminal"])
    np.testing.assert_allclose(agent._moments.gram, fresh.gram, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(agent._moments.next_cross, fresh.next_cross, rtol=1e-10, atol=1e-10)
    path = agent.save(tmp_path / "agent")
    loaded = HarmonicQAgent.load(path, warm_start=True)
    np.testing.assert_array_equal(loaded._moments.gram, agent._moments.gram)
    # Continuing the saved agent is continuing the agent itself, bit for bit.
    walker = FakeWalker(4)
    loaded.fit(walker, 30)
    agent.fit(FakeWalker(4), 30)
    np.testing.assert_array_equal(loaded.q_.weights_, agent.q_.weights_)


def test_an_agent_file_whose_sums_disagree_with_its_dataset_is_refused(tmp_path):
    agent = HarmonicQAgent(batch_size=30, random_state=2).fit(FakeWalker(3), 30)
    path = agent.save(tmp_path / "agent")
    with np.load(path) as archive:
        arrays = {key: archive[key] for key in archive.files}
    arrays["moments_n_transitions"] = np.array(7)
    np.savez_compressed(path, **arrays)
    with pytest.raises(InputError, match="its sums hold 7 transitions, its dataset 30"):
        HarmonicQAgent.load(path)
    del arrays["moments_gram"]
    np.savez_compressed(path, **arrays)
    with pytest.raises(InputError, match="no 'gram'"):
        HarmonicQAgent.load(path)
