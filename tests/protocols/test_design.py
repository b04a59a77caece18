"""Design expansion: balanced, reproducible randomisation; seeds by position; disjoint pool."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from kneestudy.protocols import expand, load_protocol
from kneestudy.protocols.kinds.blinded_crossover import allocation_key, crossover_sequences
from kneestudy.protocols.plan import child_seed
from tests.budget import call_budget

from .conftest import TINY_CROSSOVER, TINY_SECRET, write


def _crossover(
    tmp_path,
    *,
    n: int,
    days: int,
    design: str = "random_balanced",
    seed: int = 7,
    secret: str | None = TINY_SECRET,
):
    text = (
        TINY_CROSSOVER.replace("  n: 3\n", f"  n: {n}\n")
        .replace("  days: 2\n", f"  days: {days}\n")
        .replace("design: random_balanced", f"design: {design}")
        .replace("  seed: 7\n", f"  seed: {seed}\n")
    )
    loaded = load_protocol(write(tmp_path, text, f"x{n}-{days}-{design}-{seed}.yaml"))
    return expand(loaded, allocation_secret=secret)


@pytest.mark.parametrize("design", ["abab", "random_balanced"])
@pytest.mark.parametrize(("n", "days"), [(2, 2), (5, 4), (8, 6), (7, 10)])
def test_sequences_are_balanced_within_subjects_and_days(design, n, days):
    for seed in range(20):
        sequences = crossover_sequences(n, days, design, np.random.default_rng(seed))
        assert len(sequences) == n
        for sequence in sequences:
            assert len(sequence) == days
            assert sequence.count("A") == sequence.count("B") == days // 2
            if design == "abab":
                assert sequence in ("AB" * (days // 2), "BA" * (days // 2))
        for day in range(days):
            on_day = Counter(sequence[day] for sequence in sequences)
            assert abs(on_day["A"] - on_day["B"]) <= n % 2
        if design == "random_balanced" and n >= 4 and days >= 4:
            assert len(set(sequences)) > 2


def test_random_balanced_uses_orders_evenly():
    counts = Counter(crossover_sequences(60, 4, "random_balanced", np.random.default_rng(1)))
    assert set(counts) == {"AABB", "ABAB", "ABBA", "BAAB", "BABA", "BBAA"}
    assert set(counts.values()) == {10}


def test_the_key_is_either_way_round_and_the_design_is_reproducible(tmp_path):
    keys = {tuple(sorted(allocation_key(np.random.default_rng(s)).items())) for s in range(20)}
    assert keys == {(("A", "rl"), ("B", "naive")), (("A", "naive"), ("B", "rl"))}
    first = _crossover(tmp_path, n=6, days=4)
    again = _crossover(tmp_path, n=6, days=4)
    assert [p.sequence for p in first.subjects] == [p.sequence for p in again.subjects]
    assert first.allocation_key == again.allocation_key
    assert first.seeds() == again.seeds()
    other = [_crossover(tmp_path, n=6, days=4, seed=s) for s in (8, 9, 10)]
    assert any(
        [p.sequence for p in d.subjects] != [p.sequence for p in first.subjects] for d in other
    )


def test_the_sealed_key_carries_its_secret_so_its_hash_names_no_arm(tmp_path):
    import hashlib
    import json

    design = _crossover(tmp_path, n=6, days=4)
    data = design.allocation_key_bytes()
    sealed = json.loads(data)
    assert {k: sealed[k] for k in "AB"} == design.allocation_key
    assert sealed["nonce"] == design.key_nonce == TINY_SECRET
    assert _crossover(tmp_path, n=6, days=4).allocation_key_bytes() == data  # reproducible
    # the two keys without a nonce, as the file would hold them: neither matches the hash
    bare = [
        (json.dumps(key, indent=2, sort_keys=True) + "\n").encode()
        for key in ({"A": "rl", "B": "naive"}, {"A": "naive", "B": "rl"})
    ]
    assert hashlib.sha256(data).digest() not in {hashlib.sha256(b).digest() for b in bare}


def test_the_key_cannot_be_recomputed_from_the_open_protocol_and_seed(tmp_path):
    """On main the key followed from the study seed in the open manifest: one call to expand()
    named the agent's code. Now it follows from a secret that only the sealed key file holds."""
    fresh = [_crossover(tmp_path, n=6, days=4, secret=None) for _ in range(24)]
    assert len({d.key_nonce for d in fresh}) == 24
    assert {d.allocation_key["A"] for d in fresh} == {"rl", "naive"}
    # the open parts of the design do not depend on the secret
    assert len({tuple(p.sequence for p in d.subjects) for d in fresh}) == 1
    assert len({str(d.seeds()) for d in fresh}) == 1
    # the sealed secret gives the key back
    for design in fresh[:4]:
        again = _crossover(tmp_path, n=6, days=4, secret=design.key_nonce)
        assert again.allocation_key == design.allocation_key


def test_no_session_of_a_blinded_design_can_be_re_simulated_from_open_files(tmp_path):
    """With subject seeds from the open study seed, re-expanding the manifest's protocol with any
    secret and walking a subject's naive sessions matched sessions.csv bit for bit, naming the
    naive code. The subject seeds now come from the secret, and the open manifest omits them."""
    real = _crossover(tmp_path, n=3, days=2)
    guessed = _crossover(tmp_path, n=3, days=2, secret="f" * 32)
    for mine, theirs in zip(real.subjects, guessed.subjects, strict=True):
        assert mine.subject == theirs.subject and mine.sequence == theirs.sequence
        assert mine.walker_seed != theirs.walker_seed
        assert mine.target_seed != theirs.target_seed and mine.eval_seed != theirs.eval_seed
    assert real.seeds() == guessed.seeds() and real.seeds()["subjects"] == "sealed"
    again = _crossover(tmp_path, n=3, days=2)  # the sealed secret gives the same walks
    assert [p.walker_seed for p in again.subjects] == [p.walker_seed for p in real.subjects]
    # an open-label kind keeps its seeds from the study seed, listed
    open_label = expand(load_protocol("step_budget"))
    assert open_label.subjects[0].walker_seed == child_seed(
        open_label.loaded.settings.study.seed, 2, 0
    )
    assert isinstance(open_label.seeds()["subjects"], dict)


def _timing_attack_hits(design, order) -> float:
    """The live watcher's attack: the k-th job reported done is taken for the design's k-th job
    (the open protocol gives the design order), and the code whose jobs took longer (an agent's
    are slower: 2 time units against 1) for the agent's. 1 for a hit, 0 for a miss, ½ a tie."""
    took = [2.0 if design.allocation_key[job.job_id[-1]] == "rl" else 1.0 for job in order]
    mean = {
        code: np.mean(
            [t for t, job in zip(took, design.jobs, strict=True) if job.job_id[-1] == code]
        )
        for code in "AB"
    }
    if mean["A"] == mean["B"]:
        return 0.5
    return float(design.allocation_key[max(mean, key=mean.get)] == "rl")


def test_a_blinded_designs_jobs_run_in_an_order_its_secret_draws(tmp_path):
    """Design order would give the watcher every key; the order drawn from the secret leaves
    chance (within 3 binomial SEs of ½ over 200 studies). Every job runs once, whatever the
    order, and the secret gives the same order again."""
    in_design_order, in_run_order = [], []
    for k in range(200):
        design = _crossover(tmp_path, n=3, days=2, secret=f"{k:032x}")
        order = design.run_order()
        assert sorted(job.job_id for job in order) == sorted(job.job_id for job in design.jobs)
        in_design_order.append(_timing_attack_hits(design, design.jobs))
        in_run_order.append(_timing_attack_hits(design, order))
    assert np.mean(in_design_order) == 1.0
    assert abs(np.mean(in_run_order) - 0.5) <= 3.0 * np.sqrt(0.25 / 200)
    again = _crossover(tmp_path, n=3, days=2, secret=f"{7:032x}")
    assert again.run_order() == _crossover(tmp_path, n=3, days=2, secret=f"{7:032x}").run_order()
    open_label = expand(load_protocol("step_budget"))
    assert open_label.run_order() == open_label.jobs  # nothing to hide: design order


@pytest.mark.parametrize("secret", ["", "xyz", "0" * 31, "0" * 33, "g" * 32])
def test_a_malformed_allocation_secret_is_refused(tmp_path, secret):
    from kneestudy.infra.errors import InputError

    with pytest.raises(InputError, match="--allocation-secret must be 32 hex digits"):
        _crossover(tmp_path, n=2, days=2, secret=secret)


def test_jobs_are_blind_and_seeded_by_position(tmp_path):
    design = _crossover(tmp_path, n=3, days=2)
    assert [job.job_id for job in design.jobs] == [
        f"S00{k}-{code}" for k in (1, 2, 3) for code in "AB"
    ]
    for job in design.jobs:
        plan = job.entry.subject
        assert job.seed == child_seed(7, 5, plan.index, 0)
        # the subject seeds of a blinded design come from its secret (see below)
        assert plan.walker_seed == child_seed(int(design.key_nonce, 16), 2, plan.index)
        sessions = [d + 1 for d, c in enumerate(plan.sequence) if c == job.entry.arm_code]
        assert list(job.entry.sessions) == sessions
        assert job.entry.arm == design.allocation_key[job.entry.arm_code]
    # the cohort is drawn with the study seed itself
    from kneestudy.cohort import CohortSpec, generate

    assert list(design.cohort) == list(generate(CohortSpec(), 3, seed=7))


def test_seeds_are_distinct_across_purposes_and_positions():
    seeds = {child_seed(7, purpose, k) for purpose in range(1, 6) for k in range(50)}
    assert len(seeds) == 250


PVS = """\
study: {name: pvs, seed: 11}
cohort: {n: 7}
learning: {batch_size: 10, target_samples: 100}
outcome: {window_strides: 10}
protocol:
  kind: pretrained_vs_scratch
  test_subjects: 3
  budget_strides: 20
  pretrain: {pool_size: 4, strides_per_subject: 10}
  convergence: {window: 5}
"""


def test_pretraining_pool_is_disjoint_from_test_subjects(tmp_path):
    design = expand(load_protocol(write(tmp_path, PVS)))
    roles = Counter(plan.role for plan in design.subjects)
    assert roles == {"test": 3, "pretrain_pool": 4}
    pretrain = design.jobs[0]
    assert pretrain.job_id == "pretrain" and not pretrain.needs
    pool = {plan.subject_id for plan in pretrain.entry.pool}
    tested = {job.entry.subject.subject_id for job in design.jobs[1:]}
    assert len(pool) == 4 and len(tested) == 3 and not pool & tested
    for job in design.jobs[1:]:
        assert job.needs == (("pretrain",) if job.entry.init == "pretrained" else ())
    # both runs of a subject share their seeds (common random numbers)
    by_subject: dict[str, set[int]] = {}
    for job in design.jobs[1:]:
        by_subject.setdefault(job.entry.subject.subject_id, set()).add(job.seed)
    assert all(len(seeds) == 1 for seeds in by_subject.values())
    # the split is random: over seeds, every subject is sometimes tested, sometimes pooled
    tested_ever: Counter[str] = Counter()
    for seed in range(12):
        text = PVS.replace("seed: 11", f"seed: {seed}")
        other = expand(load_protocol(write(tmp_path, text, f"o{seed}.yaml")))
        tested_ever.update(p.subject_id for p in other.subjects if p.role == "test")
    assert set(tested_ever) == {f"S00{k}" for k in range(1, 8)}
    assert max(tested_ever.values()) < 12


def test_validate_prints_subjects_sequences_and_jobs(tmp_path, capsys):
    from kneestudy.cli import main

    path = write(tmp_path, TINY_CROSSOVER)
    assert main(["validate", str(path)]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith(f"{path}: valid blinded_crossover protocol 'tiny-crossover'")
    assert "Subjects: 3" in printed and "sequence " in printed
    assert "Jobs: 6, 120 strides planned" in printed
    assert "S003-B" in printed
    assert "rl" not in printed.split() and "naive" not in printed


def test_a_year_long_crossover_is_drawn_without_enumerating_its_orders():
    # A bound on work, not on seconds: drawing takes about 150 calls; enumerating the
    # C(366, 183) orders would make several calls per order and trip the budget at once.
    with call_budget(10_000):
        sequences = crossover_sequences(21, 366, "random_balanced", np.random.default_rng(3))
    assert len(sequences) == 21 and len(set(sequences)) == 21
    assert all(s.count("A") == 183 for s in sequences)
    per_day_a = np.array([[c == "A" for c in s] for s in sequences]).sum(axis=0)
    assert set(per_day_a) <= {10, 11}  # ten mirror pairs and one odd subject
