"""Tests of infra.yamlfile: line numbers of fields and syntax errors."""

from __future__ import annotations

import re

import pytest

from kneestudy.cli import main
from kneestudy.infra.errors import InputError
from kneestudy.infra.yamlfile import parse_yaml
from tests.budget import call_budget

#: Function calls that refusing one hostile document may take (see ``tests/budget.py``).
HOSTILE_CALL_BUDGET = 500_000

TEXT = """\
# a comment
body:
  male:
    height_sd_m: 0.07   # line 4
subjects:
  - id: a
  - id: b
"""


def test_every_field_path_knows_its_line():
    document = parse_yaml(TEXT, source="x.yaml")
    assert document.data["body"]["male"]["height_sd_m"] == 0.07
    assert document.lines["body"] == 2
    assert document.lines["body.male.height_sd_m"] == 4
    assert document.lines["subjects[1]"] == 7
    assert document.lines["subjects[1].id"] == 7


def test_empty_document():
    assert parse_yaml("# nothing\n").data is None


def test_syntax_error_names_the_line():
    with pytest.raises(InputError) as caught:
        parse_yaml("a: 1\nb: : 2\n", source="x.yaml")
    assert str(caught.value) == "x.yaml:2: invalid YAML: mapping values are not allowed here"


def test_repeated_key_in_a_nested_mapping():
    with pytest.raises(InputError) as caught:
        parse_yaml("a:\n  b: 1\n  b: 2\n", source="x.yaml")
    assert str(caught.value) == "x.yaml:3: a.b appears twice; each key may be given once"


def test_a_nul_character_is_an_input_error_with_its_line():
    with pytest.raises(InputError) as caught:
        parse_yaml("a: 1\nb: x\x00y\n", source="x.yaml")
    assert str(caught.value) == (
        "x.yaml:2: invalid YAML: unacceptable character #x0000: special characters are not allowed"
    )


def test_cohort_spec_with_a_nul_byte_exits_2_with_one_line(tmp_path, capsys):
    spec = tmp_path / "spec.yaml"
    spec.write_bytes(b"male_fraction: 0.5\n\x00\n")
    out = tmp_path / "c.csv"
    assert main(["cohort", "--n", "3", "--seed", "1", "--spec", str(spec), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (
        f"kneestudy cohort: error: {spec}:2: invalid YAML: unacceptable character #x0000: "
        "special characters are not allowed\n"
    )
    assert not out.exists()


# ------------------------------------------------------------------------------ bounded input
def test_only_regular_files_of_bounded_size_are_read(tmp_path):
    import os

    from kneestudy.infra.yamlfile import MAX_FILE_BYTES, read_text

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path in (fifo, "/dev/zero"):
        with pytest.raises(InputError, match="is not a regular file"):
            read_text(path)
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * (MAX_FILE_BYTES + 1))
    with pytest.raises(InputError, match=f"at most {MAX_FILE_BYTES}"):
        read_text(big)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "a: &a [x, x, x, x, x, x, x, x, x]\n"
            + "".join(
                f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 9)}]\n"
                for i in range(8)
            ),
            "expands to more than 200000 values through its aliases",
        ),
        ("a: " + "[" * 1000 + "]" * 1000 + "\n", "nests more than 64 levels deep"),
        ("a: " + "[" * 70 + "]" * 70 + "\n", "nests more than 64 levels deep"),
        ("a: &a\n  b: *a\n", "an alias refers to itself"),
        ("a: " + "9" * 5000 + "\n", "a is an integer of 5000 digits; no field takes one beyond"),
        ("a: " + "9" * 21 + "\n", "a is an integer of 21 digits"),
    ],
)
def test_hostile_documents_are_one_line_errors_fast(text, message):
    # "Fast" as a count of work, not of seconds: each document is refused within a call budget
    # (the largest takes about 35 000 calls), where expanding the aliases of the first one would
    # take hundreds of millions.
    with call_budget(HOSTILE_CALL_BUDGET), pytest.raises(InputError, match=message):
        parse_yaml(text, source="x.yaml")


def test_a_merge_key_may_be_overridden_and_keeps_the_lines():
    doc = parse_yaml("base: &b\n  x: 1\n  y: 2\nchild:\n  <<: *b\n  x: 3\n")
    assert doc.data["child"] == {"x": 3, "y": 2}
    # The override's line, and the merged key's line in the anchored mapping.
    assert doc.lines["child.x"] == 6
    assert doc.lines["child.y"] == 3


def test_a_key_written_twice_beside_a_merge_is_still_refused():
    with pytest.raises(InputError, match="appears twice") as error:
        parse_yaml("base: &b\n  x: 1\nchild:\n  <<: *b\n  x: 2\n  x: 3\n")
    assert error.value.line == 6


@pytest.mark.parametrize("opening", ["[", "{a: ", "- "])
def test_deep_nesting_is_refused_without_recursing(opening):
    # Under a recursion limit far below the document's depth: the nesting is counted on the
    # parser's events, never by recursing into the document (an error raised near the limit
    # could not even be reported, as a CI run showed).
    import sys

    if opening == "- ":
        text = "a:\n" + "".join("  " * k + "- \n" for k in range(3000)) + "  " * 3000 + "x\n"
    else:
        closing = "]" if opening == "[" else "}"
        text = "a: " + opening * 3000 + ("x" if opening != "[" else "") + closing * 3000 + "\n"
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(150)
    try:
        with pytest.raises(InputError, match="nests more than 64 levels deep") as error:
            parse_yaml(text, source="x.yaml")
    finally:
        sys.setrecursionlimit(limit)
    assert error.value.line in (1, 65)


@pytest.mark.parametrize(
    ("text", "message", "line"),
    [
        ('name: "ok"\nx: "a\\ud800b"\n', "x holds a lone surrogate ('\\ud800') in its value", 2),
        ('x:\n  - "a\\0b"\n', "x[0] holds a NUL character in its value", 2),
        ('"k\\udfff": 1\n', "holds a lone surrogate ('\\udfff') in its key", 1),
    ],
)
def test_text_that_is_not_text_is_refused_with_its_line(text, message, line):
    # A lone surrogate cannot be written as UTF-8 (a manifest, a message); a NUL cannot be in a
    # path. Both are refused where they are written, before any field is checked.
    with pytest.raises(InputError, match=re.escape(message)) as caught:
        parse_yaml(text, source="x.yaml")
    assert caught.value.line == line


def test_the_widest_integers_a_field_may_take_still_parse():
    document = parse_yaml(f"seed: {2**64 - 1}\nlow: {-(2**63)}\n", source="x.yaml")
    assert document.data == {"seed": 2**64 - 1, "low": -(2**63)}
