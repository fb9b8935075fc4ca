"""Reading text files and numbers with errors that name ``FILE:LINE``.

The formats' numbers are ASCII decimals, ``[+-]digits[.digits][e[+-]digits]`` (what Python's
``repr`` of a float writes), separated by ASCII whitespace. Python's ``float`` and ``int`` accept
more (``1_000``, Arabic-Indic and fullwidth digits, Unicode spaces), which the formats do not.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import AnyStr

from slamviz.core.files import kind_of
from slamviz.errors import DataError

#: A decimal number; the alternatives cannot both match a prefix, so a long token is one pass.
NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
NOT_FINITE = re.compile(r"[+-]?(?:inf|infinity|nan)", re.IGNORECASE)
#: What separates tokens: ASCII whitespace other than the newline (C's isspace, as gtsam reads).
SEPARATORS = re.compile(r"[ \t\r\f\v]+")
#: Ids are whole numbers of at most this many digits (below 2^56, the largest gtsam key index).
ID_DIGITS = 16
#: A token echoed in a message is cut to this many characters.
SHOWN = 40


def shown(token: str) -> str:
    """``token`` as a message quotes it: ASCII-escaped (a fullwidth '３' is not a '3'), and cut to
    ``SHOWN`` characters with its full length said."""
    if len(token) <= SHOWN:
        return ascii(token)
    return f"{token[:SHOWN]!a}... ({len(token)} characters)"


MAX_BYTES = 2 * 2**30  # a data file beyond this is not one slamviz can hold in memory as records


def read_lines(path: str | os.PathLike[str]) -> list[str]:
    """The lines of a text file, ended by LF, CR LF or CR alone (a classic Mac's, Excel's
    "Macintosh" CSV), a leading byte-order mark (Windows editors write one) removed; a
    ``DataError`` for anything unreadable."""
    name = str(path)
    if not name:
        raise DataError("''", None, "expected a file name, found an empty one")
    p = Path(path)
    if p.is_dir():
        raise DataError(name, None, "expected a text file, found a directory")
    try:
        info = p.stat()
        if kind := kind_of(info.st_mode):  # a device, a pipe or a socket: a read could block or never end
            raise DataError(name, None, f"expected a regular file, found {kind}")
        if info.st_size > MAX_BYTES:
            raise DataError(name, None, f"expected a data file of at most {MAX_BYTES // 2**30} GiB, found "
                            f"{info.st_size / 2**30:.1f} GiB")
        raw = p.read_bytes()
    except FileNotFoundError:
        raise DataError(name, None, "expected a readable file, found no such file") from None
    except OSError as exc:
        raise DataError(name, None, f"expected a readable file, found: {exc.strerror}") from None
    try:
        if b"\0" in raw:
            raise UnicodeDecodeError("utf-8", raw, raw.index(b"\0"), raw.index(b"\0") + 1, "NUL")
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = _as_lf(raw[: exc.start]).count(b"\n") + 1
        raise DataError(name, line, "expected text, found binary bytes") from None
    return _as_lf(text).split("\n")


def _as_lf(text: AnyStr) -> AnyStr:
    """``text`` with its CR LF and lone CR line endings as LF."""
    lf, cr = ("\n", "\r") if isinstance(text, str) else (b"\n", b"\r")
    return text.replace(cr + lf, lf).replace(cr, lf)


def tokens_of(line: str) -> list[str]:
    """The tokens of a line, split at ASCII whitespace only."""
    return [token for token in SEPARATORS.split(line) if token]


def token_rows(lines: list[str], comment: str | None = None) -> list[tuple[int, list[str]]]:
    """(line number, tokens) of every line that is not blank (nor, with ``comment``, only a comment)."""
    rows = []
    for n, line in enumerate(lines, start=1):
        if comment is not None:
            line = line.split(comment, 1)[0]
        if tokens := tokens_of(line):
            rows.append((n, tokens))
    return rows


def numbers(name: str, line_no: int, tokens: list[str], first_field: int = 1) -> list[float]:
    """Parse finite ASCII decimals; name the first token that is not one (fields count from ``first_field``)."""
    values = []
    for i, token in enumerate(tokens, start=first_field):
        if NUMBER.fullmatch(token):
            value = float(token)
            if not math.isfinite(value):  # overflow: 1e400
                raise DataError(name, line_no, f"expected finite numbers, found {shown(token)} (field {i})")
        elif NOT_FINITE.fullmatch(token):
            raise DataError(name, line_no, f"expected finite numbers, found {shown(token)} (field {i})")
        else:
            raise DataError(name, line_no, f"expected numbers{_why_not(token)}, found {shown(token)} (field {i})")
        values.append(value)
    return values


def _why_not(token: str) -> str:
    """What to add to 'expected numbers' for a token Python would read as one but the formats do not."""
    try:
        float(token)
    except ValueError:
        return ""
    return " in ASCII decimal notation"


def whole_number(name: str, line_no: int, token: str, field: int, what: str = "a whole number >= 0") -> int:
    """An id: ASCII digits, at most ``ID_DIGITS`` of them."""
    if not (token.isascii() and token.isdigit()):
        raise DataError(name, line_no, f"expected {what}, found {shown(token)} (field {field})")
    if len(token) > ID_DIGITS:
        raise DataError(
            name, line_no, f"expected {what} of at most {ID_DIGITS} digits, found {shown(token)} (field {field})"
        )
    return int(token)


def positive_ranges(
    name: str, line_no: int, ranges: list[float], fields: list[int], ids: list[int], of: str = "landmark"
) -> None:
    """Every range r must be > 0; name the landmark (or return: ``of``) and field of the first that is not."""
    for r, field, landmark in zip(ranges, fields, ids):
        if r <= 0:
            raise DataError(
                name,
                line_no,
                f"expected a positive range for {of} {landmark} (field {field}), found {float(r)!r}",
            )
