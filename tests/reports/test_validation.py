"""reports.kinds.walker_validation: the validation table, the convergence order and the sensitivity
signs
are what the synthetic walker-validation folder was built to give."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from kneestudy.reports.kinds import walker_validation_figures as validation_figures
from kneestudy.reports.kinds.walker_validation import (
    ACCEPTANCE_RULES,
    FALL_RATE,
    KNEE_RMSE,
    NOT_MONOTONE,
    NOT_MONOTONE_FLAG,
    RESPONSE_COLUMNS,
    RESPONSES_HEADING,
    acceptance_rule,
    convergence,
    credibility_plan,
    judge,
    knee_corners,
    load_tables,
    observed_order,
    plan_blocks,
    reference_kind,
    response_table,
    response_verdict,
    sensitivity_table,
    validation_table,
    verification_table,
)
from kneestudy.reports.study import load_study
from tests.reports.synthetic import (
    VALIDATION_ACCEPTANCE,
    VALIDATION_BASE,
    VALIDATION_PLAN,
    VALIDATION_REFERENCES,
    VALIDATION_SLOPES,
    VALIDATION_TIMESTEPS,
)


@pytest.fixture(scope="module")
def folder(studies):
    study = load_study(studies["walker_validation"].path)
    features, curves, references = load_tables(study)
    return study, features, curves, references


def test_the_validation_table_passes_and_fails_what_the_folder_was_built_to(folder):
    study, features, _, references = folder
    plan, acceptance = credibility_plan(study.manifest)
    assert plan == VALIDATION_PLAN and acceptance == list(VALIDATION_ACCEPTANCE)
    table = validation_table(features, references, acceptance)
    expected = {(f, p): result for f, p, *_, result in VALIDATION_REFERENCES}
    got = dict(
        zip(zip(table["feature"], table["population"], strict=True), table["result"], strict=True)
    )
    assert got == expected
    rows = table.set_index("feature")
    assert rows.loc["cadence_steps_min", "rule"] == "fraction_inside >= 0.8"
    assert rows.loc["cadence_steps_min", "observed"] == "0.00 of 20 subjects inside (needs >= 0.8)"
    assert rows.loc["speed_m_s", "observed"] == "1.00 of 20 subjects inside (needs >= 0.8)"
    assert rows.loc["stance_asymmetry_pct", "rule"] == "p5_p95_inside"
    assert rows.loc["stance_asymmetry_pct", "observed"].startswith("P5-P95 3.")
    assert rows.loc["scuff", "rule"] == "median_inside"
    assert rows["preset"].all()
    row = rows.loc["cadence_steps_min"]
    # The nominal walk is at the model's timestep: the first-order shift 0.3 above the finest.
    assert row["cohort_median"] == pytest.approx(
        VALIDATION_BASE["cadence_steps_min"] + 0.3, abs=0.1
    )
    assert row["inside_fraction"] == 0.0
    scuff = rows.loc["scuff"]
    assert scuff["cohort_median"] == pytest.approx(0.2)  # a mean over strides: a fraction
    assert scuff["observed"] == "median 0.2"
    assert scuff["kind"] == "assumption"
    assert rows.loc["speed_m_s", "kind"] == "published"


def test_without_a_plan_every_row_is_median_inside_and_marked_not_preset(folder):
    _, features, _, references = folder
    table = validation_table(features, references)
    assert set(table["rule"]) == {"median_inside"} and not table["preset"].any()
    assert credibility_plan({"protocol": {"kind": "walker_validation"}}) == ({}, [])
    heading, paragraph = plan_blocks({}, table)
    assert heading.text == "Credibility plan"
    assert "states no credibility plan" in paragraph.text


def test_no_subject_value_is_no_data_not_a_pass(folder):
    _, features, _, references = folder
    table = validation_table(features.assign(fell=True), references, VALIDATION_ACCEPTANCE)
    assert set(table["result"]) == {"no data"}
    assert (table["n_subjects"] == 0).all()


def test_each_rule_reads_its_own_statistic():
    x = np.array([0.5, 1.2, 1.3, 1.4, 1.45, 1.5, 1.6, 2.5, 1.35, 1.25])
    # Sorted: 0.5 1.2 1.25 1.3 1.35 1.4 1.45 1.5 1.6 2.5; median 1.375; 7 of 10 in [1.2, 1.5].
    assert judge(x, 1.2, 1.5, "median_inside") == ("pass", "median 1.38")
    assert judge(x, 1.2, 1.5, "fraction_inside", 0.7) == (
        "pass",
        "0.70 of 10 subjects inside (needs >= 0.7)",
    )
    assert judge(x, 1.2, 1.5, "fraction_inside", 0.8)[0] == "fail"
    p5, p95 = np.percentile(x, [5, 95])
    assert judge(x, 1.2, 1.5, "p5_p95_inside") == ("fail", f"P5-P95 {p5:.3g} to {p95:.3g}")
    assert judge(x, 0.0, 3.0, "p5_p95_inside")[0] == "pass"
    assert judge(np.array([np.nan]), 0.0, 1.0, "median_inside") == ("no data", "no subject value")
    with pytest.raises(ValueError, match="needs a threshold"):
        judge(x, 1.2, 1.5, "fraction_inside")


def test_the_most_specific_acceptance_entry_judges_a_row():
    entries = [
        {"rows": "all", "rule": "median_inside", "threshold": None},
        {"rows": "published", "rule": "fraction_inside", "threshold": 0.8},
        {"rows": "speed_m_s", "rule": "p5_p95_inside", "threshold": None},
        {"rows": "speed_m_s/healthy", "rule": "median_inside", "threshold": None},
    ]
    assert acceptance_rule(entries, "scuff", "prosthetic", "assumption") == (
        "median_inside",
        None,
        True,
    )
    assert acceptance_rule(entries, "cadence_steps_min", "healthy", "published")[:2] == (
        "fraction_inside",
        0.8,
    )
    assert acceptance_rule(entries, "speed_m_s", "prosthetic", "published")[0] == "p5_p95_inside"
    assert acceptance_rule(entries, "speed_m_s", "healthy", "published")[0] == "median_inside"
    assert acceptance_rule([], "speed_m_s", "healthy", "published") == (
        "median_inside",
        None,
        False,
    )


def test_the_report_and_the_protocol_agree_on_rules_kinds_and_precedence():
    from kneestudy.gait.references import ACCEPTANCE_RULES as SHIPPED_RULES
    from kneestudy.gait.references import reference_ranges
    from kneestudy.protocols import load_protocol
    from kneestudy.protocols.kinds.walker_validation_plan import acceptance_of

    assert ACCEPTANCE_RULES == SHIPPED_RULES
    protocol = load_protocol("walker_validation").settings.protocol
    entries = [
        {"rows": e.rows, "rule": e.rule, "threshold": e.threshold} for e in protocol.acceptance
    ]
    for ref in reference_ranges():
        assert reference_kind(ref.basis) == ref.kind
        chosen = acceptance_of(protocol.acceptance, ref)
        assert acceptance_rule(entries, ref.feature, ref.population, ref.kind) == (
            chosen.rule,
            chosen.threshold,
            True,
        )


@pytest.mark.parametrize("order", [1.0, 2.0, 0.5])
def test_the_observed_order_of_an_exact_power_law_is_recovered(order):
    h = np.array([0.004, 0.002, 0.001])
    values = 3.0 + 7.0 * h**order
    assert observed_order(values, 2.0) == pytest.approx(order)


def test_no_order_when_the_solutions_do_not_differ():
    assert math.isnan(observed_order([1.0, 1.0, 1.0], 2.0))
    assert math.isnan(observed_order([1.0, 2.0, 2.0], 2.0))
    assert convergence([1.0, 1.0, 1.0], 2.0)["convergence"] == "unchanged"
    assert convergence([1.0, 1.0, 1.0], 2.0)["error_band"] == 0.0


def test_the_gci_of_three_timesteps_is_roaches_by_hand():
    # f1 (coarsest) 10.4, f2 10.1, f3 (finest) 10.025, refined by r = 2: differences 0.3 and
    # 0.075, so p = ln(0.3 / 0.075) / ln 2 = 2 and GCI = 1.25 * 0.075 / (2^2 - 1) = 0.03125,
    # 0.3117% of 10.025.
    grid = convergence([10.4, 10.1, 10.025], 2.0)
    assert grid["convergence"] == "monotone"
    assert grid["observed_order"] == pytest.approx(2.0)
    assert grid["error_band"] == pytest.approx(0.03125)
    assert grid["error_band_pct"] == pytest.approx(100 * 0.03125 / 10.025)
    # A decreasing series of first order: differences -0.2, -0.1; GCI 1.25 * 0.1 / (2 - 1).
    falling = convergence([0.7, 0.9, 1.0], 2.0)
    assert falling["observed_order"] == pytest.approx(1.0)
    assert falling["error_band"] == pytest.approx(0.125)


def test_a_non_monotone_series_gets_neither_order_nor_band():
    grid = convergence([10.0, 10.2, 10.1], 2.0)
    assert grid["convergence"] == NOT_MONOTONE
    assert NOT_MONOTONE_FLAG.startswith("not monotone: no order or error band; event-driven")
    assert math.isnan(grid["observed_order"]) and math.isnan(grid["error_band"])
    assert math.isnan(observed_order([10.0, 10.2, 10.1], 2.0))
    growing = convergence([10.0, 10.1, 10.3], 2.0)
    assert growing["convergence"].startswith("monotone, not converging")
    assert math.isnan(growing["error_band"])


def _timestep_walks(values: dict[str, list[float]]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Sessions and strides of 3 subjects at 0.001, 0.0005 and 0.00025 s whose every stride
    has ``values[feature][k]`` at the k-th timestep (plus a subject offset that cancels)."""
    timesteps = (0.001, 0.0005, 0.00025)
    names = ["nominal", "timestep 0.0005 s", "timestep 0.00025 s"]
    sessions, strides = [], []
    for s, subject in enumerate(("S001", "S002", "S003")):
        for k, (dt, name) in enumerate(zip(timesteps, names, strict=True)):
            sessions.append(
                {
                    "subject_id": subject,
                    "condition": name,
                    "group": "nominal" if k == 0 else "verification",
                    "timestep_s": dt,
                    "knee_rmse_deg": 5.0 + s,
                    "falls": 0,
                    "strides": 5,
                }
            )
            for stride in range(5):
                row = {"subject_id": subject, "condition": name, "stride": stride}
                row |= {"fell": False, "stalled": False}
                row |= {f: v[k] + 0.1 * (s - 1) for f, v in values.items()}
                strides.append(row)
    return pd.DataFrame(sessions), pd.DataFrame(strides)


def test_the_verification_table_gives_the_hand_gci_and_flags_a_wavering_feature():
    sessions, features = _timestep_walks(
        {
            "speed_m_s": [10.4, 10.1, 10.025],
            "prosthetic_knee_stance_peak_pct": [12.0, 14.0, 13.0],
        }
    )
    table = verification_table(
        features, sessions, ["speed_m_s", "prosthetic_knee_stance_peak_pct"]
    ).set_index("measure")
    speed = table.loc["speed_m_s"]
    assert speed["convergence"] == "monotone"
    assert speed["observed_order"] == pytest.approx(2.0)
    assert speed["error_band"] == pytest.approx(0.03125)
    assert speed["nominal_minus_finest"] == pytest.approx(0.375)
    peak = table.loc["prosthetic_knee_stance_peak_pct"]
    assert peak["convergence"] == NOT_MONOTONE
    assert math.isnan(peak["observed_order"]) and math.isnan(peak["error_band"])
    assert table.loc[KNEE_RMSE, "convergence"] == "unchanged"
    two = verification_table(
        features[features["condition"] != "timestep 0.00025 s"],
        sessions[sessions["condition"] != "timestep 0.00025 s"],
        ["speed_m_s"],
    )
    assert set(two["convergence"]) == {"fewer than three timesteps: no order or error band"}


def test_the_first_order_synthetic_series_gives_order_one(folder):
    study, features, _, references = folder
    columns = list(dict.fromkeys(references["feature"]))
    table = verification_table(features, study.test_sessions, columns).set_index("measure")
    assert [c for c in table.columns if c.startswith("dt=")] == [
        f"dt={dt:g}" for dt in VALIDATION_TIMESTEPS
    ]
    for measure in (KNEE_RMSE, "speed_m_s", "cadence_steps_min"):
        assert table.loc[measure, "observed_order"] == pytest.approx(1.0, abs=1e-6)
        assert table.loc[measure, "nominal_minus_finest"] == pytest.approx(0.3)
        # Differences 0.2 and 0.1 at r = 2, p = 1: GCI = 1.25 * 0.1 / (2 - 1), which bounds the
        # finest timestep's true error (0.1: the series extrapolates to -0.1 at dt = 0).
        assert table.loc[measure, "error_band"] == pytest.approx(0.125, abs=1e-6)
    assert math.isnan(table.loc[FALL_RATE, "observed_order"])  # no falls at any timestep
    assert table.loc[FALL_RATE, "convergence"] == "unchanged"


def test_a_flag_feature_is_a_fraction_of_strides_in_every_table(folder):
    study, features, _, references = folder
    columns = dict(zip(references["feature"], references["per_subject"], strict=True))
    table = verification_table(features, study.test_sessions, columns).set_index("measure")
    # The scuff flag is 1 on every fifth stride: its per-subject mean is 0.2 (a median: 0).
    assert table.loc["scuff", "dt=0.001"] == pytest.approx(0.2)
    plain = verification_table(features, study.test_sessions, list(columns)).set_index("measure")
    assert plain.loc["scuff", "dt=0.001"] == 0.0


def test_sensitivity_signs_and_sizes_follow_the_synthetic_linear_model(folder):
    study, features, _, references = folder
    columns = list(dict.fromkeys(references["feature"]))
    table = sensitivity_table(features, study.test_sessions, columns)
    assert set(table["parameter"]) == set(VALIDATION_SLOPES)
    for row in table[table["measure"].isin([KNEE_RMSE, "speed_m_s"])].itertuples():
        expected = VALIDATION_SLOPES[row.parameter] * math.log(row.factor)
        assert np.sign(row.delta) == np.sign(expected)
        assert row.delta == pytest.approx(expected, abs=1e-6)
    falls = table[table["measure"] == FALL_RATE]
    assert (falls["delta"] == 0.0).all()


def test_a_protocol_without_timesteps_or_perturbations_has_empty_tables(folder):
    study, features, _, _ = folder
    sessions = study.test_sessions
    nominal = sessions[sessions["group"] == "nominal"]
    assert verification_table(features, nominal, ["speed_m_s"]).empty
    assert sensitivity_table(features, nominal, ["speed_m_s"]).empty


def test_the_report_opens_with_the_plan_then_the_verdicts(reports_written):
    text = (reports_written["walker_validation"] / "report.md").read_text(encoding="utf-8")
    plan = text.index("## Credibility plan")
    verdicts = text.index("## Verdict per reference row")
    summary = text.index("## Credibility summary")
    assert plan < verdicts < summary < text.index("## Validation") < text.index("## Verification")
    assert text.index("## Verification") < text.index("## Sensitivity")
    opening = text[plan:verdicts]
    assert "Context of use: a synthetic test bed" in opening
    assert "model risk: low-medium" in opening
    assert "fraction_inside >= 0.8 for 2 published row(s)" in opening
    assert "2 of 4 pass" in text[verdicts:summary]
    assert "0.00 of 20 subjects inside (needs >= 0.8)" in text[verdicts:summary]
    assert "fail: cadence_steps_min (healthy) 0.00 of 20 subjects inside" in text
    assert "observed order 1, GCI error band on the finest +-0.12 deg" in text
    assert "Tuner:" not in text  # a validation study runs no tuner
    figures = {
        path.stem for path in (reports_written["walker_validation"] / "figures").glob("*.png")
    }
    assert {"validation_knee", "validation_grf", "sensitivity_tornado"} <= figures
    # No per-condition trajectory: a validation study's conditions would crowd it.
    assert not {"knee_trajectory", "adverse_events_falls"} & figures
    tables = reports_written["walker_validation"] / "tables"
    assert set(pd.read_csv(tables / "validation.csv")["result"]) == {"pass", "fail"}
    assert set(pd.read_csv(tables / "verdicts.csv")["result"]) == {"pass", "fail"}


def _cohort_at(references: pd.DataFrame, value_of) -> pd.DataFrame:
    """A nominal walk of 5 subjects x 10 strides whose every feature is ``value_of(row)``."""
    rows = []
    for subject in ("S001", "S002", "S003", "S004", "S005"):
        for stride in range(10):
            row = {"subject_id": subject, "condition": "nominal", "stride": stride}
            row |= {"fell": False, "stalled": False}
            row |= {ref.feature: value_of(ref) for ref in references.itertuples()}
            rows.append(row)
    return pd.DataFrame(rows)


def _shipped_acceptance() -> list[dict]:
    """The shipped walker_validation protocol's acceptance entries, as the manifest has them."""
    from kneestudy.protocols import load_protocol

    protocol = load_protocol("walker_validation").settings.protocol
    return [{"rows": e.rows, "rule": e.rule, "threshold": e.threshold} for e in protocol.acceptance]


@pytest.fixture(scope="module")
def shipped_references() -> pd.DataFrame:
    path = Path(__file__).resolve().parents[2] / "gait" / "data" / "reference_ranges.csv"
    return pd.read_csv(path, keep_default_na=False).astype({"low": float, "high": float})


def test_an_oracle_cohort_passes_every_shipped_reference(shipped_references):
    # Every feature in the middle of its range (a sign-only range: just inside it). Features
    # shared by two populations take the healthy row's value; both ranges hold it here.
    def middle(ref):
        low, high = ref.low, ref.high
        return low + 0.01 if math.isinf(high) else 0.5 * (low + high)

    first = shipped_references.drop_duplicates("feature")
    table = validation_table(_cohort_at(first, middle), shipped_references, _shipped_acceptance())
    assert (table["result"] == "pass").all(), table[table["result"] != "pass"]


def test_a_cohort_that_knows_nothing_fails_nearly_every_reference(shipped_references):
    # Every feature far above its range: nothing of a human walk is in it.
    def far_above(ref):
        return (ref.low if math.isinf(ref.high) else ref.high) + 1000.0

    table = validation_table(
        _cohort_at(shipped_references, far_above), shipped_references, _shipped_acceptance()
    )
    passed = table[table["result"] == "pass"]
    # Only sign-only ranges (>= 0) hold a value far above their lower end.
    assert set(passed["reference"]) <= {">= 0"}
    assert len(passed) <= 2


# ------------------------------------------- the response to knee settings against directions
#: The synthetic knee corners, as a protocol's ``knee_settings`` states them: ste keeps the
#: naive equilibrium at both corners (null), so its corners move K and B only.
SYNTHETIC_CORNERS = (
    {
        "label": "stf_soft",
        "phase": "stf",
        "stiffness_factor": 0.5,
        "damping_factor": 0.5,
        "equilibrium_deg": 0.0,
    },
    {
        "label": "stf_stiff",
        "phase": "stf",
        "stiffness_factor": 2.0,
        "damping_factor": 2.0,
        "equilibrium_deg": 13.0,
    },
    {
        "label": "ste_soft",
        "phase": "ste",
        "stiffness_factor": 0.5,
        "damping_factor": 0.5,
        "equilibrium_deg": None,
    },
    {
        "label": "ste_stiff",
        "phase": "ste",
        "stiffness_factor": 2.0,
        "damping_factor": 2.0,
        "equilibrium_deg": None,
    },
    {
        "label": "swf_soft",
        "phase": "swf",
        "stiffness_factor": 0.5,
        "damping_factor": 0.5,
        "equilibrium_deg": 45.0,
    },
    {
        "label": "swf_stiff",
        "phase": "swf",
        "stiffness_factor": 2.0,
        "damping_factor": 1.5,
        "equilibrium_deg": 75.0,
    },
    {
        "label": "swe_soft",
        "phase": "swe",
        "stiffness_factor": 0.5,
        "damping_factor": 0.5,
        "equilibrium_deg": 0.0,
    },
    {
        "label": "swe_stiff",
        "phase": "swe",
        "stiffness_factor": 2.0,
        "damping_factor": 1.5,
        "equilibrium_deg": 20.0,
    },
)
#: The built-in change of a feature from each phase's soft to its stiff corner (the stiff
#: corner walks the nominal strides shifted by it, +-0.1 by subject; "alternating": +1 and -1
#: by subject, mean 0). The synthetic cohort has an even number of subjects.
SYNTHETIC_CORNER_CHANGES = {
    "stf": {"prosthetic_knee_stance_flexion_deg": "alternating"},
    "ste": {"prosthetic_knee_swing_peak_deg": 1.5},
    "swf": {"prosthetic_knee_swing_peak_deg": -2.0},
    "swe": {"prosthetic_knee_heel_strike_deg": 3.0},
}


def _with_knee_corners(source: Path, target: Path) -> Path:
    """A copy of the synthetic walker-validation folder with every phase walked at two corners.

    Each corner walks a copy of the subject's nominal strides (the same seed: common random
    numbers); the stiff corner's features are shifted by :data:`SYNTHETIC_CORNER_CHANGES`, and
    the manifest keeps :data:`SYNTHETIC_CORNERS` as the protocol's knee_settings.
    """
    import json
    import shutil

    shutil.copytree(source, target, ignore=shutil.ignore_patterns("report"))
    sessions = pd.read_csv(target / "sessions.csv", dtype=str, keep_default_na=False)
    first = int(sessions["session"].astype(int).max()) + 1
    subjects = sorted(set(sessions["subject_id"]))
    # (subject, nominal session) -> its corner copies: (session, condition, shifts).
    copies = {}
    for offset, entry in enumerate(SYNTHETIC_CORNERS):
        stiff = entry["label"].endswith("_stiff")
        for index, subject in enumerate(subjects):
            shifts = {}
            if stiff:
                for feature, value in SYNTHETIC_CORNER_CHANGES[entry["phase"]].items():
                    # +-1 by subject (mean 0), or the change +-0.1 by subject (mean exact).
                    sign = 1.0 if index % 2 else -1.0
                    shifts[feature] = sign if value == "alternating" else value + 0.1 * sign
            copies.setdefault(subject, []).append(
                (first + offset, f"knee {entry['label']}", shifts)
            )
    nominal = {
        row.subject_id: row.session for row in sessions.itertuples() if row.condition == "nominal"
    }

    def duplicated(table: pd.DataFrame, *, shift: bool = False) -> pd.DataFrame:
        parts = [table]
        for subject, runs in copies.items():
            base = table[
                (table["subject_id"] == subject)
                & (table["session"].astype(str) == str(nominal[subject]))
            ]
            for session, condition, shifts in runs:
                part = base.copy()
                part["session"] = session if table["session"].dtype != object else str(session)
                if "condition" in part:
                    part["condition"] = condition
                for feature, value in shifts.items() if shift else ():
                    part[feature] = [repr(float(v) + value) for v in part[feature]]
                parts.append(part)
        return pd.concat(parts, ignore_index=True)

    extra = duplicated(sessions)
    added = extra.iloc[len(sessions) :]
    for column, value in (
        ("group", "knee_setting"),
        ("timestep_s", sessions["timestep_s"].iloc[0]),
    ):
        extra.loc[added.index, column] = value
    labels = {f"knee {e['label']}": e for e in SYNTHETIC_CORNERS}
    extra.loc[added.index, "parameter"] = [f"knee_{labels[c]['phase']}" for c in added["condition"]]
    extra.loc[added.index, "factor"] = [
        repr(labels[c]["stiffness_factor"]) for c in added["condition"]
    ]
    extra.to_csv(target / "sessions.csv", index=False)
    for name in ("gait_features.csv", "gait_curves.csv", "knee_curves.csv"):
        table = pd.read_csv(target / name, dtype=str, keep_default_na=False)
        duplicated(table, shift=name == "gait_features.csv").to_csv(target / name, index=False)
    strides = pd.read_parquet(target / "strides.parquet")
    duplicated(strides).to_parquet(target / "strides.parquet", index=False)
    manifest = json.loads((target / "manifest.json").read_text(encoding="utf-8"))
    manifest["protocol"]["settings"]["protocol"]["knee_settings"] = list(SYNTHETIC_CORNERS)
    (target / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    return target


@pytest.fixture(scope="module")
def cornered(studies, tmp_path_factory) -> Path:
    """The synthetic walker-validation folder with knee corners, and its written report."""
    from kneestudy.reports import write_report

    folder = _with_knee_corners(
        studies["walker_validation"].path, tmp_path_factory.mktemp("corners") / "study"
    )
    write_report(folder)
    return folder


def _responses_of(folder: Path) -> pd.DataFrame:
    return pd.read_csv(folder / "report" / "tables" / "knee_responses.csv", keep_default_na=False)


def test_the_corners_are_read_from_the_knee_settings_with_what_each_moves(cornered):
    study = load_study(cornered)
    corners = knee_corners(study.manifest, study.test_sessions)
    assert list(corners) == ["stf", "ste", "swf", "swe"]
    assert corners["swf"]["soft"] == "knee swf_soft"
    assert corners["swf"]["stiff"] == "knee swf_stiff"
    assert corners["swf"]["moves"] == {"stiffness": 1, "damping": 1, "equilibrium": 1}
    assert corners["ste"]["moves"] == {"stiffness": 1, "damping": 1, "equilibrium": 0}
    assert corners["swf"]["text"] == "K x0.5 -> x2, B x0.5 -> x1.5, θe 45 -> 75 deg"


def test_agree_and_disagree_follow_the_built_in_corner_changes(cornered):
    table = _responses_of(cornered).set_index(["phase", "parameter", "feature"])
    heel = "prosthetic_knee_heel_strike_deg"
    swing = "prosthetic_knee_swing_peak_deg"
    # swe: K, B and θe all expected to raise the heel-strike angle; the walker raises it by 3.
    for parameter in ("stiffness", "equilibrium", "damping"):
        row = table.loc[("swe", parameter, heel)]
        assert row["delta"] == pytest.approx(3.0)
        assert (row["sign_agrees"], row["verdict"], bool(row["attributable"])) == (
            "yes",
            "agrees",
            True,
        )
        assert row["attribution"].startswith("yes: K +1, B +1, θe +1")
    # swf: the swing peak falls by 2: the K and B rows agree, the θe row disagrees, and none is
    # attributable (K and B act against θe).
    assert table.loc[("swf", "stiffness", swing), "verdict"] == "agrees"
    assert table.loc[("swf", "damping", swing), "verdict"] == "agrees"
    assert table.loc[("swf", "equilibrium", swing), "verdict"] == "disagrees"
    assert table.loc[("swf", "equilibrium", swing), "sign_agrees"] == "no"
    assert not table.loc[("swf", "equilibrium", swing), "attributable"]
    assert "act against each other" in table.loc[("swf", "equilibrium", swing), "attribution"]
    # ste keeps θe: its corners move K and B, both expected to lower the swing peak, which
    # rises by 1.5: attributable and contradicted; the θe row is not tested.
    for parameter in ("stiffness", "damping"):
        row = table.loc[("ste", parameter, swing)]
        assert (row["verdict"], bool(row["attributable"])) == ("disagrees", True)
    assert table.loc[("ste", "equilibrium", swing), "verdict"] == "not moved"
    assert table.loc[("ste", "equilibrium", swing), "expected_change"] == 0
    # stf: +1 and -1 by subject, mean 0: the CI includes 0.
    flexion = table.loc[("stf", "stiffness", "prosthetic_knee_stance_flexion_deg")]
    assert flexion["verdict"] == "inconclusive"
    assert flexion["delta"] == pytest.approx(0.0, abs=1e-9)
    # The loading peak has no θe row, so its stf rows cannot be attributed.
    loading = table.loc[("stf", "damping", "prosthetic_grf_loading_peak_bw")]
    assert not loading["attributable"]
    assert "no stated direction" in loading["attribution"]
    assert set(table["basis"]) <= {"published", "mechanics"}


def test_the_report_shows_the_response_table_after_the_knee_settings(cornered):
    text = (cornered / "report" / "report.md").read_text(encoding="utf-8")
    knees = text.index("## Fixed knee settings")
    heading = text.index(f"## {RESPONSES_HEADING}")
    assert knees < heading
    section_text = text[heading : text.index("\n## ", heading + 1)]
    assert "| swe | stiffness | prosthetic_knee_heel_strike_deg | +1 | +1 | 3.00 |" in section_text
    assert (
        "The corners, soft -> stiff: stf K x0.5 -> x2, B x0.5 -> x2, θe 0 -> 13 deg" in section_text
    )
    assert "move its stiffness K, damping B and equilibrium θe together" in section_text
    assert "none of the 17 rows rests on a published text" in section_text
    summary = text[text.index("## Credibility summary") : text.index("## Validation")]
    assert "Response to knee settings: 17 expected directions (0 published, 17 from mechanics)" in (
        summary
    )
    assert "swe soft -> stiff prosthetic_knee_heel_strike_deg +3" in summary
    changes = pd.read_csv(cornered / "report" / "tables" / "knee_corner_changes.csv")
    assert set(changes["phase"]) == {"stf", "ste", "swf", "swe"}


def test_a_folder_without_knee_settings_has_no_response_table(reports_written):
    text = (reports_written["walker_validation"] / "report.md").read_text(encoding="utf-8")
    assert RESPONSES_HEADING not in text
    summary = text[text.index("## Credibility summary") : text.index("## Validation")]
    assert "Response to knee settings:" not in summary


def test_a_verdict_needs_its_ci_clear_of_zero():
    assert response_verdict(2.0, 1.0, 3.0, 10, 1) == "agrees"
    assert response_verdict(2.0, 1.0, 3.0, 10, -1) == "disagrees"
    assert response_verdict(-2.0, -3.0, -1.0, 10, -1) == "agrees"
    assert response_verdict(0.5, -0.1, 1.1, 10, 1) == "inconclusive"
    assert response_verdict(2.0, math.nan, math.nan, 1, 1) == "no data"


def test_a_corner_moving_one_component_the_wrong_way_round_flips_the_expected_change():
    # A stiff corner with a lower equilibrium than the soft one: an equilibrium row expecting
    # +1 for an increase expects the stiff-minus-soft change to be -1.
    directions = pd.DataFrame(
        [
            (
                "swe",
                "equilibrium",
                "increase",
                "prosthetic_knee_heel_strike_deg",
                1,
                "",
                "mechanics",
                "mechanics: x",
            ),
            (
                "swe",
                "stiffness",
                "increase",
                "prosthetic_knee_heel_strike_deg",
                -1,
                "",
                "mechanics",
                "mechanics: y",
            ),
        ],
        columns=list(RESPONSE_COLUMNS),
    )
    corners = {
        "swe": {
            "soft": "a",
            "stiff": "b",
            "text": "",
            "moves": {"stiffness": 1, "damping": 0, "equilibrium": -1},
        },
    }
    changes = pd.DataFrame(
        [
            {
                "phase": "swe",
                "measure": "prosthetic_knee_heel_strike_deg",
                "delta": -2.0,
                "ci_low": -3.0,
                "ci_high": -1.0,
                "n_subjects": 8,
            }
        ]
    )
    table = response_table(directions, changes, corners).set_index("parameter")
    assert table.loc["equilibrium", "expected_change"] == -1
    assert table.loc["equilibrium", "verdict"] == "agrees"
    # K +1 x (-1) and θe -1 x (+1): both -1, B unmoved: attributable.
    assert bool(table.loc["stiffness", "attributable"])
    assert table.loc["stiffness", "attribution"].startswith("yes: K -1, θe -1")


def test_the_shipped_directions_are_found_without_importing_the_simulation_layer():
    import subprocess
    import sys

    code = (
        "import sys; from kneestudy.reports.kinds.walker_validation import "
        "shipped_response_directions_path as f, read_response_directions as r; t = r(f()); "
        "print(len(t), sorted({m for m in sys.modules} & {'kneestudy.gait', 'mujoco'}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    count, loaded = out.stdout.strip().split(" ", 1)
    assert int(count) >= 10
    assert loaded == "[]"


def test_the_grf_figure_draws_each_sides_reference_range_of_its_peaks():
    x = np.arange(101.0)
    grf = np.where(x < 60, np.sin(np.pi * x / 60), 0.0)
    curves = pd.DataFrame(
        {"subject_id": "S1", "cycle_pct": x, "prosthetic_grf_bw": grf, "healthy_grf_bw": grf}
    )
    references = pd.DataFrame(
        {
            "feature": ["healthy_grf_loading_peak_bw", "healthy_grf_pushoff_peak_bw"],
            "low": [1.0, 1.0],
            "high": [1.35, 1.35],
        }
    )
    prosthetic = validation_figures.plot_grf_curves(curves, references)
    healthy = prosthetic.figure.axes[1]
    labels = [text.get_text() for text in healthy.get_legend().get_texts()]
    assert labels[-1] == "reference range of the loading and push-off peaks (1-1.35 BW)"
    assert len(prosthetic.get_legend().get_texts()) == 1  # no prosthetic rows: no band
