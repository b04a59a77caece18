"""``learning.qfunction.box_qp`` against per-row bounded-variable least squares, interleaved.

The Q-learner's bootstrap minimises its quadratic Q over the action box once per stored
transition at every gradient step (12 dimensions with all four phases tuned). This script
captures those problems from a four-phase ``HarmonicQAgent`` fit on the default subject (the
Hessian, the linear terms and the box of every ``box_qp`` call), then times, in one process and
interleaved round by round, ``box_qp`` on each call's rows (from the call's own starting guesses:
the fit's previous gradient step's minimisers) against ``scipy.optimize.lsq_linear``
(method ``"bvls"``, exact) row by row on the same problems, and checks that both give the same
minimisers (the largest excess of ``box_qp``'s objective, relative to its scale). It prints the
CPU seconds of each and their ratio.

Run: ``python benchmarks/bench_box_qp.py [--strides 300] [--rounds 3] [--representation time]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.linalg
import scipy.optimize

from kneestudy.cohort import Subject
from kneestudy.gait import Walker
from kneestudy.learning import qfunction
from kneestudy.learning.agent import HarmonicQAgent

PHASES = ("stf", "ste", "swf", "swe")


def capture(representation: str, strides: int) -> list[tuple[np.ndarray | None, ...]]:
    """Every ``box_qp`` call of a four-phase fit: ``(G, c, low, high, start)``."""
    calls: list[tuple[np.ndarray, ...]] = []
    original = qfunction.box_qp

    def recording(hessian, linear, low, high, *, start=None):
        arrays = tuple(np.array(a, dtype=np.float64) for a in (hessian, linear, low, high))
        calls.append((*arrays, None if start is None else np.array(start, dtype=np.float64)))
        return original(hessian, linear, low, high, start=start)

    qfunction.box_qp = recording
    try:
        agent = HarmonicQAgent(representation=representation, phases=PHASES, random_state=0)
        agent.fit(Walker(Subject.from_anthropometry(1.75, 75.0, "male"), seed=1), strides)
    finally:
        qfunction.box_qp = original
    return calls


def bvls_rows(hessian, linear, low, high) -> np.ndarray:
    """The exact minimisers, one ``lsq_linear`` call per row."""
    lower = scipy.linalg.cholesky(hessian, lower=True)
    out = np.empty_like(linear)
    for k, c in enumerate(np.atleast_2d(linear)):
        target = -scipy.linalg.solve_triangular(lower, c, lower=True)
        out[k] = scipy.optimize.lsq_linear(lower.T, target, bounds=(low, high), method="bvls").x
    return out


def objective(hessian, linear, u) -> np.ndarray:
    return 0.5 * np.einsum("ki,ij,kj->k", u, hessian, u) + np.einsum("ki,ki->k", linear, u)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--representation", choices=("fourier", "time"), default="time")
    args = parser.parse_args()
    calls = capture(args.representation, args.strides)
    rows = sum(np.atleast_2d(c[1]).shape[0] for c in calls)
    print(f"{len(calls)} box_qp calls, {rows} rows, m = {calls[0][0].shape[0]}")
    times = {"box_qp": 0.0, "bvls per row": 0.0}
    worst = 0.0
    for _ in range(args.rounds):
        for call in calls:
            start = time.process_time()
            fast = qfunction.box_qp(*call[:4], start=call[4])
            times["box_qp"] += time.process_time() - start
            start = time.process_time()
            exact = bvls_rows(*call[:4])
            times["bvls per row"] += time.process_time() - start
            f_fast, f_exact = objective(call[0], call[1], fast), objective(call[0], call[1], exact)
            scale = 1.0 + np.abs(f_exact)
            worst = max(worst, float(np.max((f_fast - f_exact) / scale)))
    ratio = times["bvls per row"] / times["box_qp"]
    print(
        f"CPU s over {args.rounds} rounds: box_qp {times['box_qp']:.2f}, "
        f"bvls per row {times['bvls per row']:.2f}; ratio {ratio:.1f}x"
    )
    print(f"largest objective excess of box_qp over bvls, relative: {worst:.2e}")


if __name__ == "__main__":
    main()
