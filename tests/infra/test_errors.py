"""One-line errors: nothing a user typed can move the cursor, recolour or flood the terminal."""

from __future__ import annotations

from kneestudy.infra.errors import FIELD_LIMIT, InputError, printable


def test_control_characters_and_bidi_overrides_are_escaped():
    text = printable("a\x1b[31mred\nnext\u202eevil\x00\udcff")
    assert text == "a\\x1b[31mred\\x0anext\\u202eevil\\x00\\udcff"
    assert text.isprintable()


def test_an_error_is_one_printable_line_with_its_field_cut():
    error = InputError("is not a known field", source="p\n.yaml", line=2, field="k" * 10**6)
    text = str(error)
    assert "\n" not in text and text.isprintable()
    assert text.startswith("p\\x0a.yaml:2: " + "k" * (FIELD_LIMIT - 1) + "… is not")
    assert len(text) < 200


def test_plain_text_is_unchanged():
    assert printable("protocol.days must be an even integer >= 2, got 3") == (
        "protocol.days must be an even integer >= 2, got 3"
    )


def test_several_errors_are_listed_one_line_each_in_line_order_and_capped():
    from kneestudy.infra.errors import MAX_LISTED, CombinedInputError

    one = InputError("is wrong", source="p.yaml", line=9, field="b")
    assert CombinedInputError.of([one]) is one
    many = [InputError(f"is wrong {k}", source="p.yaml", line=100 - k, field="f") for k in range(3)]
    nested = CombinedInputError([one, CombinedInputError(many)])
    assert [e.line for e in nested.errors] == [9, 98, 99, 100]
    assert str(nested).splitlines()[0] == "p.yaml:9: b is wrong"
    assert (nested.line, nested.field, nested.message) == (9, "b", "is wrong")
    flood = CombinedInputError(
        [InputError("is unknown", source="p.yaml", line=k + 1, field=f"k{k}") for k in range(50)]
    )
    lines = str(flood).splitlines()
    assert len(lines) == MAX_LISTED + 1 and lines[-1] == f"... and {50 - MAX_LISTED} more errors"


def test_counted_takes_the_number_of_its_count():
    from kneestudy.infra.messages import counted

    assert [counted(n, "fall") for n in (0, 1, 2)] == ["0 falls", "1 fall", "2 falls"]
