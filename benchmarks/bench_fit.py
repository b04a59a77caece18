"""The Q fit's cost against its data, and its share of a stride's physics.

A ``HarmonicQAgent`` walks the default subject for ``--strides`` strides (one phase, swing
extension, and all four; ``--cache DIR`` keeps the walked datasets for the next run). On the last
``N`` of its transitions, for ``N`` from 500 to 8,000, this times in one process and interleaved
round by round:

* ``LinearQ.fit`` as the agent calls it (from :class:`learning.moments.BellmanMoments` kept as
  batches arrive: ``O(p²)`` per gradient step plus the rows where the action box or the clip at 0
  binds);
* the same estimator written on explicit features (``Ψ`` of shape ``(N, p)``, the residuals and
  the gradient formed row by row), with the same bootstrap (``LinearQ._minimise``): what the
  sums save, and an oracle of them. Both start from the agent's final weights; their weights
  agree to ~1e-11 relative;
* the greedy step of a stride (``LinearQ.greedy`` within the safety window, one state);
* raw ``mj_step`` for one stride's physics steps from a walking state (as ``bench_walker.py``).

Thread CPU time with one BLAS thread (as the agent runs). The share is
``(fit + batch_size greedy steps) / (batch_size strides of raw physics)``: what learning adds to
the physics of the strides between two fits. The goal set for it: <= 5 % at N = 8,000.

    python benchmarks/bench_fit.py [--strides 8000] [--rounds 3] [--cache DIR]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import mujoco
import numpy as np

from kneestudy.cohort import Subject
from kneestudy.gait import Walker
from kneestudy.learning.agent import PRIOR_STRENGTH, HarmonicQAgent
from kneestudy.learning.moments import BellmanMoments, quadratic_features
from kneestudy.learning.persistence import DATA_KEYS
from kneestudy.learning.qfunction import LinearQ
from kneestudy.learning.threads import single_blas_thread

SIZES = (500, 1000, 2000, 4000, 8000)
CONFIGURATIONS = {"one phase (swe)": ("swe",), "four phases": ("stf", "ste", "swf", "swe")}
STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def walked_agent(phases: tuple[str, ...], strides: int, cache: Path | None) -> HarmonicQAgent:
    """The agent after ``strides`` learning strides (loaded from ``cache`` if it is there)."""
    path = None if cache is None else cache / f"agent_{'_'.join(phases)}_{strides}.npz"
    if path is not None and path.exists():
        return HarmonicQAgent.load(path)
    agent = HarmonicQAgent(phases=phases, random_state=0)
    agent.fit(Walker(Subject.from_anthropometry(1.75, 75.0, "male"), seed=1), strides)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        agent.save(path)
    return agent


def reference_fit(model: LinearQ, data: dict[str, np.ndarray], weights: np.ndarray) -> np.ndarray:
    """The projected-Bellman fit on explicit features (50 steps, the agent's settings)."""
    s, u, g, s_next = (data[key] for key in DATA_KEYS[:4])
    live = ~data["terminal"]
    psi = quadratic_features(np.concatenate([s, u, np.ones((len(g), 1))], axis=1))
    gram = psi.T @ psi / len(g)
    precondition = model._preconditioner(gram)
    initial = model._initial_weights()
    r, velocity, start = weights.copy(), np.zeros_like(weights), None
    for i in range(1, 51):
        bootstrap = np.zeros(len(g))
        u_min, minima = model._minimise(s_next[live], r, start=start)
        start = u_min
        bootstrap[live] = np.maximum(minima, 0.0)
        residual = psi @ r - g - model.gamma * bootstrap
        direction = precondition(psi.T @ residual / len(g) + model.ridge * (r - initial))
        if direction @ velocity > 0.0:
            velocity = np.zeros_like(r)
        velocity = 0.9 * velocity - 0.1 * (0.7 / (1.0 + (i - 1) / 10.0)) * direction
        r = r + velocity
    return r


def cpu_s(function) -> tuple[float, object]:
    started = time.thread_time()
    result = function()
    return time.thread_time() - started, result


def raw_stride_s(strides: int = 20) -> float:
    """Thread CPU seconds of raw ``mj_step`` for one stride's physics steps."""
    walker = Walker(Subject.from_anthropometry(1.75, 75.0, "male"), seed=0)
    records = walker.walk(strides)
    steps = sum(r.duration_s for r in records) / walker.model.opt.timestep / strides
    state = np.empty(mujoco.mj_stateSize(walker.model, STATE))
    mujoco.mj_getState(walker.model, walker.data, state, STATE)
    data, ctrl = mujoco.MjData(walker.model), walker.data.ctrl.copy()
    total, done = 0.0, 0
    while done < 20_000:
        mujoco.mj_setState(walker.model, data, state, STATE)
        data.ctrl[:] = ctrl
        started = time.thread_time()
        mujoco.mj_step(walker.model, data, nstep=250)
        total += time.thread_time() - started
        done += 250
    return total / done * steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=int, default=8000)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--cache", type=Path, default=None, metavar="DIR")
    args = parser.parse_args()
    with single_blas_thread():
        for label, phases in CONFIGURATIONS.items():
            agent = walked_agent(phases, args.strides, args.cache)
            batch = agent.batch_size
            stride_s = raw_stride_s()
            print(f"\n{label}: {agent.q_.n_features} features, walked {args.strides} strides")
            print("     N   fit ms (sums)   reference ms   ratio   greedy ms   share of physics")
            for n in (size for size in SIZES if size <= agent._data["costs"].shape[0]):
                data = {key: value[-n:] for key, value in agent._data.items()}
                moments = BellmanMoments.of(
                    *(data[key] for key in DATA_KEYS[:4]), terminal=data["terminal"]
                )
                model = LinearQ(**{**agent.q_.get_params(), "ridge": PRIOR_STRENGTH / n})
                weights = agent.q_.weights_
                states = data["next_states"][:batch]
                window = agent.greedy_window()
                fits, references, greedy = [], [], []
                for _ in range(args.rounds):
                    model.weights_ = weights.copy()
                    seconds, _ = cpu_s(
                        lambda m=model, d=data, ms=moments: m.fit(
                            *(d[key] for key in DATA_KEYS[:4]),
                            terminal=d["terminal"],
                            n_iter=50,
                            learning_rate=0.7,
                            momentum=0.9,
                            warm_start=True,
                            moments=ms,
                        )
                    )
                    fits.append(seconds)
                    fitted = model.weights_.copy()
                    seconds, expected = cpu_s(
                        lambda m=model, d=data, w=weights: reference_fit(m, d, w)
                    )
                    references.append(seconds)
                    seconds, _ = cpu_s(
                        lambda m=model, s=states, w=window: [m.greedy(x, within=w) for x in s]
                    )
                    greedy.append(seconds / len(states))
                    gap = np.max(np.abs(fitted - expected)) / np.max(np.abs(expected))
                fit_s, ref_s = statistics.median(fits), statistics.median(references)
                greedy_s = statistics.median(greedy)
                share = (fit_s + batch * greedy_s) / (batch * stride_s)
                print(
                    f"{n:6d}   {1e3 * fit_s:13.1f}   {1e3 * ref_s:12.1f}   {ref_s / fit_s:5.1f}"
                    f"   {1e3 * greedy_s:9.3f}   {100 * share:6.1f} %   (weights within {gap:.0e})"
                )
            print(f"   raw physics per stride: {1e3 * stride_s:.2f} ms CPU")


if __name__ == "__main__":
    main()
