"""reports/ reads study folders only: it imports no simulation layer."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import reports

ALLOWED = {"numpy", "pandas", "scipy", "statsmodels", "matplotlib", "infra", "reports"}
FORBIDDEN = {"gait", "learning", "protocols", "mujoco"}


def test_reports_modules_import_only_the_analysis_stack():
    folder = Path(reports.__file__).parent
    for path in folder.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                assert top in ALLOWED or top in sys.stdlib_module_names, f"{path.name}: {name}"


def test_importing_reports_loads_no_simulation_layer():
    code = (
        "import sys, reports, reports.report; "
        f"print(sorted({{m.split('.')[0] for m in sys.modules}} & {FORBIDDEN!r}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
