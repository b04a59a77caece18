"""``step_budget`` trains once per subject: each budget's session is the from-scratch one."""

from __future__ import annotations

import pytest

from kneestudy.learning.representation import state_width
from kneestudy.learning.session import train_and_evaluate
from kneestudy.protocols import expand, load_protocol
from kneestudy.protocols.jobs import run_job
from kneestudy.protocols.sessions import (
    SessionLog,
    SubjectSessions,
    agent_target,
    make_tuner,
    parameter_phases,
    recorder,
)

from .conftest import write

PROTOCOL = """\
study: {{name: step, seed: 12}}
cohort: {{n: 1}}
learning: {{batch_size: 10, target_samples: 100}}
outcome: {{window_strides: 10}}
{tuner}
protocol: {{kind: step_budget, budgets: [20, 10, 30], eval_strides: 10}}
"""

TUNERS = {
    "harmonic_q": "",
    "cmaes": "tuner: {name: cmaes, params: {strides_per_setting: 5}}",
    "expert_rules": "tuner: {name: expert_rules, params: {strides_per_setting: 5}}",
    "bayesopt": "tuner: {name: bayesopt, params: {n_initial: 2, strides_per_setting: 5}}",
}


def _from_scratch(job, budget: int) -> dict[str, list]:
    """The strides of one budget trained from scratch and evaluated, as the job lists them."""
    entry = job.entry
    plan, settings = entry.subject, entry.settings
    learning, outcome = settings.learning, settings.outcome
    target = SubjectSessions(plan, (1,)).target(outcome.target)
    phases = parameter_phases(learning.phases)
    log = SessionLog(target, phases, state_width([learning.representation], learning.n_harmonics))
    agent = make_tuner(settings, seed=job.seed, target_deg=agent_target(outcome.target, target))
    session = train_and_evaluate(
        agent,
        plan.subject,
        strides=budget,
        eval_strides=entry.eval_strides,
        train_seed=plan.walker_seed,
        eval_seed=plan.eval_seed,
        on_batch=recorder(log, settings, {"phase": "train"}),
    )
    for stride in session.learned or ():
        log.add_agent_row(stride, {"phase": "eval"})
    return log.columns({"subject_id": plan.subject_id})


@pytest.mark.parametrize("tuner", list(TUNERS))
def test_one_training_gives_every_budget_its_from_scratch_session(tmp_path, tuner):
    if tuner == "bayesopt":
        pytest.importorskip("bayes_opt")
    if tuner == "cmaes":
        pytest.importorskip("cma")
    design = expand(load_protocol(write(tmp_path, PROTOCOL.format(tuner=TUNERS[tuner]))))
    (job,) = design.jobs
    assert job.job_id == "S001" and job.planned_strides == 30 + 4 * 10
    result = run_job(job)
    assert result["strides_walked"] == 30 + 3 * 10 + 10  # once, not once per budget
    sessions = {row["session"]: row for row in result["sessions"]}
    assert [sessions[s]["budget_strides"] for s in (1, 2, 3)] == [20, 10, 30]
    strides = result["strides"]
    for session, budget in ((1, 20), (2, 10), (3, 30)):
        rows = [i for i, s in enumerate(strides["session"]) if s == session]
        scratch = _from_scratch(job, budget)
        assert len(rows) == budget + 10
        for name, values in scratch.items():
            if name == "subject_id":
                continue
            got = [strides[name][i] for i in rows]
            # exact equality, NaN equal to NaN (a fall's speed)
            assert [repr(v) for v in got] == [repr(v) for v in values], (tuner, budget, name)
        assert not sessions[session]["discontinued"]
