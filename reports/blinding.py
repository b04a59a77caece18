"""Blinding: the sealed allocation key, arm labels, report hashes and the unblinding log.

Until unblinding a blinded crossover's arms are the codes ``A`` and ``B`` and every contrast is
``"B - A"``; the pre-specified result is stated under both possible keys. Unblinding opens
``allocation_key.json`` only after its SHA-256 matches ``manifest.json``'s
``allocation_key_sha256``. Each report ends with the SHA-256 of its own text, so the blinded
report written before unblinding can be shown unchanged afterwards.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from cohort.errors import InputError
from reports.results import Estimate
from reports.study import Study

#: The file holding the sealed key in a study folder.
KEY_FILE = "allocation_key.json"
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
        key = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise InputError("is not valid JSON", source=str(path)) from None
    if not isinstance(key, dict) or set(key) != set(CODES) or set(key.values()) != set(ARMS):
        raise InputError(
            f'must be {{"A": "rl" | "naive", "B": "naive" | "rl"}}, got {key!r}',
            source=str(path),
        )
    return {code: str(key[code]) for code in CODES}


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
        key_sha256: SHA-256 of ``allocation_key.json``, equal to the manifest's.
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
            f"{self.timestamp_utc} unblinded: allocation_key.json SHA-256 {self.key_sha256} "
            f"matches manifest.json; key A = {self.key['A']}, B = {self.key['B']}; "
            f"blinded report SHA-256 {self.blinded_report_sha256} ({earlier})"
        )


def append_log(folder: Path, record: UnblindingRecord) -> Path:
    """Append ``record`` to ``folder/unblinding_log.txt`` and return the log's path."""
    path = folder / LOG_FILE
    with path.open("a", encoding="utf-8") as handle:
        handle.write(record.line() + "\n")
    return path
