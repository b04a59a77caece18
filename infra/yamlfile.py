"""Read YAML files while remembering the line of every key.

Validation errors must say where in the file the offending field is. PyYAML's composed node
tree carries a mark (line, column) for every node; this module constructs the plain data from
the same node tree and records, for each field path, the line of its key.

Field paths are dotted for mappings and bracketed for sequences: ``body.male.height_sd_m``,
``subjects[3].mass_kg`` (:func:`join_path` writes them, :func:`line_of` finds a path's line).
Lines are 1-based.
"""

from __future__ import annotations

import os
import stat
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from kneestudy.infra.errors import InputError

#: Largest protocol, spec or cohort YAML file read, bytes (the shipped ones are under 3 KB).
MAX_FILE_BYTES = 1 << 20
#: Most values a document may hold once its aliases are expanded (a "billion laughs" file of
#: 1.2 KB expands to 10⁹; the largest legitimate document, a 1000-subject cohort, to about 40000).
MAX_EXPANDED_VALUES = 200_000
#: Deepest nesting of mappings and sequences (the schema nests 4 levels).
MAX_DEPTH = 64
#: Integers a document may hold: 64 bits (seeds, the widest field, are < 2**64). Beyond them a
#: value can only be a mistake, and float conversions of it overflow.
INT_RANGE = (-(2**63), 2**64 - 1)


@dataclass(frozen=True, slots=True)
class YamlDocument:
    """Plain data parsed from YAML, with the line of every field.

    Attributes:
        data: the document as plain Python data (dict, list, str, int, float, bool, None).
        lines: 1-based line of each field path's key (the root ``""`` maps to the first line).
        source: the file name, for error messages.
    """

    data: Any
    lines: dict[str, int] = field(default_factory=dict)
    source: str | None = None


def join_path(parent: str, key: str | int) -> str:
    """Return the field path of ``key`` inside ``parent`` (``a.b``, ``a[3]``)."""
    if isinstance(key, int):
        return f"{parent}[{key}]"
    return f"{parent}.{key}" if parent else str(key)


def line_of(path: str, lines: Mapping[str, int]) -> int | None:
    """Return the line of field ``path``, or of its nearest ancestor that has one.

    Args:
        path: a field path (``a.b[3].c``; ``""`` is the root).
        lines: 1-based line of each field path (:attr:`YamlDocument.lines`).

    Returns:
        The 1-based line, or ``None`` when neither the path nor any ancestor has one.
    """
    # A field computed from defaults has no line; fall back to its nearest written ancestor.
    while True:
        if path in lines:
            return lines[path]
        if not path:
            return None
        cut = max(path.rfind("."), path.rfind("["))
        path = path[:cut] if cut > 0 else ""


def read_bytes(path: str | Path, *, limit: int = MAX_FILE_BYTES) -> bytes:
    """Return the bytes of the regular file ``path``, at most ``limit`` of them.

    Raises:
        InputError: the file does not exist, is a directory or not a regular file (a device,
            FIFO or socket, which could be endless or block), is larger than ``limit``, or
            cannot be read.
    """
    source = str(path)
    try:
        info = os.stat(path)
        if stat.S_ISDIR(info.st_mode):
            raise InputError("is a directory, expected a file", source=source)
        if not stat.S_ISREG(info.st_mode):
            raise InputError(
                "is not a regular file (a device, FIFO or socket); expected a file",
                source=source,
            )
        if info.st_size > limit:
            raise InputError(
                f"is {info.st_size} bytes; a protocol, spec or cohort file is at most {limit}",
                source=source,
            )
        with open(path, "rb") as handle:
            data = handle.read(limit + 1)
    except FileNotFoundError:
        raise InputError("file not found", source=source) from None
    except OSError as error:
        raise InputError(f"cannot be read: {error.strerror}", source=source) from None
    if len(data) > limit:
        raise InputError(f"is larger than {limit} bytes", source=source)
    return data


def read_text(path: str | Path) -> str:
    """Return the UTF-8 text of ``path`` (a regular file of at most ``MAX_FILE_BYTES``).

    Raises:
        InputError: see :func:`read_bytes`; or the file is not UTF-8 text.
    """
    try:
        return read_bytes(path).decode("utf-8")
    except UnicodeDecodeError as error:
        raise InputError(f"is not UTF-8 text ({error.reason})", source=str(path)) from None


def load_yaml(path: str | Path) -> YamlDocument:
    """Read and parse one YAML file.

    Args:
        path: the YAML file.

    Returns:
        The parsed document with line numbers; an empty file gives ``data=None``.

    Raises:
        InputError: missing or unreadable file, a YAML syntax error (with its line), or a
            key repeated within one mapping.
    """
    return parse_yaml(read_text(path), source=str(path))


def parse_yaml(text: str, *, source: str | None = None) -> YamlDocument:
    """Parse YAML text (see :func:`load_yaml`).

    Args:
        text: the YAML document.
        source: name of its origin for error messages.

    Returns:
        The parsed document with line numbers.

    Raises:
        InputError: a YAML syntax error (with its line) or a repeated key.
    """
    loader = None
    try:
        # Inside the try: the loader's reader rejects unprintable characters (NUL, ...) at once.
        _check_nesting(text, source)
        loader = yaml.SafeLoader(text)
        node = loader.get_single_node()
        if node is None:
            return YamlDocument(data=None, lines={}, source=source)
        _check_size(node, source)
        # Before construction, which splices merged keys (``<<: *base``) into the node tree.
        lines: dict[str, int] = {}
        _record_lines(node, "", lines, source)
        data = loader.construct_document(node)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        line = mark.line + 1 if mark is not None else None
        problem = " ".join(str(error.problem or error.context or "syntax error").split())
        raise InputError(f"invalid YAML: {problem}", source=source, line=line) from None
    except yaml.reader.ReaderError as error:
        character = error.character
        shown = f"#x{character:04x}" if isinstance(character, int) else repr(character)
        line = text.count("\n", 0, error.position) + 1 if error.position >= 0 else None
        raise InputError(
            f"invalid YAML: unacceptable character {shown}: {error.reason}",
            source=source,
            line=line,
        ) from None
    except yaml.YAMLError as error:
        message = " ".join(str(error).split())
        raise InputError(f"invalid YAML: {message}", source=source) from None
    except InputError:
        raise
    except ValueError as error:  # e.g. an integer beyond Python's digit limit
        message = " ".join(str(error).split())[:200]
        if "integer string conversion" in message:
            message = f"an integer has more than {sys.get_int_max_str_digits()} digits"
        raise InputError(f"invalid YAML value: {message}", source=source) from None
    finally:
        if loader is not None:
            loader.dispose()
    return YamlDocument(data=data, lines=lines, source=source)


def _check_nesting(text: str, source: str | None) -> None:
    """Refuse a document that nests more than :data:`MAX_DEPTH` levels, before it is composed.

    PyYAML's parser is iterative but its composer recurses once per level: composing a deeply
    nested document would run into Python's recursion limit, and an exception raised that deep
    (a finaliser's included) cannot even be reported. Counting the parser's events keeps the
    stack flat whatever the input.

    Raises:
        InputError: more than :data:`MAX_DEPTH` levels.
        yaml.YAMLError: a syntax error (the caller turns it into an :class:`InputError`).
    """
    loader = yaml.SafeLoader(text)
    try:
        depth = 0
        while loader.check_event():
            event = loader.get_event()
            if isinstance(event, yaml.CollectionStartEvent):
                depth += 1
                if depth > MAX_DEPTH:
                    raise InputError(
                        f"invalid YAML: nests more than {MAX_DEPTH} levels deep",
                        source=source,
                        line=event.start_mark.line + 1,
                    )
            elif isinstance(event, yaml.CollectionEndEvent):
                depth -= 1
    finally:
        loader.dispose()


def _check_size(root: yaml.Node, source: str | None) -> None:
    """Refuse a document that nests too deeply or expands to too many values through aliases.

    An alias is the node it names, so counting the node graph with a memo counts the expanded
    document in time linear in the file.

    Raises:
        InputError: more than :data:`MAX_DEPTH` levels or :data:`MAX_EXPANDED_VALUES` values.
    """
    sizes: dict[int, int] = {}
    stack: list[tuple[yaml.Node, int, bool]] = [(root, 1, False)]
    on_path: set[int] = set()
    while stack:
        node, depth, done = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            children = _children(node)
            sizes[key] = 1 + sum(sizes.get(id(child), 1) for child in children)
            if sizes[key] > MAX_EXPANDED_VALUES:
                raise InputError(
                    f"invalid YAML: expands to more than {MAX_EXPANDED_VALUES} values through "
                    "its aliases",
                    source=source,
                    line=node.start_mark.line + 1,
                )
            continue
        if key in sizes:
            continue
        if key in on_path:
            raise InputError(
                "invalid YAML: an alias refers to itself",
                source=source,
                line=node.start_mark.line + 1,
            )
        if depth > MAX_DEPTH:
            raise InputError(
                f"invalid YAML: nests more than {MAX_DEPTH} levels deep",
                source=source,
                line=node.start_mark.line + 1,
            )
        on_path.add(key)
        stack.append((node, depth, True))
        stack.extend((child, depth + 1, False) for child in _children(node))


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [part for pair in node.value for part in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _record_lines(node: yaml.Node, path: str, lines: dict[str, int], source: str | None) -> None:
    """Record the line of every field under ``node``; refuse a key written twice.

    A key merged in with ``<<`` may be overridden by one written in the mapping itself (as
    YAML's merge rule says); only keys written twice in the same mapping are refused.
    """
    lines.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, yaml.ScalarNode):
        _check_scalar(node, path, source)
    if isinstance(node, yaml.MappingNode):
        seen: set[str] = set()
        merged: list[yaml.Node] = []
        for key_node, value_node in node.value:
            if key_node.tag == _MERGE_TAG:
                merged.append(value_node)
                continue
            key = str(key_node.value)
            child = join_path(path, key)
            _check_text(key, key_node, child, source, "key")
            if key in seen:
                raise InputError(
                    "appears twice; each key may be given once",
                    source=source,
                    line=key_node.start_mark.line + 1,
                    field=child,
                )
            seen.add(key)
            lines[child] = key_node.start_mark.line + 1
            _record_lines(value_node, child, lines, source)
        for value_node in merged:
            many = isinstance(value_node, yaml.SequenceNode)
            for source_node in value_node.value if many else [value_node]:
                if not isinstance(source_node, yaml.MappingNode):
                    continue  # PyYAML's constructor refuses it with its line
                for key_node, inner in source_node.value:
                    key = str(key_node.value)
                    if key_node.tag == _MERGE_TAG or key in seen:
                        continue
                    seen.add(key)
                    child = join_path(path, key)
                    lines[child] = key_node.start_mark.line + 1
                    _record_lines(inner, child, lines, source)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            _record_lines(item, join_path(path, index), lines, source)


#: Tag of YAML's merge key ``<<``.
_MERGE_TAG = "tag:yaml.org,2002:merge"
_INT_TAG = "tag:yaml.org,2002:int"


def _check_text(text: str, node: yaml.Node, path: str, source: str | None, what: str) -> None:
    """Refuse a NUL or a lone surrogate (not text: it cannot be written as UTF-8) in ``text``."""
    bad = next((c for c in text if c == "\0" or "\ud800" <= c <= "\udfff"), None)
    if bad is not None:
        name = "a NUL character" if bad == "\0" else f"a lone surrogate ({bad!r})"
        raise InputError(
            f"holds {name} in its {what}; expected plain text",
            source=source,
            line=node.start_mark.line + 1,
            field=path or None,
        )


def _check_scalar(node: yaml.ScalarNode, path: str, source: str | None) -> None:
    """Refuse text that is not text, and integers beyond :data:`INT_RANGE`, with their line."""
    _check_text(str(node.value), node, path, source, "value")
    if node.tag == _INT_TAG:
        digits = str(node.value).replace("_", "").lstrip("+-")
        # A decimal integer longer than 20 digits is beyond 64 bits; shorter ones are checked
        # once constructed (hex, octal and binary forms included) by the caller's validators.
        if digits.isdigit() and len(digits.lstrip("0")) > 20:
            raise InputError(
                f"is an integer of {len(digits.lstrip('0'))} digits; no field takes one beyond "
                f"64 bits ({INT_RANGE[0]} to {INT_RANGE[1]})",
                source=source,
                line=node.start_mark.line + 1,
                field=path or None,
            )
