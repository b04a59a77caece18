"""Tests of learning/env.py: Gymnasium conformance, determinism, registration, falls, rendering,
normalised actions and walker reuse across resets."""

from __future__ import annotations

import re
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
import threadpoolctl
from gymnasium.utils.env_checker import check_env

from kneestudy import learning
from kneestudy.cohort import Subject
from kneestudy.infra.errors import InputError
from kneestudy.learning.actions import ActionScaling
from kneestudy.learning.agent import HarmonicQAgent
from kneestudy.learning.env import ENV_ID, RENDER_HEIGHT_PX, RENDER_WIDTH_PX, KneeStrideEnv

from .fakes import FakeWalker

#: Warnings check_env gives for deliberate choices: unbounded feature boxes, the asymmetric box.
DELIBERATE = ".*(infinity|symmetric and normalized).*"


def fake_factory(**kwargs):
    return lambda subject, seed, day: FakeWalker(seed, **kwargs)


class CountingFactory:
    """A walker factory that keeps every walker it built and the arguments it got."""

    def __init__(self, walker_class: type = FakeWalker, **kwargs) -> None:
        self.walker_class, self.kwargs = walker_class, kwargs
        self.calls: list[tuple[object, int, int]] = []
        self.walkers: list[FakeWalker] = []

    def __call__(self, subject, seed, day):
        self.calls.append((subject, seed, day))
        self.walkers.append(self.walker_class(seed, **self.kwargs))
        return self.walkers[-1]


class NoRestartWalker:
    """A factory walker without ``restart``: the stride interface of a FakeWalker, nothing else."""

    def __init__(self, seed: int, **kwargs) -> None:
        self._walker = FakeWalker(seed, **kwargs)
        self.body = self._walker.body

    @property
    def n_strides(self) -> int:
        return self._walker.n_strides

    def step_stride(self, knee=None):
        return self._walker.step_stride(knee)


def check_env_quietly(env, **kwargs) -> list[str]:
    """check_env with the deliberate warnings ignored; returns the other warnings' messages."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, **kwargs)
    others = [str(w.message) for w in caught]
    return [m for m in others if not re.match(DELIBERATE, m, flags=re.DOTALL)]


@pytest.fixture(scope="module")
def subject() -> Subject:
    return Subject.from_anthropometry(1.75, 75.0, "male")


def test_make_with_rgb_array_renders_and_passes_check_env_on_the_mujoco_walker():
    # stable-baselines3's make_vec_env makes the env exactly so (and falls over on a ValueError).
    env = gymnasium.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.dtype == np.uint8 and first.shape == (RENDER_HEIGHT_PX, RENDER_WIDTH_PX, 3)
    env.step(env.action_space.sample())
    assert not np.array_equal(env.render(), first)
    # Also re-makes the env from its spec for every declared render mode, and closes it twice.
    assert check_env_quietly(env.unwrapped) == []
    env.close()


@pytest.mark.parametrize("observation", ["features", "curve"])
@pytest.mark.parametrize("representation", ["fourier", "time"])
def test_check_env_passes_for_every_variant(observation, representation):
    env = KneeStrideEnv(
        representation=representation,
        observation=observation,
        phases=("swf", "swe"),
        walker_factory=fake_factory(),
    )
    assert check_env_quietly(env, skip_render_check=True) == []
    width = {"features": {"fourier": 13, "time": 8}[representation], "curve": 101}[observation]
    assert env.observation_space.shape == (width,)
    assert env.action_space.shape == (6,)


def test_all_four_phases_make_a_twelve_dimensional_action():
    env = KneeStrideEnv(phases=("stf", "ste", "swf", "swe"), walker_factory=fake_factory())
    assert check_env_quietly(env, skip_render_check=True) == []
    assert env.action_space.shape == (12,)
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.zeros(12, dtype=np.float32))
    assert not terminated and set(info["knee"]) == {"stf", "ste", "swf", "swe"}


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
    env = KneeStrideEnv(subject)
    first = rollout(env, seed=3)
    assert env.walker.n_restarts == 1
    second = rollout(env, seed=3)
    # The second episode restarted the walker the first one walked on, after 3 strides.
    assert env.walker.n_restarts == 2
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    other = rollout(env, seed=4, n_steps=1)
    assert not np.array_equal(first[0][0], other[0][0])


def test_step_reward_and_info_match_the_agents_costs():
    env = KneeStrideEnv(walker_factory=fake_factory(), fall_cost=30.0)
    observation, info = env.reset(seed=0)
    assert info["warmup_strides"] == 1 and info["walker_built"]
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
        "from kneestudy import learning\n"
        "assert learning.HarmonicQAgent and learning.LinearQ\n"
        "try:\n"
        "    learning.KneeStrideEnv\n"
        "except ImportError as error:\n"
        "    print(error)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "needs gymnasium: pip install 'kneestudy[rl]'" in result.stdout


# ------------------------------------------------------------------------------ rendering


def test_render_modes_none_rgb_array_and_refused():
    assert KneeStrideEnv(walker_factory=fake_factory()).render() is None
    env = KneeStrideEnv(walker_factory=fake_factory(), render_mode="rgb_array")
    target_only = env.render()  # before any stride
    assert target_only.shape == (RENDER_HEIGHT_PX, RENDER_WIDTH_PX, 3)
    env.reset(seed=0)
    after_reset = env.render()
    env.step(np.zeros(3, dtype=np.float32))
    after_step = env.render()
    assert after_step.dtype == np.uint8 and after_step.flags.c_contiguous
    assert not np.array_equal(target_only, after_reset)
    assert not np.array_equal(after_reset, after_step)
    env.close()
    env.close()  # twice is allowed; rendering again builds a new figure
    assert env.render().shape == after_step.shape
    with pytest.raises(InputError, match=r"render_mode must be None \(no rendering\) or one of "):
        KneeStrideEnv(render_mode="human")


def test_check_env_with_rgb_array_through_make():
    env = gymnasium.make(ENV_ID, render_mode="rgb_array", walker_factory=fake_factory())
    assert check_env_quietly(env.unwrapped) == []


def test_a_sync_vector_env_of_rgb_array_envs_steps_and_renders():
    def make() -> gymnasium.Env:
        return gymnasium.make(ENV_ID, render_mode="rgb_array", walker_factory=fake_factory())

    envs = gymnasium.vector.SyncVectorEnv([make] * 2)
    observations, _ = envs.reset(seed=0)
    assert observations.shape == (2, 13)
    for _ in range(3):
        observations, rewards, terminated, truncated, _ = envs.step(envs.action_space.sample())
        assert not (terminated.any() or truncated.any())
    assert observations.shape == (2, 13) and rewards.shape == (2,)
    assert not np.array_equal(observations[0], observations[1])  # seeds 0 and 1
    frames = envs.render()
    assert [f.shape for f in frames] == [(RENDER_HEIGHT_PX, RENDER_WIDTH_PX, 3)] * 2
    envs.close()


# ------------------------------------------------------------------------------ normalised actions


def test_check_env_passes_with_normalized_actions_without_the_box_warning():
    env = KneeStrideEnv(walker_factory=fake_factory(), normalize_actions=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    assert not [w for w in caught if "symmetric" in str(w.message)]
    box = env.action_space
    assert box.dtype == np.float32
    np.testing.assert_array_equal(box.low, -1.0)
    np.testing.assert_array_equal(box.high, 1.0)


def test_normalized_corners_reach_the_physical_box_and_naive_maps_to_zero():
    env = KneeStrideEnv(
        walker_factory=fake_factory(), normalize_actions=True, phases=("swf", "swe")
    )
    box = ActionScaling(("swf", "swe"), 75.0)
    env.reset(seed=0)
    *_, info = env.step(-np.ones(6, dtype=np.float32))
    np.testing.assert_array_equal(info["action"], box.low)
    *_, info = env.step(np.ones(6, dtype=np.float32))
    np.testing.assert_array_equal(info["action"], box.high)
    *_, info = env.step(np.full(6, 3.0, dtype=np.float32))  # clipped to +1 first
    np.testing.assert_array_equal(info["action"], box.high)
    naive = env.naive_action
    np.testing.assert_allclose(naive, [0, 0, 2 / np.log2(3) - 1, 0, -0.5, 2 / np.log2(3) - 1])
    *_, info = env.step(naive.astype(np.float32))
    np.testing.assert_allclose(info["action"], 0.0, atol=1e-7)
    np.testing.assert_allclose(env.walker.actions[-1], 0.0, atol=1e-7)  # the walker walked naive
    assert info["knee"]["swe"].damping_nms_per_rad == pytest.approx(
        env.scaling.naive["swe"].damping_nms_per_rad
    )
    np.testing.assert_array_equal(KneeStrideEnv(walker_factory=fake_factory()).naive_action, 0.0)


def test_the_docstring_states_the_box_and_the_naive_position_the_code_has():
    doc = KneeStrideEnv.__doc__
    high = ActionScaling(("swe",), 75.0).high
    assert high[2] == pytest.approx(np.log2(1.5)) and f"log2 1.5 ≈ {high[2]:.3f}" in doc
    naive = KneeStrideEnv(normalize_actions=True).naive_action
    assert naive[1] == -0.5 and f"≈ {naive[2]:.14f}" in doc


# ------------------------------------------------------------------------------ resets


def test_same_seed_same_episode_whatever_ran_before():
    def episode(env: KneeStrideEnv, seed: int | None):
        observation, info = env.reset(seed=seed)
        steps = [env.step(np.array([0.1 * k, 0.2, -0.3], dtype=np.float32)) for k in range(4)]
        return observation, info, [(s[0], s[1]) for s in steps]

    env = KneeStrideEnv(walker_factory=fake_factory(carry=0.5))
    first = episode(env, 7)
    unseeded = [episode(env, None) for _ in range(2)]
    again = episode(env, 7)
    assert not again[1]["walker_built"]
    other = KneeStrideEnv(walker_factory=fake_factory(carry=0.5))
    episode(other, 8)
    fresh = episode(other, 7)  # builds the walker of seed 7 again
    assert fresh[1]["walker_built"]
    for run in (again, fresh):
        np.testing.assert_array_equal(run[0], first[0])
        for (obs, reward), (obs_1, reward_1) in zip(run[2], first[2], strict=True):
            np.testing.assert_array_equal(obs, obs_1)
            assert reward == reward_1
    assert not np.array_equal(unseeded[0][0], unseeded[1][0])  # a new noise stream per episode


def test_reset_restarts_the_walker_and_walks_one_stride():
    factory = CountingFactory()
    env = KneeStrideEnv(walker_factory=factory)
    _, info = env.reset(seed=0)
    assert len(factory.calls) == 1 and info["walker_built"]
    walker = factory.walkers[0]
    for _ in range(5):
        env.step(np.zeros(3, dtype=np.float32))
        strides = walker.n_strides
        _, info = env.reset()
        assert walker.n_strides - strides == 1 == info["warmup_strides"]
        assert not info["walker_built"] and info["walker_seed"] == factory.calls[0][1]
    assert len(factory.calls) == 1 and walker.n_restarts == 6 and env.walker is walker
    env.reset(seed=0)  # the same seed draws the same walker seed: no new walker
    assert len(factory.calls) == 1


def test_a_walker_without_restart_is_built_anew_at_every_reset():
    factory = CountingFactory(NoRestartWalker)
    env = KneeStrideEnv(walker_factory=factory, warmup_strides=3)
    seeds = [env.reset(seed=0)[1]["walker_seed"], env.reset()[1]["walker_seed"]]
    assert len(factory.calls) == 2 and [call[1] for call in factory.calls] == seeds
    assert all(w.n_strides == 3 for w in factory.walkers)
    assert env.reset(seed=0)[1]["episode_seed"] == seeds[0]


def test_reset_options_change_the_day_and_the_subject():
    factory = CountingFactory()
    env = KneeStrideEnv(walker_factory=factory)
    env.reset(seed=0)
    _, info = env.reset(options={"day": 1})
    assert info["walker_built"] and factory.calls[-1][2] == 1 and env.day == 1
    env.reset()
    env.reset(options={"day": 1})
    assert len(factory.calls) == 2  # day 1 is kept; asking for it again builds nothing
    heavy = Subject.from_anthropometry(1.80, 95.0, "male")
    env.reset(options={"subject": heavy, "day": 2})
    assert factory.calls[-1][0] is heavy and factory.calls[-1][2] == 2 and env.subject is heavy
    assert len(factory.calls) == 3


def test_bad_reset_options_are_refused_with_the_allowed_keys():
    env = KneeStrideEnv(walker_factory=fake_factory())
    with pytest.raises(InputError, match=r"options has unknown key\(s\) \['speed'\]; "
                       r"allowed: \['day', 'subject'\]"):  # fmt: skip
        env.reset(options={"speed": 1.2, "day": 1})
    with pytest.raises(InputError, match=r"options.day must be an integer >= 0 .*got -1"):
        env.reset(options={"day": -1})
    with pytest.raises(InputError, match=r"options.day must be an integer >= 0 .*got 1.5"):
        env.reset(options={"day": 1.5})
    with pytest.raises(InputError, match="day must be an integer >= 0"):
        KneeStrideEnv(day=True)
    with pytest.raises(RuntimeError, match=r"call reset\(\) first"):
        env.step(np.zeros(3, dtype=np.float32))


class BlasRecordingWalker(FakeWalker):
    """Records the BLAS thread limits in force while it walks."""

    blas_threads: list[int]

    def step_stride(self, knee=None):
        infos = threadpoolctl.threadpool_info()
        self.blas_threads = [
            *getattr(self, "blas_threads", []),
            *(i["num_threads"] for i in infos if i["user_api"] == "blas"),
        ]
        return super().step_stride(knee)


def test_step_and_reset_walk_with_one_blas_thread():
    env = KneeStrideEnv(walker_factory=lambda subject, seed, day: BlasRecordingWalker(seed))
    env.reset(seed=0)
    env.step(np.zeros(3, dtype=np.float32))
    assert env.walker.blas_threads and set(env.walker.blas_threads) == {1}


def _fresh_interpreter(code: str) -> list[str]:
    """Run ``code`` in a new Python process; return its stdout's words (it must exit 0)."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def test_v1_resolves_in_a_fresh_interpreter_after_import_kneestudy():
    code = (
        "import gymnasium, sys, kneestudy\n"
        "assert 'mujoco' not in sys.modules and 'kneestudy.learning' not in sys.modules\n"
        "env = gymnasium.make('kneestudy/KneeStride-v1')\n"
        "space = env.action_space\n"
        "assert (space.low == -1).all() and (space.high == 1).all(), space\n"
        "print(env.spec.max_episode_steps, space.shape)\n"
    )
    assert _fresh_interpreter(code) == ["200", "(3,)"]


def test_the_module_prefixed_id_resolves_without_importing_kneestudy_first():
    """A worker that SB3's SubprocVecEnv (forkserver) or any spawned process starts has not
    imported kneestudy: ``kneestudy:kneestudy/KneeStride-v1`` makes Gymnasium import it."""
    code = (
        "import gymnasium\n"
        "env = gymnasium.make('kneestudy:kneestudy/KneeStride-v1')\n"
        "print(env.spec.id, env.action_space.shape)\n"
    )
    assert _fresh_interpreter(code) == ["kneestudy/KneeStride-v1", "(3,)"]


def test_spawned_vector_workers_build_the_env_from_its_id():
    """Gymnasium's own process-based vector env, with workers started by spawn (which import
    nothing of the parent's): two MuJoCo walkers, one stride each."""
    envs = gymnasium.make_vec(
        "kneestudy:kneestudy/KneeStride-v1",
        num_envs=2,
        vectorization_mode="async",
        vector_kwargs={"context": "spawn"},
    )
    try:
        observations, _ = envs.reset(seed=0)
        assert observations.shape == (2, 13)
        after, rewards, *_ = envs.step(np.zeros((2, 3), dtype=np.float32))
        assert after.shape == (2, 13) and np.isfinite(rewards).all()
        assert not np.array_equal(after[0], after[1])  # seeds 0 and 1: two walkers of their own
    finally:
        envs.close()


@pytest.mark.parametrize("algorithm", ["PPO", "SAC"])
def test_sb3_trains_from_the_id_alone_in_subprocess_workers(algorithm):
    """stable-baselines3 as its users build it: ``make_vec_env`` with ``SubprocVecEnv`` (its
    workers start by forkserver and import nothing of ours), then a few learning steps."""
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    envs = make_vec_env(
        "kneestudy:kneestudy/KneeStride-v1", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv
    )
    try:
        if algorithm == "PPO":
            model = sb3.PPO("MlpPolicy", envs, n_steps=4, batch_size=4, n_epochs=1, seed=0)
        else:
            model = sb3.SAC("MlpPolicy", envs, learning_starts=2, batch_size=4, seed=0)
        model.learn(total_timesteps=8)
        action, _ = model.predict(envs.reset(), deterministic=True)
        assert action.shape == (2, 3) and np.all(np.abs(action) <= 1.0)
    finally:
        envs.close()
