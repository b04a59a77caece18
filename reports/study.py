"""Load a study folder (the contract of :mod:`infra.study_folder`) into a typed :class:`Study`.

Reports read only the folder's files: ``manifest.json``, ``subjects.csv``, ``sessions.csv``,
``strides.parquet``, ``knee_curves.csv``, ``target_knee.csv`` and (open-label kinds)
``learning_curves.csv``. A blinded crossover's ``sealed/`` folder (the key, the learning curves,
the per-stride detail and the discontinuation reasons) is read only when unblinding, after
:mod:`reports.blinding` has checked every sealed file's SHA-256 (:func:`load_sealed`). Every
problem is an ``InputError`` with one line naming the file, the line or column, and what was
expected.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import KeysView, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from kneestudy.infra import jsontext
from kneestudy.infra import study_folder as contract
from kneestudy.infra.errors import InputError

#: The protocol kinds a report knows.
KINDS: KeysView[str] = contract.KINDS

#: The column that names a session's condition (its "arm"), by protocol kind.
CONDITION_COLUMNS: Mapping[str, str] = contract.CONDITION_COLUMNS

#: The open files every study folder holds, by attribute of :class:`Study`.
FILES: Mapping[str, str] = contract.FILES
#: The open learning curves of the kinds that seal nothing.
LEARNING_CURVES = contract.LEARNING_CURVES.file
#: The kinds whose arm-revealing files are in ``sealed/``.
SEALED_KINDS = contract.SEALED_KINDS
#: The sealed files of a blinded crossover (paths as the manifest's ``sealed`` names them).
SEALED_FILES: Mapping[str, str] = contract.SEALED_FILES

# Column types of the contract (infra.study_folder): "str" (text, empty allowed), "int",
# "float" (empty = NaN), "bool".
_SUBJECT_COLUMNS = contract.dtypes(contract.SUBJECTS.columns)
_OPTIONAL_SUBJECT_COLUMNS = contract.dtypes(contract.SUBJECTS.optional)
_SESSION_COLUMNS = contract.dtypes(contract.SESSIONS.columns)
_STRIDE_KEYS = {name: _SESSION_COLUMNS.get(name, "int") for name in contract.STRIDE_KEYS}
_STRIDE_COLUMNS = contract.dtypes(contract.STRIDES.columns)
# Typed where present: the impedance columns depend on the phases a protocol learns; a blinded
# crossover's detail columns are sealed (``sealed/strides_detail.parquet``).
_OPTIONAL_STRIDE_COLUMNS = contract.dtypes(contract.STRIDES.optional)
_KNEE_CURVE_COLUMNS = contract.dtypes(contract.KNEE_CURVES.columns)
# A blinded crossover's open curves are per subject, both codes pooled; folders written before
# they were pooled hold per-session rows (``session``, ``arm_code``), which read alike.
_POOLED_KNEE_CURVE_COLUMNS = contract.dtypes(contract.POOLED_KNEE_CURVES.columns)
_OPEN_BLINDED_KNEE_CURVE_COLUMNS = {
    name: kind for name, kind in _POOLED_KNEE_CURVE_COLUMNS.items() if name != "n_sessions"
}
_OPTIONAL_BLINDED_KNEE_CURVE_COLUMNS = {**_KNEE_CURVE_COLUMNS, **_POOLED_KNEE_CURVE_COLUMNS}
_TARGET_COLUMNS = contract.dtypes(contract.TARGET.columns)
_LEARNING_CURVE_COLUMNS = contract.dtypes(contract.LEARNING_CURVES.columns)
_DISCONTINUATION_COLUMNS = contract.dtypes(contract.DISCONTINUATIONS.columns)
_MANIFEST_KEYS = ("kneestudy_version", "study", "protocol", "outcome", "versions")
_TRUE = frozenset({"true", "1"})
_FALSE = frozenset({"false", "0"})


@dataclass(frozen=True)
class Study:
    """The contents of one study folder, typed.

    Tables keep the contract's columns (typed: text as ``str`` with ``""`` for empty, counts as
    ``int64``, measurements as ``float64`` with NaN for missing, flags as ``bool``) plus any
    extra columns as read.

    Attributes:
        path: the study folder.
        manifest: ``manifest.json`` as plain data.
        manifest_sha256: SHA-256 (hex) of the exact bytes of ``manifest.json``.
        cohort_metadata: the ``# key: JSON`` header of ``subjects.csv`` (``seed``,
            ``screening``, ``spec``; empty where absent).
        subjects: one row per enrolled subject (``subjects.csv``), with ``role`` filled in.
        sessions: one row per subject × session (``sessions.csv``).
        strides: one row per stride (``strides.parquet``).
        knee_curves: mean knee trajectory per session, 101 rows each (``knee_curves.csv``); in
            a blinded crossover per subject, both arm codes pooled, until :func:`load_sealed`
            reads the sealed per-session one.
        target: each subject's target knee curve (``target_knee.csv``).
        learning_curves: one row per learning iteration (``learning_curves.csv``; in a
            blinded crossover empty until :func:`load_sealed` reads the sealed one).
        discontinuations: each discontinued session's reason (``subject_id, session,
            arm_code, discontinuation_reason``): ``sessions.csv``'s reasons, or in a blinded
            crossover ``sealed/discontinuations.csv`` once read (``None`` until then).
        unsealed: whether the sealed files have been read (blinded crossovers).
    """

    path: Path
    manifest: Mapping[str, Any]
    manifest_sha256: str
    cohort_metadata: Mapping[str, Any]
    subjects: pd.DataFrame
    sessions: pd.DataFrame
    strides: pd.DataFrame
    knee_curves: pd.DataFrame
    target: pd.DataFrame
    learning_curves: pd.DataFrame
    discontinuations: pd.DataFrame | None = None
    unsealed: bool = False

    @property
    def kind(self) -> str:
        """The protocol kind, one of :data:`KINDS`."""
        return str(self.manifest["protocol"]["kind"])

    @property
    def condition_column(self) -> str:
        """The sessions column naming the condition compared (``arm_code``, ``init``, ...)."""
        return CONDITION_COLUMNS[self.kind]

    @property
    def blinded_design(self) -> bool:
        """Whether the study has a sealed allocation key and sealed files (blinded crossovers)."""
        return self.kind in SEALED_KINDS

    @property
    def test_subject_ids(self) -> tuple[str, ...]:
        """Subjects in the trial proper (``role == "test"``), in enrolment order."""
        return tuple(self.subjects.loc[self.subjects["role"] == "test", "subject_id"])

    @property
    def test_sessions(self) -> pd.DataFrame:
        """Sessions of the test subjects (pretraining-pool rows, if any, dropped)."""
        return self.sessions[self.sessions["subject_id"].isin(self.test_subject_ids)]


def load_study(path: str | Path) -> Study:
    """Read and check every file of a study folder.

    Args:
        path: the study folder written by ``kneestudy run``.

    Returns:
        The typed :class:`Study`.

    Raises:
        InputError: a missing folder or file, invalid JSON, a missing manifest key, an unknown
            protocol kind, a missing column, a value of the wrong type (with its line), or
            sessions of subjects that ``subjects.csv`` does not list.
    """
    folder = Path(path)
    manifest_bytes = _manifest_bytes(folder)
    manifest = _parse_manifest(manifest_bytes, source=str(folder / FILES["manifest"]))
    kind = manifest["protocol"]["kind"]
    for name in open_files(kind):
        if not (folder / name).is_file():
            _missing(folder / name, open_files(kind))
    kind_columns = contract.dtypes(contract.SESSION_CONDITIONS[kind])

    subjects, cohort_metadata = _read_subjects(folder / FILES["subjects"])
    sessions = read_table(folder / FILES["sessions"], {**_SESSION_COLUMNS, **kind_columns})
    keys = _condition_keys()
    condition_types = {c: t for c, t in kind_columns.items() if c in keys}
    sealed = kind in SEALED_KINDS
    # A blinded crossover's open strides hold the keys only; the measurements are sealed.
    stride_columns = _STRIDE_KEYS if sealed else _STRIDE_COLUMNS
    strides = read_table(
        folder / FILES["strides"],
        stride_columns,
        optional={**_STRIDE_COLUMNS, **_OPTIONAL_STRIDE_COLUMNS, **condition_types},
    )
    if sealed:
        knee_curves = read_table(
            folder / FILES["knee_curves"],
            _OPEN_BLINDED_KNEE_CURVE_COLUMNS,
            optional=_OPTIONAL_BLINDED_KNEE_CURVE_COLUMNS,
        )
    else:
        knee_curves = read_table(
            folder / FILES["knee_curves"], _KNEE_CURVE_COLUMNS, optional=condition_types
        )
    target = read_table(folder / FILES["target"], _TARGET_COLUMNS)
    if sealed:  # the learning curves are sealed: an empty table with the contract's columns
        learning_curves = _empty(_LEARNING_CURVE_COLUMNS)
        discontinuations = None
    else:
        learning_curves = read_table(
            folder / LEARNING_CURVES, _LEARNING_CURVE_COLUMNS, optional=condition_types
        )
        stopped = sessions[sessions["discontinuation_reason"] != ""]
        discontinuations = stopped[list(_DISCONTINUATION_COLUMNS)].reset_index(drop=True)

    known = set(subjects["subject_id"])
    for name, table in (
        ("sessions", sessions),
        ("knee_curves", knee_curves),
        ("target", target),
    ):
        unknown = sorted(set(table["subject_id"]) - known)
        if unknown:
            raise InputError(
                f"names subjects that subjects.csv does not list: {', '.join(unknown[:5])}",
                source=str(folder / FILES[name]),
                field="subject_id",
            )
    if subjects.duplicated("subject_id").any():
        first = subjects.loc[subjects.duplicated("subject_id"), "subject_id"].iloc[0]
        raise InputError(
            f"has two rows for subject {first}; expected one per subject",
            source=str(folder / FILES["subjects"]),
            field="subject_id",
        )
    if sessions.duplicated(["subject_id", "session"]).any():
        first = sessions.loc[sessions.duplicated(["subject_id", "session"]), "subject_id"].iloc[0]
        raise InputError(
            f"has two rows for one subject_id × session (subject {first}); expected one",
            source=str(folder / FILES["sessions"]),
        )
    if sealed:  # a blinded study's sessions carry arm codes only
        codes = sorted(set(sessions["arm_code"]) - {"A", "B"})
        if codes:
            raise InputError(
                f"must be A or B in a blinded crossover, got {codes[0]!r}",
                source=str(folder / FILES["sessions"]),
                field="arm_code",
            )
    return Study(
        path=folder,
        manifest=manifest,
        manifest_sha256=hashlib.sha256(manifest_bytes).hexdigest(),
        cohort_metadata=cohort_metadata,
        subjects=subjects,
        sessions=sessions,
        strides=strides,
        knee_curves=knee_curves,
        target=target,
        learning_curves=learning_curves,
        discontinuations=discontinuations,
    )


def read_manifest(path: str | Path) -> dict[str, Any]:
    """Read and check the ``manifest.json`` of a study folder, and no other file.

    Args:
        path: the study folder.

    Returns:
        The manifest as plain data, with the keys :func:`load_study` checks.

    Raises:
        InputError: a missing folder or manifest, invalid JSON, a missing manifest key or an
            unknown protocol kind.
    """
    folder = Path(path)
    return _parse_manifest(_manifest_bytes(folder), source=str(folder / FILES["manifest"]))


def _manifest_bytes(folder: Path) -> bytes:
    """The exact bytes of ``folder/manifest.json``; ``InputError`` where either is missing."""
    if not folder.is_dir():
        raise InputError("is not a study folder (no such directory)", source=str(folder))
    manifest_path = folder / FILES["manifest"]
    if not manifest_path.is_file():
        _missing(manifest_path, open_files(None))
    return manifest_path.read_bytes()


def open_files(kind: str | None) -> tuple[str, ...]:
    """The open files a study folder of ``kind`` holds (``None``: kind not known yet)."""
    names = tuple(FILES.values())
    if kind is not None and kind not in SEALED_KINDS:
        names += (LEARNING_CURVES,)
    return names


def load_sealed(study: Study) -> Study:
    """The study with its sealed files read: learning curves, per-stride detail (joined to
    the open strides), discontinuation reasons.

    Call only after :func:`reports.blinding.verify_sealed` has checked the files' SHA-256.

    Args:
        study: a blinded-crossover study loaded by :func:`load_study`.

    Returns:
        A copy with ``learning_curves`` and ``discontinuations`` from ``sealed/``, ``strides``
        with the detail columns, and ``unsealed`` true.

    Raises:
        InputError: a sealed table is unreadable, misses a column or does not match the open
            strides row for row.
    """
    folder = study.path
    learning_curves = read_table(folder / SEALED_FILES["learning_curves"], _LEARNING_CURVE_COLUMNS)
    detail_path = folder / SEALED_FILES["strides_detail"]
    detail = read_table(detail_path, _STRIDE_KEYS, optional=_OPTIONAL_STRIDE_COLUMNS)
    keys = list(_STRIDE_KEYS)
    if len(detail) != len(study.strides) or detail.duplicated(keys).any():
        raise InputError(
            f"has {len(detail)} rows for the {len(study.strides)} strides of strides.parquet; "
            "expected one row per stride",
            source=str(detail_path),
        )
    shared = [c for c in detail.columns if c in study.strides.columns and c not in keys]
    strides = study.strides.merge(
        detail.drop(columns=shared), on=keys, how="left", validate="one_to_one", indicator=True
    )
    if (strides["_merge"] != "both").any():
        raise InputError(
            "names strides that strides.parquet does not hold; expected the same strides",
            source=str(detail_path),
        )
    discontinuations = read_table(
        folder / SEALED_FILES["discontinuations"], _DISCONTINUATION_COLUMNS
    )
    knee_curves = study.knee_curves
    sealed_curves = folder / SEALED_FILES["knee_curves"]
    if sealed_curves.is_file():  # studies run before it was sealed keep the open table
        knee_curves = read_table(sealed_curves, _KNEE_CURVE_COLUMNS)
    return replace(
        study,
        knee_curves=knee_curves,
        strides=strides.drop(columns="_merge"),
        learning_curves=learning_curves,
        discontinuations=discontinuations,
        unsealed=True,
    )


def _missing(path: Path, names: tuple[str, ...]) -> None:
    raise InputError(
        f"is missing; a study folder holds {', '.join(names)} (see protocols/STUDY_FOLDER.md)",
        source=str(path),
    )


def _empty(columns: Mapping[str, str]) -> pd.DataFrame:
    dtypes = {"str": str, "int": np.int64, "float": float, "bool": bool}
    return pd.DataFrame({name: pd.Series(dtype=dtypes[kind]) for name, kind in columns.items()})


def _condition_keys() -> frozenset[str]:
    """The sessions columns that identify a session's condition in the other tables, in any
    kind of the contract (registered ones too)."""
    return frozenset(
        [name for names in contract.IDENTIFYING_COLUMNS.values() for name in names]
        + [column.name for columns in contract.STRIDE_CONDITIONS.values() for column in columns]
    )


def read_table(
    path: Path,
    columns: Mapping[str, str],
    *,
    optional: Mapping[str, str] | None = None,
    comment: str | None = None,
) -> pd.DataFrame:
    """Read a CSV or Parquet table and type its contract columns.

    Args:
        path: a ``.csv`` or ``.parquet`` file.
        columns: required column → type (``"str"``, ``"int"``, ``"float"``, ``"bool"``).
        optional: columns typed the same way where present.
        comment: CSV comment character (leading comment lines are skipped).

    Returns:
        The table; extra columns are kept as read.

    Raises:
        InputError: unreadable file, missing columns or a value of the wrong type.
    """
    if not path.is_file():
        raise InputError("is missing: the study folder holds no such table", source=str(path))
    if path.suffix == ".parquet":
        try:
            table = pd.read_parquet(path)
        except ImportError as error:
            raise InputError(f"cannot be read: {error}", source=str(path)) from None
        except Exception as error:  # pyarrow raises its own types for corrupt files
            raise InputError(f"is not a readable Parquet file: {error}", source=str(path)) from None
        first_data_line = None
    else:
        try:
            table = pd.read_csv(
                path, comment=comment, dtype=str, keep_default_na=False, skip_blank_lines=True
            )
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as error:
            message = str(error).splitlines()[0] if str(error) else "empty file"
            raise InputError(f"is not a readable CSV table: {message}", source=str(path)) from None
        first_data_line = 2 + _leading_comment_lines(path, comment)
    missing = [name for name in columns if name not in table.columns]
    if missing:
        raise InputError(
            f"misses column(s) {', '.join(missing)}; expected at least "
            f"{', '.join(columns)} (see protocols/STUDY_FOLDER.md)",
            source=str(path),
        )
    wanted = {**(optional or {}), **columns}
    for name, kind in wanted.items():
        if name in table.columns:
            table[name] = _typed(table[name], kind, path=path, column=name, line=first_data_line)
    return table.reset_index(drop=True)


def _typed(values: pd.Series, kind: str, *, path: Path, column: str, line: int | None) -> pd.Series:
    """Return ``values`` converted to ``kind``; ``InputError`` naming the first bad value."""
    if kind == "str":
        return values.astype(object).where(values.notna(), "").astype(str)
    if kind == "bool":
        if values.dtype == bool:
            return values
        text = values.astype(str).str.strip().str.lower()
        bad = ~text.isin(_TRUE | _FALSE)
        if bad.any():
            _raise_bad(values, bad, "true or false", path=path, column=column, line=line)
        return text.isin(_TRUE)
    if pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values):
        numbers = values.astype(float)
        bad = pd.Series(False, index=values.index)
    else:
        text = values.astype(str).str.strip()
        numbers = pd.to_numeric(text.replace("", np.nan), errors="coerce")
        empty = text.eq("") | text.str.lower().isin({"nan", "none", "null"}) | values.isna()
        bad = numbers.isna() & ~empty
    if kind == "int":
        bad = bad | numbers.isna() | (numbers.notna() & (numbers % 1 != 0))
        if bad.any():
            _raise_bad(values, bad, "an integer", path=path, column=column, line=line)
        return numbers.astype(np.int64)
    if bad.any():
        _raise_bad(values, bad, "a number", path=path, column=column, line=line)
    return numbers.astype(float)


def _raise_bad(
    values: pd.Series,
    bad: pd.Series,
    expected: str,
    *,
    path: Path,
    column: str,
    line: int | None,
) -> None:
    position = int(np.flatnonzero(bad.to_numpy())[0])
    value = values.iloc[position]
    raise InputError(
        f"must be {expected}, got {value!r}" + ("" if line else f" (row {position + 1})"),
        source=str(path),
        line=None if line is None else line + position,
        field=column,
    )


def _leading_comment_lines(path: Path, comment: str | None) -> int:
    if comment is None:
        return 0
    count = 0
    with path.open(encoding="utf-8") as handle:
        for text in handle:
            if not text.startswith(comment):
                break
            count += 1
    return count


def _read_subjects(path: Path) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Read ``subjects.csv``: its ``# key: JSON`` header and its table (``role`` filled in)."""
    metadata: dict[str, Any] = {}
    try:
        lines = path.read_bytes().decode("utf-8").splitlines()
    except UnicodeDecodeError as error:
        raise InputError(f"is not UTF-8 text (byte {error.start})", source=str(path)) from None
    for number, text in enumerate(lines, start=1):
        if not text.startswith("#"):
            break
        key, separator, value = text[1:].partition(":")
        if not separator or not key.strip().isidentifier():
            continue  # a free-text comment such as the format line
        try:
            metadata[key.strip()] = jsontext.loads(value)
        except json.JSONDecodeError:
            raise InputError(
                f"header {key.strip()!r} is not valid JSON", source=str(path), line=number
            ) from None
    subjects = read_table(path, _SUBJECT_COLUMNS, optional=_OPTIONAL_SUBJECT_COLUMNS, comment="#")
    if "role" not in subjects.columns:
        subjects["role"] = "test"
    subjects["role"] = subjects["role"].replace("", "test")
    roles = sorted(set(subjects["role"]) - {"test", "pretrain_pool"})
    if roles:
        raise InputError(
            f"must be test or pretrain_pool, got {roles[0]!r}", source=str(path), field="role"
        )
    return subjects, metadata


#: The JSON types of the manifest's values that reports read (``a.b`` for nested keys).
_MANIFEST_TYPES: Mapping[str, tuple[type, ...]] = {
    "kneestudy_version": (str,),
    "study": (dict,),
    "study.name": (str,),
    "study.seed": (int, type(None)),
    "protocol": (dict,),
    "protocol.kind": (str,),
    "protocol.text": (str, type(None)),
    "protocol.settings": (dict,),
    "protocol.settings.protocol": (dict, type(None)),
    "protocol.settings.cohort": (dict, type(None)),
    "protocol.settings.learning": (dict, type(None)),
    "protocol.settings.tuner": (dict, type(None)),
    "outcome": (dict,),
    "versions": (dict,),
    "stopping": (dict, type(None)),
    "seeds": (dict, type(None)),
    "seeds.subjects": (dict, str, type(None)),
    "seeds.jobs": (dict, type(None)),
    "jobs": (dict, type(None)),
    "sealed": (dict, type(None)),
    "open_sha256": (dict, type(None)),
    "allocation_key_sha256": (str, type(None)),
}
_JSON_NAMES: Mapping[type, str] = {
    dict: "an object",
    list: "an array",
    str: "text",
    int: "an integer",
    float: "a number",
    bool: "true or false",
    type(None): "null",
}
_ABSENT = object()
#: Deepest nesting of a manifest that reports walk.
_MANIFEST_DEPTH = 64


def _dig(data: Mapping[str, Any], dotted: str) -> Any:
    """``data[a][b]`` for ``"a.b"``; :data:`_ABSENT` where a level is missing or not a mapping."""
    value: Any = data
    for part in dotted.split("."):
        if not isinstance(value, dict) or part not in value:
            return _ABSENT
        value = value[part]
    return value


def _check_text(node: Any, *, source: str, path: str = "", depth: int = 0) -> None:
    """Every text of the manifest (keys and values) is valid Unicode, and it nests boundedly:
    a lone surrogate could not be written into a UTF-8 report."""
    if depth > _MANIFEST_DEPTH:
        raise InputError(f"nests more than {_MANIFEST_DEPTH} levels deep", source=source)
    items: Any = ()
    if isinstance(node, dict):
        items = node.items()
    elif isinstance(node, list):
        items = enumerate(node)
    elif isinstance(node, str):
        try:
            node.encode("utf-8")
        except UnicodeEncodeError:
            raise InputError(
                "holds text that is not valid Unicode (a lone surrogate)",
                source=source,
                field=path or None,
            ) from None
    for key, value in items:
        where = f"{path}.{key}" if path else str(key)
        if isinstance(key, str):
            _check_text(key, source=source, path=where, depth=depth + 1)
        _check_text(value, source=source, path=where, depth=depth + 1)


def _parse_manifest(data: bytes, *, source: str) -> dict[str, Any]:
    """Parse ``manifest.json`` and check the keys reports use."""
    try:
        manifest = jsontext.loads(data)
    except UnicodeDecodeError:
        raise InputError("is not UTF-8 text", source=source) from None
    except json.JSONDecodeError as error:
        raise InputError(
            f"is not valid JSON: {error.msg} (column {error.colno})",
            source=source,
            line=error.lineno,
        ) from None
    if not isinstance(manifest, dict):
        raise InputError("must hold a JSON object", source=source)
    for key in _MANIFEST_KEYS:
        if key not in manifest:
            raise InputError("is missing (see protocols/STUDY_FOLDER.md)", source=source, field=key)
    _check_text(manifest, source=source)
    for key, types in _MANIFEST_TYPES.items():
        value = _dig(manifest, key)
        # true and false are ints to Python, not to the manifest's readers
        wrong = isinstance(value, bool) and bool not in types
        if value is not _ABSENT and (wrong or not isinstance(value, types)):
            expected = " or ".join("null" if k is type(None) else _JSON_NAMES[k] for k in types)
            raise InputError(
                f"must be {expected}, got {_JSON_NAMES.get(type(value), type(value).__name__)}",
                source=source,
                field=key,
            )
    protocol = manifest["protocol"]
    if not isinstance(protocol, dict) or "kind" not in protocol:
        raise InputError("is missing", source=source, field="protocol.kind")
    if protocol["kind"] not in KINDS:
        raise InputError(
            f"must be one of {', '.join(KINDS)}, got {protocol['kind']!r}",
            source=source,
            field="protocol.kind",
        )
    if protocol["kind"] in SEALED_KINDS:
        if not manifest.get("allocation_key_sha256"):
            raise InputError(
                "must hold the SHA-256 of sealed/allocation_key.json in a blinded crossover",
                source=source,
                field="allocation_key_sha256",
            )
        sealed = manifest.get("sealed")
        if not isinstance(sealed, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in sealed.items()
        ):
            raise InputError(
                "must map each sealed file to its SHA-256 in a blinded crossover "
                '({"sealed/learning_curves.csv": "<hex>", ...})',
                source=source,
                field="sealed",
            )
    return manifest
