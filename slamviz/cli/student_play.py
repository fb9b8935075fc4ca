"""``play --filter STUDENT.py``: run the student's filter, judge each function against the reference,
record the run beside the reference's, and report. ``play`` does it once; ``play --watch`` at each save."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import rerun as rr

from slamviz.core.filters import FilterConfig
from slamviz.core.models.course import course_models
from slamviz.core.records import Dataset
from slamviz.errors import SlamvizError
from slamviz.sinks import drive
from slamviz.sinks.base import Sink
from slamviz.sinks.console import summary
from slamviz.sinks.stopping import check_requests
from slamviz.sinks.rerun.blueprint import play_blueprint
from slamviz.sinks.rerun.difference import ReferenceDifference
from slamviz.sinks.rerun.recorder import Recorder
from slamviz.sinks.rerun.world import union, with_margin
from slamviz.teaching.replay import FUNCTION_OF, TOLERANCE, StudentRun, Verdict, judge, run_student
from slamviz.teaching.student import StudentFailure, StudentFilter, explanation, load_student_path

JUDGED = ("init_landmarks", "predict", "update")


def check_student_flags(args: argparse.Namespace, update: str) -> None:
    """A ``SlamvizError`` for the flags a student's run cannot take (``update``: the mode asked for)."""
    if args.tum_out:
        raise SlamvizError("play: --tum-out writes the reference filter's trajectories; drop it with --filter")
    if (args.substeps or update != "sequential" or args.init_cross_cov not in (None, "zero")
            or args.heatmap_every or args.ellipses_every or args.jacobians[0] != "current" or args.smoother):
        raise SlamvizError(
            "play: --filter compares with the reference in both update modes itself, with the course's "
            "zero initial cross-covariance and Jacobians, step by step; drop --update, --init-cross-cov, "
            "--jacobians, --substeps, --heatmap-every, --ellipses-every and --smoother (and --config's update)"
        )


def check_student_options(args: argparse.Namespace, dataset: Dataset, config: FilterConfig) -> None:
    """A ``SlamvizError`` for the options and the data a student's run cannot take."""
    if not dataset.identified or config.association.method not in ("auto", "known"):
        raise SlamvizError("play: --filter runs a student's filter with the data's landmark ids; this run needs "
                           "its own association (scans, or --association nn/jcbb): drop --filter")
    check_student_flags(args, config.update)
    if not dataset.course_layout:
        raise SlamvizError(f"play: --filter runs the course's functions, which take course-format data, not {dataset.path}")


@dataclass(frozen=True, eq=False)
class StudentTry:
    """One run of the student's file: the failure that kept it from starting, or its run and verdict."""

    name: str  # "slamviz: student filter PATH", how the console names it
    start_failure: StudentFailure | None = None
    run: StudentRun | None = None
    verdict: Verdict | None = None
    printed: int = 0  # lines the student's code printed

    def verdicts(self) -> dict[str, str]:
        """Each function's verdict in a few words (``play --watch`` says which changed)."""
        if self.start_failure is not None:
            return {"the file": self.start_failure.message} | {f: "not run" for f in JUDGED}
        reached = {FUNCTION_OF[step.kind] for step, _ in self.run.steps}
        out = {"the file": "imports"} | {f: "follows the reference" if f in reached else "not reached" for f in JUDGED}
        for d in self.verdict.departures.values():
            name, s, r = d.entries[0]
            out[d.function] = f"departs at step {d.step} (data line {d.line}): {name} off by {s - r:+.3g}"
        if (failure := self.run.failure) is not None:
            out[failure.function] = (f"stopped the run at step {len(self.run.steps)} (data line "
                                     f"{self.run.failed_record_line}): {failure.message}")
        return out

    def report(self, total: int, written: str | None, errors: object = None, sent: bool = False) -> tuple[list[str], int]:
        """The console's lines about this run of ``total`` steps, and ``play``'s exit code (1: a
        function departs or failed); ``sent``: a try of ``play --watch``, in the viewer whatever happened."""
        name = self.name
        if self.start_failure is not None:
            failure = self.start_failure
            outcome = "" if sent else "; nothing recorded"
            return [f"{name}: {failure.message}{outcome}" + explanation(failure.hint, failure.details)], 1
        run, verdict = self.run, self.verdict
        lines = [f"{name} printed {self.printed} line{'s' * (self.printed > 1)} (not shown)"] if self.printed else []
        departed = sorted(verdict.departures.values(), key=lambda d: d.step)
        compared = f"compared with the reference in {verdict.mode} update mode (the closer of the two)"
        lines += [f"{name}, {compared}: {d.describe()}" for d in departed]
        wrote = f"; wrote {written}" if written else ""
        if run.failure is not None:
            failure = run.failure
            lines.append(f"{name}: the run stopped at step {len(run.steps)} (line {run.failed_record_line}), in "
                         f"{failure.function}: {failure.message}" + explanation(failure.hint, failure.details))
            return [*lines, f"slamviz: {len(run.steps)} of {total} steps recorded{wrote}"], 1
        if departed:
            functions = ", ".join(d.function for d in departed)
            return [*lines, f"slamviz: the student's run of {len(run.steps)} steps departs in {functions}{wrote}"], 1
        return [*lines, summary(len(run.steps), written, errors),
                f"{name} follows the reference in {verdict.mode} update mode: no departure beyond "
                f"{TOLERANCE:g} (relative) over {len(run.steps)} steps"], 0


def try_student(
    args: argparse.Namespace, dataset: Dataset, config: FilterConfig, student: StudentFilter | None = None
) -> StudentTry:
    """Start the student's file and run it over ``dataset``, then judge it; ``student``: its worker,
    prepared ahead (``StudentFilter.prepare``), ended here."""
    name = f"slamviz: student filter {args.filter}"
    path = load_student_path(args.filter)  # gone since the worker was prepared: said as such
    with student or StudentFilter(path, args.timeout, args.python, poll=check_requests) as student:
        try:
            student.start()
        except StudentFailure as failure:
            return StudentTry(name, start_failure=failure)
        run = run_student(student, dataset, config)
        printed = len(student.output().splitlines())
    return StudentTry(name, run=run, verdict=judge(run, dataset, config), printed=printed)


def record_student(
    rec: rr.RecordingStream, attempt: StudentTry, dataset: Dataset, config: FilterConfig, ellipse_sigma: float,
    sinks: list[Sink], watching: bool = False,
) -> object:
    """Log the student's run and its difference from the reference to ``rec``, the layout last (both
    runs in its frame: the student's may leave the reference's). Returns the landmark errors."""
    recorder = Recorder(rec, course_models(config.sigmas), config, ellipse_sigma=ellipse_sigma)
    difference = ReferenceDifference(rec, attempt.verdict.reference, TOLERANCE)
    errors = drive(attempt.run.steps, dataset, [recorder, difference, *sinks])
    if (extent := recorder.seen.extent()) is not None:
        bounds = with_margin(union(extent, difference.extent()))
        rec.send_blueprint(play_blueprint(dataset, config, comparison=True, bounds=bounds, tops=recorder.tops,
                                          watching=watching))
    return errors
