"""Reading text files and numbers with errors that name ``FILE:LINE``."""

from __future__ import annotations

import math
import os
from pathlib import Path

from slamviz.errors import DataError


def read_lines(path: str | os.PathLike[str]) -> list[str]:
    """The lines of a text file, CR/LF endings removed; a ``DataError`` for anything unreadable."""
    name = str(path)
    p = Path(path)
    if p.is_dir():
        raise DataError(name, None, "expected a text file, found a directory")
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise DataError(name, None, "expected a readable file, found no such file") from None
    except OSError as exc:
        raise DataError(name, None, f"expected a readable file, found: {exc.strerror}") from None
    try:
        if b"\0" in raw:
            raise UnicodeDecodeError("utf-8", raw, raw.index(b"\0"), raw.index(b"\0") + 1, "NUL")
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise DataError(name, line, "expected text, found binary bytes") from None
    return [line.rstrip("\r") for line in text.split("\n")]


def token_rows(lines: list[str], comment: str | None = None) -> list[tuple[int, list[str]]]:
    """(line number, tokens) of every line that is not blank (nor, with ``comment``, only a comment)."""
    rows = []
    for n, line in enumerate(lines, start=1):
        if comment is not None:
            line = line.split(comment, 1)[0]
        if tokens := line.split():
            rows.append((n, tokens))
    return rows


def numbers(name: str, line_no: int, tokens: list[str], first_field: int = 1) -> list[float]:
    """Parse finite floats; name the first token that is not one (fields count from ``first_field``)."""
    values = []
    for i, token in enumerate(tokens, start=first_field):
        try:
            value = float(token)
        except ValueError:
            raise DataError(name, line_no, f"expected numbers, found {token!r} (field {i})") from None
        if not math.isfinite(value):
            raise DataError(name, line_no, f"expected finite numbers, found {token!r} (field {i})")
        values.append(value)
    return values


def positive_ranges(name: str, line_no: int, ranges: list[float], fields: list[int], ids: list[int]) -> None:
    """Every range r must be > 0; name the landmark and field of the first that is not."""
    for r, field, landmark in zip(ranges, fields, ids):
        if r <= 0:
            raise DataError(
                name,
                line_no,
                f"expected a positive range for landmark {landmark} (field {field}), found {float(r)!r}",
            )
