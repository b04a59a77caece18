"""The error type every layer raises for bad user input.

It lives in the infrastructure leaf so that cohort/, gait/, learning/, protocols/ and reports/
can raise it and the CLI can turn any of them into one line and exit code 2.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: a spec, protocol, file or argument that cannot be used.

    The message is one line that names where the problem is (file, line, field)
    and what was expected, e.g. ``spec.yaml:4: height.male.mean_m must be > 0, got -1``.

    Args:
        message: what is wrong and what was expected.
        source: file name (or other origin) of the input, if any.
        line: 1-based line number in ``source``, if known.
        field: dotted path of the offending field, if any.
    """

    def __init__(
        self,
        message: str,
        *,
        source: str | None = None,
        line: int | None = None,
        field: str | None = None,
    ) -> None:
        self.message = message
        self.source = source
        self.line = line
        self.field = field
        super().__init__(self.__str__())

    def __str__(self) -> str:
        location = ""
        if self.source is not None:
            source = printable(self.source)
            location = f"{source}:{self.line}: " if self.line else f"{source}: "
        subject = f"{printable(self.field, limit=FIELD_LIMIT)} " if self.field else ""
        return printable(f"{location}{subject}{self.message}", limit=MESSAGE_LIMIT)


#: Longest field path and whole message a terminal is shown, characters.
FIELD_LIMIT = 80
MESSAGE_LIMIT = 2000
#: Characters that move the cursor, change colours or reorder text on a terminal: C0 and C1
#: controls (newline and ANSI escape included), the bidirectional overrides and isolates.
_UNPRINTABLE = {
    *range(0x00, 0x20),
    0x7F,
    *range(0x80, 0xA0),
    *range(0x202A, 0x202F),
    *range(0x2066, 0x206A),
}


def printable(text: str, *, limit: int | None = None) -> str:
    """``text`` safe to print on one terminal line: unprintable characters and lone surrogates
    as escapes (``\\x1b``, ``\\u202e``), cut to ``limit`` characters with ``…``."""
    out = []
    for char in str(text):
        code = ord(char)
        if code in _UNPRINTABLE or 0xD800 <= code <= 0xDFFF:
            out.append(f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}")
        else:
            out.append(char)
    result = "".join(out)
    if limit is not None and len(result) > limit:
        result = result[: limit - 1] + "…"
    return result
