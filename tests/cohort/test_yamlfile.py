"""Tests of cohort.yamlfile: line numbers of fields and syntax errors."""

from __future__ import annotations

import pytest

from cohort import InputError
from cohort.yamlfile import parse_yaml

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
