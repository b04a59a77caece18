"""Cohort files: subjects plus metadata as CSV or YAML, with exact round trips.

Both formats carry the same content: the subjects (one record per subject, the ``Subject``
fields in order) and metadata (``seed``, ``screening`` counts and the ``spec``), as plain data.
Floats are written with ``repr``, the shortest text that reads back to the same float.

CSV: a comment header of ``# key: <JSON>`` lines, then an ordinary CSV table::

    # kneestudy cohort, format 1
    # seed: 11
    # screening: {"screened": 2210, "excluded": {"age_y": 61, ...}, "enrolled": 2000}
    # spec: {"male_fraction": 0.82, ...}
    subject_id,sex,age_y,height_m,...
    S001,male,47.30..., ...

``pandas.read_csv(path, comment="#")`` reads the table. A CSV without the comment header is
read as subjects with no metadata.

YAML: one mapping with ``format``, ``seed``, ``screening``, ``spec`` and ``subjects`` (a list of
mappings).
"""

from __future__ import annotations

import csv
import difflib
import io
import json
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from kneestudy.cohort.subject import SUBJECT_FIELDS, Subject
from kneestudy.infra import jsontext
from kneestudy.infra.build import build
from kneestudy.infra.errors import InputError
from kneestudy.infra.yamlfile import load_yaml, read_text

FORMAT = "kneestudy cohort, format 1"
METADATA_KEYS: tuple[str, ...] = ("seed", "screening", "spec")

_FIELD_TYPES = typing.get_type_hints(Subject)


def write_csv(path: str | Path, subjects: Sequence[Subject], metadata: dict[str, Any]) -> None:
    """Write subjects and metadata as a commented CSV (see the module docstring).

    Args:
        path: output file; its folder must exist.
        subjects: the subjects, in order.
        metadata: plain data keyed by :data:`METADATA_KEYS`.

    Raises:
        OSError: the file cannot be written.
    """
    buffer = io.StringIO()
    buffer.write(f"# {FORMAT}\n")
    for key in METADATA_KEYS:
        if key in metadata:
            buffer.write(f"# {key}: {json.dumps(metadata[key], ensure_ascii=False)}\n")
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(SUBJECT_FIELDS)
    for subject in subjects:
        writer.writerow(_format(getattr(subject, name)) for name in SUBJECT_FIELDS)
    Path(path).write_text(buffer.getvalue(), encoding="utf-8")


def read_csv(path: str | Path) -> tuple[list[Subject], dict[str, Any], dict[str, int]]:
    """Read a cohort CSV written by :func:`write_csv` (or a plain CSV of subjects).

    Args:
        path: the CSV file.

    Returns:
        ``(subjects, metadata, lines)``, ``lines`` giving the line of each metadata key.

    Raises:
        InputError: missing file, a malformed header, missing or unknown columns, or a value
            that is not valid for its field; the message names the file, line and field.
    """
    source = str(path)
    text = read_text(path)
    lines = text.splitlines()
    metadata: dict[str, Any] = {}
    metadata_lines: dict[str, int] = {}
    first_data_line = 0
    for number, line in enumerate(lines, start=1):
        if not line.startswith("#"):
            break
        first_data_line = number
        content = line[1:].strip()
        if number == 1:
            if content != FORMAT:
                raise InputError(
                    f"starts with {content!r}; expected '# {FORMAT}'", source=source, line=1
                )
            continue
        key, sep, value = content.partition(":")
        if not sep or key not in METADATA_KEYS:
            raise InputError(
                f"has a comment {line!r}; expected '# KEY: JSON' with KEY one of "
                f"{', '.join(METADATA_KEYS)}",
                source=source,
                line=number,
            )
        metadata_lines[key] = number
        try:
            metadata[key] = jsontext.loads(value)
        except json.JSONDecodeError as error:
            raise InputError(
                f"is not valid JSON ({error.msg})", source=source, line=number, field=key
            ) from None

    reader = csv.reader(lines[first_data_line:])
    header_line = first_data_line + 1
    header = next(reader, None)
    if header is None:
        raise InputError("has no header row; expected the Subject columns", source=source)
    _check_columns(header, source=source, line=header_line)
    subjects = []
    for offset, row in enumerate(reader, start=1):
        line = header_line + offset
        if not row:
            continue
        if len(row) != len(header):
            raise InputError(
                f"has {len(row)} values; expected {len(header)}, one per column",
                source=source,
                line=line,
            )
        values = {}
        for name, text_value in zip(header, row, strict=True):
            values[name] = _parse(text_value, name, source=source, line=line)
        row_lines = dict.fromkeys(("", *SUBJECT_FIELDS), line)
        subjects.append(build(Subject, values, source=source, lines=row_lines))
    return subjects, metadata, metadata_lines


def write_yaml(path: str | Path, subjects: Sequence[Subject], metadata: dict[str, Any]) -> None:
    """Write subjects and metadata as one YAML mapping (see the module docstring).

    Raises:
        OSError: the file cannot be written.
    """
    document: dict[str, Any] = {"format": FORMAT}
    document.update((key, metadata[key]) for key in METADATA_KEYS if key in metadata)
    document["subjects"] = [
        {name: getattr(subject, name) for name in SUBJECT_FIELDS} for subject in subjects
    ]
    text = yaml.safe_dump(document, sort_keys=False, allow_unicode=True, width=100)
    Path(path).write_text(text, encoding="utf-8")


def read_yaml(path: str | Path) -> tuple[list[Subject], dict[str, Any], dict[str, int]]:
    """Read a cohort YAML written by :func:`write_yaml`.

    Returns:
        ``(subjects, metadata, lines)``, ``lines`` giving the line of each field path.

    Raises:
        InputError: missing file, YAML syntax error, unknown keys or invalid subjects; the
            message names the file, line and field (``subjects[3].mass_kg``).
    """
    document = load_yaml(path)
    data, source, lines = document.data, document.source, document.lines
    if not isinstance(data, dict):
        raise InputError("must be a YAML mapping with format and subjects", source=source, line=1)
    allowed = ("format", *METADATA_KEYS, "subjects")
    for key in data:
        if key not in allowed:
            raise InputError(
                f"is not a known key (expected one of: {', '.join(allowed)})",
                source=source,
                line=lines.get(str(key)),
                field=str(key),
            )
    if data.get("format") != FORMAT:
        raise InputError(
            f"must be {FORMAT!r}, got {data.get('format')!r}",
            source=source,
            line=lines.get("format", 1),
            field="format",
        )
    items = data.get("subjects")
    if not isinstance(items, list):
        raise InputError(
            f"must be a list of subjects, got {items!r}",
            source=source,
            line=lines.get("subjects", 1),
            field="subjects",
        )
    subjects = [
        build(Subject, item, path=f"subjects[{index}]", source=source, lines=lines)
        for index, item in enumerate(items)
    ]
    metadata = {key: data[key] for key in METADATA_KEYS if key in data}
    return subjects, metadata, lines


def _format(value: Any) -> str:
    # repr is the shortest text that parses back to the same float.
    return repr(value) if isinstance(value, float) else str(value)


def _parse(text: str, name: str, *, source: str, line: int) -> Any:
    if _FIELD_TYPES[name] is not float:
        return text
    try:
        return float(text)
    except ValueError:
        raise InputError(
            f"must be a number, got {text!r}", source=source, line=line, field=name
        ) from None


def _check_columns(header: list[str], *, source: str, line: int) -> None:
    missing = [name for name in SUBJECT_FIELDS if name not in header]
    unknown = [name for name in header if name not in SUBJECT_FIELDS]
    if unknown:
        close = difflib.get_close_matches(unknown[0], SUBJECT_FIELDS, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise InputError(
            f"is not a Subject field{hint}", source=source, line=line, field=unknown[0]
        )
    if missing:
        raise InputError(f"is missing column(s): {', '.join(missing)}", source=source, line=line)
    if len(set(header)) != len(header):
        raise InputError("has a repeated column", source=source, line=line)
