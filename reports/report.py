"""``write_report``: analyse a study folder and write ``DIR/report/``.

Before it reads any table, the report checks every open table's SHA-256 against the
manifest's ``open_sha256`` and refuses a folder the run did not write that way, unless told to
accept it (then its first line says which tables differ). The report restates the design
(protocol, seeds, versions, manifest hash), then the flow of subjects, Table 1, the
pre-specified analyses of the protocol kind, adverse events and the figures. A blinded
crossover is reported by arm code only; ``unblind=True`` checks and opens the key, logs the
unblinding and appends the unblinded section to the unchanged blinded report. Outputs:
``report.md``, ``report.html`` (self-contained), ``results.json``,
``figures/*.png``, ``tables/*.csv`` and, once unblinded, ``unblinding_log.txt``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from kneestudy.infra import stopping
from kneestudy.infra.errors import InputError
from kneestudy.infra.messages import describe_exception
from kneestudy.reports import figures, unsealed
from kneestudy.reports.adverse_events import (
    fall_rate_ratio,
    fall_rates,
    falls_by_arm,
    falls_by_subject,
)
from kneestudy.reports.baseline import table_one
from kneestudy.reports.blinding import (
    KEY_FILE,
    LOG_FILE,
    ModifiedTable,
    UnblindingRecord,
    append_log,
    check_open,
    modified_notice,
    recorded_blinded_sha256,
    seal,
    unseal,
)
from kneestudy.reports.consort import consort_flow
from kneestudy.reports.kinds import REPORT_KINDS
from kneestudy.reports.populations import OUTCOME, allocation_groups, outcome_sessions
from kneestudy.reports.render import Bullets, Code, Heading, Paragraph, to_html, to_markdown
from kneestudy.reports.results import AnalysisResult, Estimate, json_safe
from kneestudy.reports.study import Study, load_study, read_manifest
from kneestudy.reports.trajectories import arm_trajectories, target_curve
from kneestudy.reports.writer import ReportWriter, with_arm

#: The report's folder inside a study folder.
REPORT_FOLDER = "report"
#: The one "arm" of a blinded report's knee trajectory: both codes, pooled.
POOLED_ARMS = "A and B pooled"


def write_report(
    study_dir: str | Path,
    *,
    unblind: bool = False,
    accept_modified: bool = False,
    vector_formats: Sequence[str] = (),
) -> Path:
    """Analyse the study folder ``study_dir`` and write its report to ``study_dir/report/``.

    Before any table is read, every open table the manifest's ``open_sha256`` lists is checked
    against its SHA-256 there (a manifest without ``open_sha256`` lists none).

    Args:
        study_dir: a study folder (``protocols/STUDY_FOLDER.md``).
        unblind: open ``sealed/`` (blinded crossovers only) after checking the SHA-256 of the
            key, of every sealed file and of every open table against the manifest, log the
            unblinding and add the unblinded section. A modified open table is refused
            whatever ``accept_modified`` says.
        accept_modified: report a folder whose open tables differ from (or lack) those the
            run wrote; the report's first line after its title names them, and
            ``results.json`` lists them under ``modified_tables``.
        vector_formats: also write every figure as ``figures/<name>.svg`` and/or ``.pdf``
            (``"svg"``, ``"pdf"``) beside the PNG the report shows.

    Returns:
        The path of ``report.html``.

    Raises:
        InputError: a malformed study folder, a listed open table that is missing or whose
            SHA-256 differs from the manifest's (unless ``accept_modified``, and never with
            ``unblind``), or (with ``unblind``) a study without a key, a missing sealed file,
            or a sealed file (the key included) whose SHA-256 differs from the manifest's;
            nothing is written then.
    """
    unknown = sorted(set(vector_formats) - set(figures.VECTOR_FORMATS))
    if unknown:
        raise InputError(
            f"must be among {list(figures.VECTOR_FORMATS)}, got {unknown}", field="vector_formats"
        )
    if unblind:  # verify_open, after the key and the sealed files, refuses a modified table
        study = load_study(study_dir)
        key, opened = unseal(study)
        modified: tuple[ModifiedTable, ...] = ()
    else:
        modified = check_open(
            Path(study_dir), read_manifest(study_dir), accept_modified=accept_modified
        )
        study = load_study(study_dir)
        key, opened = None, None
    folder = study.path / REPORT_FOLDER
    earlier_md = folder / "report.md"
    earlier = (
        recorded_blinded_sha256(earlier_md.read_text(encoding="utf-8"))
        if earlier_md.is_file()
        else None
    )
    writer = ReportWriter(folder, vector_formats=vector_formats)
    seed = int(study.manifest["study"].get("seed") or 0)

    with library_warnings(writer):
        results = _blinded_report(study, writer, seed=seed, modified=modified)
    blinded_blocks = writer.take()
    blinded_md, blinded_sha = seal(to_markdown(blinded_blocks), label=_label(study, key=None))
    markdown, blocks = blinded_md, [*blinded_blocks, Paragraph(_last_line(blinded_md))]
    if key is not None:
        record = UnblindingRecord.now(
            key,
            key_sha256=str(study.manifest["allocation_key_sha256"]).lower(),
            blinded_report_sha256=blinded_sha,
            earlier_blinded_sha256=earlier,
        )
        log = append_log(folder, record)
        assert opened is not None
        with library_warnings(writer, level=3):
            unblinded = _unblinded_report(opened, writer, key, record, log=log, seed=seed)
        results = unblinded  # the same analyses, contrast rl - naive
        extra = writer.take()
        markdown, _ = seal(blinded_md + "\n" + to_markdown(extra), label=_label(study, key=key))
        blocks += [*extra, Paragraph(_last_line(markdown))]

    title = f"Study report: {study.manifest['study'].get('name', study.path.name)}"
    (folder / "report.md").write_text(markdown, encoding="utf-8")
    (folder / "report.html").write_text(to_html(blocks, title=title), encoding="utf-8")
    payload: dict[str, object] = {
        "analyses": [e.to_dict() for r in results for e in r.estimates],
        "blinded": study.blinded_design and key is None,
    }
    if modified:
        payload["modified_tables"] = [table.name for table in modified]
    if writer.not_estimable:
        payload["not_estimable"] = writer.not_estimable
    (folder / "results.json").write_text(
        json.dumps(json_safe(payload), indent=2, ensure_ascii=False, allow_nan=False) + "\n",
        encoding="utf-8",
    )
    return folder / "report.html"


@contextlib.contextmanager
def library_warnings(writer: ReportWriter, *, level: int = 2) -> Iterator[None]:
    """Keep the libraries' warnings off the terminal and list them at the end of the section.

    statsmodels' ``RuntimeWarning``s while it computes a mixed model's standard errors on a
    singular fit are dropped: the analyses detect that themselves (non-finite standard errors,
    boundary fits) and say so in their notes. Every other warning (scipy's precision loss on
    nearly identical data, say) becomes one bullet with its count, in order of first occurrence,
    without file paths, so that the report stays the same on every machine.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.filterwarnings("ignore", category=RuntimeWarning, module=r"statsmodels\.")
        yield
    counts: dict[str, int] = {}
    for warning in caught:
        text = f"{warning.category.__name__}: {describe_exception(warning.message, typed=False)}"
        counts[text] = counts.get(text, 0) + 1
    if counts:
        writer.add(
            Heading("Library warnings", level),
            Paragraph(
                "Warnings the numerical libraries gave during the analyses above (the estimates "
                "they concern may be unreliable):"
            ),
            Bullets(tuple(f"{text} ({n}×)" for text, n in counts.items())),
        )


def _label(study: Study, *, key: dict[str, str] | None) -> str:
    if not study.blinded_design:
        return "open-label report"
    return "blinded report" if key is None else "unblinded report"


def _last_line(text: str) -> str:
    return text.rstrip("\n").rsplit("\n", 1)[-1]


# ---------------------------------------------------------------------------------------------
# The blinded (or open-label) report


def _blinded_report(
    study: Study, writer: ReportWriter, *, seed: int, modified: tuple[ModifiedTable, ...] = ()
) -> list[AnalysisResult]:
    """Add the design, flow, Table 1, analyses, adverse events and figures; return results.

    ``modified`` (the open tables that are not the run's) opens the report, under its title.
    """
    name = study.manifest["study"].get("name", study.path.name)
    writer.add(Heading(f"Study report: {name}", 1))
    if modified:
        writer.add(Paragraph(modified_notice(modified)))
    if study.blinded_design:
        writer.add(
            Paragraph(
                "Blinded report: the arms are named by code (A, B) only. The sealed files (the "
                f"allocation key {KEY_FILE}, the learning curves, every per-stride "
                "measurement, the per-session knee curves and the discontinuation reasons) were "
                "not opened. Every contrast is B - A."
            )
        )
        log = writer.folder / LOG_FILE
        if log.exists():
            times = [line.split(" ", 1)[0] for line in log.read_text("utf-8").splitlines() if line]
            writer.add(
                Paragraph(
                    f"Note: this study was unblinded before this report was written ("
                    f"{', '.join(times)}; report/{LOG_FILE}). Its analyses still read no sealed "
                    "file, but whoever wrote it may know the key."
                )
            )
    else:
        writer.add(Paragraph(f"Open-label report of a {study.kind} study (nothing to conceal)."))
    with writer.part("the design"):
        _design(study, writer, seed=seed, modified=modified)
    with writer.part("the flow of subjects"):
        _flow(study, writer)
    sessions = study.test_sessions
    rows = outcome_sessions(sessions)
    arm = "arm" if study.blinded_design else study.condition_column
    with writer.part("the primary outcome by arm"):
        writer.table(
            outcome_by_arm(with_arm(rows, study, key=None), arm),
            "outcome_by_arm",
            "Primary outcome (knee RMSE, deg) by "
            + ("arm code" if study.blinded_design else arm)
            + ": sessions with an outcome",
        )
    results: list[AnalysisResult] = []
    with writer.part(f"the {study.kind} analyses"):
        results = REPORT_KINDS[study.kind].section(study, writer, rows, seed=seed)
    safety: list[AnalysisResult] = []
    with writer.part("the adverse events"):
        safety = _adverse_events(
            study, writer, with_arm(sessions, study, key=None), arm=arm, name="adverse_events"
        )
    if REPORT_KINDS[study.kind].condition_figures:
        with writer.part("the outcome figures"):
            _outcome_figures(study, writer, rows, key=None)
    return [*results, *safety]


def _design(
    study: Study, writer: ReportWriter, *, seed: int, modified: tuple[ModifiedTable, ...]
) -> None:
    manifest = study.manifest
    protocol = manifest["protocol"]
    outcome = manifest.get("outcome", {})
    jobs = manifest.get("jobs") or {}
    seeds = _seed_table(manifest.get("seeds"))
    items = [
        f"Protocol: {protocol['kind']} ({REPORT_KINDS[protocol['kind']].title}), file "
        f"{protocol.get('path', '?')}, SHA-256 {protocol.get('sha256', '?')}",
        f"Study seed: {manifest['study'].get('seed')}; cohort seed: "
        f"{study.cohort_metadata.get('seed')}; bootstrap seed of this report: {seed}"
        + ("; every subject's and job's seed: tables/seeds.csv" if seeds is not None else ""),
        f"Primary outcome: {outcome.get('primary', OUTCOME)}, mean per-stride prosthetic knee "
        f"RMSE against the {outcome.get('target', '?')} target over the last "
        f"{outcome.get('window_strides', '?')} strides that neither fell nor stalled "
        "(deg; lower is better)",
        f"Subjects: {len(study.test_subject_ids)} in the trial"
        + (
            f", {int((study.subjects['role'] == 'pretrain_pool').sum())} in the pretraining pool"
            if (study.subjects["role"] == "pretrain_pool").any()
            else ""
        ),
        *_design_lines(study),
        f"Computation: {jobs.get('total', '?')} jobs ({jobs.get('completed', '?')} completed, "
        f"{jobs.get('discontinued', '?')} discontinued) on executor "
        f"{manifest.get('executor', '?')} with {manifest.get('workers', '?')} worker(s); run "
        f"{manifest.get('started_at', '?')} to {manifest.get('finished_at') or 'unfinished'}",
        f"Software: kneestudy {manifest.get('kneestudy_version')}, git commit "
        f"{manifest.get('git_commit') or 'not recorded'}; "
        + ", ".join(
            f"{k} {v}" for k, v in (manifest.get("versions") or {}).items() if k != "kneestudy"
        ),
        f"manifest.json SHA-256: {study.manifest_sha256}",
    ]
    signed = sorted(manifest.get("open_sha256") or {})
    if signed:
        differ = [table.name for table in modified]
        items.append(
            f"Open tables checked against the manifest's open_sha256: {', '.join(signed)}; "
            + (
                f"{', '.join(differ)} {'differs' if len(differ) == 1 else 'differ'} (see the "
                "report's first line)"
                if differ
                else "each one's SHA-256 is the run's"
            )
        )
    if study.blinded_design:
        items.append(
            f"Allocation key: sealed; its SHA-256 recorded in the manifest is "
            f"{manifest['allocation_key_sha256']}"
        )
    writer.add(Heading("Design"), Bullets(tuple(items)))
    if seeds is not None:
        writer.table(seeds, "seeds", show=False)
    if protocol.get("text"):
        writer.add(Code(str(protocol["text"]), "The protocol file, verbatim"))
    writer.add(Heading("Pre-specified analysis"), Paragraph(REPORT_KINDS[study.kind].plan))


def outcome_by_arm(rows: pd.DataFrame, arm: str) -> pd.DataFrame:
    """Mean, SD, median and counts of the primary outcome per level of ``arm``.

    Args:
        rows: outcome sessions (``subject_id``, ``knee_rmse_deg`` and the ``arm`` column).
        arm: the column naming each session's arm or condition.
    """
    records = []
    for level, group in rows.groupby(arm, sort=True):
        values = group[OUTCOME].to_numpy(float)
        records.append(
            {
                arm: level,
                "sessions": len(values),
                "subjects": int(group["subject_id"].nunique()),
                "mean_deg": float(np.mean(values)) if len(values) else float("nan"),
                "sd_deg": float(np.std(values, ddof=1)) if len(values) > 1 else float("nan"),
                "median_deg": float(np.median(values)) if len(values) else float("nan"),
            }
        )
    columns = [arm, "sessions", "subjects", "mean_deg", "sd_deg", "median_deg"]
    return pd.DataFrame(records, columns=columns)


def _design_lines(study: Study) -> list[str]:
    """The design in words: the kind's settings, the sessions, the sequences, the tuner."""
    settings = study.manifest["protocol"].get("settings") or {}
    block = settings.get("protocol") or {}
    shown = ", ".join(
        f"{name} {_setting(value)}" for name, value in block.items() if name != "kind"
    )
    sessions = study.test_sessions
    lines = [f"Design: {shown}" if shown else "Design: as in the protocol file below"]
    walked = int((sessions["strides"] > 0).sum()) if "strides" in sessions else len(sessions)
    lines.append(
        f"Sessions: {len(sessions)} planned for the trial's subjects, {walked} walked, "
        f"{int(sessions['discontinued'].sum())} discontinued"
    )
    sequences = sessions.drop_duplicates("subject_id")["sequence"]
    sequences = sequences[sequences != ""]
    if len(sequences):
        counts = sequences.value_counts().sort_index()
        lines.append("Sequences: " + ", ".join(f"{seq} × {n}" for seq, n in counts.items()))
    tuner = settings.get("tuner") or {}
    uses_tuner = REPORT_KINDS[study.kind].uses_tuner
    # A comparison lists its own tuners in the design.
    if tuner and uses_tuner and "tuners" not in block:
        name = tuner.get("entry_point") or tuner.get("name") or "harmonic_q"
        lines.append(
            f"Tuner: {name}" + (f", params {tuner['params']}" if tuner.get("params") else "")
        )
    if study.blinded_design:
        lines.append(
            "The agent arm is measured while it learns: its outcome window holds exploring "
            "strides (the exploration noise of learning.exploration_sd, inside the safety "
            "trust box); the naive arm never explores"
        )
    return lines


def _setting(value: object) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_setting(v) for v in value) + "]"
    if isinstance(value, dict):
        inner = ", ".join(f"{k}: {_setting(v)}" for k, v in value.items() if v not in (None, ""))
        return "{" + inner + "}"
    return str(value)


def _seed_table(seeds: object) -> pd.DataFrame | None:
    """The manifest's ``seeds`` (optional) as rows ``scope, id, name, seed``."""
    if not isinstance(seeds, dict):
        return None
    rows = [
        ("study", "", "study", seeds.get("study")),
        ("cohort", "", "cohort", seeds.get("cohort")),
    ]
    subjects = seeds.get("subjects") or {}
    if isinstance(subjects, dict):
        for subject, named in subjects.items():
            if isinstance(named, dict):
                rows += [("subject", subject, name, value) for name, value in named.items()]
            else:  # not what a run writes; shown as it is
                rows.append(("subject", subject, "", str(named)))
    else:  # a blinded study's subject seeds come from its sealed allocation secret
        rows.append(("subject", "", "every subject's", str(subjects)))
    rows += [("job", job, "job", value) for job, value in (seeds.get("jobs") or {}).items()]
    return pd.DataFrame(rows, columns=["scope", "id", "name", "seed"])


def _flow(study: Study, writer: ReportWriter) -> None:
    flow = consort_flow(study)
    writer.add(Heading("Flow of subjects"))
    writer.figure(figures.plot_consort(flow), "consort", "Flow of subjects (CONSORT).")
    writer.table(flow.to_frame(), "consort", "Flow of subjects")
    groups = allocation_groups(study.test_sessions, study.test_subject_ids, study.condition_column)
    writer.add(Heading("Baseline characteristics"))
    writer.table(
        table_one(study.subjects, groups),
        "table1",
        "Table 1. Baseline characteristics by allocation group (mean (SD) or n (%); "
        "no significance tests at baseline)",
    )


def _adverse_events(
    study: Study, writer: ReportWriter, sessions: pd.DataFrame, *, arm: str, name: str
) -> list[AnalysisResult]:
    """Falls by arm: counts, exact rates, by subject, a figure and (two arms) the rate ratio."""
    writer.add(Heading("Adverse events", 2 if name == "adverse_events" else 3))
    writer.table(
        falls_by_arm(sessions, arm), name, "Falls by arm (every session, discontinued too)"
    )
    rates = fall_rates(sessions, arm)
    writer.table(
        rates,
        f"{name}_rates",
        "Falls per 1000 strides by arm with exact Poisson 95% CIs (pooled over sessions and "
        "subjects: the CI ignores that falls cluster in subjects; the rate ratio below does not)",
    )
    by_subject = falls_by_subject(sessions, arm)
    writer.table(by_subject, f"{name}_by_subject", "Falls and strides by subject and arm")
    if REPORT_KINDS[study.kind].condition_figures:
        writer.figure(
            figures.plot_fall_rates(rates, by_subject),
            f"{name}_falls",
            "Falls per 1000 strides: each arm's rate with its exact 95% CI; grey lines, each "
            "subject.",
        )
    _stopping_rule(study, writer, sessions, unblinded=name != "adverse_events")
    levels = sorted(str(level) for level in sessions[arm].unique())
    if len(levels) != 2:
        return []
    reference, treatment = levels
    ratio = fall_rate_ratio(sessions, arm, treatment=treatment, reference=reference)
    suffix = "" if name == "adverse_events" else "_unblinded"
    result = AnalysisResult(
        "Safety: fall-rate ratio",
        (
            Estimate(
                name="fall_rate_ratio",
                protocol=study.kind,
                estimand="ratio of fall rates per stride between arms (unitless)",
                contrast=f"{treatment} / {reference}",
                estimate=ratio.ratio,
                ci_low=ratio.ci_low,
                ci_high=ratio.ci_high,
                p_value=ratio.p_value,
                method=ratio.method,
                n=ratio.n_subjects,
                reason=ratio.reason,
            ),
        ),
    )
    writer.results(
        [result], f"Fall-rate ratio ({treatment} / {reference})", suffix=f"_safety{suffix}"
    )
    return [result]


def _stopping_rule(
    study: Study, writer: ReportWriter, sessions: pd.DataFrame, *, unblinded: bool
) -> None:
    """Whether the study's stopping rule for harm fired, and (unblinded) its day-end checks."""
    rule = study.manifest.get("stopping")
    if not rule:
        if study.blinded_design and not unblinded:
            writer.add(Paragraph("Stopping rule for harm: none was pre-specified."))
        return
    settings = (study.manifest.get("protocol") or {}).get("settings") or {}
    days = int((settings.get("protocol") or {}).get("days") or sessions["session"].max())
    threshold, min_falls = float(rule["stop_fall_rate_ratio"]), int(rule["stop_min_falls"])
    stated = (
        f"Stopping rule for harm (pre-specified, safety.stop_fall_rate_ratio): at the end of "
        f"each day, stop if the fall rate per stride of the RL arm, pooled over the subjects' "
        f"sessions so far, is at least {threshold:g} times the naive arm's, with at least "
        f"{min_falls} RL falls."
    )
    if rule.get("fired") is None:
        verdict = "The checks were not recorded (the run did not finish)."
    elif rule["fired"]:
        after = int(rule["stopped_after_day"])
        verdict = (
            f"It fired at the end of day {after} of {days}: the sessions of days "
            f"{after + 1}-{days} were not walked (discontinued, 'study stopped'). A study "
            "stopped for harm is unblinded in effect: the code with the higher fall rate is RL."
        )
    else:
        verdict = f"It did not fire at any of the {days} day-end checks."
    if not unblinded:
        writer.add(Paragraph(f"{stated} {verdict}"))
        return
    key = dict(zip(sessions["arm_code"], sessions["arm"], strict=True))
    outcome = stopping.check_days(
        sessions.to_dict("records"), key, days=days, threshold=threshold, min_falls=min_falls
    )
    writer.table(
        pd.DataFrame([dataclasses.asdict(check) for check in outcome.checks]),
        "stopping_rule_checks_unblinded",
        "Day-end checks of the stopping rule (falls and strides pooled over days 1..day; "
        "ratio RL / naive)",
    )


def _outcome_figures(
    study: Study, writer: ReportWriter, rows: pd.DataFrame, *, key: dict[str, str] | None
) -> None:
    suffix = "" if key is None else "_unblinded"
    arm = "arm"
    keys = ["subject_id", "session"]
    labelled = with_arm(rows, study, key=key)
    pooled = study.blinded_design and key is None
    if pooled:  # the open curves are per subject: one curve of both codes, subjects pooled
        tested = study.knee_curves["subject_id"].isin(list(study.test_subject_ids))
        curves = study.knee_curves[tested].assign(**{arm: POOLED_ARMS})
    else:
        curves = study.knee_curves.drop(columns=["arm"], errors="ignore").merge(
            labelled[[*keys, arm]], on=keys, how="inner"
        )
    trajectories = arm_trajectories(curves, arm)
    writer.table(trajectories, f"knee_trajectories{suffix}", show=False)
    target = target_curve(study.target, study.test_subject_ids)
    writer.add(Heading("Figures", 2 if key is None else 3))
    writer.figure(
        figures.plot_knee_trajectory(trajectories, target, arm=arm),
        f"knee_trajectory{suffix}",
        (
            "Prosthetic knee angle over the gait cycle, both arm codes pooled (mean ± SD over "
            "the outcome window's strides; the curves per arm are sealed until unblinding, "
            "since with the session RMSEs they would give each arm's stride spread) against "
            "the target."
            if pooled
            else "Prosthetic knee angle over the gait cycle per arm (mean ± SD over the outcome "
            "window's strides) against the target."
        ),
    )
    x = "period" if study.blinded_design else study.condition_column
    writer.figure(
        figures.plot_subject_outcomes(labelled, arm=arm, x=x),
        f"subject_outcomes{suffix}",
        "Each subject's knee RMSE across " + ("periods" if x == "period" else "conditions") + ".",
    )


# ---------------------------------------------------------------------------------------------
# The unblinded section


def _unblinded_report(
    study: Study,
    writer: ReportWriter,
    key: dict[str, str],
    record: UnblindingRecord,
    *,
    log: Path,
    seed: int,
) -> list[AnalysisResult]:
    writer.add(
        Heading("Unblinded analysis", 2),
        Paragraph(
            f"Unblinded at {record.timestamp_utc}: {KEY_FILE} has SHA-256 {record.key_sha256}, "
            "equal to the manifest's, as does every other sealed file's; "
            f"A = {key['A']}, B = {key['B']}. The blinded report above "
            f"is unchanged (SHA-256 {record.blinded_report_sha256}). Every contrast below is "
            "rl - naive."
        ),
    )
    rows = outcome_sessions(study.test_sessions)
    results: list[AnalysisResult] = []
    with writer.part(f"the unblinded {study.kind} analyses"):
        results = REPORT_KINDS[study.kind].section(study, writer, rows, seed=seed, key=key)
    with writer.part("the unblinded adverse events"):
        results += _adverse_events(
            study,
            writer,
            with_arm(study.test_sessions, study, key=key),
            arm="arm",
            name="adverse_events_unblinded",
        )
    with writer.part("the unblinded outcome figures"):
        _outcome_figures(study, writer, rows, key=key)
    with writer.part("the sealed data"):
        _sealed_data(study, writer, key)
    writer.add(
        Heading("Unblinding log", 3),
        Bullets(tuple(log.read_text(encoding="utf-8").splitlines())),
    )
    return results


def _sealed_data(study: Study, writer: ReportWriter, key: dict[str, str]) -> None:
    """The sealed files' content: the RL arm's learning curve, impedances, reasons."""
    subjects = study.test_subject_ids
    rl_code = next(code for code, arm in key.items() if arm == "rl")
    curves = study.learning_curves[study.learning_curves["arm_code"] == rl_code]
    curve = unsealed.learning_curve(curves, subjects)
    rows = outcome_sessions(study.test_sessions)
    naive = rows.loc[rows["arm_code"].map(key) == "naive", OUTCOME].to_numpy(float)
    writer.add(Heading("Learning and knee impedances (sealed data)", 3))
    writer.table(curve, "learning_curve_unblinded", show=False)
    if len(curve):
        writer.figure(
            figures.plot_learning_curve(
                curve, naive_rmse_deg=float(naive.mean()) if len(naive) else float("nan")
            ),
            "learning_curve_unblinded",
            "Mean knee RMSE per learning iteration of the RL arm across subjects (95% CI band), "
            "against the strides its agent has learnt over all its sessions; dashed: the naive "
            "arm's mean session outcome.",
        )
    strides = study.strides[study.strides["subject_id"].isin(subjects)]
    window = int((study.manifest.get("outcome") or {}).get("window_strides") or 50)
    writer.table(
        unsealed.impedances(
            strides.assign(arm=strides["arm_code"].map(key)), arm="arm", window=window
        ),
        "impedances_unblinded",
        f"Knee impedances by arm over each session's outcome window (last {window} non-fallen "
        "strides; mean and SD), and the fraction of exploring strides",
    )
    stopped = study.discontinuations
    if stopped is not None:
        stopped = stopped[stopped["subject_id"].isin(subjects)]
        writer.table(
            unsealed.discontinuation_reasons(
                stopped.assign(arm=stopped["arm_code"].map(key)), arm="arm"
            ),
            "discontinuations_unblinded",
            "Discontinuation reasons by arm (sealed while blinded)",
        )
