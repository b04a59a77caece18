"""Blinding: the sealed files, arm labels, report hashes and the unblinding log.

Until unblinding a blinded crossover's arms are the codes ``A`` and ``B``, every contrast is
``"B - A"`` and nothing under ``sealed/`` is read; the pre-specified result is stated under both
possible keys. Unblinding opens ``sealed/allocation_key.json`` only after its SHA-256 matches
``manifest.json``'s ``allocation_key_sha256``, and reads the other sealed files only after each
one's SHA-256 matches the manifest's ``sealed``. Each report ends with the SHA-256 of its own
text, so the blinded report written before unblinding can be shown unchanged afterwards.

The open tables are signed too (the manifest's ``open_sha256``): every report checks them
before it reads any (:func:`check_open`, which may accept a modified folder and have the report
say so), and unblinding refuses a modified one whatever the caller accepts
(:func:`verify_open`); both compare with :func:`modified_open_tables`.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from kneestudy.infra import jsontext
from kneestudy.infra.errors import InputError
from kneestudy.infra.study_folder import OPEN_TABLES
from kneestudy.infra.study_folder import OPTIONAL_SEALED_FILES as OPTIONAL_SEALED
from kneestudy.reports.results import Estimate
from kneestudy.reports.study import FILES, SEALED_FILES, Study, load_sealed

#: The file holding the sealed key in a study folder.
KEY_FILE = SEALED_FILES["key"]
#: The folder of the sealed files.
SEALED_FOLDER = "sealed"
#: Arm codes, in the order blinded analyses use (``A`` is the reference).
CODES: tuple[str, str] = ("A", "B")
#: Arm names, in the order unblinded analyses use (``naive`` is the reference).
ARMS: tuple[str, str] = ("naive", "rl")
BLINDED_CONTRAST = "B - A"
UNBLINDED_CONTRAST = "rl - naive"
#: The name of the append-only unblinding log in ``DIR/report/``.
LOG_FILE = "unblinding_log.txt"

_SEAL = "Report SHA-256 ({label}; SHA-256 of the UTF-8 text above this line): {digest}"
_SEAL_PATTERN = re.compile(r"^Report SHA-256 \(([^;]+);[^)]*\): ([0-9a-f]{64})$", re.MULTILINE)


def read_allocation_key(study: Study) -> dict[str, str]:
    """Open the sealed key after checking its SHA-256 against the manifest.

    Args:
        study: a blinded-crossover study.

    Returns:
        ``{"A": arm, "B": arm}`` with the arms ``"rl"`` and ``"naive"``.

    Raises:
        InputError: the study is not blinded, the key is missing, its SHA-256 differs from
            the manifest's (altered, or another study's key), or it is not a valid key.
    """
    if not study.blinded_design:
        raise InputError(
            f"is a {study.kind} study, which has no allocation key; only blinded_crossover "
            "studies are unblinded",
            source=str(study.path),
        )
    path = study.path / KEY_FILE
    if not path.is_file():
        raise InputError("is missing; unblinding needs the sealed key", source=str(path))
    data = path.read_bytes()
    digest = hashlib.sha256(data).hexdigest()
    expected = str(study.manifest["allocation_key_sha256"]).lower()
    if digest != expected:
        raise InputError(
            f"has SHA-256 {digest[:16]}…, but manifest.json allocation_key_sha256 is "
            f"{expected[:16]}…: the key was altered or belongs to another study; not unblinding",
            source=str(path),
        )
    try:
        key = jsontext.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise InputError("is not valid JSON", source=str(path)) from None
    if (
        not isinstance(key, dict)
        or set(key) - {"nonce"} != set(CODES)
        or {key[code] for code in CODES} != set(ARMS)
        or not isinstance(key.get("nonce", ""), str)
    ):
        raise InputError(
            f'must be {{"A": "rl" | "naive", "B": "naive" | "rl", "nonce": "<hex>"}}, got {key!r}',
            source=str(path),
        )
    return {code: str(key[code]) for code in CODES}


@dataclass(frozen=True, slots=True)
class ModifiedTable:
    """An open table that is not the file the study's run wrote.

    Attributes:
        name: the table's file name, as the manifest's ``open_sha256`` lists it.
        path: the table's path in the study folder.
        expected: the SHA-256 the manifest records (the run's file).
        actual: the SHA-256 of the file now, or ``None`` where it is missing.
    """

    name: str
    path: Path
    expected: str
    actual: str | None

    def refusal(self) -> str:
        """What differs, as the message of a refusal whose source is :attr:`path`."""
        if self.actual is None:
            return (
                f"is missing, but the manifest's open_sha256 lists it (the run wrote it with "
                f"SHA-256 {self.expected[:16]}…)"
            )
        return (
            f"its SHA-256 differs from the manifest's open_sha256: it is {self.actual[:16]}…, "
            f"the run wrote {self.expected[:16]}…; the table was altered after the run or "
            "belongs to another study"
        )

    def notice(self) -> str:
        """What differs, as the report states it."""
        if self.actual is None:
            return f"{self.name} is missing (the run wrote it with SHA-256 {self.expected})"
        return (
            f"{self.name} differs from the file the run wrote (SHA-256 {self.actual}; the run "
            f"wrote {self.expected})"
        )


def modified_open_tables(
    folder: Path, manifest: Mapping[str, Any], *, refusing: str
) -> tuple[ModifiedTable, ...]:
    """Compare every open table the manifest's ``open_sha256`` lists with the file in ``folder``.

    A study run before the manifest signed its open tables lists none, and has none modified.

    Args:
        folder: the study folder.
        manifest: its ``manifest.json`` as plain data.
        refusing: what the caller does not do on a malformed ``open_sha256`` (the end of the
            message, e.g. ``"not unblinding"``).

    Returns:
        The listed tables that are missing or have another SHA-256, in the order of their names.

    Raises:
        InputError: ``open_sha256`` is not a map of file name to SHA-256, or names a file that
            is not an open table (:data:`infra.study_folder.OPEN_TABLES`).
    """
    source = str(folder / FILES["manifest"])
    listed = manifest.get("open_sha256") or {}
    if not isinstance(listed, Mapping) or not all(
        isinstance(name, str) and isinstance(digest, str) for name, digest in listed.items()
    ):
        raise InputError(
            f"must map each open table to its SHA-256 (sessions.csv: <hex>, ...); {refusing}",
            source=source,
            field="open_sha256",
        )
    for name in sorted(listed):
        if name not in OPEN_TABLES:
            raise InputError(
                f"names {name!r} in open_sha256, which is not an open table; {refusing}",
                source=source,
                field="open_sha256",
            )
    modified = []
    for name, expected in sorted(listed.items()):
        path = folder / name
        actual = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None
        if actual != expected.lower():
            modified.append(ModifiedTable(name, path, expected.lower(), actual))
    return tuple(modified)


def verify_open(study: Study) -> dict[str, str]:
    """Check every open table's SHA-256 against the manifest's ``open_sha256`` (unblinding).

    A study run before the manifest signed its open tables has none to check (``{}``).

    Returns:
        The verified ``{table: SHA-256}``.

    Raises:
        InputError: a listed table is missing or has another SHA-256 (altered after the run,
            or another study's), or ``open_sha256`` is malformed; one line, and nothing is
            unblinded.
    """
    modified = modified_open_tables(study.path, study.manifest, refusing="not unblinding")
    if modified:
        raise InputError(
            "differs from the file this study's run wrote (its SHA-256 is not the "
            "manifest's open_sha256): the open table was altered after the run or belongs "
            "to another study; not unblinding",
            source=str(modified[0].path),
        )
    return dict(study.manifest.get("open_sha256") or {})


def check_open(
    folder: Path, manifest: Mapping[str, Any], *, accept_modified: bool = False
) -> tuple[ModifiedTable, ...]:
    """Check every open table's SHA-256 against the manifest's ``open_sha256`` (reporting).

    Args:
        folder: the study folder.
        manifest: its ``manifest.json`` as plain data (:func:`reports.study.read_manifest`).
        accept_modified: return the modified tables instead of refusing them.

    Returns:
        The modified tables (empty where every listed table is the run's, or none is listed).

    Raises:
        InputError: ``open_sha256`` is malformed, or (unless ``accept_modified``) a listed
            table is missing or has another SHA-256; one line naming the first such table and
            what differs, and nothing is reported.
    """
    modified = modified_open_tables(folder, manifest, refusing="not reporting")
    if modified and not accept_modified:
        first, others = modified[0], [table.name for table in modified[1:]]
        raise InputError(
            first.refusal()
            + (f" (modified too: {', '.join(others)})" if others else "")
            + "; not reporting (--accept-modified reports it anyway and says so on the "
            "report's first line)",
            source=str(first.path),
        )
    return modified


def modified_notice(modified: Sequence[ModifiedTable]) -> str:
    """The report's opening line about a study folder whose open tables were modified."""
    return (
        "Modified study folder: "
        + "; ".join(table.notice() for table in modified)
        + "; these results are not the run's."
    )


def verify_sealed(study: Study) -> dict[str, str]:
    """Check every sealed file's SHA-256 against the manifest's ``sealed`` before any is read.

    Args:
        study: a blinded-crossover study.

    Returns:
        The verified ``{path: SHA-256}`` (paths relative to the study folder).

    Raises:
        InputError: the manifest does not list a sealed file the report needs, names a path
            outside ``sealed/``, or a listed file is missing or has another SHA-256 (altered,
            or another study's); one line, and nothing is unblinded.
    """
    manifest = study.path / FILES["manifest"]
    listed = dict(study.manifest.get("sealed") or {})
    for role, name in SEALED_FILES.items():
        if name not in listed and role not in OPTIONAL_SEALED:
            raise InputError(
                f"does not list the SHA-256 of {name}; the sealed files cannot be checked, "
                "not unblinding",
                source=str(manifest),
                field="sealed",
            )
    verified = {}
    for name, expected in sorted(listed.items()):
        parts = name.split("/")
        if len(parts) < 2 or parts[0] != SEALED_FOLDER or any(p in ("", ".", "..") for p in parts):
            raise InputError(
                f"names {name!r}, which is not a file under {SEALED_FOLDER}/; not unblinding",
                source=str(manifest),
                field="sealed",
            )
        path = study.path.joinpath(*parts)
        if not path.is_file():
            raise InputError(
                "is missing; unblinding needs every sealed file manifest.json lists",
                source=str(path),
            )
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        if digest != str(expected).lower():
            raise InputError(
                f"has SHA-256 {digest[:16]}…, but manifest.json sealed[{name!r}] is "
                f"{str(expected)[:16]}…: the sealed file was altered or belongs to another "
                "study; not unblinding",
                source=str(path),
            )
        verified[name] = digest
    return verified


def unseal(study: Study) -> tuple[dict[str, str], Study]:
    """Open the key and the sealed files of a blinded crossover, each after its hash check.

    Args:
        study: a blinded-crossover study loaded by :func:`reports.study.load_study`.

    Returns:
        ``(key, unsealed study)``: the key as :func:`read_allocation_key` returns it, and the
        study with its sealed tables read (:func:`reports.study.load_sealed`).

    Raises:
        InputError: as :func:`read_allocation_key` and :func:`verify_sealed`, or a sealed
            table that cannot be read.
    """
    key = read_allocation_key(study)
    verify_sealed(study)
    verify_open(study)
    return key, load_sealed(study)


def interpretations(estimate: Estimate, *, unit: str = "°") -> tuple[str, str]:
    """State a blinded ``B - A`` difference in knee RMSE under each possible key.

    Args:
        estimate: an estimate whose contrast is ``"B - A"`` (lower RMSE is better).
        unit: the unit printed after numbers.

    Returns:
        ``("If A is RL: …", "If B is RL: …")``.
    """
    texts = []
    for rl_code, sign in (("A", -1.0), ("B", 1.0)):
        value = sign * estimate.estimate
        low, high = sorted((sign * estimate.ci_low, sign * estimate.ci_high))
        ci = "" if math.isnan(low) else f" (95% CI {low:+.2f} to {high:+.2f}{unit})"
        if math.isnan(low) or low <= 0 <= high:
            verdict = "no difference is shown at the 5% level"
        elif high < 0:
            verdict = "RL tracks the target with less error than the naive controller"
        else:
            verdict = "RL tracks the target with more error than the naive controller"
        texts.append(f"If {rl_code} is RL: RL − naive = {value:+.2f}{unit}{ci}; {verdict}.")
    return texts[0], texts[1]


def text_sha256(text: str) -> str:
    """Return the SHA-256 (hex) of ``text`` encoded as UTF-8."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def seal(text: str, *, label: str) -> tuple[str, str]:
    """Append the line recording the SHA-256 of ``text``.

    A blank line separates the seal from the text; the digest covers everything above the
    seal line (the text and that blank line), so anyone can check it with ``sha256sum``
    after dropping the last line.

    Args:
        text: the report text, ending with a newline.
        label: what the report is, e.g. ``"blinded report"``.

    Returns:
        ``(sealed_text, digest)``.
    """
    body = text + "\n"
    digest = text_sha256(body)
    return body + _SEAL.format(label=label, digest=digest) + "\n", digest


def recorded_blinded_sha256(text: str) -> str | None:
    """Return the blinded report hash an earlier ``report.md`` records, if any.

    A blinded report records its own hash on its last line; an unblinded report starts with
    the blinded report it extends, that line included.
    """
    for label, digest in _SEAL_PATTERN.findall(text):
        if label == "blinded report":
            return digest
    return None


@dataclass(frozen=True, slots=True)
class UnblindingRecord:
    """One unblinding, as the log keeps it.

    Attributes:
        timestamp_utc: when the key was opened (ISO 8601, UTC).
        key_sha256: SHA-256 of ``sealed/allocation_key.json``, equal to the manifest's.
        key: the opened key, ``{"A": arm, "B": arm}``.
        blinded_report_sha256: hash of the blinded report regenerated just before unblinding.
        earlier_blinded_sha256: the hash an earlier ``report.md`` recorded, if there was one.
    """

    timestamp_utc: str
    key_sha256: str
    key: dict[str, str]
    blinded_report_sha256: str
    earlier_blinded_sha256: str | None

    @classmethod
    def now(
        cls,
        key: dict[str, str],
        *,
        key_sha256: str,
        blinded_report_sha256: str,
        earlier_blinded_sha256: str | None,
    ) -> UnblindingRecord:
        """Return the record of an unblinding happening now."""
        stamp = datetime.now(UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z")
        return cls(stamp, key_sha256, dict(key), blinded_report_sha256, earlier_blinded_sha256)

    def line(self) -> str:
        """Return the record as one log line."""
        if self.earlier_blinded_sha256 is None:
            earlier = "no earlier blinded report.md to compare"
        elif self.earlier_blinded_sha256 == self.blinded_report_sha256:
            earlier = "equal to the hash the earlier report.md recorded"
        else:
            earlier = f"DIFFERENT from the earlier report.md's {self.earlier_blinded_sha256}"
        return (
            f"{self.timestamp_utc} unblinded: {KEY_FILE} SHA-256 {self.key_sha256} "
            f"matches manifest.json, as do the other sealed files; key A = {self.key['A']}, "
            f"B = {self.key['B']}; "
            f"blinded report SHA-256 {self.blinded_report_sha256} ({earlier})"
        )


def append_log(folder: Path, record: UnblindingRecord) -> Path:
    """Append ``record`` to ``folder/unblinding_log.txt`` and return the log's path."""
    path = folder / LOG_FILE
    with path.open("a", encoding="utf-8") as handle:
        handle.write(record.line() + "\n")
    return path
