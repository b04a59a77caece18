"""Study protocols: YAML schema and validation, design expansion, jobs, executors and the runner.

``load_protocol("quickstart")`` reads and validates a protocol (a path or a shipped name),
``expand`` turns it into a :class:`~protocols.design.Design` of independent jobs, and
``run_study`` runs them and writes the study folder described in ``protocols/STUDY_FOLDER.md``.
``KINDS`` holds the protocol kinds by name (one module each in :mod:`protocols.kinds`).
``protocols/README.md`` documents every field of a protocol file.
"""

from protocols.design import Design, Job, expand
from protocols.kinds import KINDS, ProtocolKind
from protocols.runner import Progress, StudyError, StudyResult, run_study
from protocols.schema import StudyProtocol
from protocols.validation import LoadedProtocol, load_protocol, parse_protocol, shipped_protocols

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
