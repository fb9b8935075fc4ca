"""The Python API's two verbs: ``run`` a filter over a dataset, ``record`` a run for Rerun."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from typing import TYPE_CHECKING

from slamviz.core.filters import Filter, FilterConfig, filter_for
from slamviz.core.records import Dataset
from slamviz.core.run import run_steps
from slamviz.core.steps import Step

if TYPE_CHECKING:
    import rerun as rr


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
        Stop cleanly between steps on SIGTERM or Ctrl-C (installs handlers for the run's time).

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

    blueprint = play_blueprint(dataset, config)
    with contextlib.ExitStack() as stack:
        stop = [stack.enter_context(StopRequests())] if handle_signals else []
        if save is None:
            rec = new_stream()
            rec.send_blueprint(blueprint)
        else:
            rec = stack.enter_context(recording_file(save, blueprint))
        record_run(rec, dataset, config, ellipse_sigma=ellipse_sigma, substeps=substeps, sinks=stop)
    return rec
