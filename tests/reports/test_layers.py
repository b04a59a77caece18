"""reports/ reads study folders only: it imports no simulation layer."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from kneestudy import reports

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
                parts = name.split(".")
                top = parts[1] if parts[0] == "kneestudy" and len(parts) > 1 else parts[0]
                assert top in ALLOWED or top in sys.stdlib_module_names, f"{path.name}: {name}"


def test_importing_reports_loads_no_simulation_layer():
    code = (
        "import sys, kneestudy.reports, kneestudy.reports.report; "
        "layers = {m.split('.')[1] if m.startswith('kneestudy.') else m.split('.')[0] "
        "for m in sys.modules}; "
        f"print(sorted(layers & {FORBIDDEN!r}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
