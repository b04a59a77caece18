"""Strict JSON from user-editable files: every refusal is a JSONDecodeError saying what."""

from __future__ import annotations

import json
import re

import pytest

from kneestudy.infra.jsontext import MAX_INT_DIGITS, MAX_NESTING, loads


def test_plain_json_reads_as_json_does():
    text = '{"a": [1, -2.5, "x", null, true], "b": {"c": 12345678901234567890}}'
    assert loads(text) == json.loads(text)
    assert loads(text.encode()) == json.loads(text)
    assert loads('"[[[[{{"') == "[[[[{{"  # brackets inside a string do not nest


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[" * (MAX_NESTING + 1) + "]" * (MAX_NESTING + 1), "nests deeper than 64 levels"),
        ("[" * 100_000 + "]" * 100_000, "nests deeper"),  # json.loads: RecursionError
        ('{"seed": ' + "9" * 5000 + "}", "an integer of 5000 digits"),  # ValueError
        ("1" * (MAX_INT_DIGITS + 1), f"an integer of {MAX_INT_DIGITS + 1} digits"),
        ('{"x": NaN}', "NaN (not a JSON number)"),
        ("[-Infinity]", "-Infinity (not a JSON number)"),
        ('{"x": 1e400}', "beyond the float range"),
        ('{"x": 1,', "Expecting"),
    ],
)
def test_what_json_loads_lets_through_or_crashes_on_is_refused(text, message):
    with pytest.raises(json.JSONDecodeError, match=re.escape(message)):
        loads(text)
