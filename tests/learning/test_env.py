"""Tests of learning/env.py: Gymnasium conformance, determinism, registration, falls."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import learning
from cohort import Subject
from learning.agent import HarmonicQAgent
from learning.env import ENV_ID, KneeStrideEnv

from .fakes import FakeWalker


def fake_factory(**kwargs):
    return lambda subject, seed, day: FakeWalker(seed, **kwargs)


@pytest.fixture(scope="module")
def subject() -> Subject:
    return Subject.from_anthropometry(1.75, 75.0, "male")


def test_check_env_passes_on_the_mujoco_walker(subject):
    env = KneeStrideEnv(subject, warmup_strides=1)
    with warnings.catch_warnings():
        # Unbounded feature boxes and the asymmetric set-point range are deliberate.
        warnings.filterwarnings("ignore", message=".*(infinity|symmetric and normalized).*")
        check_env(env, skip_render_check=True)


@pytest.mark.parametrize("observation", ["features", "curve"])
@pytest.mark.parametrize("representation", ["fourier", "time"])
def test_check_env_passes_for_every_variant(observation, representation):
    env = KneeStrideEnv(
        representation=representation,
        observation=observation,
        phases=("swf", "swe"),
        walker_factory=fake_factory(),
    )
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*(infinity|symmetric and normalized).*")
        check_env(env, skip_render_check=True)
    width = {"features": {"fourier": 13, "time": 8}[representation], "curve": 101}[observation]
    assert env.observation_space.shape == (width,)
    assert env.action_space.shape == (6,)


def rollout(env: KneeStrideEnv, seed: int, n_steps: int = 3):
    observation, _ = env.reset(seed=seed)
    observations, rewards = [observation], []
    for k in range(n_steps):
        observation, reward, terminated, truncated, info = env.step(np.full(3, 0.1 * k))
        observations.append(observation)
        rewards.append(reward)
        assert not (terminated or truncated)
    return np.array(observations), np.array(rewards), info


def test_same_seed_same_trajectory_on_the_walker(subject):
    env = KneeStrideEnv(subject, warmup_strides=1)
    first = rollout(env, seed=3)
    second = rollout(env, seed=3)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    other = rollout(env, seed=4, n_steps=1)
    assert not np.array_equal(first[0][0], other[0][0])


def test_step_reward_and_info_match_the_agents_costs():
    env = KneeStrideEnv(walker_factory=fake_factory(), fall_cost=30.0)
    observation, info = env.reset(seed=0)
    assert info["warmup_strides"] == 6
    action = np.array([0.2, -0.1, 0.3], dtype=np.float32)
    next_observation, reward, terminated, truncated, info = env.step(action)
    agent = HarmonicQAgent("fourier")
    agent.evaluate(FakeWalker(0), 1)  # builds the agent's representation
    expected = agent.representation_.cost(observation, action.astype(np.float64))
    assert reward == pytest.approx(-expected)
    assert info["cost_tracking"] + info["cost_action"] == pytest.approx(expected)
    assert info["cost_fall"] == 0.0 and not terminated and not truncated
    assert set(info) == {
        "knee_rmse_deg", "knee", "action", "duration_s", "speed_m_s", "fell",
        "cost_tracking", "cost_action", "cost_fall",
    }  # fmt: skip
    assert info["knee"]["swe"] == env.scaling.to_knee(action.astype(np.float64))["swe"]
    np.testing.assert_allclose(next_observation, agent.representation_.state(env.walker.last_curve))


def test_a_fall_terminates_with_the_fall_cost_and_needs_a_reset():
    env = KneeStrideEnv(walker_factory=fake_factory(fall_every=9), warmup_strides=2, fall_cost=12.5)
    env.reset(seed=1)
    for _ in range(20):
        observation, reward, terminated, _, info = env.step(np.zeros(3, dtype=np.float32))
        if terminated:
            break
    assert terminated and info["fell"] and reward == -12.5 and info["cost_fall"] == 12.5
    np.testing.assert_array_equal(observation, np.zeros(13))
    with pytest.raises(RuntimeError, match=r"call reset\(\) first"):
        env.step(np.zeros(3, dtype=np.float32))
    env.reset(seed=2)
    env.step(np.zeros(3, dtype=np.float32))


def test_actions_are_clipped_and_checked():
    env = KneeStrideEnv(walker_factory=fake_factory())
    env.reset(seed=0)
    *_, info = env.step(np.array([5.0, -5.0, 0.0], dtype=np.float32))
    np.testing.assert_array_equal(info["action"], [1.0, -0.5, 0.0])
    with pytest.raises(ValueError, match="must be 3 finite numbers"):
        env.step(np.array([np.nan, 0.0, 0.0]))


def test_registered_with_a_time_limit():
    assert ENV_ID in gymnasium.registry and "KneeStrideEnv" in learning.__all__
    env = gymnasium.make(ENV_ID, walker_factory=fake_factory(), max_episode_steps=2)
    env.reset(seed=0)
    assert env.step(env.action_space.sample())[3] is False
    assert env.step(env.action_space.sample())[3] is True
    assert env.spec.max_episode_steps == 2
    assert gymnasium.spec(ENV_ID).max_episode_steps == 200


def test_learning_imports_without_gymnasium():
    code = (
        "import sys; sys.modules['gymnasium'] = None\n"
        "import learning\n"
        "assert learning.HarmonicQAgent and learning.LinearQ\n"
        "try:\n"
        "    learning.KneeStrideEnv\n"
        "except ImportError as error:\n"
        "    print(error)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "needs gymnasium: pip install 'kneestudy[rl]'" in result.stdout
