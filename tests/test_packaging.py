"""One import namespace: every layer installs as a subpackage of ``kneestudy`` and is importable
under that one name (``kneestudy.gait``, never ``gait``), in this editable install as in a wheel."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

from tests.test_layers import LAYERS, ROOT

#: Files a folder ships besides Python modules (pyproject's package-data).
DATA_SUFFIXES = {".csv", ".yaml"}


def _setuptools() -> dict:
    with open(ROOT / "pyproject.toml", "rb") as file:
        return tomllib.load(file)["tool"]["setuptools"]


def _run(code: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd, check=False
    )


def test_pyproject_lists_every_package_folder_under_its_kneestudy_name():
    folders = set()
    for top in (*LAYERS, "kneestudy"):
        for path in (ROOT / top).rglob("*"):
            ships = path.name == "__init__.py" or path.suffix in DATA_SUFFIXES
            if path.is_file() and ships and "__pycache__" not in path.parts:
                folders.add(path.parent.relative_to(ROOT).parts)
    expected = {
        ".".join(("kneestudy", *parts) if parts[0] in LAYERS else parts) for parts in folders
    }
    setuptools = _setuptools()
    assert set(setuptools["packages"]) == expected
    assert setuptools["package-dir"] == {f"kneestudy.{layer}": layer for layer in LAYERS}


def test_a_layer_imports_as_kneestudy_dot_layer_from_its_folder(tmp_path):
    out = _run(
        "import kneestudy.gait as g, kneestudy.reports as r; print(g.__file__, r.__file__)",
        tmp_path,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [
        str(ROOT / "gait" / "__init__.py"),
        str(ROOT / "reports" / "__init__.py"),
    ]


def test_a_layer_is_not_importable_under_its_folder_name(tmp_path):
    outside = _run("import gait", tmp_path)
    assert "ModuleNotFoundError: No module named 'gait'" in outside.stderr
    # From the repository root the folder is on sys.path, and its __init__ refuses the name.
    for layer in LAYERS:
        inside = _run(f"import {layer}", ROOT)
        assert inside.returncode == 1
        assert inside.stderr.strip().splitlines()[-1] == (
            f"ImportError: import kneestudy.{layer}, not {layer}: {layer}/ installs as "
            f"kneestudy.{layer}"
        )


def test_running_a_study_job_loads_each_module_under_one_name(tmp_path):
    code = (
        "import sys, kneestudy.protocols.jobs, kneestudy.reports, kneestudy.cli; "
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {LAYERS!r}))"
    )
    out = _run(code, ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
