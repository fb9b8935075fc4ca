"""Parse data files into typed records (../shared/MODEL.md, "Data file").

All knowledge of the text format lives here: downstream code sees ``Control`` and
``Measurement`` records that remember the line they came from, never text.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from slamviz.errors import DataError


@dataclass(frozen=True)
class Control:
    """Odometry u = (d, alpha): drive d along the heading, then turn alpha (MODEL.md "Motion")."""

    d: float
    alpha: float
    line: int


@dataclass(frozen=True, eq=False)
class Measurement:
    """Range-bearing observations z = (beta, r) of the landmarks ``landmark_ids``.

    ``z`` has shape (m, 2), one row (beta, r) per observed landmark, in file order.
    """

    landmark_ids: tuple[int, ...]
    z: npt.NDArray[np.float64] = field(repr=False)
    line: int


Record = Control | Measurement


@dataclass(frozen=True)
class Dataset:
    """A parsed data file: k landmarks, the initialising measurement and the records after it."""

    path: str
    k: int
    first: Measurement
    records: tuple[Record, ...]

    @property
    def controls(self) -> int:
        return sum(isinstance(r, Control) for r in self.records)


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


def _numbers(name: str, line_no: int, tokens: list[str]) -> list[float]:
    """Parse finite floats; name the first token that is not one."""
    values = []
    for i, token in enumerate(tokens, start=1):
        try:
            value = float(token)
        except ValueError:
            raise DataError(name, line_no, f"expected numbers, found {token!r} (field {i})") from None
        if not math.isfinite(value):
            raise DataError(
                name, line_no, f"expected finite numbers, found {token!r} (field {i})"
            )
        values.append(value)
    return values


def _measurement(name: str, line_no: int, values: list[float]) -> Measurement:
    """All k landmarks observed, in order: beta_1 r_1 ... beta_k r_k."""
    z = np.array(values, dtype=np.float64).reshape(-1, 2)
    for j, r in enumerate(z[:, 1]):
        if r <= 0:
            raise DataError(
                name,
                line_no,
                f"expected a positive range for landmark {j} (field {2 * j + 2}), found {float(r)!r}",
            )
    z.flags.writeable = False
    return Measurement(tuple(range(len(z))), z, line_no)


def parse_course(path: str | os.PathLike[str]) -> Dataset:
    """Parse the course format: a first line of 2k numbers, then controls (2) and measurements (2k)."""
    name = str(path)
    rows = [(n, line.split()) for n, line in enumerate(read_lines(path), start=1)]
    rows = [(n, tokens) for n, tokens in rows if tokens]
    if not rows:
        raise DataError(
            name, 1, "expected a first line measuring every landmark (beta r pairs), found an empty file"
        )
    first_no, first_tokens = rows[0]
    first_values = _numbers(name, first_no, first_tokens)
    count = len(first_values)
    if count == 2:
        raise DataError(
            name,
            first_no,
            "expected a first line of 2k numbers with k >= 2, found 2: with k = 1 a 2-number line "
            "could be a control or a measurement, so the file is ambiguous",
        )
    if count % 2:
        raise DataError(
            name,
            first_no,
            f"expected a first line measuring every landmark (an even count of beta r numbers), "
            f"found {count} numbers",
        )
    k = count // 2
    first = _measurement(name, first_no, first_values)
    records: list[Record] = []
    for line_no, tokens in rows[1:]:
        values = _numbers(name, line_no, tokens)
        if len(values) == 2:
            records.append(Control(values[0], values[1], line_no))
        elif len(values) == count:
            records.append(_measurement(name, line_no, values))
        else:
            raise DataError(
                name,
                line_no,
                f"expected 2 numbers (a control d alpha) or {count} (a measurement of {k} "
                f"landmarks), found {len(values)}",
            )
    return Dataset(name, k, first, tuple(records))


def parse_truth(spec: str, k: int) -> npt.NDArray[np.float64]:
    """Ground-truth landmarks (k, 2) from a file of ``x y`` lines or an inline ``"x,y;x,y;..."``."""
    inline = not Path(spec).exists() and ("," in spec or ";" in spec)
    if inline:
        name = "--truth"
        items = [item for item in spec.split(";") if item.strip()]
        rows = [(n, item.replace(",", " ").split()) for n, item in enumerate(items, start=1)]
        what = "an 'x,y' pair"
    else:
        name = spec
        rows = [(n, line.split()) for n, line in enumerate(read_lines(spec), start=1)]
        rows = [(n, tokens) for n, tokens in rows if tokens]
        what = "two numbers 'x y'"
    points = []
    for line_no, tokens in rows:
        values = _numbers(name, line_no, tokens)
        if len(values) != 2:
            raise DataError(name, line_no, f"expected {what}, found {len(values)} numbers")
        points.append(values)
    if len(points) != k:
        raise DataError(
            name,
            None,
            f"expected {k} landmarks (as many as the data file measures), found {len(points)}",
        )
    truth = np.array(points, dtype=np.float64).reshape(k, 2)
    truth.flags.writeable = False
    return truth


def format_course(first: Measurement, records: tuple[Record, ...] | list[Record]) -> str:
    """The course format's text for these records (full float precision, tab separated)."""

    def line(values: np.ndarray | list[float]) -> str:
        return "\t".join(repr(float(v)) for v in np.ravel(values))

    every = first.landmark_ids
    if every != tuple(range(len(every))) or any(
        isinstance(r, Measurement) and r.landmark_ids != every for r in records
    ):
        raise ValueError("the course format needs every landmark measured, in id order, on every line")
    lines = [line(first.z)]
    for record in records:
        lines.append(line([record.d, record.alpha]) if isinstance(record, Control) else line(record.z))
    return "\n".join(lines) + "\n"


def format_truth(landmarks: npt.ArrayLike) -> str:
    """A truth file: one landmark ``x y`` per line."""
    return "".join(f"{float(x)!r} {float(y)!r}\n" for x, y in np.asarray(landmarks))
