"""The one exception family that reaches users as a message instead of a traceback.

``SlamvizError``, ``ConfigError`` and ``DivergenceError`` are defined in ``slamviz.core.errors`` (the filter raises
them) and re-exported here with the data errors.
"""

from __future__ import annotations

from slamviz.core.errors import ConfigError, DivergenceError, SlamvizError

__all__ = ["ConfigError", "DataError", "DivergenceError", "SlamvizError"]


class DataError(SlamvizError):
    """A data or truth file that cannot be used, located as ``FILE:LINE`` where a line is known."""

    def __init__(self, path: str, line: int | None, message: str) -> None:
        self.path = str(path)
        self.line = line
        self.message = message
        where = self.path if line is None else f"{self.path}:{line}"
        super().__init__(f"{where}: {message}")

    def __reduce__(self):  # worker processes send it back pickled
        return DataError, (self.path, self.line, self.message)
