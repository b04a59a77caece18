"""Tests of learning/qfunction.py: the LQ oracle, the box-constrained greedy step, persistence."""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from kneestudy.infra.errors import InputError
from kneestudy.learning.qfunction import LinearQ, box_qp, naive_q_matrix

GAMMA = 0.7  # the paper's discount factor (Table I)


def relative_error(estimate: np.ndarray, truth: np.ndarray) -> float:
    """Relative Frobenius error."""
    return float(np.linalg.norm(estimate - truth) / np.linalg.norm(truth))


@dataclass(frozen=True)
class LQProblem:
    """``s⁺ = A s + B u + w``, ``w ~ N(0, σ² I)``, stage cost ``sᵀ Q s + uᵀ R u``, discount γ."""

    a: np.ndarray
    b: np.ndarray
    q: np.ndarray
    r: np.ndarray
    noise_sd: float

    @property
    def dims(self) -> tuple[int, int]:
        return self.b.shape

    def riccati(self) -> np.ndarray:
        """``P`` of ``V(s) = sᵀ P s + c``: the DARE for ``(√γ A, √γ B, Q, R)`` is exactly
        ``P = Q + γAᵀPA - γ²AᵀPB (R + γBᵀPB)⁻¹ BᵀPA``."""
        root = np.sqrt(GAMMA)
        return scipy.linalg.solve_discrete_are(root * self.a, root * self.b, self.q, self.r)

    def q_matrix(self) -> np.ndarray:
        """The exact ``H`` of ``Q*(s, u) = [s; u; 1]ᵀ H [s; u; 1]``."""
        n, m = self.dims
        p = self.riccati()
        h = np.zeros((n + m + 1, n + m + 1))
        h[:n, :n] = self.q + GAMMA * self.a.T @ p @ self.a
        h[:n, n : n + m] = GAMMA * self.a.T @ p @ self.b
        h[n : n + m, :n] = h[:n, n : n + m].T
        h[n : n + m, n : n + m] = self.r + GAMMA * self.b.T @ p @ self.b
        # V = sᵀPs + c with c = γ (c + σ² tr P), and Q* = ... + γ (c + σ² tr P) = ... + c.
        h[-1, -1] = GAMMA * self.noise_sd**2 * np.trace(p) / (1.0 - GAMMA)
        return h

    def gain(self) -> np.ndarray:
        """The optimal ``u = K s``: ``K = -H_uu⁻¹ H_us``."""
        n, m = self.dims
        h = self.q_matrix()
        return -np.linalg.solve(h[n : n + m, n : n + m], h[n : n + m, :n])

    def data(self, n_samples: int, seed: int):
        """Exploratory transitions: states and actions uniform on [-1, 1]."""
        n, m = self.dims
        rng = np.random.default_rng(seed)
        states = rng.uniform(-1.0, 1.0, (n_samples, n))
        actions = rng.uniform(-1.0, 1.0, (n_samples, m))
        noise = rng.normal(0.0, self.noise_sd, (n_samples, n))
        next_states = states @ self.a.T + actions @ self.b.T + noise
        costs = np.einsum("ki,ij,kj->k", states, self.q, states) + np.einsum(
            "ki,ij,kj->k", actions, self.r, actions
        )
        return states, actions, costs, next_states


LQ_PROBLEMS = {
    "2 states, 1 action": LQProblem(
        a=np.array([[0.95, 0.2], [-0.1, 0.8]]),
        b=np.array([[0.0], [0.7]]),
        q=np.diag([1.0, 0.5]),
        r=np.array([[0.3]]),
        noise_sd=0.03,
    ),
    "3 states, 2 actions": LQProblem(
        a=np.array([[0.9, 0.1, 0.0], [0.0, 0.8, 0.2], [0.1, 0.0, 0.7]]),
        b=np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]]),
        q=np.diag([1.0, 0.5, 2.0]),
        r=np.diag([0.5, 0.2]),
        noise_sd=0.03,
    ),
}
ACTION_BOX = 5.0  # |u| <= 5; the optimal actions on the data stay far inside (asserted)


def oracle_errors(problem: LQProblem, seed: int = 0) -> dict[str, float]:
    """Fit with LinearQ's defaults and the paper's η = 0.7, μ = 0.9; relative errors vs LQR."""
    n, m = problem.dims
    states, actions, costs, next_states = problem.data(2000, seed)
    assert np.abs(next_states @ problem.gain().T).max() < 0.5 * ACTION_BOX  # interior optimum
    model = LinearQ(n, m, gamma=GAMMA, action_low=-ACTION_BOX, action_high=ACTION_BOX)
    model.fit(states, actions, costs, next_states, n_iter=300, learning_rate=0.7, momentum=0.9)
    h, truth = model.q_matrix_, problem.q_matrix()
    gain, offset = model.gain()
    return {
        "gain": relative_error(gain, problem.gain()),
        "H_ss": relative_error(h[:n, :n], truth[:n, :n]),
        "H_su": relative_error(h[:n, n : n + m], truth[:n, n : n + m]),
        "H_uu": relative_error(h[n : n + m, n : n + m], truth[n : n + m, n : n + m]),
        "offset": float(np.abs(offset).max()),
        "be_ratio": model.bellman_errors_[-1] / model.bellman_errors_[0],
    }


@pytest.mark.parametrize("name", list(LQ_PROBLEMS))
def test_lq_oracle_recovers_discounted_lqr(name):
    errors = oracle_errors(LQ_PROBLEMS[name])
    print(name, {key: f"{value:.2e}" for key, value in errors.items()})  # pytest -s shows them
    for key in ("gain", "H_ss", "H_su", "H_uu"):
        assert errors[key] < 0.05, (key, errors)
    assert errors["offset"] < 0.05  # no affine term in the optimal policy


@pytest.mark.parametrize("name", list(LQ_PROBLEMS))
def test_bellman_error_of_exact_solution_is_noise_only(name):
    problem = LQ_PROBLEMS[name]
    n, m = problem.dims
    states, actions, costs, next_states = problem.data(4000, 1)
    exact = LinearQ(
        n,
        m,
        gamma=GAMMA,
        action_low=-ACTION_BOX,
        action_high=ACTION_BOX,
        initial_q_matrix=problem.q_matrix(),
    )
    # δ = -γ (V(s⁺) - E V(s⁺)) = -γ (2 μᵀ P w + wᵀ P w - σ² tr P), μ = A s + B u:
    # E δ² = γ² (4 σ² μᵀ P² μ + 2 σ⁴ tr P²).
    p, sd = problem.riccati(), problem.noise_sd
    mean = states @ problem.a.T + actions @ problem.b.T
    expected = GAMMA**2 * (
        4 * sd**2 * np.mean(np.sum((mean @ p) ** 2, axis=1)) + 2 * sd**4 * np.trace(p @ p)
    )
    assert exact.bellman_error(states, actions, costs, next_states) == pytest.approx(
        expected, rel=0.1
    )
    np.testing.assert_allclose(exact.greedy(next_states), next_states @ problem.gain().T)


def test_warm_started_fits_on_growing_data_converge():
    problem = LQ_PROBLEMS["3 states, 2 actions"]
    states, actions, costs, next_states = problem.data(2000, 2)
    model = LinearQ(3, 2, gamma=GAMMA, action_low=-ACTION_BOX, action_high=ACTION_BOX)
    for batch in range(1, 9):  # the agent's pattern: 50 steps per batch of new data
        rows = slice(0, 250 * batch)
        model.fit(
            states[rows],
            actions[rows],
            costs[rows],
            next_states[rows],
            n_iter=50,
            learning_rate=0.7,
            momentum=0.9,
            warm_start=True,
        )
    assert model.n_steps_ == 400
    gain, _ = model.gain()
    assert relative_error(gain, problem.gain()) < 0.05


# ------------------------------------------------------------------------------------------------
# Greedy step
# ------------------------------------------------------------------------------------------------


def random_convex(rng: np.random.Generator, m: int, condition: float = 10.0) -> np.ndarray:
    basis, _ = np.linalg.qr(rng.normal(size=(m, m)))
    return (basis * np.geomspace(1.0, condition, m)) @ basis.T


def reference_minimum(g, c, low, high) -> np.ndarray:
    """Brute force over the box's 3^m faces: on each face (every coordinate free, at its lower or at
    its upper bound) minimise the quadratic, keep the feasible minimisers, return the best one."""
    m = c.size
    best, best_value = None, np.inf
    for pattern in itertools.product((0, 1, 2), repeat=m):
        state = np.array(pattern)
        free = state == 0
        u = np.where(state == 1, low, high).astype(float)
        if np.any(free):
            rhs = -c[free] - g[np.ix_(free, ~free)] @ u[~free]
            u[free] = np.linalg.solve(g[np.ix_(free, free)], rhs)
        if np.all(u >= low - 1e-12) and np.all(u <= high + 1e-12):
            value = 0.5 * u @ g @ u + c @ u
            if value < best_value:
                best, best_value = u, value
    return best


@pytest.mark.parametrize("m", [1, 2, 3, 5])
def test_box_qp_matches_brute_force_on_random_convex_quadratics(m):
    rng = np.random.default_rng(m)
    for _ in range(5):
        g = random_convex(rng, m, condition=50.0)
        low = -rng.uniform(0.2, 1.0, m)
        high = rng.uniform(0.2, 1.0, m)
        c = rng.normal(0.0, 3.0, (20, m))  # most unconstrained minimisers fall outside the box
        u = box_qp(g, c, low, high)
        assert np.all(u >= low) and np.all(u <= high)
        for k in range(c.shape[0]):
            reference = reference_minimum(g, c[k], low, high)
            objective = 0.5 * u[k] @ g @ u[k] + c[k] @ u[k]
            assert objective <= 0.5 * reference @ g @ reference + c[k] @ reference + 1e-9
            np.testing.assert_allclose(u[k], reference, atol=1e-9)


@pytest.mark.parametrize("m", [2, 5, 12])
def test_box_qp_gives_the_same_minimisers_from_any_start(m):
    """A starting guess changes the path, not the answer: good (the answer), bad (random
    points, corners, outside the box) or a nearby problem's minimisers."""
    rng = np.random.default_rng(100 + m)
    g = random_convex(rng, m, condition=200.0)
    low, high = -rng.uniform(0.2, 1.0, m), rng.uniform(0.2, 1.0, m)
    c = rng.normal(0.0, 3.0, (200, m))
    reference = box_qp(g, c, low, high)
    nearby = box_qp(g * 1.05, c + rng.normal(0.0, 0.1, c.shape), low, high)
    starts = {
        "answer": reference,
        "random": rng.uniform(low, high, c.shape),
        "corner": np.where(rng.random(c.shape) < 0.5, low, high),
        "outside": rng.normal(0.0, 10.0, c.shape),
        "nearby": nearby,
    }
    for name, start in starts.items():
        u = box_qp(g, c, low, high, start=start)
        np.testing.assert_allclose(u, reference, atol=1e-10, err_msg=name)


def test_box_qp_matches_a_fine_grid_in_two_dimensions():
    rng = np.random.default_rng(11)
    g = random_convex(rng, 2, condition=20.0)
    low, high = np.array([-1.0, -0.5]), np.array([0.5, 1.0])
    grid = np.stack(np.meshgrid(np.linspace(-1, 0.5, 601), np.linspace(-0.5, 1, 601)), -1)
    grid = grid.reshape(-1, 2)
    for c in rng.normal(0.0, 4.0, (10, 2)):
        u = box_qp(g, c[None, :], low, high)[0]
        values = 0.5 * np.einsum("ki,ij,kj->k", grid, g, grid) + grid @ c
        assert 0.5 * u @ g @ u + c @ u <= values.min() + 1e-12
        np.testing.assert_allclose(u, grid[np.argmin(values)], atol=0.01)


def test_box_qp_fallback_handles_ill_conditioned_problems():
    rng = np.random.default_rng(12)
    m = 8
    g = random_convex(rng, m, condition=1e6)
    low, high = -np.ones(m), np.ones(m)
    c = rng.normal(0.0, 1e3, (10, m))
    u = box_qp(g, c, low, high)
    for k in range(10):
        lower = np.linalg.cholesky(g)
        reference = scipy.optimize.lsq_linear(
            lower.T, -np.linalg.solve(lower, c[k]), bounds=(low, high), method="bvls"
        ).x
        objective = 0.5 * u[k] @ g @ u[k] + c[k] @ u[k]
        assert objective <= 0.5 * reference @ g @ reference + c[k] @ reference + 1e-6 * abs(
            objective
        )


def test_greedy_is_exact_vectorised_and_respects_the_box():
    rng = np.random.default_rng(13)
    n, m = 4, 3
    h = rng.normal(size=(n + m + 1, n + m + 1))
    h = h @ h.T
    low, high = np.array([-1.0, -0.5, 0.0]), np.array([1.0, 0.5, 2.0])
    model = LinearQ(n, m, gamma=GAMMA, action_low=low, action_high=high, initial_q_matrix=h)
    states = rng.normal(0.0, 2.0, (50, n))
    actions = model.greedy(states)
    assert actions.shape == (50, m)
    assert np.all(actions >= low) and np.all(actions <= high)
    for k in (0, 7, 31):
        np.testing.assert_allclose(model.greedy(states[k]), actions[k])
        reference = reference_minimum(
            2 * h[n : n + m, n : n + m], 2 * (h[n : n + m, :n] @ states[k] + h[n : n + m, -1]),
            low, high,
        )  # fmt: skip
        assert model.value(states[k], actions[k]) <= model.value(states[k], reference) + 1e-9
        assert model.state_value(states[k]) == pytest.approx(model.value(states[k], actions[k]))


def test_curvature_floor_makes_a_concave_q_greedy_step_defined():
    n, m = 1, 2
    h = np.zeros((4, 4))
    h[1:3, 1:3] = -np.eye(2)  # concave in u: the minimum over the box is a corner
    h[0, 1] = h[1, 0] = 0.5
    model = LinearQ(
        n, m, gamma=GAMMA, action_low=-1.0, action_high=1.0, initial_q_matrix=h,
        curvature_floor=1e-3,
    )  # fmt: skip
    actions = model.greedy(np.array([[1.0], [-1.0]]))
    assert np.all(np.isfinite(actions))
    assert np.all(np.abs(actions[:, 0]) == 1.0)  # pushed to the bound the linear term favours


# ------------------------------------------------------------------------------------------------
# Basis, initial weights, options, persistence
# ------------------------------------------------------------------------------------------------


def test_basis_and_q_matrix_describe_the_same_function():
    rng = np.random.default_rng(14)
    n, m = 3, 2
    h = rng.normal(size=(6, 6))
    h = 0.5 * (h + h.T)
    model = LinearQ(n, m, gamma=GAMMA, action_low=-1, action_high=1, initial_q_matrix=h)
    states, actions = rng.normal(size=(10, n)), rng.normal(size=(10, m))
    z = np.concatenate([states, actions, np.ones((10, 1))], axis=1)
    np.testing.assert_allclose(model.value(states, actions), np.einsum("ki,ij,kj->k", z, h, z))
    np.testing.assert_allclose(model.q_matrix(model.weights_from_q_matrix(h)), h)
    assert model.features(states, actions).shape == (10, model.n_features) == (10, 21)


def test_naive_initial_weights_make_zero_the_greedy_action():
    state_cost, action_cost = np.diag([0.25, 0.5, 0.5]), 0.01 * np.eye(2)
    h = naive_q_matrix(state_cost, action_cost, gamma=GAMMA)
    model = LinearQ(3, 2, gamma=GAMMA, action_low=-1, action_high=1, initial_q_matrix=h)
    rng = np.random.default_rng(15)
    states = rng.normal(size=(20, 3))
    np.testing.assert_allclose(model.greedy(states), 0.0, atol=1e-12)
    actions = rng.uniform(-1, 1, (20, 2))
    expected = np.einsum("ki,ij,kj->k", states, state_cost / (1 - GAMMA), states) + np.einsum(
        "ki,ij,kj->k", actions, action_cost + np.eye(2), actions
    )
    np.testing.assert_allclose(model.value(states, actions), expected)


def test_defaults_leave_the_lq_fixed_point_alone_and_ridge_pulls_to_the_start():
    problem = LQ_PROBLEMS["2 states, 1 action"]
    states, actions, costs, next_states = problem.data(1000, 3)
    kwargs = {"n_iter": 200, "learning_rate": 0.7, "momentum": 0.9}
    box = {"action_low": -ACTION_BOX, "action_high": ACTION_BOX}
    default = LinearQ(2, 1, gamma=GAMMA, **box).fit(states, actions, costs, next_states, **kwargs)
    clipped = LinearQ(2, 1, gamma=GAMMA, clip_target=True, **box)
    clipped.fit(states, actions, costs, next_states, **kwargs)
    np.testing.assert_allclose(clipped.weights_, default.weights_, rtol=1e-6, atol=1e-9)
    start = naive_q_matrix(problem.q, problem.r, gamma=GAMMA)
    ridged = LinearQ(2, 1, gamma=GAMMA, ridge=1e6, initial_q_matrix=start, **box)
    ridged.fit(states, actions, costs, next_states, **kwargs)
    np.testing.assert_allclose(ridged.q_matrix_, start, atol=1e-3)


def test_raw_gradient_diverges_with_a_clear_error():
    problem = LQ_PROBLEMS["3 states, 2 actions"]
    states, actions, costs, next_states = problem.data(500, 4)
    model = LinearQ(3, 2, gamma=GAMMA, action_low=-5, action_high=5, preconditioner="none")
    with pytest.raises(FloatingPointError, match="diverged at step"):
        model.fit(
            100 * states, actions, costs, next_states, n_iter=200, learning_rate=50.0, momentum=0.9
        )


def test_to_dict_round_trips_through_json_with_identical_predictions():
    problem = LQ_PROBLEMS["3 states, 2 actions"]
    states, actions, costs, next_states = problem.data(500, 5)
    model = LinearQ(3, 2, gamma=GAMMA, action_low=[-1, -2], action_high=[1, 2], ridge=1e-4)
    model.fit(states, actions, costs, next_states, n_iter=20, learning_rate=0.7, momentum=0.9)
    restored = LinearQ.from_dict(json.loads(json.dumps(model.to_dict())))
    np.testing.assert_array_equal(restored.weights_, model.weights_)
    np.testing.assert_array_equal(restored.greedy(next_states), model.greedy(next_states))
    assert restored.get_params()["action_high"] == [1.0, 2.0]
    unfitted = LinearQ.from_dict(LinearQ(2, 1, gamma=0.5, action_low=-1, action_high=1).to_dict())
    assert not hasattr(unfitted, "weights_")


def test_bad_arguments_raise_input_errors():
    model = LinearQ(2, 1, gamma=GAMMA, action_low=1.0, action_high=-1.0)
    with pytest.raises(InputError, match="high > low"):
        model.greedy(np.zeros(2))
    model = LinearQ(2, 1, gamma=GAMMA, action_low=-1.0, action_high=1.0)
    with pytest.raises(InputError, match=r"states must have shape \(K, 2\)"):
        model.greedy(np.zeros((4, 3)))
    with pytest.raises(InputError, match="batch sizes differ"):
        model.fit(
            np.zeros((4, 2)), np.zeros((4, 1)), np.zeros(3), np.zeros((4, 2)),
            n_iter=1, learning_rate=0.7, momentum=0.9,
        )  # fmt: skip
    with pytest.raises(InputError, match="momentum"):
        model.fit(
            np.zeros((4, 2)), np.zeros((4, 1)), np.zeros(4), np.zeros((4, 2)),
            n_iter=1, learning_rate=0.7, momentum=1.0,
        )  # fmt: skip
    with pytest.raises(InputError, match="gamma"):
        LinearQ(2, 1, gamma=1.0, action_low=-1, action_high=1).greedy(np.zeros(2))
    with pytest.raises(InputError, match="type"):
        LinearQ.from_dict({"type": "Other"})


def test_terminal_transitions_are_not_bootstrapped():
    """``terminal``: the target is the cost alone (the agent's falls); the default is unchanged."""
    rng = np.random.default_rng(5)
    states, actions = rng.normal(size=(40, 2)), rng.normal(size=(40, 1))
    costs, next_states = rng.uniform(1.0, 2.0, 40), rng.normal(size=(40, 2))
    terminal = np.arange(40) % 4 == 0
    q = LinearQ(2, 1, gamma=GAMMA, action_low=-1.0, action_high=1.0)
    q.fit(states, actions, costs, next_states, n_iter=20, learning_rate=0.7, momentum=0.9)
    live = q.td_residuals(states, actions, costs, next_states)
    done = q.td_residuals(states, actions, costs, next_states, terminal=terminal)
    np.testing.assert_allclose(done[~terminal], live[~terminal])
    np.testing.assert_allclose(done[terminal], q.value(states, actions)[terminal] - costs[terminal])
    # Only terminal transitions: undamped Gauss-Newton steps converge to least squares on the costs.
    all_done = np.ones(40, dtype=bool)
    exact = LinearQ(2, 1, gamma=GAMMA, action_low=-1.0, action_high=1.0, damping=0.0)
    exact.fit(
        states, actions, costs, next_states, n_iter=200, learning_rate=1.0, momentum=0.0,
        terminal=all_done,
    )  # fmt: skip
    psi = exact.features(states, actions)
    least_squares = np.linalg.lstsq(psi, costs, rcond=None)[0]
    np.testing.assert_allclose(psi @ exact.weights_, psi @ least_squares, atol=1e-6)
    with pytest.raises(InputError, match="terminal must be 40 booleans"):
        q.bellman_error(states, actions, costs, next_states, terminal=np.zeros(40))
