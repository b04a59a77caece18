"""Every path argument of every command is checked before the command starts (cli's gate)."""

from __future__ import annotations

import pytest

from kneestudy.cli import main

LONG = "d" * 300


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["validate", LONG], "protocol"),
        (["run", "quickstart", "--out", LONG], "--out"),
        (["report", LONG], "study"),
        (["power", LONG], "study"),
        (["cohort", "--n", "2", "--seed", "1", "--out", LONG + ".csv"], "--out"),
        (["walk", "--strides", "2", "--plot", LONG + ".png"], "--plot"),
        (["walk", "--cohort", LONG], "--cohort"),
        (["train", "--strides", "10", "--save-agent", LONG + ".npz"], "--save-agent"),
        (["reproduce", "--out", LONG], "--out"),
        (["run", "quickstart", "--out", "a\x00b"], "--out"),
    ],
    ids=lambda value: value[0] if isinstance(value, list) else value,
)
def test_a_path_the_file_system_cannot_hold_is_one_line_and_exit_2(argv, field, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith(f"kneestudy {argv[0]}: error: {field} ")
    assert captured.err.count("\n") == 1 and captured.out == ""
