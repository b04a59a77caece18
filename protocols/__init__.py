"""Study protocols: YAML schema and validation, design expansion, jobs, executors and the runner.

``load_protocol("quickstart")`` reads and validates a protocol (a path or a shipped name),
``expand`` turns it into a :class:`~protocols.design.Design` of independent jobs, and
``run_study`` runs them and writes the study folder described in ``protocols/STUDY_FOLDER.md``.
``KINDS`` holds the protocol kinds by name (one module each in :mod:`protocols.kinds`).
``protocols/README.md`` documents every field of a protocol file.
"""

if __name__ != "kneestudy.protocols":  # one module, one name (pyproject.toml's package-dir)
    raise ImportError(
        f"import kneestudy.protocols, not {__name__}: protocols/ installs as kneestudy.protocols"
    )

from kneestudy.protocols.design import Design, Job, expand
from kneestudy.protocols.kinds import KINDS, ProtocolKind
from kneestudy.protocols.runner import Progress, StudyError, StudyResult, run_study
from kneestudy.protocols.schema import StudyProtocol
from kneestudy.protocols.validation import (
    LoadedProtocol,
    load_protocol,
    parse_protocol,
    shipped_protocols,
)

__all__ = [
    "KINDS",
    "Design",
    "Job",
    "LoadedProtocol",
    "Progress",
    "ProtocolKind",
    "StudyError",
    "StudyProtocol",
    "StudyResult",
    "expand",
    "load_protocol",
    "parse_protocol",
    "run_study",
    "shipped_protocols",
]
