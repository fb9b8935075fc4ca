"""The Python API's verbs: ``run`` a filter over a dataset, ``record`` a run for Rerun, ``sweep``
a setting, ``snapshot`` a recording, and the ``errors_table`` of a run's final map."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from slamviz.core.checks import is_count, is_positive, require, shown
from slamviz.core.errors import ConfigError
from slamviz.core.evaluation import LandmarkErrors
from slamviz.core.filters import Filter, FilterConfig, filter_for
from slamviz.core.records import Dataset
from slamviz.core.run import run_steps
from slamviz.core.steps import Step

if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb

    from slamviz.core.numerics import Matrix
    from slamviz.studies.sweep import RunResult


def run(dataset: Dataset, filter: Filter | None = None, config: FilterConfig = FilterConfig()) -> Iterator[Step]:
    """Run a filter over ``dataset``, yielding one step result per record.

    Parameters
    ----------
    dataset : Dataset
        Parsed data (``slamviz.load``).
    filter : Filter, optional
        The filter to drive; by default the EKF in the dataset's models with ``config``. Its
        read-only ``x`` (3 + 2k,) and ``P`` (3 + 2k, 3 + 2k) hold the state after each step.
    config : FilterConfig
        Used when ``filter`` is not given.

    Yields
    ------
    InitStep, then PredictStep or UpdateStep
        Immutable results: pose beliefs before and after (metres, radians), innovations, NIS.
    """
    yield from run_steps(filter or filter_for(dataset, config), dataset)


def record(
    dataset: Dataset,
    config: FilterConfig = FilterConfig(),
    *,
    save: str | os.PathLike[str] | None = None,
    ellipse_sigma: float = 3.0,
    substeps: bool = False,
    handle_signals: bool = False,
    compact: bool = False,
) -> rr.RecordingStream:
    """Run the EKF over ``dataset`` and log every step as ``slamviz play`` does.

    Parameters
    ----------
    dataset : Dataset
        Parsed data; its truth, when it has any, is drawn and evaluated.
    config : FilterConfig
        Noise, initial pose and update options.
    save : path, optional
        Write the recording to this ``.rrd`` file (whole and verified, or not at all).
    ellipse_sigma : float
        Draw N-sigma covariance ellipses.
    substeps : bool
        Also record each correction on a ``substep`` timeline (sequential updates).
    handle_signals : bool
        Stop cleanly between steps on SIGTERM, Ctrl-C or SIGHUP (installs handlers for the run's time).
    compact : bool
        The layout for a notebook cell (800 to 1000 px wide), ``explore``'s: the world views above,
        the metrics, heatmaps, legend and documents below. By default ``play``'s, for a window.

    Returns
    -------
    rerun.RecordingStream
        In memory when ``save`` is not given: show it with ``.notebook_show()`` in Jupyter, or
        send it elsewhere with Rerun's own API. Closed when ``save`` is given.
    """
    from slamviz.sinks.rerun.blueprint import play_blueprint
    from slamviz.sinks.rerun.output import new_stream, recording_file
    from slamviz.sinks.rerun.record import record_run
    from slamviz.sinks.stopping import StopRequests

    require("record: ellipse_sigma", ellipse_sigma, is_positive, "a positive number")

    def layout(bounds: Matrix | None = None, tops: dict[str, float] | None = None) -> rrb.Blueprint:
        return play_blueprint(dataset, config, bounds=bounds, tops=tops, compact=compact)

    blueprint = layout()  # bounded by the dead-reckoned path; refit at the end to the estimate
    with contextlib.ExitStack() as stack:
        stop = [stack.enter_context(StopRequests())] if handle_signals else []
        if save is None:
            rec = new_stream()
            rec.send_blueprint(blueprint)
        else:
            rec = stack.enter_context(recording_file(save, blueprint))
        record_run(rec, dataset, config, ellipse_sigma=ellipse_sigma, substeps=substeps, sinks=stop, refit=layout)
    return rec


def sweep(
    dataset: Dataset, parameters: Mapping[str, Sequence] | None = None, config: FilterConfig = FilterConfig(),
    *, workers: int | None = None,
) -> list[RunResult]:
    """Filter ``dataset`` once per value of each setting, the others as in ``config``, the runs in
    parallel worker processes (``slamviz sweep``).

    Parameters
    ----------
    dataset : Dataset
        Parsed data; with truth, each run's final map is scored against it.
    parameters : mapping of str to sequence, optional
        A filter option (``sigma_x`` ... ``sigma_r``, ``pose_sigmas``, ``update``,
        ``init_cross_cov``, ``jacobians``, ``association``, ``gate``, ``new_landmark_gate``) to the
        values it takes: one run per value, one option changed at a time. By default each noise
        sigma at 0.1, 1 and 10 times its value in ``config`` (``--study sigmas``, 15 runs).
    config : FilterConfig
        The settings every run starts from.
    workers : int, optional
        Worker processes (default: one per core).

    Returns
    -------
    list of RunResult
        In the order of ``parameters``: each with its ``run.name`` (``"sigma_r=0.8"``), the
        ``errors`` of its final map (``LandmarkErrors``, None without truth) and its ``steps``
        (each step result with the state after it).

    Raises
    ------
    ConfigError
        An option no study varies, no values for one, or a value its setting refuses (before any
        run starts).

    Notes
    -----
    From a script, call it under ``if __name__ == "__main__":``: each worker process starts by
    importing the script (Python's ``spawn``), and a call at its top level would run again there.
    """
    from slamviz.studies.sweep import check_parameter, plan, run_all, sigma_study

    if parameters is None:
        runs = sigma_study(config.sigmas)
    else:
        for name, values in parameters.items():
            check_parameter(name)
            if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
                raise ConfigError(f"sweep: {name}: expected a list of values, found {shown(values)}")
        runs = plan([(name, list(values)) for name, values in parameters.items()])
    if workers is not None:
        require("sweep: workers", workers, lambda v: is_count(v, 1), "a whole number >= 1")
    for planned in runs:
        planned.config(config)  # a value its setting refuses: a ConfigError here, in this process
    return run_all(dataset, config, runs, workers=workers)


def errors_table(errors: LandmarkErrors) -> str:
    """The evaluation table ``slamviz eval`` prints: each landmark's estimate, truth, Euclidean
    and Mahalanobis distance, then their means.

    Parameters
    ----------
    errors : LandmarkErrors
        A final map's errors (``slamviz.landmark_errors``, a ``sweep`` run's ``errors``).

    Returns
    -------
    str
        One line per landmark and a last line of the means.
    """
    from slamviz.sinks.console import errors_table as table

    return table(errors)


def snapshot(recording: str | os.PathLike[str], output: str | os.PathLike[str], *, view: str | None = None,
             step: int | None = None) -> Path:
    """Render a recording's stored layout (or one of its views) to a PNG with the real Rerun
    viewer, headless (``slamviz snapshot``): a picture where the live viewer can't go, such as a
    saved notebook.

    Parameters
    ----------
    recording : path
        A ``.rrd`` file slamviz wrote (``record(data, save=...)``).
    output : path
        The PNG to write (whole, or not at all).
    view : str, optional
        One view shown alone, by its name or the start of one (``"History"``, ``"P"``, ``"NIS"``).
    step : int, optional
        The step shown (default: the last).

    Returns
    -------
    Path
        ``output``, for ``IPython.display.Image``.

    Raises
    ------
    SlamvizError
        No renderer (the viewer needs a Vulkan driver: on Debian, ``apt-get install libvulkan1
        mesa-vulkan-drivers``), or a file that is not a whole recording.
    """
    from slamviz.sinks.rerun.snapshot import snapshot as shoot

    timeline = None if step is None else "step"
    shoot(Path(recording), Path(output), views=[] if view is None else [view], timeline=timeline, at=step)
    return Path(output)
