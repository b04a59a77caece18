"""A worker that walks and learns imports none of the table, statistics and plotting stacks
(lean workers): they cost about 1 s of CPU per worker process and only the parent, which writes
the tables and the report, needs them."""

from __future__ import annotations

import json
import subprocess
import sys

from .conftest import REPO, TINY_CROSSOVER

#: Modules a job must not import. ``scipy.interpolate`` imports ``scipy.optimize``; the target
#: curve's spline is shipped resampled (``gait/data/winter_knee_1pct.csv``), so neither is needed.
HEAVY = (
    "pandas",
    "pyarrow",
    "statsmodels",
    "matplotlib",
    "sklearn",
    "scipy.optimize",
    "scipy.interpolate",
)

SCRIPT = """
import json, sys
from kneestudy.protocols import parse_protocol
from kneestudy.protocols.design import expand
from kneestudy.protocols.jobs import run_job
design = expand(parse_protocol(sys.argv[1], source="tiny.yaml"))
result = run_job(design.jobs[0])
heavy = json.loads(sys.argv[2])
print(json.dumps({"walked": result["strides_walked"],
                  "imported": [m for m in heavy if m in sys.modules]}))
"""


def test_a_learning_job_imports_no_table_statistics_or_plotting_stack():
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, TINY_CROSSOVER, json.dumps(HEAVY)],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    report = json.loads(done.stdout.splitlines()[-1])
    assert report["walked"] > 0
    assert report["imported"] == []
