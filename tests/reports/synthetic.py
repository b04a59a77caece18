"""Synthetic study folders, written from the contract (``infra.study_folder``), with known effects.

``write_study(folder, kind, seed=...)`` writes every file of the contract for one protocol kind
from a simple generative model whose parameters are returned as ``SyntheticStudy.truth``, so a
test can check that each analysis recovers them. The cohort is a real ``cohort.generate`` draw
written by ``Cohort.to_csv``, as the runner writes it. A blinded crossover is written as the
runner seals it: the key, the learning curves, the per-stride detail and the discontinuation
reasons and the knee curves' SDs under ``sealed/``, their SHA-256 in the manifest's ``sealed``.

Models (knee RMSE in degrees; ``u_i`` subject intercept, ``e`` residual noise):

- ``blinded_crossover``: ``y = 6 + u_i + TAU·[arm is RL] + PERIOD_EFFECT·[period 2] + e``;
  AB/BA sequences, balanced; one subject discontinues period 2.
- ``pretrained_vs_scratch``: every test subject runs both inits; strides to convergence are
  exponential with medians 150 (pretrained) and 400 (scratch), censored at 600; final RMSE
  lower by 0.6 when pretrained. Six pretraining-pool subjects have no sessions.
- ``step_budget``: ``y = rmse_naive - DELTA_MAX·(1 - exp(-budget / TAU_STRIDES)) + e``.
- ``representation_comparison``: ΔBE% ~ N(60, 8) (Fourier), N(15, 10) (time); iterations to
  convergence ≈ 7 vs 12; RMSE lower by 0.6 with Fourier; BE curves ``exp(-k·(iteration-1))``.
- ``tuner_comparison``: ``y = 12 + u_i + TUNER_EFFECTS_DEG[tuner] + e`` for tuners naive,
  harmonic_q, cmaes, best_fixed in a random order per subject; each session's batch means fall
  from the subject's naive level to its final RMSE as ``1 - exp(-strides / TUNER_TAU[tuner])``.
- ``walker_validation``: every feature of a stride is ``VALIDATION_BASE[feature] + u_i + e``,
  the same ``u_i`` and ``e`` under every condition (common random numbers), plus
  ``VALIDATION_DT_SLOPE · (dt - 0.00025)`` at timestep ``dt`` (first order) and
  ``VALIDATION_SLOPES[parameter] · ln(factor)`` under a perturbation; the session knee RMSE
  moves the same way. ``VALIDATION_REFERENCES`` gives the ranges and the results they must get
  under the manifest's acceptance rules (``VALIDATION_ACCEPTANCE``: fraction_inside >= 0.8 for
  the published rows, median_inside for the scuff assumption, p5_p95_inside for the asymmetry).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from kneestudy.cohort import CohortSpec, generate
from kneestudy.infra import study_folder as contract

CYCLE_PCT = np.arange(101, dtype=float)

# blinded_crossover
TAU_RL_DEG = -1.2
PERIOD_EFFECT_DEG = 0.4
RESIDUAL_SD_DEG = 0.7
SUBJECT_SD_DEG = 1.5
# pretrained_vs_scratch
MEDIAN_STRIDES = {"pretrained": 150.0, "scratch": 400.0}
BUDGET_STRIDES = 600
PRETRAINED_RMSE_SHIFT_DEG = -0.6
# step_budget
BUDGETS = (25, 50, 100, 200, 400, 800)
DELTA_MAX_DEG = 2.5
TAU_STRIDES = 120.0
# representation_comparison
DELTA_BE_PCT = {"fourier": (60.0, 8.0), "time": (15.0, 10.0)}
ITERATIONS_TO_CONVERGENCE = {"fourier": (7.0, 1.5), "time": (12.0, 2.5)}
BE_DECAY = {"fourier": 0.35, "time": 0.15}
FOURIER_RMSE_SHIFT_DEG = -0.6
N_ITERATIONS = 20
# tuner_comparison
TUNER_EFFECTS_DEG = {"naive": 0.0, "harmonic_q": -0.8, "cmaes": -0.5, "best_fixed": -1.0}
TUNER_TAU = {"naive": 1.0, "harmonic_q": 300.0, "cmaes": 150.0, "best_fixed": 1.0}
TUNER_STRIDES = 1000
TUNER_BATCH = 100
# walker_validation
VALIDATION_BASE = {"speed_m_s": 1.2, "cadence_steps_min": 130.0, "stance_asymmetry_pct": 3.0}
VALIDATION_TIMESTEPS = (0.001, 0.0005, 0.00025)
VALIDATION_DT_SLOPE = 400.0  # per second of timestep: 0.3 at the model's 0.001 s
VALIDATION_SLOPES = {"contact_stiffness": 0.8, "prosthesis_mass": -1.5}
VALIDATION_FACTORS = (0.5, 2.0)
VALIDATION_SCUFF_FRACTION = 0.2
#: (feature, population, low, high, per_subject, the result the cohort must get).
VALIDATION_REFERENCES = (
    ("speed_m_s", "healthy", 1.0, 1.8, "median", "pass"),
    ("cadence_steps_min", "healthy", 100.0, 120.0, "median", "fail"),
    ("stance_asymmetry_pct", "prosthetic", 0.0, math.inf, "median", "pass"),
    ("scuff", "prosthetic", 0.0, 0.05, "mean", "fail"),
)
VALIDATION_STRIDES = 40
#: The synthetic protocol's credibility plan and acceptance rules (as the manifest keeps them).
VALIDATION_PLAN = {
    "context_of_use": "a synthetic test bed",
    "question_of_interest": "do the report's tables read the folder right?",
    "model_influence": "medium",
    "decision_consequence": "low",
    "model_risk": "low-medium",
    "rationale": "synthetic",
}
VALIDATION_ACCEPTANCE = (
    {"rows": "assumption", "rule": "median_inside", "threshold": None},
    {"rows": "published", "rule": "fraction_inside", "threshold": 0.8},
    {"rows": "stance_asymmetry_pct/prosthetic", "rule": "p5_p95_inside", "threshold": None},
)
# the contract's names, as the runner uses them
SEALED = contract.SEALED_FILES
SEALED_REASON = contract.SEALED_REASON
STRIDE_KEYS = contract.STRIDE_KEYS
OPEN_STRIDE_COLUMNS = contract.OPEN_STRIDE_COLUMNS
DISCONTINUATION_COLUMNS = contract.names(contract.DISCONTINUATIONS.columns)


@dataclass(frozen=True)
class SyntheticStudy:
    """A written synthetic study folder and the values its model was built with.

    Attributes:
        path: the study folder.
        kind: the protocol kind.
        truth: known values by name (see each writer).
        key: the allocation key of a blinded crossover, else ``None``.
    """

    path: Path
    kind: str
    truth: dict[str, float] = field(default_factory=dict)
    key: dict[str, str] | None = None


def normative_knee_deg(cycle_pct: np.ndarray) -> np.ndarray:
    """A smooth normative-looking knee flexion curve over the gait cycle (deg)."""
    c = np.asarray(cycle_pct, dtype=float)
    return (
        5.0 + 15.0 * np.exp(-(((c - 15.0) / 8.0) ** 2)) + 55.0 * np.exp(-(((c - 72.0) / 12.0) ** 2))
    )


def write_study(
    folder: Path,
    kind: str,
    *,
    seed: int = 0,
    n_subjects: int | None = None,
    a_is_rl: bool = True,
    sequences: tuple[str, ...] = ("AB", "BA"),
    paired: bool = True,
) -> SyntheticStudy:
    """Write a synthetic study folder of ``kind`` into ``folder`` (created if needed).

    Args:
        folder: the study folder.
        kind: a protocol kind.
        seed: seed of every draw.
        n_subjects: test subjects (default per kind).
        a_is_rl: blinded crossover only: whether code ``A`` is the RL arm.
        sequences: blinded crossover only: the arm sequences, allocated in equal numbers.
        paired: pretrained vs scratch only: every subject runs both inits (else one each,
            alternating).

    Returns:
        The written study with its known values.
    """
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    writer = {
        "blinded_crossover": _crossover,
        "pretrained_vs_scratch": _pretrained,
        "step_budget": _step_budget,
        "representation_comparison": _representation,
        "tuner_comparison": _tuners,
        "walker_validation": _validation,
    }[kind]
    n_pool = 6 if kind == "pretrained_vs_scratch" else 0
    default_n = {"blinded_crossover": 24, "pretrained_vs_scratch": 30, "step_budget": 16}
    n_test = n_subjects or default_n.get(kind, 20)
    cohort = generate(CohortSpec(), n_test + n_pool, seed=seed)
    cohort.to_csv(folder / contract.SUBJECTS.file)
    ids = [s.subject_id for s in cohort]
    if n_pool:
        _add_roles(folder / contract.SUBJECTS.file, {i: "pretrain_pool" for i in ids[n_test:]})
    options = {"blinded_crossover": {"a_is_rl": a_is_rl, "sequences": sequences}}
    options["pretrained_vs_scratch"] = {"paired": paired}
    tables, truth, key, settings = writer(ids[:n_test], rng, **options.get(kind, {}))
    sessions = tables["sessions"]
    window = 50
    target = pd.DataFrame(
        [
            (i, c, k)
            for i in ids[:n_test]
            for c, k in zip(CYCLE_PCT, normative_knee_deg(CYCLE_PCT), strict=True)
        ],
        columns=["subject_id", "cycle_pct", "knee_deg"],
    )
    sessions = _ordered(sessions, (*contract.SESSIONS.columns, *contract.SESSION_CONDITIONS[kind]))
    knee_curves = _ordered(tables["knee_curves"], contract.KNEE_CURVES.columns)
    _write_csv(knee_curves, folder / contract.KNEE_CURVES.file)
    _write_csv(_ordered(target, contract.TARGET.columns), folder / contract.TARGET.file)
    learning_curves = _ordered(tables["learning_curves"], contract.LEARNING_CURVES.columns)
    strides = _ordered(tables["strides"], contract.STRIDES.columns)
    key_sha, sealed = None, None
    if key is None:
        _write_csv(sessions, folder / contract.SESSIONS.file)
        _write_csv(learning_curves, folder / contract.LEARNING_CURVES.file)
        strides.to_parquet(folder / contract.STRIDES.file, index=False)
    else:
        (folder / "sealed").mkdir(exist_ok=True)
        stopped = sessions[sessions["discontinuation_reason"] != ""]
        _write_csv(stopped[list(DISCONTINUATION_COLUMNS)], folder / SEALED["discontinuations"])
        reasons = sessions["discontinuation_reason"].where(
            sessions["discontinuation_reason"] == "", SEALED_REASON
        )
        _write_csv(sessions.assign(discontinuation_reason=reasons), folder / contract.SESSIONS.file)
        _write_csv(learning_curves, folder / SEALED["learning_curves"])
        _write_csv(knee_curves, folder / SEALED["knee_curves"])
        _write_csv(pooled_knee_curves(knee_curves), folder / contract.POOLED_KNEE_CURVES.file)
        detail = [c for c in strides.columns if c not in OPEN_STRIDE_COLUMNS]
        strides[list(OPEN_STRIDE_COLUMNS)].to_parquet(folder / contract.STRIDES.file, index=False)
        strides[[*STRIDE_KEYS, *detail]].to_parquet(folder / SEALED["strides_detail"], index=False)
        key_bytes = (json.dumps({**key, "nonce": f"{seed:032x}"}, indent=2) + "\n").encode()
        (folder / SEALED["key"]).write_bytes(key_bytes)
        key_sha = hashlib.sha256(key_bytes).hexdigest()
        sealed = {
            name: hashlib.sha256((folder / name).read_bytes()).hexdigest()
            for name in sorted(SEALED.values())
        }
    text = f"kind: {kind}\nname: synthetic-{kind}\nseed: {seed}\n"
    manifest = {
        "kneestudy_version": "0.1.0",
        "study": {"name": f"synthetic-{kind}", "seed": seed},
        "protocol": {
            "kind": kind,
            "path": f"protocols/library/synthetic_{kind}.yaml",
            "text": text,
            "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
            "settings": {"kind": kind, "subjects": n_test, **settings},
        },
        "outcome": {"primary": "knee_rmse_deg", "window_strides": window, "target": "normative"},
        "allocation_key_sha256": key_sha,
        "sealed": sealed,
        "seeds": {
            "study": seed,
            "cohort": seed,
            "subjects": {i: {"walker": seed + k, "target": seed} for k, i in enumerate(ids)},
            "jobs": {
                f"{i}-{s}": seed + k
                for k, (i, s) in enumerate(
                    zip(sessions["subject_id"], sessions["session"], strict=True)
                )
            },
        },
        "versions": {"python": "3.11.0", "numpy": np.__version__, "mujoco": "3.0.0"},
        "git_commit": None,
        "executor": "serial",
        "workers": 1,
        "started_at": "2026-01-01T00:00:00Z",
        "finished_at": "2026-01-01T01:00:00Z",
        "jobs": {
            "total": len(sessions),
            "completed": int((~sessions["discontinued"]).sum()),
            "discontinued": int(sessions["discontinued"].sum()),
        },
    }
    for table in (contract.GAIT_FEATURES, contract.GAIT_CURVES, contract.REFERENCE_RANGES):
        if table.file in tables:
            _write_csv(_ordered(tables[table.file], table.columns), folder / table.file)
    (folder / contract.MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    (folder / ("sealed/jobs" if key is not None else "jobs")).mkdir(exist_ok=True)
    return SyntheticStudy(folder, kind, truth, key)


def _crossover(
    ids: list[str], rng: np.random.Generator, *, a_is_rl: bool, sequences: tuple[str, ...]
) -> tuple[dict[str, pd.DataFrame], dict[str, float], dict[str, str], dict[str, Any]]:
    key = {"A": "rl", "B": "naive"} if a_is_rl else {"A": "naive", "B": "rl"}
    allocation = np.array(list(sequences) * (len(ids) // len(sequences) + 1))[: len(ids)]
    rng.shuffle(allocation)
    rows = []
    for k, (subject, sequence) in enumerate(zip(ids, allocation, strict=True)):
        intercept = 6.0 + rng.normal(0.0, SUBJECT_SD_DEG)
        for period, code in enumerate(sequence, start=1):
            rl = key[code] == "rl"
            y = intercept + TAU_RL_DEG * rl + PERIOD_EFFECT_DEG * (period == 2)
            y += rng.normal(0.0, RESIDUAL_SD_DEG)
            stopped = k == 0 and period == 2
            rows.append(
                {
                    "subject_id": subject,
                    "session": period,
                    "period": period,
                    "sequence": sequence,
                    "arm_code": code,
                    "strides": 20 if stopped else 60,
                    "falls": 3 if stopped else int(rng.poisson(0.3)),
                    "knee_rmse_deg": math.nan if stopped else y,
                    "speed_m_s": 1.1 + rng.normal(0, 0.05),
                    "discontinued": stopped,
                    "discontinuation_reason": "repeated falls" if stopped else "",
                    "_rl": rl,
                }
            )
    sessions = pd.DataFrame(rows)
    b_minus_a = TAU_RL_DEG if key["B"] == "rl" else -TAU_RL_DEG
    truth = {
        "b_minus_a_deg": b_minus_a,
        "rl_minus_naive_deg": TAU_RL_DEG,
        "dz_b_minus_a": b_minus_a / math.sqrt(2 * RESIDUAL_SD_DEG**2 + PERIOD_EFFECT_DEG**2),
    }
    bias = {True: 2.0, False: 6.0}
    tables = _per_session_tables(
        sessions,
        rng,
        bias=lambda row: bias[row["_rl"]],
        n_iterations=6,
        learns=lambda row: row["_rl"],  # the naive controller does not learn
    )
    tables["sessions"] = sessions.drop(columns="_rl")
    settings = {"sequences": list(sequences), "strides_per_session": 60}
    return tables, truth, key, settings


def _pretrained(
    ids: list[str], rng: np.random.Generator, *, paired: bool
) -> tuple[dict[str, pd.DataFrame], dict[str, float], None, dict[str, Any]]:
    rows = []
    for k, subject in enumerate(ids):
        intercept = 5.0 + rng.normal(0.0, 1.0)
        inits = (
            rng.permutation(["pretrained", "scratch"])
            if paired
            else [("pretrained", "scratch")[k % 2]]
        )
        for session, init in enumerate(inits, start=1):
            time = rng.exponential(MEDIAN_STRIDES[init] / math.log(2))
            converged = time < BUDGET_STRIDES
            y = intercept + PRETRAINED_RMSE_SHIFT_DEG * (init == "pretrained")
            rows.append(
                {
                    "subject_id": subject,
                    "session": session,
                    "period": 1,
                    "sequence": "",
                    "arm_code": "",
                    "strides": BUDGET_STRIDES,
                    "falls": int(rng.poisson(0.5)),
                    "knee_rmse_deg": y + rng.normal(0.0, 0.5),
                    "speed_m_s": 1.1 + rng.normal(0, 0.05),
                    "discontinued": False,
                    "discontinuation_reason": "",
                    "init": str(init),
                    "converged_stride": min(math.ceil(time), BUDGET_STRIDES),
                    "converged": bool(converged),
                    "budget_strides": BUDGET_STRIDES,
                }
            )
    sessions = pd.DataFrame(rows)
    truth: dict[str, float] = {"rmse_pretrained_minus_scratch_deg": PRETRAINED_RMSE_SHIFT_DEG}
    for init, median in MEDIAN_STRIDES.items():
        rate = math.log(2) / median
        truth[f"median_{init}"] = median
        truth[f"rmst_{init}"] = (1 - math.exp(-rate * BUDGET_STRIDES)) / rate
    truth["rmst_difference"] = truth["rmst_pretrained"] - truth["rmst_scratch"]
    shift = {"pretrained": 2.5, "scratch": 3.5}
    tables = _per_session_tables(
        sessions,
        rng,
        bias=lambda row: shift[row["init"]],
        n_iterations=8,
        keys=("init", "budget_strides"),
    )
    tables["sessions"] = sessions
    return tables, truth, None, {"budget_strides": BUDGET_STRIDES, "pretrain_pool": 6}


def improvement_deg(budget: np.ndarray | float) -> np.ndarray:
    """The model's mean improvement over the naive controller at a budget (deg)."""
    return DELTA_MAX_DEG * (1.0 - np.exp(-np.asarray(budget, dtype=float) / TAU_STRIDES))


def _step_budget(
    ids: list[str], rng: np.random.Generator
) -> tuple[dict[str, pd.DataFrame], dict[str, float], None, dict[str, Any]]:
    rows = []
    for subject in ids:
        intercept = 7.0 + rng.normal(0.0, 1.0)
        for session, budget in enumerate(BUDGETS, start=1):
            naive = intercept + rng.normal(0.0, 0.3)
            rows.append(
                {
                    "subject_id": subject,
                    "session": session,
                    "period": 1,
                    "sequence": "",
                    "arm_code": "",
                    "strides": budget + 30,
                    "falls": int(rng.poisson(0.2)),
                    "knee_rmse_deg": naive - float(improvement_deg(budget)) + rng.normal(0.0, 0.3),
                    "speed_m_s": 1.1 + rng.normal(0, 0.05),
                    "discontinued": False,
                    "discontinuation_reason": "",
                    "budget_strides": budget,
                    "rmse_naive_deg": naive,
                    "eval_strides": 30,
                }
            )
    sessions = pd.DataFrame(rows)
    log2 = np.log2(BUDGETS)
    mean_rmse = -improvement_deg(np.array(BUDGETS))
    slope = np.cov(log2, mean_rmse, ddof=0)[0, 1] / np.var(log2)
    truth = {
        "delta_max_deg": DELTA_MAX_DEG,
        "budget_90pct": TAU_STRIDES * math.log(10),
        "smallest_budget_90pct": 400.0,
        "slope_per_doubling_deg": float(slope),
    }
    for budget in BUDGETS[:-1]:
        truth[f"budget_{budget}_vs_{BUDGETS[-1]}"] = float(
            improvement_deg(BUDGETS[-1]) - improvement_deg(budget)
        )
    tables = _per_session_tables(
        sessions,
        rng,
        bias=lambda row: 6.0 - float(improvement_deg(row["budget_strides"])),
        n_iterations=4,
        keys=("budget_strides",),
        phase="eval",
    )
    tables["sessions"] = sessions
    return tables, truth, None, {"budgets_strides": list(BUDGETS)}


def _representation(
    ids: list[str], rng: np.random.Generator
) -> tuple[dict[str, pd.DataFrame], dict[str, float], None, dict[str, Any]]:
    rows = []
    for subject in ids:
        intercept = 4.6 + rng.normal(0.0, 0.8)
        for session, representation in enumerate(rng.permutation(["fourier", "time"]), start=1):
            mean, sd = DELTA_BE_PCT[representation]
            delta = rng.normal(mean, sd)
            be_initial = float(rng.lognormal(2.0, 0.3))
            it_mean, it_sd = ITERATIONS_TO_CONVERGENCE[representation]
            rows.append(
                {
                    "subject_id": subject,
                    "session": session,
                    "period": 1,
                    "sequence": "",
                    "arm_code": "",
                    "strides": 400,
                    "falls": int(rng.poisson(0.3)),
                    "knee_rmse_deg": intercept
                    + FOURIER_RMSE_SHIFT_DEG * (representation == "fourier")
                    + rng.normal(0.0, 0.4),
                    "speed_m_s": 1.1 + rng.normal(0, 0.05),
                    "discontinued": False,
                    "discontinuation_reason": "",
                    "representation": str(representation),
                    "delta_be_pct": delta,
                    "be_heldout": be_initial * 0.05 * (1 - delta / 100),
                    "be_no_control_heldout": be_initial * 0.05,
                    "delta_be_paper_pct": float(rng.normal(97.0, 1.0)),
                    "be_initial": be_initial,
                    "be_final": be_initial * 0.03,
                    "iterations": N_ITERATIONS,
                    "iterations_to_convergence": float(max(1, round(rng.normal(it_mean, it_sd)))),
                }
            )
    sessions = pd.DataFrame(rows)
    truth = {
        "delta_be_fourier": DELTA_BE_PCT["fourier"][0],
        "delta_be_time": DELTA_BE_PCT["time"][0],
        "delta_be_difference": DELTA_BE_PCT["fourier"][0] - DELTA_BE_PCT["time"][0],
        "iterations_fourier": ITERATIONS_TO_CONVERGENCE["fourier"][0],
        "iterations_time": ITERATIONS_TO_CONVERGENCE["time"][0],
        "rmse_difference": FOURIER_RMSE_SHIFT_DEG,
    }
    tables = _per_session_tables(
        sessions,
        rng,
        bias=lambda row: 2.5 if row["representation"] == "fourier" else 3.5,
        n_iterations=N_ITERATIONS,
        keys=("representation",),
        decay=lambda row: BE_DECAY[row["representation"]],
    )
    tables["sessions"] = sessions
    return tables, truth, None, {"representations": ["fourier", "time"], "iterations": N_ITERATIONS}


def _tuners(
    ids: list[str], rng: np.random.Generator
) -> tuple[dict[str, pd.DataFrame], dict[str, float], None, dict[str, Any]]:
    names = list(TUNER_EFFECTS_DEG)
    rows, learning = [], []
    for subject in ids:
        intercept = 12.0 + rng.normal(0.0, SUBJECT_SD_DEG)
        order = rng.permutation(len(names))
        sequence = "".join("ABCD"[i] for i in order)
        for session, tuner in enumerate(names, start=1):
            final = intercept + TUNER_EFFECTS_DEG[tuner] + rng.normal(0.0, 0.1)
            position = int(np.flatnonzero(order == session - 1)[0]) + 1
            rows.append(
                {
                    "subject_id": subject,
                    "session": session,
                    "period": position,
                    "sequence": sequence,
                    "arm_code": "",
                    "strides": TUNER_STRIDES + 100,
                    "falls": int(rng.poisson(1.0 if tuner == "cmaes" else 0.5)),
                    "knee_rmse_deg": final,
                    "speed_m_s": 1.1 + rng.normal(0, 0.05),
                    "discontinued": False,
                    "discontinuation_reason": "",
                    "tuner": tuner,
                    "tuner_name": tuner,
                    "order": position,
                    "train_strides": TUNER_STRIDES,
                    "eval_strides": 100,
                    "train_falls": 0,
                    "eval_falls": 0,
                    "iterations": TUNER_STRIDES // TUNER_BATCH,
                    "tuner_converged": False,
                }
            )
            seen = np.arange(1, TUNER_STRIDES // TUNER_BATCH + 1) * TUNER_BATCH
            progress = 1.0 - np.exp(-seen / TUNER_TAU[tuner])
            learning.append(
                pd.DataFrame(
                    {
                        "subject_id": subject,
                        "session": session,
                        "arm_code": "",
                        "tuner": tuner,
                        "iteration": np.arange(1, len(seen) + 1),
                        "strides_seen": seen,
                        "bellman_error": np.nan,
                        "bellman_error_normalised": np.nan,
                        "delta_be_pct": np.nan,
                        "delta_be_paper_pct": np.nan,
                        "trust_radius": np.inf,
                        "mean_rmse_deg": intercept
                        + TUNER_EFFECTS_DEG[tuner] * progress
                        + rng.normal(0.0, 0.05, len(seen)),
                    }
                )
            )
    sessions = pd.DataFrame(rows)
    tables = _per_session_tables(
        sessions, rng, bias=lambda row: 3.0, n_iterations=2, keys=("tuner",)
    )
    tables["learning_curves"] = pd.concat(learning, ignore_index=True)
    tables["sessions"] = sessions
    truth = {f"effect_{t}": e for t, e in TUNER_EFFECTS_DEG.items()}
    settings = {"protocol": {"kind": "tuner_comparison", "reference": "naive", "tuners": names}}
    return tables, truth, None, settings


def _validation(
    ids: list[str], rng: np.random.Generator
) -> tuple[dict[str, pd.DataFrame], dict[str, float], None, dict[str, Any]]:
    conditions = [("nominal", "nominal", "", 1.0, VALIDATION_TIMESTEPS[0])]
    conditions += [
        (f"timestep {dt:g} s", "verification", "", 1.0, dt) for dt in VALIDATION_TIMESTEPS[1:]
    ]
    conditions += [
        (f"{p} x{f:g}", "sensitivity", p, f, VALIDATION_TIMESTEPS[0])
        for p in VALIDATION_SLOPES
        for f in VALIDATION_FACTORS
    ]
    finest = VALIDATION_TIMESTEPS[-1]
    feature_names = contract.names(contract.GAIT_FEATURE_COLUMNS)
    rows, features, curves = [], [], []
    for subject in ids:
        u = rng.normal(0.0, 0.05)
        noise = rng.normal(0.0, 0.02, VALIDATION_STRIDES)
        scuff = (np.arange(VALIDATION_STRIDES) % 5 == 0).astype(float)  # 20% of strides
        rmse = 10.0 + rng.normal(0.0, 0.5)
        for session, (name, group, parameter, factor, dt) in enumerate(conditions, start=1):
            shift = VALIDATION_DT_SLOPE * (dt - finest)
            if parameter:
                shift += VALIDATION_SLOPES[parameter] * math.log(factor)
            rows.append(
                {
                    "subject_id": subject,
                    "session": session,
                    "period": 1,
                    "sequence": "",
                    "arm_code": "",
                    "strides": VALIDATION_STRIDES,
                    "falls": 0,
                    "knee_rmse_deg": rmse + shift,
                    "speed_m_s": 1.2,
                    "discontinued": False,
                    "discontinuation_reason": "",
                    "condition": name,
                    "group": group,
                    "parameter": parameter,
                    "factor": factor,
                    "timestep_s": dt,
                }
            )
            frame = pd.DataFrame(
                {
                    "subject_id": subject,
                    "session": session,
                    "condition": name,
                    "stride": np.arange(VALIDATION_STRIDES),
                    "fell": False,
                    "stalled": False,
                    **{f: 1.0 + u + noise + shift for f in feature_names},
                }
            )
            for feature, base in VALIDATION_BASE.items():
                frame[feature] = base + u + noise + shift
            frame["scuff"] = scuff
            features.append(frame)
            curves.append(
                pd.DataFrame(
                    {
                        "subject_id": subject,
                        "session": session,
                        "condition": name,
                        "cycle_pct": CYCLE_PCT,
                        "prosthetic_knee_deg": normative_knee_deg(CYCLE_PCT) * 1.1,
                        "healthy_knee_deg": normative_knee_deg(CYCLE_PCT),
                        "prosthetic_grf_bw": np.sin(np.pi * CYCLE_PCT / 60.0).clip(0.0),
                        "healthy_grf_bw": np.sin(np.pi * CYCLE_PCT / 62.0).clip(0.0),
                        "n_strides": VALIDATION_STRIDES,
                    }
                )
            )
    sessions = pd.DataFrame(rows)
    tables = _per_session_tables(
        sessions, rng, bias=lambda row: 0.0, n_iterations=1, keys=("condition",)
    )
    tables["learning_curves"] = tables["learning_curves"].iloc[0:0]
    tables["sessions"] = sessions
    tables[contract.GAIT_FEATURES.file] = pd.concat(features, ignore_index=True)
    tables[contract.GAIT_CURVES.file] = pd.concat(curves, ignore_index=True)
    tables[contract.REFERENCE_RANGES.file] = pd.DataFrame(
        [
            {
                "feature": feature,
                "population": population,
                "low": low,
                "high": high,
                "per_subject": per_subject,
                "source_value": "synthetic",
                "n": "",
                "source": "synthetic reference",
                "basis": "assumption: a project target" if feature == "scuff" else "the range",
            }
            for feature, population, low, high, per_subject, _ in VALIDATION_REFERENCES
        ]
    )
    truth = {
        "dt_slope": VALIDATION_DT_SLOPE,
        **{f"slope_{p}": b for p, b in VALIDATION_SLOPES.items()},
    }
    settings = {
        "protocol": {
            "kind": "walker_validation",
            "strides": VALIDATION_STRIDES,
            "credibility": VALIDATION_PLAN,
            "acceptance": list(VALIDATION_ACCEPTANCE),
        }
    }
    return tables, truth, None, settings


def _per_session_tables(
    sessions: pd.DataFrame,
    rng: np.random.Generator,
    *,
    bias: Any,
    n_iterations: int,
    keys: tuple[str, ...] = (),
    phase: str | None = None,
    decay: Any = None,
    learns: Any = None,
) -> dict[str, pd.DataFrame]:
    """Strides, knee curves and learning curves consistent with each session row."""
    strides, curves, learning = [], [], []
    target = normative_knee_deg(CYCLE_PCT)
    for _, row in sessions.iterrows():
        ident = {
            "subject_id": row["subject_id"],
            "session": row["session"],
            "arm_code": row["arm_code"],
        }
        ident.update({k: row[k] for k in keys})
        n = int(row["eval_strides"]) if phase == "eval" else int(row["strides"])
        outcome = row["knee_rmse_deg"] if np.isfinite(row["knee_rmse_deg"]) else 8.0
        frame = pd.DataFrame(
            {
                **ident,
                "stride": np.arange(n),
                "knee_rmse_deg": outcome + rng.normal(0.0, 0.5, n),
                "fell": rng.random(n) < 0.005,
                "stalled": np.zeros(n, dtype=bool),
                "cost": rng.random(n),
                "speed_m_s": 1.1 + rng.normal(0.0, 0.03, n),
                "duration_s": 1.1 + rng.normal(0.0, 0.02, n),
                "swe_stiffness_nm_per_rad": 2.0 + rng.normal(0.0, 0.1, n),
                "swe_equilibrium_deg": 5.0 + rng.normal(0.0, 0.5, n),
                "swe_damping_nms_per_rad": 0.1 + rng.normal(0.0, 0.01, n),
                "exploring": np.arange(n) < n // 3,
                "state_0": rng.normal(size=n),
                "state_1": rng.normal(size=n),
            }
        )
        if phase is not None:
            frame["phase"] = phase
        strides.append(frame)
        amplitude = bias(row)
        curves.append(
            pd.DataFrame(
                {
                    **ident,
                    "cycle_pct": CYCLE_PCT,
                    "knee_mean_deg": target
                    + amplitude * np.sin(2 * np.pi * CYCLE_PCT / 100)
                    + rng.normal(0, 0.2, 101),
                    "knee_sd_deg": 3.0 + rng.random(101),
                    "n_strides": 50,
                }
            )
        )
        if learns is not None and not learns(row):
            continue
        k = 0.3 if decay is None else decay(row)
        iterations = np.arange(1, n_iterations + 1)
        normalised = np.exp(-k * (iterations - 1)) * np.exp(rng.normal(0.0, 0.05, n_iterations))
        normalised[0] = 1.0
        first = float(rng.lognormal(2.0, 0.3))
        learning.append(
            pd.DataFrame(
                {
                    **ident,
                    "iteration": iterations,
                    "strides_seen": iterations * 25,
                    "bellman_error": first * normalised,
                    "bellman_error_normalised": normalised,
                    "delta_be_pct": (1.0 - normalised) * 50.0,
                    "delta_be_paper_pct": (1.0 - normalised) * 100.0,
                    "trust_radius": 0.25 + 0.05 * (iterations - 1),
                    "mean_rmse_deg": outcome + rng.normal(0.0, 0.3, n_iterations),
                }
            )
        )
    return {
        "strides": pd.concat(strides, ignore_index=True),
        "knee_curves": pd.concat(curves, ignore_index=True),
        "learning_curves": pd.concat(learning, ignore_index=True),
    }


def _ordered(table: pd.DataFrame, columns: tuple[contract.Column, ...]) -> pd.DataFrame:
    """``table`` with the contract's columns first, in its order (all must be there)."""
    first = list(contract.names(columns))
    missing = [name for name in first if name not in table.columns]
    assert not missing, f"the synthetic table lacks contract columns {missing}"
    return table[[*first, *(c for c in table.columns if c not in first)]]


def pooled_knee_curves(curves: pd.DataFrame) -> pd.DataFrame:
    """Per-session knee curves pooled per subject over all its strides (both arm codes): the
    contract's ``POOLED_KNEE_CURVES``, computed here independently of ``protocols.storage``."""
    curves = curves[curves["n_strides"] > 0]
    rows = []
    for (subject, cycle), group in curves.groupby(["subject_id", "cycle_pct"], sort=False):
        n = group["n_strides"].to_numpy(float)
        m = group["knee_mean_deg"].to_numpy(float)
        sd = np.nan_to_num(group["knee_sd_deg"].to_numpy(float))
        mean = float(np.sum(n * m) / n.sum())
        variance = (np.sum((n - 1) * sd**2) + np.sum(n * (m - mean) ** 2)) / (n.sum() - 1)
        rows.append((subject, cycle, mean, float(np.sqrt(variance)), int(n.sum()), len(group)))
    return pd.DataFrame(rows, columns=contract.names(contract.POOLED_KNEE_CURVES.columns))


def _write_csv(table: pd.DataFrame, path: Path) -> None:
    """Write ``table`` with booleans as ``true``/``false`` and missing values empty."""
    out = table.copy()
    for name in out.columns:
        if out[name].dtype == bool:
            out[name] = out[name].map({True: "true", False: "false"})
    out.to_csv(path, index=False)


def _add_roles(path: Path, roles: dict[str, str]) -> None:
    """Add the ``role`` column to a cohort CSV, keeping its comment header."""
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    header = [line for line in lines if line.startswith("#")]
    table = pd.read_csv(path, comment="#", dtype=str, keep_default_na=False)
    table["role"] = [roles.get(i, "test") for i in table["subject_id"]]
    path.write_text("".join(header) + table.to_csv(index=False), encoding="utf-8")
