"""A seeded generator of malformed protocol and cohort-spec YAML texts, for the fuzz tests.

Each case starts from a valid document (a shipped protocol, or the default cohort spec) and
applies one or two mutations drawn from :data:`MUTATIONS`: a field deleted, a value replaced by
one of another type or out of range (huge and negative numbers, NaN, infinities, long and
control-character strings, nested containers), an unknown or duplicated key, an alias, a
billion-laughs block, deep nesting, broken YAML syntax, a truncation, random bytes. The same
seed gives the same cases.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import yaml

#: Values a mutation puts in place of a field's value (YAML text).
ODD_VALUES: tuple[str, ...] = (
    "null", "~", "''", "true", "-1", "0", "1e308", "-1e308", ".nan", ".inf", "-.inf",
    "1" + "0" * 5000, "-" + "9" * 40, "3.5", "[]", "{}", "[1, [2, [3]]]", "{a: {b: {c: 1}}}",
    "'x'", "'" + "y" * 10000 + "'", '"\\x1b[31mred\\u202e"', '"\\0nul"', '"\\udcff"',
    "!!binary aGVsbG8=", "2026-12-18", "0x10", "0o17", "+.5", "'\\n'",
)  # fmt: skip


@dataclass(frozen=True)
class Case:
    """One fuzz case: its text and the mutations that made it."""

    text: str
    mutations: tuple[str, ...]


def _paths(node: object, prefix: tuple = ()) -> list[tuple]:
    """Every path to a value in a parsed document (mapping keys and list indices)."""
    found = []
    if isinstance(node, dict):
        for key, value in node.items():
            found.append((*prefix, key))
            found += _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            found.append((*prefix, index))
            found += _paths(value, (*prefix, index))
    return found


def _set(node: dict, path: tuple, value: object, *, delete: bool = False) -> None:
    for step in path[:-1]:
        node = node[step]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value


def _dump(document: object) -> str:
    return yaml.safe_dump(document, sort_keys=False, allow_unicode=True)


def _replace_value(rng: random.Random, text: str) -> str:
    document = yaml.safe_load(text)
    path = rng.choice(_paths(document))
    marker = "__FUZZ_VALUE__"
    _set(document, path, marker)
    return (
        _dump(document)
        .replace(f"'{marker}'", rng.choice(ODD_VALUES))
        .replace(marker, rng.choice(ODD_VALUES))
    )


def _delete_field(rng: random.Random, text: str) -> str:
    document = yaml.safe_load(text)
    path = rng.choice(_paths(document))
    _set(document, path, None, delete=True)
    return _dump(document)


def _unknown_key(rng: random.Random, text: str) -> str:
    document = yaml.safe_load(text)
    mappings = [p for p in _paths(document) if isinstance(_get(document, p), dict)] + [()]
    path = rng.choice(mappings)
    target = _get(document, path)
    key = rng.choice(["dayz", "seeed", "x" * 100_000, "\x1b[2J", "\u202ekcatta", "", "1", "null"])
    target[key] = rng.choice([1, "a", None, [1]])
    return _dump(document)


def _get(document: object, path: tuple) -> object:
    for step in path:
        document = document[step]  # type: ignore[index]
    return document


def _duplicate_key(rng: random.Random, text: str) -> str:
    lines = text.splitlines()
    keyed = [i for i, line in enumerate(lines) if ":" in line and not line.lstrip().startswith("#")]
    i = rng.choice(keyed)
    return "\n".join([*lines[: i + 1], lines[i], *lines[i + 1 :]]) + "\n"


def _alias_bomb(rng: random.Random, text: str) -> str:
    depth = rng.choice([3, 9, 12])
    bomb = ["bomb0: &b0 [x, x, x, x, x, x, x, x, x, x]"]
    bomb += [f"bomb{k}: &b{k} [" + ", ".join([f"*b{k - 1}"] * 10) + "]" for k in range(1, depth)]
    return text + "\n".join(bomb) + "\n"


def _self_alias(rng: random.Random, text: str) -> str:
    return text + "loop: &loop\n  again: *loop\n"


def _deep_nesting(rng: random.Random, text: str) -> str:
    depth = rng.choice([70, 500, 3000])
    return text + "deep: " + "[" * depth + "]" * depth + "\n"


def _broken_syntax(rng: random.Random, text: str) -> str:
    lines = text.splitlines()
    i = rng.randrange(len(lines))
    breakage = rng.choice(["\t", "{", "]", ": :", "- - -", "'unclosed", "&", "*", "%", "@", "`"])
    lines[i] = lines[i] + breakage if rng.random() < 0.5 else breakage + lines[i]
    return "\n".join(lines) + "\n"


def _truncate(rng: random.Random, text: str) -> str:
    return text[: rng.randrange(len(text))]


def _random_bytes(rng: random.Random, text: str) -> str:
    size = rng.choice([1, 16, 512])
    noise = "".join(chr(rng.randrange(0, 0x3000)) for _ in range(size))
    position = rng.randrange(len(text) + 1)
    return text[:position] + noise + text[position:]


def _wrong_top(rng: random.Random, text: str) -> str:
    return rng.choice(["[1, 2, 3]\n", "just text\n", "42\n", "", "---\n---\n", "null\n"])


#: The mutations, by name.
MUTATIONS: dict[str, Callable[[random.Random, str], str]] = {
    "replace_value": _replace_value,
    "delete_field": _delete_field,
    "unknown_key": _unknown_key,
    "duplicate_key": _duplicate_key,
    "alias_bomb": _alias_bomb,
    "self_alias": _self_alias,
    "deep_nesting": _deep_nesting,
    "broken_syntax": _broken_syntax,
    "truncate": _truncate,
    "random_bytes": _random_bytes,
    "wrong_top": _wrong_top,
}
#: Mutations after which the text may no longer parse (no second mutation is applied).
_UNPARSEABLE = {"broken_syntax", "truncate", "random_bytes", "wrong_top", "alias_bomb",
                "self_alias", "deep_nesting", "duplicate_key"}  # fmt: skip


def cases(seeds: list[str], n_cases: int, *, seed: int) -> Iterator[Case]:
    """``n_cases`` malformed texts made from the valid ``seeds``, reproducibly from ``seed``."""
    rng = random.Random(seed)
    names = list(MUTATIONS)
    for _ in range(n_cases):
        text = rng.choice(seeds)
        applied = []
        for _ in range(rng.choice([1, 1, 2])):
            name = rng.choice(names)
            try:
                text = MUTATIONS[name](rng, text)
            except (yaml.YAMLError, IndexError, ValueError, KeyError, TypeError):
                break  # the text no longer parses: keep it as it is
            applied.append(name)
            if name in _UNPARSEABLE:
                break
        yield Case(text, tuple(applied))
