"""``slamviz.explore(data)``: the filter's knobs as notebook sliders over the inline Rerun viewer.

A slider for each noise sigma (log scale, two decades either side of its start), the update mode,
and the step shown. Each change of a sigma or the mode runs the filter again, as a new recording
in the same viewer (the viewer's recording list keeps the earlier ones to flip back to), and
the evaluation table below follows; the step slider moves the viewer's time cursor.

The viewer's code is inlined into the notebook (``RERUN_NOTEBOOK_ASSET=inline``) unless that
variable says otherwise before Rerun's notebook package is first imported: an offline class
machine cannot fetch it from app.rerun.io, Rerun's default.
"""

from __future__ import annotations

import contextlib
import dataclasses
import html
import io
import math
import os
import time
import uuid

from slamviz.core.filters import UPDATE_MODES, FilterConfig
from slamviz.core.models.course import Sigmas
from slamviz.core.records import Dataset
from slamviz.errors import SlamvizError

DECADES = 2.0  # each sigma's slider spans this many decades either side of its start
HEIGHT = 620  # the viewer's height in pixels; its width is the cell's


class Explorer:
    """The sliders, the viewer and the table of ``explore``; displayed by Jupyter when it is a cell's
    value. ``sliders``, ``update`` and ``step`` are the ipywidgets, ``config`` the last run's settings."""

    def __init__(self, dataset: Dataset, config: FilterConfig, height: int) -> None:
        os.environ.setdefault("RERUN_NOTEBOOK_ASSET", "inline")
        try:
            import ipywidgets as widgets
            with contextlib.redirect_stdout(io.StringIO()):  # it prints that it inlines the viewer
                from rerun.notebook import Viewer
        except ImportError as exc:
            raise SlamvizError(f"slamviz.explore needs the notebook extra ({exc.name} is missing): "
                               "pip install 'rerun-sdk[notebook]==0.41.*'") from None
        if not dataset.truth or not dataset.truth.landmarks:
            raise SlamvizError(f"slamviz.explore: {dataset.path} has no ground truth to evaluate against: "
                               "load it with truth=...")
        self.dataset, self.config, self.runs = dataset, config, 0
        self._last: tuple[str, object] | None = None  # the previous run's settings and landmark errors
        slider = dict(base=10, step=0.01, continuous_update=False, readout_format=".3g",
                      style={"description_width": "88px"}, layout={"width": "330px"})
        start = config.sigmas.as_dict()
        self.sliders = {
            name: widgets.FloatLogSlider(value=v, min=math.log10(v) - DECADES, max=math.log10(v) + DECADES,
                                         description=name, **slider)
            for name, v in start.items()
        }
        self.update = widgets.ToggleButtons(options=UPDATE_MODES, value=config.update, description="update",
                                            style={"description_width": "88px", "button_width": "100px"})
        self.step = widgets.IntSlider(value=len(dataset.records), min=0, max=len(dataset.records), description="step",
                                      style={"description_width": "88px"}, layout={"width": "95%", "max_width": "680px"})
        self.status = widgets.HTML()
        self.table = widgets.HTML()
        self.viewer = Viewer(width="auto", height=height)
        self.controls = widgets.VBox([
            widgets.GridBox(list(self.sliders.values()), layout={"grid_template_columns": "repeat(auto-fill, 340px)"}),
            widgets.HBox([self.update, self.status]), self.step,
        ])
        for control in (*self.sliders.values(), self.update):
            control.observe(lambda _: self.rerun(), names="value")
        self.step.observe(lambda change: self._show_step(change["new"]), names="value")
        self.rerun()

    def rerun(self) -> None:
        """Run the filter with the sliders' settings into a new recording, shown at the step slider's step."""
        from slamviz.sinks.console import errors_table
        from slamviz.sinks.rerun.blueprint import play_blueprint
        from slamviz.sinks.rerun.output import new_stream
        from slamviz.sinks.rerun.record import record_run

        began = time.perf_counter()
        sigmas = Sigmas(**{name: s.value for name, s in self.sliders.items()})
        config = dataclasses.replace(self.config, sigmas=sigmas, update=self.update.value)
        recording_id = str(uuid.uuid4())
        rec = new_stream(recording_id)
        self.runs += 1
        rec.send_recording_name(f"run {self.runs}: " + ", ".join(f"{n}={v:.3g}" for n, v in sigmas.as_dict().items()))
        self.viewer.add_recording(rec)  # the layout comes with the run's end: one per run (each costs threads)
        errors = record_run(rec, self.dataset, config,
                            refit=lambda bounds, tops: play_blueprint(self.dataset, config, bounds=bounds, tops=tops,
                                                                      compact=True))
        rec.flush()
        self.viewer.set_active_recording(recording_id=recording_id)
        self._show_step(self.step.value)
        self.config = config
        settings = f"update {config.update}; " + ", ".join(f"{n}={v:g}" for n, v in sigmas.as_dict().items())
        text = f"{settings}\n{errors_table(errors)}\n{_against(self._last, errors)}"
        self._last = settings, errors
        self.table.value = (f"<pre class='slamviz-evaluation' style='white-space: pre; overflow-x: auto'>"
                            f"{html.escape(text)}</pre>")
        self.status.value = f"<span class='slamviz-status'>run {self.runs}: {time.perf_counter() - began:.2f} s</span>"

    def _show_step(self, step: int) -> None:
        self.viewer.set_time_ctrl(sequence=step, timeline="step")

    def _ipython_display_(self) -> None:
        from IPython.display import display

        display(self.controls)
        self.viewer.display()
        display(self.table)


def _against(last: tuple[str, object] | None, errors) -> str:
    """The run's mean errors beside the previous run's: what the change did to the map."""
    if last is None:
        return "(the final map, at the last step; change a slider to compare)"
    settings, before = last
    return (f"the final map; the run before ({settings}): mean euclidean {before.mean_euclidean:.4f} → "
            f"{errors.mean_euclidean:.4f}, mean mahalanobis {before.mean_mahalanobis:.4f} → {errors.mean_mahalanobis:.4f}")


def explore(dataset: Dataset, config: FilterConfig = FilterConfig(), *, height: int = HEIGHT) -> Explorer:
    """Sliders for each noise sigma (log scale) and the update mode, and a step slider, over the
    inline Rerun viewer and the evaluation table; each change runs the filter again (the course's
    data takes a fraction of a second).

    Parameters
    ----------
    dataset : Dataset
        Parsed data with ground-truth landmarks (``slamviz.load(path, truth=...)``).
    config : FilterConfig
        Where the sliders start; its other settings are kept.
    height : int
        The viewer's height in pixels (its width is the notebook cell's).

    Returns
    -------
    Explorer
        Shown when it is a cell's value; its ``sliders``, ``update`` and ``step`` are ipywidgets.
    """
    return Explorer(dataset, config, height)
