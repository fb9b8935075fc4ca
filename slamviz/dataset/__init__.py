"""Data files into typed records: the course format, the slamviz log format, iSAM and g2o files;
the named datasets; the simulator.

All knowledge of file formats lives in this package: ``load`` picks the format by the file's
first line (the log's header, an iSAM or g2o tag) so users never name it, and the parsers say what a
format implies (``Dataset.model``, ``Dataset.course_layout``).
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from slamviz.core.checks import shown
from slamviz.core.models import models_for
from slamviz.core.models.sigmas import Sigmas
from slamviz.core.records import Dataset, Measurement
from slamviz.dataset.course import format_course, format_truth, parse_course, parse_truth
from slamviz.dataset.g2o import format_g2o, is_g2o, parse_g2o
from slamviz.dataset.isam import is_isam, parse_isam
from slamviz.dataset.log import format_log, is_log, parse_log
from slamviz.dataset.named import is_named, named_files
from slamviz.dataset.plaza import NAMES as PLAZA
from slamviz.dataset.plaza import parse_plaza
from slamviz.dataset.text import read_lines
from slamviz.errors import DataError, SlamvizError

__all__ = [
    "format_course", "format_g2o", "format_log", "format_truth", "load", "parse_course", "parse_g2o", "parse_isam",
    "parse_log", "parse_truth",
]

#: rad: a bearing beyond this is no angle a sensor gives (a double holds it to worse than 1e-10
#: rad, and at 1e16 not at all: wrapping returns noise); within it, any number of turns is read.
MAX_ANGLE = 1e6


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
    _check_angles(dataset)
    if truth is None:
        return dataset
    if dataset.format == "log":
        raise SlamvizError(f"{dataset.path}: a slamviz log carries its own truth; --truth is for course-format files")
    if dataset.format in ("isam", "g2o"):
        raise SlamvizError(
            f"{dataset.path}: --truth lists landmarks in measurement order, which iSAM files do not have, nor g2o files"
        )
    return dataclasses.replace(dataset, truth=parse_truth(truth, dataset.k))


def _check_angles(dataset: Dataset) -> None:
    """A DataError at the first measured angle (a bearing: the model's angle components) beyond
    ``MAX_ANGLE`` in magnitude, naming its file and line."""
    components = models_for(dataset, Sigmas()).measurement.components
    angles = [i for i, (_, is_angle) in enumerate(components) if is_angle]
    seen = [r for r in (dataset.first, *dataset.records) if isinstance(r, Measurement) and len(r.z)]
    if not angles or not seen or np.abs(np.concatenate([r.z[:, angles] for r in seen])).max() <= MAX_ANGLE:
        return
    record = next(r for r in seen if np.abs(r.z[:, angles]).max() > MAX_ANGLE)
    value = float(record.z[:, angles].flat[np.abs(record.z[:, angles]).argmax()])
    raise DataError(dataset.path, record.line, f"a bearing of {shown(value)} rad: beyond {MAX_ANGLE:,.0f} rad in "
                    "magnitude an angle is lost in rounding (bearings are radians, a few turns at most)")
