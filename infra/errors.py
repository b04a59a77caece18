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
            location = f"{self.source}:{self.line}: " if self.line else f"{self.source}: "
        subject = f"{self.field} " if self.field else ""
        return f"{location}{subject}{self.message}"
