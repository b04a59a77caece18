"""Job functions (protocols/kinds/pretrained_vs_scratch.py, run by protocols/jobs.py): the
pretrained runs' exploration seeds."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from kneestudy.infra.errors import InputError
from kneestudy.protocols import load_protocol
from kneestudy.protocols.design import expand
from kneestudy.protocols.jobs import run_job
from kneestudy.protocols.kinds import pretrained_vs_scratch as jobs

from .conftest import write

PVS = """\
study: {name: pvs, seed: 11}
cohort: {n: 3}
learning: {batch_size: 10, target_samples: 100}
outcome: {window_strides: 10}
protocol:
  kind: pretrained_vs_scratch
  test_subjects: 2
  budget_strides: 10
  pretrain: {pool_size: 1, strides_per_subject: 10}
  convergence: {window: 5}
"""


def test_each_pretrained_run_explores_with_its_own_job_seed(tmp_path, monkeypatch):
    design = expand(load_protocol(write(tmp_path, PVS)))
    by_id = {job.job_id: job for job in design.jobs}
    pretrained = run_job(by_id["pretrain"])
    runs = [job for job in design.jobs if job.function == "pretrained_run"]
    tested = sorted({job.entry.subject.subject_id for job in runs})
    assert len(tested) == 2

    draws: dict[str, np.ndarray] = {}  # the first exploration draws of each run's agent
    load_agent, make_tuner = jobs.load_agent, jobs.make_tuner

    def recording_load(files, **kwargs):
        agent = load_agent(files, **kwargs)
        draws[current] = copy.deepcopy(agent._rng).normal(size=6)
        return agent

    def recording_make(settings, **kwargs):
        agent = make_tuner(settings, **kwargs)
        draws[current] = np.random.default_rng(agent._exploration_seed()).normal(size=6)
        return agent

    monkeypatch.setattr(jobs, "load_agent", recording_load)
    monkeypatch.setattr(jobs, "make_tuner", recording_make)
    results = {}
    for subject_id in tested:
        for init in ("pretrained", "scratch"):
            current = f"{subject_id}-{init}"
            results[current] = run_job(by_id[current], {"pretrain": pretrained})
            assert results[current]["strides_walked"] == 10, results[current]["reason"]
    one, two = tested
    # Two test subjects' pretrained runs explore differently (before the reseed they continued
    # the pretraining's stream and drew identical noise) ...
    assert not np.allclose(draws[f"{one}-pretrained"], draws[f"{two}-pretrained"])
    # ... and each shares its exploration noise with the subject's scratch run, as it shares
    # the gait noise (the same walker seed): common random numbers within the pair.
    for subject_id in tested:
        pair = [by_id[f"{subject_id}-{init}"] for init in ("pretrained", "scratch")]
        assert pair[0].seed == pair[1].seed
        assert pair[0].entry.subject.walker_seed == pair[1].entry.subject.walker_seed
        np.testing.assert_array_equal(
            draws[f"{subject_id}-pretrained"], draws[f"{subject_id}-scratch"]
        )
    # Reseeding is reproducible: the same job gives the same result.
    current = f"{one}-pretrained"
    again = run_job(by_id[current], {"pretrain": pretrained})
    assert json.dumps(again, sort_keys=True) == json.dumps(results[current], sort_keys=True)


def test_a_pretrained_run_starts_the_trust_box_over_unless_told_to_keep_it(tmp_path, monkeypatch):
    """Trust is earned per person: by default the pool's evidence is not carried to a new
    subject (the weights and data are); ``pretrain.trust: keep`` carries it."""
    evidence: dict[str, float] = {}
    train = jobs.train

    current = None

    def recording_train(agent, walker, n_strides, log, settings):
        if current is not None:  # a test subject's run, not the pretraining
            evidence[current] = agent.safety_state_.evidence_strides
        return train(agent, walker, n_strides, log, settings)

    monkeypatch.setattr(jobs, "train", recording_train)
    blocks = {
        "reset": "trust: reset",
        "keep": "trust: keep",
        "credit": "trust: reset, credit_strides: 5",
        "credit above the pool's": "credit_strides: 1000",
    }
    for name, block in blocks.items():
        text = PVS.replace("strides_per_subject: 10}", f"strides_per_subject: 20, {block}}}")
        design = expand(load_protocol(write(tmp_path, text)))
        by_id = {job.job_id: job for job in design.jobs}
        current = None
        pretrained = run_job(by_id["pretrain"])
        run = next(job for job in design.jobs if job.job_id.endswith("-pretrained"))
        current = name
        run_job(run, {"pretrain": pretrained})
    assert evidence["reset"] == 0.0
    assert evidence["keep"] > 0.0  # the pool's fall-free strides
    assert evidence["credit"] == 5.0
    assert evidence["credit above the pool's"] == evidence["keep"]  # never more than earned


def test_a_credit_with_the_pools_box_kept_is_refused_at_its_line(tmp_path):
    text = PVS.replace(
        "strides_per_subject: 10}", "strides_per_subject: 20, trust: keep, credit_strides: 5}"
    )
    with pytest.raises(InputError, match=r"p.yaml:9: protocol.pretrain.credit_strides must be 0"):
        load_protocol(write(tmp_path, text))
