"""One-line errors: nothing a user typed can move the cursor, recolour or flood the terminal."""

from __future__ import annotations

from infra.errors import FIELD_LIMIT, InputError, printable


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
