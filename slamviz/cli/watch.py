"""``play --watch``: keep a viewer open and run again at every save of the student's file (and the
modules it imports from its folder), the data, its truth or the ``--config`` file. Each try is a
new recording in that viewer, named by the time and the files saved, whose "This try" panel says
which verdicts changed since the last try; the console says it too. A try that fails (a syntax
error, a crash, a data file that does not parse) is a line in the viewer's log and the console,
and the loop keeps watching until Ctrl-C."""

from __future__ import annotations

import argparse
import datetime
import math
from pathlib import Path

import rerun as rr

from slamviz.cli.config_file import SIGMAS, with_config
from slamviz.cli.options import check_substeps, config_from_args, load_inputs, target_from_args
from slamviz.cli.student_play import check_student_flags, check_student_options, record_student, try_student
from slamviz.core.evaluation import LandmarkErrors
from slamviz.core.filters import filter_for
from slamviz.core.numerics import Matrix, Vector
from slamviz.dataset.course import is_inline_truth
from slamviz.dataset.named import NAMED
from slamviz.dataset.text import read_lines
from slamviz.errors import SlamvizError
from slamviz.sinks.console import run_notes, say, summary
from slamviz.sinks.rerun.blueprint import failed_try_blueprint, play_blueprint
from slamviz.sinks.rerun.live import live_stream, live_viewer, refuse_files, release_streams
from slamviz.sinks.rerun.output import refused_at
from slamviz.sinks.rerun.record import record_run
from slamviz.sinks.stopping import Stopped, StopRequests, check_requests
from slamviz.teaching.student import StudentFilter, explanation, load_student_path
from slamviz.teaching.watch import Summary, changes, folder_modules, signature, signatures, try_document, wait_for_change


def add_watch_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--watch",
        action="store_true",
        help="keep a viewer open (spawned, or --connect, or --serve) and run again at every save of --filter's "
        "file or a module it imports from its folder, DATA, --truth or --config: each try is a new recording "
        "there, named by the time and the files saved, and says which verdicts changed; Ctrl-C stops",
    )
    parser.add_argument(
        "--config",
        metavar="FILE.toml",
        help="the sigmas and update mode in a TOML file, e.g. 'sigma_r = 0.08' and 'update = \"batch\"' "
        "(keys: " + ", ".join(SIGMAS) + ", update); what it sets replaces the flag; --watch reads it at each save",
    )


def main(args: argparse.Namespace) -> int:
    """Try, then wait for a save and try again, until SIGTERM or Ctrl-C (exit 0)."""
    target = target_from_args(args)
    refuse_files(target)  # before the other refusals: the first flag to drop is the one said
    _check_once(args)
    tries, previous, saved, worker, failed = 0, None, None, None, False
    with StopRequests() as stop, live_viewer(target) as url:
        say(f"slamviz: watching {', '.join(_shown(p) for p in watched(args))}; each save sends a try to {url}; "
            "Ctrl-C stops")
        try:
            while True:
                before = signatures(watched(args))  # a save during the try starts the next one
                tries += 1
                name = f"{datetime.datetime.now():%H:%M:%S} " + (
                    "first try" if saved is None else f"{', '.join(p.name for p in saved)} saved")
                verdicts = _try(args, url, name, tries, previous, stop, worker,
                                "the last try that ran" if failed else "the last try")
                failed = "error" in verdicts
                previous = previous if failed else verdicts  # after an error: what changed since the last run
                _end(worker)  # used by the try, or not (the data did not parse)
                release_streams()  # the try's recording stream and its threads
                worker = _prepared(args)  # the next try's, ready while the student edits
                saved = wait_for_change({p: before[p] if p in before else signature(p) for p in watched(args)},
                                        stop.requested)
                if saved is None:
                    break
        except Stopped:
            pass  # Ctrl-C during a try: it was sent as far as it got
        finally:
            _end(worker)
    say(f"slamviz: stopped watching after {tries} {'try' if tries == 1 else 'tries'}")
    return 0


def _check_once(args: argparse.Namespace) -> None:
    """The errors no save can mend, in one line before the loop starts."""
    if args.tum_out or args.smoother:
        raise SlamvizError("play --watch: --tum-out and --smoother are for one run; drop them")
    if args.filter:
        load_student_path(args.filter)
        check_student_flags(args, args.update)
    if args.config and Path(args.config).exists():
        read_lines(args.config)  # a directory or a pipe is refused (a broken TOML is a try's error)
    if not watched(args):
        raise SlamvizError(f"play --watch: nothing to watch: {args.data} is a named dataset, not a file; add "
                           "--config FILE.toml (the sigmas) or --filter STUDENT.py")


def _prepared(args: argparse.Namespace) -> StudentFilter | None:
    """With ``--filter``, a worker for the next try, started ahead of the save (``StudentFilter.prepare``);
    None where the file is gone (the next try says so) or the student's Python does not run."""
    if not args.filter or not Path(args.filter).is_file():
        return None
    worker = StudentFilter(args.filter, args.timeout, args.python, poll=check_requests)
    try:
        worker.prepare()
    except SlamvizError:
        _end(worker)
        return None
    return worker


def _end(worker: StudentFilter | None) -> None:
    """End a worker and its capture file (again, if the try ended them)."""
    if worker is not None:
        worker.__exit__(None, None, None)


def watched(args: argparse.Namespace) -> list[Path]:
    """The files whose save starts a try (a named dataset is not one; a missing file is watched for)."""
    paths = [] if args.data in NAMED else [Path(args.data)]
    if args.truth and not is_inline_truth(args.truth):
        paths.append(Path(args.truth))
    if args.config:
        paths.append(Path(args.config))
    if args.filter:
        paths += sorted(folder_modules(Path(args.filter)))
    return [p.resolve() for p in paths]


def _shown(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _try(args: argparse.Namespace, url: str, name: str, number: int, previous: Summary | None,
         stop: StopRequests, worker: StudentFilter | None, before: str) -> Summary:
    """One try, recorded as a new recording named by ``number`` and ``name``; its verdicts. The console says what
    changed since ``previous`` (``before`` names that try). ``worker``: the student's, prepared ahead (or None)."""
    if why := refused_at(url):  # the viewer's window was closed, or its server ended
        raise SlamvizError(f"play --watch: the viewer at {url} no longer answers ({why}); stopped watching")
    with live_stream(url, f"{number} · {name}") as rec:  # the number first: the viewer's list cuts long names
        verdicts, lines = _outcome(args, rec, stop, worker)
        since = None if previous is None else changes(previous, verdicts)
        document = try_document(name, number, since, verdicts, before)
        rec.log("watch", rr.TextDocument(document, media_type=rr.MediaType.MARKDOWN), static=True)
    for line in lines:
        say(line)
    news = "" if since is None else f"; since {before}:" + ("".join(f"\n  {c}" for c in since) if since else " no verdict changed")
    say(f"slamviz: try {number} ({name}) sent to the viewer{news}")
    return verdicts


def _outcome(args: argparse.Namespace, rec: rr.RecordingStream, stop: StopRequests,
             worker: StudentFilter | None) -> tuple[Summary, list[str]]:
    """``_run``'s, or the error that stopped the try (in the viewer's log, and the verdict "error")."""
    try:
        return _run(args, rec, stop, worker)
    except Stopped:
        raise
    except SlamvizError as exc:
        _failed(rec, str(exc))
        return {"error": str(exc)}, [f"slamviz: {exc}"]


def _failed(rec: rr.RecordingStream, message: str) -> None:
    """A try that recorded no run: its layout, and the error in the log."""
    rec.send_blueprint(failed_try_blueprint())
    _log_error(rec, 0, message)


def _log_error(rec: rr.RecordingStream, step: int, message: str) -> None:
    """``message`` in the viewer's log at ``step`` (the log view lists what is on the step timeline)."""
    rec.set_time("step", sequence=step)
    rec.log("log", rr.TextLog(message, level=rr.TextLogLevel.ERROR))


def _run(args: argparse.Namespace, rec: rr.RecordingStream, stop: StopRequests,
         worker: StudentFilter | None) -> tuple[Summary, list[str]]:
    """Read the inputs again and record the run (the student's, with ``--filter``, in ``worker`` if
    one is prepared); its verdicts, then its settings, and the console's lines."""
    args = with_config(args)
    dataset = load_inputs(args)
    config = config_from_args(args, dataset)
    sigmas = {name: f"{getattr(config.sigmas, name):g}" for name in SIGMAS}
    total = len(dataset.records) + 1
    check_substeps(args, config)
    # The layout first, then the one fitted to the run at its end: a viewer left to lay out a
    # recording itself takes longer to show it (Rerun keeps two threads for every layout sent).
    if not args.filter:
        rec.send_blueprint(play_blueprint(dataset, config, watching=True))
        engine = filter_for(dataset, config)
        errors = record_run(
            rec, dataset, config, ellipse_sigma=args.ellipse_sigma, substeps=args.substeps,
            heatmap_every=args.heatmap_every, ellipses_every=args.ellipses_every, filter=engine, sinks=[stop],
            refit=lambda bounds, tops: play_blueprint(dataset, config, bounds=bounds, tops=tops, watching=True),
        )
        figures = _figures(engine.x, engine.P, errors) | sigmas | {"update mode": config.update}
        return figures, [summary(total, None, errors), *run_notes(engine)]
    check_student_options(args, dataset, config)
    attempt, errors = try_student(args, dataset, config, worker), None
    if (failure := attempt.start_failure) is not None:
        _failed(rec, f"{args.filter}: {failure.message}" + explanation(failure.hint, failure.details))
    else:
        rec.send_blueprint(play_blueprint(dataset, config, comparison=True, watching=True))
        errors = record_student(rec, attempt, dataset, config, args.ellipse_sigma, [stop], watching=True)
        if (failure := attempt.run.failure) is not None:
            _log_error(rec, max(len(attempt.run.steps) - 1, 0),
                       f"{failure.function}: {failure.message}" + explanation(failure.hint, failure.details))
    lines, _ = attempt.report(total, None, errors, sent=True)
    return attempt.verdicts() | sigmas, lines  # the student's update mode is judged, not set


def _figures(x: Vector, P: Matrix, errors: LandmarkErrors | None) -> Summary:
    """The run's result in a few figures: the final pose, and the landmarks' error where truth is known."""
    out = {"final pose": f"x {x[0]:.3f} m, y {x[1]:.3f} m, theta {math.degrees(x[2]):.2f} deg",
           "final pose sigma": f"x {math.sqrt(P[0, 0]):.3g} m, y {math.sqrt(P[1, 1]):.3g} m"}
    if errors is not None:
        out |= {"landmark error (mean)": f"{errors.mean_euclidean:.3g} m", "landmark NEES/dof": f"{errors.nees_per_dof:.3g}"}
    return out

