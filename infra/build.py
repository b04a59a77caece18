"""Build validated frozen dataclasses from plain data (a YAML document or a dict), and back.

Each config dataclass checks its own values in ``__post_init__`` with the ``require_*``
helpers of :mod:`infra.validators`, raising :class:`~infra.errors.InputError` with the field's
name. :func:`build` walks a nested mapping, rejects unknown keys (suggesting the closest known
one) and values of the wrong type, constructs the dataclasses bottom-up, and completes every
error with the full dotted field path, the file and the line of the field. :func:`to_plain`
turns such a dataclass back into plain dicts.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from kneestudy.infra.errors import CombinedInputError, InputError
from kneestudy.infra.messages import describe, unknown_field_message
from kneestudy.infra.yamlfile import join_path, line_of

T = TypeVar("T")


def build(
    cls: type[T],
    data: Any,
    *,
    base: T | None = None,
    path: str = "",
    source: str | None = None,
    lines: Mapping[str, int] | None = None,
) -> T:
    """Construct dataclass ``cls`` from the mapping ``data``, on top of defaults.

    Fields absent from ``data`` keep their value in ``base`` or, without ``base``, the field's
    default; a nested mapping changes only the nested fields it names, so
    ``{"body": {"male": {"height_sd_m": 0.07}}}`` keeps every other default.

    Args:
        cls: a dataclass whose fields are ``float``, ``int``, ``str``, ``bool``, a ``Literal``
            of such values, optionally ``| None``, or dataclasses.
        data: a mapping of field names to values (``None`` means no changes).
        base: the instance whose values absent fields keep.
        path: dotted path of ``data`` inside the whole document, for messages.
        source: file name for messages.
        lines: 1-based line of each field path (from :class:`infra.yamlfile.YamlDocument`).

    Returns:
        The validated instance.

    Raises:
        InputError: an unknown or missing field, a value of the wrong type or a value the
            dataclass rejects; the error names the file, line, dotted field path and what was
            expected.
    """
    lines = lines or {}
    if data is None:
        data = {}

    def fail(message: str, field_path: str) -> InputError:
        return InputError(
            message, source=source, line=line_of(field_path, lines), field=field_path or None
        )

    if not isinstance(data, Mapping):
        where = "" if path else " at the top level"
        raise fail(f"must be a mapping of field names to values{where}, got {describe(data)}", path)
    # Every unknown key and every bad field is reported; the dataclass's own range checks run
    # (and report their first failure) once every field has a value of its type.
    errors: list[InputError] = []
    init_fields = [f for f in dataclasses.fields(cls) if f.init]
    known = [f.name for f in init_fields]
    for key in data:
        if not isinstance(key, str):
            errors.append(fail(f"has a key {key!r}; expected field names (text)", path))
        elif key not in known:
            errors.append(fail(unknown_field_message(key, known), join_path(path, key)))

    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for spec_field in init_fields:
        name = spec_field.name
        field_path = join_path(path, name)
        if name not in data:
            value = getattr(base, name) if base is not None else _default(spec_field)
            if value is dataclasses.MISSING:
                errors.append(fail(f"is missing; expected {_expected(hints[name])}", field_path))
            else:
                kwargs[name] = value
            continue
        value = data[name]
        expected = hints[name]
        try:
            if dataclasses.is_dataclass(expected):
                nested_base = getattr(base, name) if base is not None else _default(spec_field)
                if nested_base is dataclasses.MISSING:
                    nested_base = None
                kwargs[name] = build(
                    expected, value, base=nested_base, path=field_path, source=source, lines=lines
                )
            else:
                kwargs[name] = _coerce(value, expected, lambda msg, p=field_path: fail(msg, p))
        except InputError as error:
            errors.append(error)
    if len(kwargs) == len(init_fields):  # every field sound: the range checks can run
        try:
            instance = cls(**kwargs)
        except InputError as error:
            where = join_path(path, error.field) if error.field else path
            errors.append(fail(error.message, where))
    if errors:
        raise CombinedInputError.of(errors)
    return instance


def _default(spec_field: dataclasses.Field) -> Any:
    if spec_field.default is not dataclasses.MISSING:
        return spec_field.default
    if spec_field.default_factory is not dataclasses.MISSING:
        return spec_field.default_factory()
    return dataclasses.MISSING


def _expected(annotation: Any) -> str:
    if dataclasses.is_dataclass(annotation):
        return "a mapping of fields"
    if typing.get_origin(annotation) is typing.Literal:
        return " or ".join(repr(option) for option in typing.get_args(annotation))
    names = {float: "a number", int: "an integer", str: "text", bool: "true or false"}
    return names.get(annotation, str(annotation))


def to_plain(obj: Any) -> Any:
    """Return a dataclass (nested) as plain dicts, in field order."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    return obj


def _coerce(value: Any, expected: Any, fail: Any) -> Any:
    """Check ``value`` against the annotation ``expected``; ints become floats where needed."""
    if isinstance(expected, types.UnionType) or typing.get_origin(expected) is typing.Union:
        options = typing.get_args(expected)
        if value is None and type(None) in options:
            return None
        (expected,) = [option for option in options if option is not type(None)]
    if typing.get_origin(expected) is typing.Literal:
        allowed = typing.get_args(expected)
        if value not in allowed or isinstance(value, bool):
            options = " or ".join(repr(option) for option in allowed)
            raise fail(f"must be {options}, got {describe(value)}")
        return value
    if expected is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise fail(f"must be a number, got {describe(value)}")
        return float(value)
    if expected is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail(f"must be an integer, got {describe(value)}")
        return value
    if expected is bool:
        if not isinstance(value, bool):
            raise fail(f"must be true or false, got {describe(value)}")
        return value
    if expected is str:
        if not isinstance(value, str):
            raise fail(f"must be text, got {describe(value)}")
        return value
    raise TypeError(f"build() does not support fields annotated {expected!r}")
