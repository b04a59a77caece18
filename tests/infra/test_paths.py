"""infra.paths: a path the file system cannot hold is one InputError, before any work."""

from __future__ import annotations

from pathlib import Path

import pytest

from kneestudy.infra.errors import InputError
from kneestudy.infra.paths import NAME_MAX_BYTES, check_path


def test_a_path_the_file_system_can_hold_comes_back_as_a_path(tmp_path):
    name = "é" * (NAME_MAX_BYTES // 2)  # 254 bytes in UTF-8: inside the limit
    assert check_path(tmp_path / name / "x.csv", "--out") == tmp_path / name / "x.csv"
    assert check_path("relative/study", "--out") == Path("relative/study")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("d" * 256, "--out has a name of 256 bytes (dddddddddddddddddddddddd…); the file system"),
        ("ok/" + "é" * 128, "--out has a name of 256 bytes (éééééééééééé…); the file system"),
        ("a\x00b", "--out must not contain a NUL character"),
        ("\ud800", "--out is not valid text for a file name (a lone surrogate?), got '\\ud800'"),
        ("x/" * 3000, "--out is 6000 bytes long; the file system allows"),
    ],
    ids=["long name", "long in bytes", "NUL", "surrogate", "long path"],
)
def test_a_path_it_cannot_hold_is_one_line_naming_the_argument(text, message):
    with pytest.raises(InputError) as caught:
        check_path(text, "--out")
    assert str(caught.value).startswith(message)
    assert "\n" not in str(caught.value)
