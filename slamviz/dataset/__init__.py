"""Data files into typed records: the course format, the slamviz log format and iSAM files.

All knowledge of text formats lives in this package; ``load`` picks the format by the file's
first line (the log's header, an iSAM tag) so users never name it.
"""

from __future__ import annotations

import os

from slamviz.dataset.course import format_course, format_truth, parse_course, parse_truth
from slamviz.dataset.isam import is_isam, parse_isam
from slamviz.dataset.log import format_log, is_log, parse_log
from slamviz.dataset.records import Control, Dataset, Measurement, Motion, Odometry, Record, Truth, measurement
from slamviz.dataset.text import read_lines

__all__ = [
    "Control", "Dataset", "Measurement", "Motion", "Odometry", "Record", "Truth", "format_course",
    "format_log", "format_truth", "load", "measurement", "parse_course", "parse_isam", "parse_log",
    "parse_truth",
]


def load(path: str | os.PathLike[str]) -> Dataset:
    """Parse ``path`` as a slamviz log if it starts with the log header, as iSAM if it starts
    with an ODOMETRY or LANDMARK line, else as the course format."""
    lines = read_lines(path)
    if is_log(lines):
        return parse_log(path, lines)
    return parse_isam(path, lines) if is_isam(lines) else parse_course(path, lines)
