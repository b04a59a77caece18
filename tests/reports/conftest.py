"""Shared fixtures: one synthetic study folder per protocol kind, and their reports."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from kneestudy.reports import write_report
from tests.reports.synthetic import SEALED, SyntheticStudy, write_study

#: Seeds of the synthetic studies (fixed: each analysis's 95% CI covers the truth at these).
SEEDS = {
    "blinded_crossover": 11,
    "pretrained_vs_scratch": 12,
    "step_budget": 13,
    "representation_comparison": 15,
    "tuner_comparison": 16,
    "walker_validation": 17,
}


@pytest.fixture(scope="session", autouse=True)
def _needs_pyarrow() -> None:
    """Skip (visibly) where pyarrow, which strides.parquet needs, is not installed yet."""
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        pytest.skip("pyarrow is not installed (strides.parquet needs it)")


def read_sessions(study: SyntheticStudy) -> pd.DataFrame:
    """``sessions.csv`` read plainly with pandas (independent of ``reports.study``)."""
    return pd.read_csv(study.path / "sessions.csv", keep_default_na=False, na_values=[""])


def swap_key(source: Path, target: Path) -> None:
    """Copy a blinded study folder, swapping its allocation key (and the manifest's hashes)."""
    shutil.copytree(source, target, ignore=shutil.ignore_patterns("report"))
    path = target / SEALED["key"]
    key = json.loads(path.read_text(encoding="utf-8"))
    swapped = {**key, "A": key["B"], "B": key["A"]}
    data = (json.dumps(swapped, indent=2) + "\n").encode("utf-8")
    path.write_bytes(data)
    manifest = json.loads((target / "manifest.json").read_text(encoding="utf-8"))
    manifest["allocation_key_sha256"] = hashlib.sha256(data).hexdigest()
    manifest["sealed"][SEALED["key"]] = hashlib.sha256(data).hexdigest()
    (target / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")


@pytest.fixture(scope="session")
def studies(tmp_path_factory: pytest.TempPathFactory) -> dict[str, SyntheticStudy]:
    """One synthetic study folder per protocol kind (code A is RL in the crossover)."""
    root = tmp_path_factory.mktemp("studies")
    return {kind: write_study(root / kind, kind, seed=seed) for kind, seed in SEEDS.items()}


@pytest.fixture(scope="session")
def crossover(studies: dict[str, SyntheticStudy]) -> SyntheticStudy:
    """The synthetic blinded crossover."""
    return studies["blinded_crossover"]


@pytest.fixture(scope="session")
def reports_written(studies: dict[str, SyntheticStudy]) -> dict[str, Path]:
    """The blinded (or open-label) report folder of every kind, written once."""
    return {kind: write_report(study.path).parent for kind, study in studies.items()}


@pytest.fixture(scope="session")
def unblinded(
    crossover: SyntheticStudy, reports_written: dict[str, Path], tmp_path_factory
) -> Path:
    """A copy of the crossover, reported blinded and then unblinded; its report folder."""
    folder = tmp_path_factory.mktemp("unblinded") / "study"
    shutil.copytree(crossover.path, folder)  # holds the blinded report written before
    return write_report(folder, unblind=True).parent
