"""The error type every layer raises for bad user input.

It lives in the infrastructure leaf so that cohort/, gait/, learning/, protocols/ and reports/
can raise it and the CLI can turn any of them into one line per error and exit code 2.
"""

from __future__ import annotations

from collections.abc import Sequence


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

    @property
    def errors(self) -> tuple[InputError, ...]:
        """The single errors this one stands for: itself (several in a
        :class:`CombinedInputError`)."""
        return (self,)

    def __str__(self) -> str:
        location = ""
        if self.source is not None:
            source = printable(self.source)
            location = f"{source}:{self.line}: " if self.line else f"{source}: "
        subject = f"{printable(self.field, limit=FIELD_LIMIT)} " if self.field else ""
        return printable(f"{location}{subject}{self.message}", limit=MESSAGE_LIMIT)


class CombinedInputError(InputError):
    """Several independent errors of one input (a protocol or spec file), one line each.

    It is an :class:`InputError` whose location and message are the first error's, so code
    that handles one error handles these; ``str()`` gives one line per error (at most
    :data:`MAX_LISTED`, then a line that counts the rest). Build it with :meth:`of`.

    Args:
        errors: the errors (a ``CombinedInputError`` among them is expanded); listed in the
            order of their lines.
    """

    def __init__(self, errors: Sequence[InputError]) -> None:
        flat = [single for error in errors for single in error.errors]
        if not flat:
            raise ValueError("CombinedInputError needs at least one error")
        # In the order of the input's lines (those without a line last, as found).
        flat.sort(key=lambda error: (error.line is None, error.line or 0))
        self._errors = tuple(flat)
        first = flat[0]
        super().__init__(first.message, source=first.source, line=first.line, field=first.field)

    @property
    def errors(self) -> tuple[InputError, ...]:
        """The single errors, in the order of their lines."""
        return self._errors

    def __str__(self) -> str:
        shown = [InputError.__str__(error) for error in self.errors[:MAX_LISTED]]
        hidden = len(self.errors) - len(shown)
        if hidden:
            shown.append(f"... and {hidden} more error{'s' if hidden > 1 else ''}")
        return "\n".join(shown)

    @classmethod
    def of(cls, errors: Sequence[InputError]) -> InputError:
        """The one error itself, or a ``CombinedInputError`` of several (``errors`` not empty)."""
        return errors[0] if len(errors) == 1 else cls(errors)


#: Most errors of one input listed; the rest are counted.
MAX_LISTED = 20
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
