"""The one exception family that reaches users as a message instead of a traceback.

It is defined in the core because the core raises it too: numbers that break the filter are an
answer about the input (``DivergenceError``), not a bug. ``slamviz.errors`` re-exports it beside
the data errors, for every layer above.
"""

from __future__ import annotations


class SlamvizError(Exception):
    """A problem the user can fix (bad input, bad option); the CLI prints it on one line."""

    exit_code = 2


class ConfigError(SlamvizError, ValueError):
    """A setting outside what it takes (a negative sigma, an unknown update mode), raised by the
    setting's constructor with the field and the value: a ``SlamvizError`` for the CLI to print,
    a ``ValueError`` for Python code that catches those."""


class DivergenceError(SlamvizError):
    """The filter's numbers broke: ``what`` broke and ``why``, located by ``at`` at a run's step.

    The message reads ``FILE: WHAT at step N (line L): WHY``."""

    def __init__(self, what: str, why: str, step: int | None = None, line: int | None = None, path: str = "") -> None:
        self.what, self.why, self.step, self.line, self.path = what, why, step, line, path
        where = "" if step is None else f" at step {step}" + ("" if line is None else f" (line {line})")
        super().__init__(f"{path + ': ' if path else ''}{what}{where}: {why}")

    def at(self, step: int, line: int | None, path: str) -> DivergenceError:
        """The same breakdown, located at step ``step`` (source line ``line``) of the file ``path``."""
        return DivergenceError(self.what, self.why, step, line, path)

    def __reduce__(self):  # worker processes send it back pickled
        return DivergenceError, (self.what, self.why, self.step, self.line, self.path)
