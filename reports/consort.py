"""The CONSORT-style flow of subjects: screened → excluded → enrolled → allocated → completed /
discontinued → analysed.

Screening counts come from the ``# screening:`` header of ``subjects.csv``; allocation,
completion and discontinuation from ``sessions.csv``; "analysed" counts the subjects with at
least one outcome session (the mixed models' population), and beside it the subjects with an
outcome under every condition (the population of the paired primary analyses).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import pandas as pd

from kneestudy.infra.criteria import criterion_label, exclusion_reason
from kneestudy.reports.populations import allocation_groups, complete_subjects, outcome_sessions
from kneestudy.reports.study import Study


@dataclass(frozen=True)
class ConsortFlow:
    """Counts of subjects at each stage of the flow.

    Attributes:
        screened: candidates screened.
        excluded: candidates excluded, by reason (text).
        enrolled: subjects enrolled (``subjects.csv`` rows).
        pretrain_pool: enrolled subjects assigned to the pretraining pool (not in the trial).
        randomised: whether allocation was randomised (sequences), else assigned.
        allocated: test subjects per allocation group.
        completed: subjects with no discontinued session, per group.
        discontinued: subjects with a discontinued session, per group.
        reasons: discontinuation reasons per group, ``{group: {reason: n}}``.
        analysed: subjects with at least one outcome session, per group.
        complete: subjects with an outcome under every condition (the paired primary
            analyses' population), per group.
    """

    screened: int
    excluded: Mapping[str, int]
    enrolled: int
    pretrain_pool: int
    randomised: bool
    allocated: Mapping[str, int]
    completed: Mapping[str, int]
    discontinued: Mapping[str, int]
    reasons: Mapping[str, Mapping[str, int]]
    analysed: Mapping[str, int]
    complete: Mapping[str, int]

    @property
    def groups(self) -> tuple[str, ...]:
        """The allocation groups, in order."""
        return tuple(self.allocated)

    def to_frame(self) -> pd.DataFrame:
        """Return one row per stage × group: ``stage, group, n, detail``."""
        rows: list[tuple[str, str, int, str]] = [("screened", "", self.screened, "")]
        total = sum(self.excluded.values())
        detail = "; ".join(f"{reason}: {n}" for reason, n in self.excluded.items() if n)
        rows.append(("excluded", "", total, detail))
        rows.append(("enrolled", "", self.enrolled, ""))
        if self.pretrain_pool:
            rows.append(("pretraining pool", "", self.pretrain_pool, "not in the trial"))
        stage = "randomised" if self.randomised else "allocated"
        for group in self.groups:
            rows.append((stage, group, self.allocated[group], ""))
        for group in self.groups:
            rows.append(("completed", group, self.completed[group], ""))
            reasons = "; ".join(f"{r}: {n}" for r, n in self.reasons[group].items())
            rows.append(("discontinued", group, self.discontinued[group], reasons))
        for group in self.groups:
            rows.append(
                (
                    "analysed",
                    group,
                    self.analysed[group],
                    f"{self.complete[group]} with outcomes under every condition",
                )
            )
        return pd.DataFrame(rows, columns=["stage", "group", "n", "detail"])


def consort_flow(study: Study) -> ConsortFlow:
    """Count the flow of ``study``'s subjects (see the module docstring).

    Args:
        study: a loaded study.

    Returns:
        The counts; without a screening header, every enrolled subject counts as screened.
    """
    subjects = study.subjects
    enrolled = len(subjects)
    screening: Mapping[str, Any] = study.cohort_metadata.get("screening") or {}
    screened = int(screening.get("screened", enrolled))
    inclusion = (study.cohort_metadata.get("spec") or {}).get("inclusion", {})
    excluded = {
        _reason(name, inclusion.get(name)): int(n)
        for name, n in (screening.get("excluded") or {}).items()
    }
    sessions = study.test_sessions
    condition = study.condition_column
    groups = allocation_groups(sessions, study.test_subject_ids, condition)
    order = sorted(set(groups) - {"no sessions"}) + (
        ["no sessions"] if "no sessions" in set(groups) else []
    )
    stopped = sessions[sessions["discontinued"]].sort_values(["subject_id", "session"])
    first_reason = stopped.groupby("subject_id", sort=False)["discontinuation_reason"].first()
    outcome = outcome_sessions(sessions)
    levels = sorted(sessions[condition].unique())
    analysed = set(outcome["subject_id"])
    complete = set(complete_subjects(outcome, condition, levels))
    allocated, completed, discontinued, reasons, n_analysed, n_complete = ({} for _ in range(6))
    for group in order:
        members = [s for s, g in groups.items() if g == group]
        with_sessions = [s for s in members if s in set(sessions["subject_id"])]
        allocated[group] = len(members)
        stopped_members = [s for s in with_sessions if s in first_reason.index]
        discontinued[group] = len(stopped_members)
        completed[group] = len(with_sessions) - len(stopped_members)
        reasons[group] = dict(
            Counter(first_reason[s] or "reason not given" for s in stopped_members)
        )
        n_analysed[group] = sum(s in analysed for s in members)
        n_complete[group] = sum(s in complete for s in members)
    return ConsortFlow(
        screened=screened,
        excluded=excluded,
        enrolled=enrolled,
        pretrain_pool=int((subjects["role"] == "pretrain_pool").sum()),
        randomised=bool(len(sessions)) and bool((sessions["sequence"] != "").all()),
        allocated=allocated,
        completed=completed,
        discontinued=discontinued,
        reasons=reasons,
        analysed=n_analysed,
        complete=n_complete,
    )


def _reason(criterion: str, bounds: Mapping[str, float] | None) -> str:
    if not bounds or "min" not in bounds or "max" not in bounds:
        return f"{criterion_label(criterion)[0]} outside the inclusion range"
    return exclusion_reason(criterion, bounds["min"], bounds["max"])
