"""The slamviz log format: self-describing text for what the course format cannot carry.

    slamviz-log 1                      header, the first line that is not blank or a comment
    # a comment; '#' starts one anywhere on a line
    setting seed 16833                 a simulation setting: a name and a value
    landmark 3 7.0 8.0                 the true position of landmark 3
    pose 0.0 0.0 0.0                   the true pose now (x y theta)
    observe 0 1.107 6.706 3 0.852 10.64  observations by landmark id: id beta r, repeated
                                       (id beta after 'setting sensor bearing': a bearing-only sensor)
    scan 1.107 6.706 0.852 10.64       returns without ids: beta r, repeated (for --association)
    sources 0 clutter                  the true landmark of each return of the scan above, or clutter
    control 3.0 0.0                    drive d along the heading, then turn alpha

The first record (observe, scan or control) must be an observe or a scan. True poses are optional;
where given, one comes before the first record and one after every control. ``sources`` lines are
optional too (ground truth, like poses), each right after its scan.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from slamviz.core.models.bearing_only import BEARING_ONLY
from slamviz.core.models.course import COURSE
from slamviz.core.records import Control, Dataset, Measurement, Record, Truth, measurement, read_only
from slamviz.dataset.text import numbers, positive_ranges, read_lines, shown, token_rows, whole_number
from slamviz.errors import DataError

HEADER = "slamviz-log"
VERSION = "1"
KEYWORDS = ("setting", "landmark", "pose", "observe", "scan", "sources", "control")
CLUTTER = "clutter"
SENSOR = "sensor"
BEARING = "bearing"  # the sensor setting of a bearing-only log


def is_log(lines: list[str]) -> bool:
    """Whether the first line that is not blank or a comment is the log header."""
    rows = token_rows(lines, comment="#")
    return bool(rows) and rows[0][1][0] == HEADER


def parse_log(path: str | os.PathLike[str], lines: list[str] | None = None) -> Dataset:
    """Parse a slamviz log into a ``Dataset`` with its truth and settings.

    ``lines`` are the file's lines when the caller has read them already."""
    name = str(path)
    rows = token_rows(read_lines(path) if lines is None else lines, comment="#")
    if not rows or rows[0][1] != [HEADER, VERSION]:
        line, tokens = rows[0] if rows else (1, [])
        raise DataError(name, line, f"expected the header '{HEADER} {VERSION}', found {shown(' '.join(tokens))}")
    parser = _LogParser(name)
    for line_no, tokens in rows[1:]:
        parser.line(line_no, tokens)
    return parser.dataset()


class _LogParser:
    """Line-by-line state: records, truth and the pose bookkeeping."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.records: list[Record] = []
        self.landmarks: dict[int, np.ndarray] = {}
        self.settings: dict[str, str] = {}
        self.poses: list[np.ndarray] = []  # one per step, once poses are given
        self.current_pose: np.ndarray | None = None
        self.pose_due_after: int | None = None  # line of a control still waiting for its pose

    def fail(self, line_no: int, message: str) -> DataError:
        return DataError(self.name, line_no, message)

    def line(self, line_no: int, tokens: list[str]) -> None:
        keyword, args = tokens[0], tokens[1:]
        if keyword not in KEYWORDS:
            raise self.fail(line_no, f"expected one of {', '.join(KEYWORDS)}, found {shown(keyword)}")
        getattr(self, keyword)(line_no, args)

    def setting(self, line_no: int, args: list[str]) -> None:
        if len(args) < 2:
            raise self.fail(line_no, f"expected 'setting NAME VALUE', found {len(args)} words after it")
        if args[0] in self.settings:
            raise self.fail(line_no, f"expected each setting once, found {shown(args[0])} again")
        if args[0] == SENSOR and (self.records or args[1:] not in ([BEARING], ["range-bearing"])):
            raise self.fail(line_no, f"expected 'setting sensor bearing' (or range-bearing) before the first record, found {shown(' '.join(args))}")
        self.settings[args[0]] = " ".join(args[1:])

    def landmark(self, line_no: int, args: list[str]) -> None:
        if len(args) != 3:
            raise self.fail(line_no, f"expected 'landmark ID X Y', found {len(args)} values")
        landmark = self.landmark_id(line_no, args[0], 2)
        if landmark in self.landmarks:
            raise self.fail(line_no, f"expected each landmark's truth once, found landmark {landmark} again")
        self.landmarks[landmark] = read_only(np.array(numbers(self.name, line_no, args[1:], 3)))

    def pose(self, line_no: int, args: list[str]) -> None:
        if len(args) != 3:
            raise self.fail(line_no, f"expected 'pose X Y THETA', found {len(args)} values")
        if self.records and self.current_pose is None:
            raise self.fail(line_no, "expected true poses from the start (before the first record), found the first one here")
        if self.records and self.pose_due_after is None:
            raise self.fail(line_no, "expected a pose line only at the start and after each control, found one here")
        pose = read_only(np.array(numbers(self.name, line_no, args, 2)))
        if self.pose_due_after is not None:
            self.poses[-1] = pose
        self.current_pose, self.pose_due_after = pose, None

    @property
    def bearing_only(self) -> bool:
        """Whether the log's ``setting sensor bearing`` says each observation is a bearing alone."""
        return self.settings.get(SENSOR) == BEARING

    def observe(self, line_no: int, args: list[str]) -> None:
        if self.bearing_only:
            ids = self.observed_ids(line_no, args, 2, "pairs ID BETA (a bearing-only log)")
            values = [numbers(self.name, line_no, [args[i + 1]], i + 3)[0] for i in range(0, len(args), 2)]
            self.add(line_no, Measurement(tuple(ids), read_only(np.array(values, dtype=np.float64).reshape(-1, 1)), line_no))
            return
        ids = self.observed_ids(line_no, args, 3, "triples ID BETA R")
        values = []
        for i in range(0, len(args), 3):
            values += numbers(self.name, line_no, args[i + 1 : i + 3], i + 3)
        positive_ranges(self.name, line_no, values[1::2], [i + 4 for i in range(0, len(args), 3)], ids)
        self.add(line_no, measurement(tuple(ids), values, line_no))

    def observed_ids(self, line_no: int, args: list[str], width: int, groups: str) -> list[int]:
        """The landmark ids of an observe line of ``width``-token groups, each id once."""
        if len(args) % width:
            raise self.fail(line_no, f"expected 'observe' then {groups}, found {len(args)} values")
        ids = [self.landmark_id(line_no, args[i], i + 2) for i in range(0, len(args), width)]
        if len(set(ids)) != len(ids):
            twice = next(j for j in ids if ids.count(j) > 1)
            raise self.fail(line_no, f"expected each landmark once per observe line, found landmark {twice} twice")
        return ids

    def scan(self, line_no: int, args: list[str]) -> None:
        if self.bearing_only:
            raise self.fail(line_no, "expected observe lines in a bearing-only log: its returns can't be associated without ids")
        if len(args) % 2:
            raise self.fail(line_no, f"expected 'scan' then pairs BETA R, found {len(args)} values")
        values = numbers(self.name, line_no, args, 2)
        returns = len(args) // 2
        positive_ranges(self.name, line_no, values[1::2], [2 * i + 3 for i in range(returns)], list(range(returns)), "return")
        self.add(line_no, measurement(None, values, line_no))

    def sources(self, line_no: int, args: list[str]) -> None:
        last = self.records[-1] if self.records else None
        if not isinstance(last, Measurement) or last.identified or last.sources is not None:
            raise self.fail(line_no, "expected a sources line only right after a scan line, once")
        if len(args) != len(last.z):
            raise self.fail(line_no, f"expected one source per return of the scan ({len(last.z)}), found {len(args)}")
        labels = tuple(
            None if token == CLUTTER else self.landmark_id(line_no, token, i + 2) for i, token in enumerate(args)
        )
        self.records[-1] = dataclasses.replace(last, sources=labels)

    def control(self, line_no: int, args: list[str]) -> None:
        if len(args) != 2:
            raise self.fail(line_no, f"expected 'control D ALPHA', found {len(args)} values")
        if not self.records:
            raise self.fail(
                line_no, "expected an observe or scan line first (what the robot sees where it starts), found a control"
            )
        d, alpha = numbers(self.name, line_no, args, 2)
        self.add(line_no, Control(d, alpha, line_no))
        if self.current_pose is not None:
            self.pose_due_after = line_no

    def add(self, line_no: int, record: Record) -> None:
        if self.pose_due_after is not None:
            raise self.fail(line_no, f"expected a pose line after the control on line {self.pose_due_after}")
        self.records.append(record)
        if self.current_pose is not None:
            self.poses.append(self.current_pose)

    def landmark_id(self, line_no: int, token: str, field: int) -> int:
        return whole_number(self.name, line_no, token, field, "a landmark id (a whole number >= 0)")

    def dataset(self) -> Dataset:
        if not self.records:
            raise self.fail(1, "expected at least one observe or scan line, found none")
        if self.pose_due_after is not None:
            raise self.fail(self.pose_due_after, "expected a pose line after this control, found the end of the file")
        first, *rest = self.records
        measurements = [r for r in self.records if isinstance(r, Measurement)]
        ids = {j for r in measurements for j in (r.landmark_ids or r.sources or ()) if j is not None}
        missing = sorted(ids - set(self.landmarks))
        if self.landmarks and missing:
            line = min(r.line for r in measurements if set(r.landmark_ids or r.sources or ()) & set(missing))
            raise self.fail(line, f"expected truth for every observed landmark (or none), missing {missing}")
        truth = None
        if self.landmarks or self.poses:
            truth = Truth(self.landmarks, read_only(np.array(self.poses)) if self.poses else None)
        k = len(ids) if ids or all(r.identified for r in measurements) else len(self.landmarks)
        model = BEARING_ONLY.name if self.bearing_only else COURSE.name
        return Dataset(self.name, "log", k, first, tuple(rest), truth, self.settings, model=model)


def format_log(
    first: Measurement,
    records: tuple[Record, ...] | list[Record],
    truth: Truth | None = None,
    settings: dict[str, str] | None = None,
) -> str:
    """The log text for these records, with truth and settings (full float precision)."""

    def f(v: float) -> str:
        return repr(float(v))

    lines = [f"{HEADER} {VERSION}"]
    lines += [f"setting {key} {value}" for key, value in (settings or {}).items()]
    if truth is not None:
        lines += [f"landmark {j} {f(x)} {f(y)}" for j, (x, y) in sorted(truth.landmarks.items())]
    poses = truth.poses if truth is not None else None
    for step, record in enumerate((first, *records)):
        if poses is not None and step == 0:
            lines.append("pose " + " ".join(map(f, poses[0])))
        if isinstance(record, Control):
            lines.append(f"control {f(record.d)} {f(record.alpha)}")
            if poses is not None:
                lines.append("pose " + " ".join(map(f, poses[step])))
        elif record.identified and record.z.shape[1] == 1:
            lines.append(" ".join(["observe", *(f"{j} {f(beta)}" for j, (beta,) in zip(record.landmark_ids, record.z))]))
        elif record.identified:
            triples = (f"{j} {f(beta)} {f(r)}" for j, (beta, r) in zip(record.landmark_ids, record.z))
            lines.append(" ".join(["observe", *triples]))
        else:
            lines.append(" ".join(["scan", *(f"{f(beta)} {f(r)}" for beta, r in record.z)]))
            if record.sources is not None:
                lines.append(" ".join(["sources", *(CLUTTER if j is None else str(j) for j in record.sources)]))
    return "\n".join(lines) + "\n"
