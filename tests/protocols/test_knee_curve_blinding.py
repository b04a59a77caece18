"""A blinded crossover's open knee curves: pooled per subject over both arm codes, so that with
the open session RMSEs they give no arm's stride spread (the spread names an exploring agent).

The attack: a session's mean squared knee error is the squared error of its mean curve plus the
stride spread, so an analyst with each session's mean curve and RMSE gets each session's spread
and names the agent's code as the one that spreads more. It must hit on every subject with
per-session curves (the attack works) and at chance with the pooled curves."""

from __future__ import annotations

import numpy as np

from kneestudy.gait.cycle import CYCLE_POINTS
from kneestudy.protocols.tables import pool_knee_curves

N_SUBJECTS = 200
STRIDES = 30


def _session_rows(subject: str, session: int, code: str, strides: np.ndarray) -> list[dict]:
    mean = strides.mean(axis=0)
    sd = strides.std(axis=0, ddof=1) if len(strides) > 1 else np.full(CYCLE_POINTS, np.nan)
    return [
        {
            "subject_id": subject,
            "session": session,
            "arm_code": code,
            "cycle_pct": c,
            "knee_mean_deg": float(mean[c]),
            "knee_sd_deg": float(sd[c]),
            "n_strides": len(strides),
        }
        for c in range(CYCLE_POINTS)
    ]


def _study(seed: int):
    """Per subject two sessions with the same mean squared error: the agent's (codes drawn at
    random) spreads 3× more from stride to stride and is as much closer to the target on average.
    Returns the per-session curve rows, each session's mean squared error, the target and the
    agent's code per subject."""
    rng = np.random.default_rng(seed)
    target = 30.0 * np.sin(np.linspace(0.0, np.pi, CYCLE_POINTS))
    rows, mse, agent = [], {}, {}
    for i in range(N_SUBJECTS):
        subject = f"S{i:03d}"
        agent[subject] = str(rng.choice(["A", "B"]))
        for session, code in enumerate("AB", start=1):
            spread = 3.0 if code == agent[subject] else 1.0
            bias = np.sqrt(max(12.0 - spread**2, 0.0))  # bias² + spread² = 12 deg²
            strides = target + bias + spread * rng.standard_normal((STRIDES, CYCLE_POINTS))
            rows += _session_rows(subject, session, code, strides)
            mse[(subject, session)] = float(np.mean((strides - target) ** 2))
    return rows, mse, target, agent


def _hit_rate(curves: dict[tuple[str, int], np.ndarray], mse, target, agent) -> float:
    """The attack: per subject, the code whose session's spread (MSE minus the squared error of
    the mean curve the analyst holds for it) is larger; ties count half."""
    hits = 0.0
    for subject, code in agent.items():
        spread = {
            c: mse[(subject, s)] - float(np.mean((curves[(subject, s)] - target) ** 2))
            for s, c in enumerate("AB", start=1)
        }
        if np.isclose(spread["A"], spread["B"], rtol=0.0, atol=1e-9):
            hits += 0.5
        else:
            hits += float(max(spread, key=spread.get) == code)
    return hits / len(agent)


def test_the_spread_attack_hits_with_session_curves_and_is_at_chance_with_pooled_ones():
    with_sessions, with_pooled = [], []
    for seed in range(3):
        rows, mse, target, agent = _study(seed)
        per_session: dict[tuple[str, int], list[float]] = {}
        for r in rows:
            per_session.setdefault((r["subject_id"], r["session"]), []).append(r["knee_mean_deg"])
        curves = {key: np.array(curve) for key, curve in per_session.items()}
        with_sessions.append(_hit_rate(curves, mse, target, agent))
        pooled = {}
        by_subject: dict[str, list[dict]] = {}
        for r in rows:
            by_subject.setdefault(r["subject_id"], []).append(r)
        for subject, own in by_subject.items():
            curve = np.array([r["knee_mean_deg"] for r in pool_knee_curves(own, subject)])
            pooled[(subject, 1)] = pooled[(subject, 2)] = curve  # the analyst's best: the pool
        with_pooled.append(_hit_rate(pooled, mse, target, agent))
    assert min(with_sessions) >= 0.95
    # What is left is comparing the two sessions' outcomes, equal by construction: chance, within
    # 3 binomial SEs of 0.5 over the 600 subjects.
    assert abs(np.mean(with_pooled) - 0.5) <= 3.0 * np.sqrt(0.25 / (3 * N_SUBJECTS))


def test_the_pooled_curves_do_not_change_when_the_codes_are_swapped():
    rows, *_ = _study(3)
    swapped = [{**r, "arm_code": "B" if r["arm_code"] == "A" else "A"} for r in rows]
    assert pool_knee_curves(rows, "S007") == pool_knee_curves(swapped, "S007")


def test_the_pooled_curve_is_the_mean_and_sd_of_all_the_strides():
    rng = np.random.default_rng(7)
    sessions = [rng.normal(10.0 * k, 1.0 + k, (n, CYCLE_POINTS)) for k, n in enumerate((5, 1, 9))]
    rows = [
        row
        for k, strides in enumerate(sessions, start=1)
        for row in _session_rows("S1", k, "AB"[k % 2], strides)
    ]
    pooled = pool_knee_curves(rows, "S1")
    everything = np.concatenate(sessions)
    np.testing.assert_allclose([r["knee_mean_deg"] for r in pooled], everything.mean(axis=0))
    np.testing.assert_allclose([r["knee_sd_deg"] for r in pooled], everything.std(axis=0, ddof=1))
    assert {(r["n_strides"], r["n_sessions"]) for r in pooled} == {(15, 3)}
    assert pool_knee_curves(rows, "nobody") == []
