"""Data files into typed records: the course format, the slamviz log format, iSAM and g2o files;
the named datasets; the simulator.

All knowledge of file formats lives in this package: ``load`` picks the format by the file's
first line (the log's header, an iSAM or g2o tag) so users never name it, and the parsers say what a
format implies (``Dataset.model``, ``Dataset.course_layout``).
"""

from __future__ import annotations

import dataclasses
import os

from slamviz.core.records import Dataset
from slamviz.dataset.course import format_course, format_truth, parse_course, parse_truth
from slamviz.dataset.g2o import format_g2o, is_g2o, parse_g2o
from slamviz.dataset.isam import is_isam, parse_isam
from slamviz.dataset.log import format_log, is_log, parse_log
from slamviz.dataset.named import is_named, named_files
from slamviz.dataset.plaza import NAMES as PLAZA
from slamviz.dataset.plaza import parse_plaza
from slamviz.dataset.text import read_lines
from slamviz.errors import SlamvizError

__all__ = [
    "format_course", "format_g2o", "format_log", "format_truth", "load", "parse_course", "parse_g2o", "parse_isam",
    "parse_log", "parse_truth",
]


def load(data: str | os.PathLike[str], truth: str | None = None) -> Dataset:
    """Parse a data file, or a named dataset such as ``"course"`` or ``"victoria-park"`` (a file of
    that name wins).

    Parameters
    ----------
    data : path or name
        A course-format file, a slamviz log (its header), an iSAM file (an ODOMETRY or
        LANDMARK first line) or a 2D g2o file (a VERTEX_SE2, EDGE_SE2, ... first line).
    truth : str, optional
        Ground-truth landmarks for a course-format file: a file of ``x y`` lines in measurement
        order, or inline ``"3,6;3,12;..."``. A log carries its own truth; iSAM and g2o files have none.

    Returns
    -------
    Dataset
        Its ``truth`` is the log's own or the one given here.

    Raises
    ------
    DataError
        A bad file, located as ``FILE:LINE``.
    """
    named = is_named(str(data))
    path, own = named_files(str(data)) if named else (data, None)
    if named and str(data) in PLAZA:
        if truth is not None:
            raise SlamvizError(f"{data} carries its own truth; --truth is for course-format files")
        return parse_plaza(str(data), path)
    if own is not None:
        if truth is not None:
            raise SlamvizError(f"{data} comes with its own truth; --truth is for a data file of your own")
        truth = str(own)
    lines = read_lines(path)
    if is_log(lines):
        dataset = parse_log(path, lines)
    elif is_g2o(lines):
        dataset = parse_g2o(path, lines)
    else:
        dataset = parse_isam(path, lines) if is_isam(lines) else parse_course(path, lines)
    if truth is None:
        return dataset
    if dataset.format == "log":
        raise SlamvizError(f"{dataset.path}: a slamviz log carries its own truth; --truth is for course-format files")
    if dataset.format in ("isam", "g2o"):
        raise SlamvizError(
            f"{dataset.path}: --truth lists landmarks in measurement order, which iSAM files do not have, nor g2o files"
        )
    return dataclasses.replace(dataset, truth=parse_truth(truth, dataset.k))
