"""The course format (docs/model.md, "Data file") and its truth files, read and written.

A first line of 2k numbers measures all k landmarks; later lines are controls (2 numbers) or
measurements of all k landmarks in the same order (2k numbers).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import numpy.typing as npt

from slamviz.core.records import Control, Dataset, Measurement, Record, Truth, measurement, read_only
from slamviz.dataset.text import numbers, positive_ranges, read_lines, token_rows, tokens_of
from slamviz.errors import DataError


def _measurement(name: str, line_no: int, values: list[float]) -> Measurement:
    """All k landmarks observed, in order: beta_1 r_1 ... beta_k r_k."""
    k = len(values) // 2
    positive_ranges(name, line_no, values[1::2], [2 * j + 2 for j in range(k)], list(range(k)))
    return measurement(tuple(range(k)), values, line_no)


def parse_course(path: str | os.PathLike[str], lines: list[str] | None = None) -> Dataset:
    """Parse the course format into a ``Dataset`` (without truth: see ``parse_truth``).

    ``lines`` are the file's lines when the caller has read them already."""
    name = str(path)
    rows = token_rows(read_lines(path) if lines is None else lines)
    if not rows:
        raise DataError(
            name, 1, "expected a first line measuring every landmark (beta r pairs), found an empty file"
        )
    first_no, first_tokens = rows[0]
    first_values = numbers(name, first_no, first_tokens)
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
        values = numbers(name, line_no, tokens)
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
    return Dataset(name, "course", k, first, tuple(records), course_layout=True)


def is_inline_truth(spec: str) -> bool:
    """Whether ``--truth`` gives the landmarks inline (``"x,y;x,y"``) rather than naming a file."""
    return not Path(spec).exists() and ("," in spec or ";" in spec)


def parse_truth(spec: str, k: int) -> Truth:
    """Ground-truth landmarks 0..k-1 from a file of ``x y`` lines or an inline ``"x,y;x,y;..."``."""
    if is_inline_truth(spec):
        name = "--truth"
        items = [item for item in spec.split(";") if item.strip()]
        rows = [(n, tokens_of(item.replace(",", " "))) for n, item in enumerate(items, start=1)]
        what = "an 'x,y' pair"
    else:
        name = spec
        rows = token_rows(read_lines(spec))
        what = "two numbers 'x y'"
    points = []
    for line_no, tokens in rows:
        values = numbers(name, line_no, tokens)
        if len(values) != 2:
            raise DataError(name, line_no, f"expected {what}, found {len(values)} numbers")
        points.append(values)
    if len(points) != k:
        raise DataError(
            name,
            None,
            f"expected {k} landmarks (as many as the data file measures), found {len(points)}",
        )
    return Truth({j: read_only(np.array(p)) for j, p in enumerate(points)})


def format_course(first: Measurement, records: tuple[Record, ...] | list[Record]) -> str:
    """The course format's text for these records (full float precision, tab separated).

    Raises ``ValueError`` unless every measurement observes every landmark in id order: the
    course format cannot say which landmarks a line observes.
    """
    every = first.landmark_ids
    if every != tuple(range(len(every))) or any(
        isinstance(r, Measurement) and r.landmark_ids != every for r in records
    ):
        raise ValueError("the course format needs every landmark measured, in id order, on every line")

    def line(values: np.ndarray | list[float]) -> str:
        return "\t".join(repr(float(v)) for v in np.ravel(values))

    lines = [line(first.z)]
    for record in records:
        lines.append(line([record.d, record.alpha]) if isinstance(record, Control) else line(record.z))
    return "\n".join(lines) + "\n"


def format_truth(landmarks: npt.ArrayLike) -> str:
    """A truth file: one landmark ``x y`` per line."""
    return "".join(f"{float(x)!r} {float(y)!r}\n" for x, y in np.asarray(landmarks))
