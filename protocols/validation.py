"""Read a protocol YAML into validated dataclasses, with file:line: field messages.

The blocks are built with :func:`infra.build.build`, the same validator as cohort specs,
so every message reads the same: ``protocols/x.yaml:14: protocol.days must be an even integer
>= 2, got 3``. This module adds what protocols need beyond it: list fields (``budgets``,
``phases``), the choice of the ``protocol`` dataclass by ``kind`` (the registry
:data:`protocols.kinds.KINDS`), the cohort ``overrides`` merged into a cohort spec, and checks
that span blocks (each kind's ``check``: a session must be a whole number of learning
batches). Unknown fields are errors with a did-you-mean, at every level.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import hashlib
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from kneestudy.cohort import CohortSpec
from kneestudy.infra.build import build
from kneestudy.infra.errors import CombinedInputError, InputError
from kneestudy.infra.messages import describe, unknown_field_message
from kneestudy.infra.paths import check_path
from kneestudy.infra.yamlfile import YamlDocument, join_path, line_of, parse_yaml, read_bytes
from kneestudy.protocols.kinds import KINDS
from kneestudy.protocols.schema import (
    BLOCKS,
    CohortBlock,
    LearningBlock,
    OutcomeBlock,
    SafetyBlock,
    StudyBlock,
    StudyProtocol,
    TunerBlock,
)

#: Blocks a protocol file must have; the others default.
REQUIRED_BLOCKS: tuple[str, ...] = ("study", "cohort", "protocol")

#: The blocks with a fixed dataclass (``protocol``'s depends on its ``kind``), in check order.
PLAIN_BLOCKS: dict[str, type] = {
    "study": StudyBlock,
    "cohort": CohortBlock,
    "learning": LearningBlock,
    "tuner": TunerBlock,
    "outcome": OutcomeBlock,
    "safety": SafetyBlock,
}

#: Key under ``cohort.overrides`` that groups the cohort spec's top-level fields.
POPULATION_GROUP = "population"


@dataclass(frozen=True, slots=True)
class LoadedProtocol:
    """A validated protocol file and where it came from.

    Attributes:
        settings: the validated protocol, every default filled in.
        text: the file's text, verbatim.
        sha256: hex SHA-256 of the file's bytes.
        path: the file as named in messages and the manifest.
        base_dir: the folder that relative paths in the file (``cohort.spec``, ``cohort.csv``)
            are resolved against.
        cohort_spec: the cohort spec with ``overrides`` applied (``None`` with ``cohort.csv``).
        cohort_csv: the cohort CSV to read (``None`` when drawing from ``cohort_spec``).
        lines: 1-based line of every field path written in the file.
    """

    settings: StudyProtocol
    text: str
    sha256: str
    path: str
    base_dir: Path
    cohort_spec: CohortSpec | None
    cohort_csv: Path | None
    lines: Mapping[str, int] = field(default_factory=dict)

    def error(self, message: str, field_path: str) -> InputError:
        """An ``InputError`` about ``field_path``, located at its line (or its block's)."""
        return InputError(
            message, source=self.path, line=line_of(field_path, self.lines), field=field_path
        )


def shipped_protocols() -> tuple[str, ...]:
    """Names of the protocols in ``protocols/library/`` (``quickstart``, ...), sorted."""
    library = resources.files("kneestudy.protocols").joinpath("library")
    return tuple(
        sorted(p.name[: -len(".yaml")] for p in library.iterdir() if p.name.endswith(".yaml"))
    )


def resolve_protocol(name_or_path: str | Path) -> Path:
    """The protocol file a command line names: a path, or the name of a shipped protocol.

    Args:
        name_or_path: a file path, or a shipped name such as ``quickstart``.

    Returns:
        The file's path.

    Raises:
        InputError: neither an existing file nor a shipped protocol's name.
    """
    path = check_path(name_or_path, "protocol")
    if path.exists():
        return path
    name = str(name_or_path)
    stem = name[: -len(".yaml")] if name.endswith(".yaml") else name
    if "/" not in name and stem in shipped_protocols():
        return Path(str(resources.files("kneestudy.protocols").joinpath("library", f"{stem}.yaml")))
    raise InputError(
        f"no such file, and not a shipped protocol (shipped: {', '.join(shipped_protocols())})",
        source=name,
    )


def load_protocol(name_or_path: str | Path) -> LoadedProtocol:
    """Read and validate a protocol file (a path or a shipped name).

    Raises:
        InputError: a missing or unreadable file, invalid YAML, or any invalid field; the
            message names the file, the line, the field path and what was expected.
    """
    path = resolve_protocol(name_or_path)
    source = _display_path(path)
    try:
        raw = read_bytes(path)
    except InputError as error:
        message = error.message.replace("expected a file", "expected a protocol file")
        raise InputError(message, source=source) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise InputError(f"is not UTF-8 text ({error.reason})", source=source) from None
    loaded = parse_protocol(text, source=source, base_dir=path.parent)
    return dataclasses.replace(loaded, sha256=hashlib.sha256(raw).hexdigest())


def parse_protocol(
    text: str, *, source: str = "<protocol>", base_dir: str | Path = "."
) -> LoadedProtocol:
    """Validate protocol YAML text.

    Args:
        text: the YAML document.
        source: its name in messages.
        base_dir: folder for the relative paths ``cohort.spec`` and ``cohort.csv``.

    Returns:
        The validated protocol (``sha256`` of ``text`` encoded as UTF-8).

    Raises:
        InputError: invalid YAML or an invalid field, naming file, line, field and expectation.
    """
    document = parse_yaml(text, source=source)
    data = document.data
    if data is None:
        raise InputError(
            f"is empty; expected a protocol with the blocks {', '.join(BLOCKS)}", source=source
        )
    if not isinstance(data, Mapping):
        raise _fail(
            document,
            f"must be a mapping of blocks ({', '.join(BLOCKS)}), got {describe(data)}",
            "",
        )
    # Every block is checked, and every error of every block listed; the checks across
    # blocks need sound blocks, so they run only then.
    errors: list[InputError] = []
    for key in data:
        if not isinstance(key, str):
            errors.append(_fail(document, f"has a key {key!r}; expected block names (text)", ""))
        elif key not in BLOCKS:
            errors.append(_fail(document, unknown_field_message(key, list(BLOCKS)), key))
    missing = [block for block in REQUIRED_BLOCKS if block not in data]
    for block in missing:
        errors.append(_fail(document, "is missing; expected a mapping of fields", block))
    blocks: dict[str, Any] = {}
    for name in (*PLAIN_BLOCKS, "protocol"):
        if name in missing:
            continue
        try:
            cls = PLAIN_BLOCKS.get(name) or _kind_class(data.get(name), document)
            blocks[name] = _build(cls, data.get(name), name, document)
        except InputError as error:
            errors.append(error)
    if errors:
        raise CombinedInputError.of(errors)
    settings = StudyProtocol(**blocks)
    _check_across_blocks(settings, document)
    base = Path(base_dir)
    for path, block in KINDS[settings.kind].tuner_blocks(settings):
        check_tuner_block(block, settings, base, functools.partial(_fail, document), path)
    spec, csv = _cohort_source(settings.cohort, document, base)
    return LoadedProtocol(
        settings=settings,
        text=text,
        sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(),
        path=source,
        base_dir=base,
        cohort_spec=spec,
        cohort_csv=csv,
        lines=dict(document.lines),
    )


# ------------------------------------------------------------------------------------ helpers
def _display_path(path: Path) -> str:
    """A shipped protocol is named ``protocols/library/NAME.yaml``; others as given."""
    library = Path(str(resources.files("kneestudy.protocols").joinpath("library")))
    try:
        if path.resolve().parent == library.resolve():
            return f"protocols/library/{path.name}"
    except OSError:
        pass
    return str(path)


def _referenced_file_error(
    document: YamlDocument, field_path: str, error: InputError
) -> InputError:
    """An error in a file that the protocol names, located at the protocol line naming it.

    ``p.yaml:6: cohort.spec points to spec.yaml:2: male_fraction must be a number, ...``
    """
    return CombinedInputError.of(
        [_fail(document, f"points to {single}", field_path) for single in error.errors]
    )


def _fail(document: YamlDocument, message: str, field_path: str) -> InputError:
    return InputError(
        message,
        source=document.source,
        line=line_of(field_path, document.lines),
        field=field_path or None,
    )


def _sequence_item_type(annotation: Any) -> type | None:
    """``int``, ``float`` or ``str`` for ``tuple[int | float | str, ...]``, else ``None``."""
    if typing.get_origin(annotation) is tuple:
        args = typing.get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            return args[0]
    return None


def _build(cls: type, data: Any, path: str, document: YamlDocument) -> Any:
    """:func:`infra.build.build` plus list fields and free mappings (``overrides``)."""
    hints = typing.get_type_hints(cls)
    special: dict[str, Any] = {}
    rest = data
    if isinstance(data, Mapping):
        rest = dict(data)
        for spec_field in dataclasses.fields(cls):
            name = spec_field.name
            if name not in rest:
                continue
            block_type = _sequence_dataclass(hints[name])
            item_type = _sequence_item_type(hints[name])
            if block_type is not None:
                where = join_path(path, name)
                special[name] = tuple(
                    _build(block_type, item, join_path(where, index), document)
                    for index, item in enumerate(_list(rest.pop(name), where, document))
                )
            elif item_type is not None:
                special[name] = _sequence(
                    rest.pop(name), item_type, join_path(path, name), document
                )
            elif name in ("overrides", "params"):
                special[name] = _mapping(rest.pop(name), join_path(path, name), document, name)
    instance = build(cls, rest, path=path, source=document.source, lines=document.lines)
    if not special:
        return instance
    try:
        return dataclasses.replace(instance, **special)
    except InputError as error:
        where = join_path(path, error.field) if error.field else path
        raise _fail(document, error.message, where) from None


def _sequence(value: Any, item_type: type, path: str, document: YamlDocument) -> tuple[Any, ...]:
    noun = {int: "integers", float: "numbers", str: "names"}[item_type]
    if not isinstance(value, list):
        raise _fail(document, f"must be a list of {noun}, got {describe(value)}", path)
    # A number may be written as an integer (``2``) where a float is expected.
    accepted = (int, float) if item_type is float else item_type
    items = []
    for index, item in enumerate(value):
        wrong = isinstance(item, bool) or not isinstance(item, accepted)
        if wrong:
            what = {int: "an integer", float: "a number", str: "a name (text)"}[item_type]
            raise _fail(document, f"must be {what}, got {describe(item)}", join_path(path, index))
        items.append(float(item) if item_type is float else item)
    return tuple(items)


def _sequence_dataclass(annotation: Any) -> Any:
    """The dataclass ``X`` of a ``tuple[X, ...]`` annotation, else ``None``."""
    if typing.get_origin(annotation) is tuple:
        args = typing.get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis and dataclasses.is_dataclass(args[0]):
            return args[0]
    return None


def _list(value: Any, path: str, document: YamlDocument) -> list[Any]:
    if not isinstance(value, list):
        raise _fail(document, f"must be a list of mappings, got {describe(value)}", path)
    return value


def _mapping(
    value: Any, path: str, document: YamlDocument, name: str = "overrides"
) -> dict[str, Any] | None:
    if value is None:
        return None
    what = "cohort-spec fields" if name == "overrides" else "the tuner's parameters"
    if not isinstance(value, Mapping):
        raise _fail(document, f"must be a mapping of {what}, got {describe(value)}", path)
    return dict(value)


def check_tuner_block(
    block: TunerBlock,
    settings: StudyProtocol,
    base_dir: Path,
    fail: Any,
    path: str = "tuner",
) -> None:
    """Resolve a tuner block's class and check its parameters (before anything runs).

    Args:
        block: the ``tuner`` block (or one of ``protocol.tuners``).
        settings: the protocol (its ``learning`` block builds the check's tuner).
        base_dir: the protocol file's folder (searched first for an entry point's module).
        fail: ``fail(message, field_path)`` -> the located ``InputError``.
        path: the block's field path.

    Raises:
        InputError: an unknown tuner, a missing module or class, a class that is not a tuner,
            or a bad parameter, located at its field.
    """
    from kneestudy.learning.tuners import check_params, resolve_tuner, user_code
    from kneestudy.protocols.sessions import tuner_context

    def located(message: str) -> InputError:
        return fail(message, join_path(path, "entry_point"))

    try:
        with user_code(block.entry_point):
            cls = resolve_tuner(block.name, block.entry_point, search_path=base_dir)
            check_params(cls, block.params, tuner_context(settings, seed=0))
    except InputError as error:
        raise fail(error.message, join_path(path, error.field) if error.field else path) from None
    with user_code(block.entry_point, located):
        KINDS[settings.kind].check_tuner(cls, block, settings, fail)


def _kind_class(data: Any, document: YamlDocument) -> type:
    if not isinstance(data, Mapping):
        raise _fail(
            document,
            f"must be a mapping of fields with a 'kind', got {describe(data)}",
            "protocol",
        )
    if "kind" not in data:
        options = " or ".join(repr(k) for k in KINDS)
        raise _fail(document, f"is missing; expected {options}", "protocol.kind")
    kind = data["kind"]
    if not isinstance(kind, str) or kind not in KINDS:
        close = difflib.get_close_matches(str(kind), list(KINDS), n=1, cutoff=0.6)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        options = " or ".join(repr(k) for k in KINDS)
        raise _fail(document, f"must be {options}, got {describe(kind)}{hint}", "protocol.kind")
    return KINDS[kind].schema


def _check_across_blocks(settings: StudyProtocol, document: YamlDocument) -> None:
    """Checks that involve two blocks: the kind's (whole learning batches, windows that fit),
    then the cohort's size, which the kind may fix."""

    def fail(message: str, field_path: str) -> InputError:
        return _fail(document, message, field_path)

    kind = KINDS[settings.kind]
    kind.check(settings, fail)
    if settings.safety.stop_fall_rate_ratio is not None and not kind.sealed:
        raise fail(
            f"applies to blinded_crossover studies (RL against naive by day); a {kind.name} "
            "study has no such arms; remove it",
            "safety.stop_fall_rate_ratio",
        )
    cohort = settings.cohort
    size = kind.cohort_size(settings.protocol)
    if size is not None:
        if cohort.n is not None and cohort.n != size.n:
            raise fail(
                f"must equal {size.formula} = {size.n} (or be left out), got {cohort.n}",
                "cohort.n",
            )
    elif cohort.n is None and cohort.csv is None:
        raise fail("is missing; expected an integer (the number of subjects)", "cohort.n")


def _cohort_source(
    cohort: CohortBlock, document: YamlDocument, base_dir: Path
) -> tuple[CohortSpec | None, Path | None]:
    """The cohort spec to draw from (overrides applied), or the cohort CSV to read."""
    if cohort.csv is not None:
        if cohort.spec != "default" or cohort.overrides:
            raise _fail(
                document,
                "excludes cohort.spec and cohort.overrides; give the cohort one way",
                "cohort.csv",
            )
        return None, base_dir / cohort.csv
    spec = CohortSpec()
    if cohort.spec != "default":
        try:
            spec = CohortSpec.from_yaml(base_dir / cohort.spec)
        except InputError as error:
            raise _referenced_file_error(document, "cohort.spec", error) from None
    overrides = dict(cohort.overrides or {})
    source, lines = document.source, document.lines
    if POPULATION_GROUP in overrides:
        group = overrides.pop(POPULATION_GROUP)
        path = f"cohort.overrides.{POPULATION_GROUP}"
        spec = build(CohortSpec, group, base=spec, path=path, source=source, lines=lines)
    if overrides:
        spec = build(
            CohortSpec, overrides, base=spec, path="cohort.overrides", source=source, lines=lines
        )
    return spec, None
