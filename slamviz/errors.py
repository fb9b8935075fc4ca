"""The one exception family that reaches users as a message instead of a traceback."""

from __future__ import annotations


class SlamvizError(Exception):
    """A problem the user can fix (bad input, bad option); the CLI prints it on one line."""

    exit_code = 2


class DataError(SlamvizError):
    """A data or truth file that cannot be used, located as ``FILE:LINE`` where a line is known."""

    def __init__(self, path: str, line: int | None, message: str) -> None:
        self.path = str(path)
        self.line = line
        self.message = message
        where = self.path if line is None else f"{self.path}:{line}"
        super().__init__(f"{where}: {message}")
