"""Statistical reports of kneestudy studies, read from a study folder's files only.

``write_report(DIR)`` analyses the study folder ``DIR`` (``protocols/STUDY_FOLDER.md``) with
the pre-specified analyses of its protocol kind and writes ``DIR/report/``: ``report.html``
(one self-contained file), ``report.md``, ``figures/*.png``, ``tables/*.csv`` and
``results.json`` = ``{"analyses": [{"name", "protocol", "estimand", "contrast", "estimate",
"ci_low", "ci_high", "p_value", "method", "n"}], "blinded": true | false}`` (NaN as null).
It first checks every open table against the SHA-256 the manifest's ``open_sha256`` records and
refuses a modified folder; ``accept_modified=True`` reports it anyway, opening the report with
the tables that differ and listing them in ``results.json`` (``"modified_tables": [...]``).

Modules: :mod:`~reports.study` (loading), :mod:`~reports.kinds.blinded_crossover`,
:mod:`~reports.kinds.pretrained_vs_scratch`, :mod:`~reports.kinds.step_budget`,
:mod:`~reports.kinds.representation_comparison` and the rest of :mod:`~reports.kinds` (analyses
per protocol kind, each with
its report section, registered in :mod:`~reports.kinds`), :mod:`~reports.writer` (the report
writer and the interface of a kind's section), :mod:`~reports.consort`,
:mod:`~reports.baseline`, :mod:`~reports.adverse_events` (every study),
:mod:`~reports.figures`, :mod:`~reports.render`, :mod:`~reports.blinding`,
:mod:`~reports.unsealed` (a blinded crossover's sealed data, once unblinded) and
:mod:`~reports.report` (the whole report). This layer imports no simulation code.
"""

if __name__ != "kneestudy.reports":  # one module, one name (pyproject.toml's package-dir)
    raise ImportError(
        f"import kneestudy.reports, not {__name__}: reports/ installs as kneestudy.reports"
    )

from kneestudy.reports.report import write_report
from kneestudy.reports.results import AnalysisResult, Estimate
from kneestudy.reports.study import Study, load_study

__all__ = ["AnalysisResult", "Estimate", "Study", "load_study", "write_report"]
