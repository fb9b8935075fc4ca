"""What the filters built for scale show: the compressed form's region and global updates, the
landmarks forgotten, and what a step costs.

Entities (under the recorder's prefix): ``world/region`` (the region's circle, at each global
update), ``world/landmarks/outside_region`` (B's landmarks, dim, as of that update; the compressed form's
``world/landmarks/estimates`` holds A's alone),
``world/landmarks/forgotten`` (where each forgotten landmark was: a hollow grey ring, its name and step on hover), ``metrics/scale/state_size``
(entries of x), ``metrics/scale/step_ms`` (the filter's time for the step) and
``metrics/scale/global_update_s`` (each global update's cost).
"""

from __future__ import annotations

import time

import numpy as np
import rerun as rr

from slamviz.core.filters import Forgets, Regional, capability
from slamviz.core.numerics import ellipse_points
from slamviz.core.steps import State, Step, state_size
from slamviz.sinks.rerun import style


class ScaleView:
    """Follows a run's steps for the recorder: logs the entities above and says in words what
    happened (``events``), for the narration and the log."""

    def __init__(self) -> None:
        self._updates = 0  # global updates logged so far
        self._last = time.perf_counter()

    def log(self, recorder, index: int, step: Step, state: State) -> list[str]:
        """Step ``index``'s entities; returns the sentences that say what happened at it."""
        events = []
        step_ms = 1000 * (time.perf_counter() - self._last)
        recorder.scalar("metrics/scale/state_size", state_size(state))
        recorder.scalar("metrics/scale/step_ms", step_ms)
        regional = capability(state, Regional)
        updates = None if regional is None else regional.updates
        if updates is not None and len(updates) > self._updates:
            for update in updates[self._updates :]:
                recorder.scalar("metrics/scale/global_update_s", update.seconds)
                events.append(
                    f"Global update ({update.reason}): B brought up to date in {1000 * update.seconds:.1f} ms; "
                    f"A now holds {update.a_landmarks} landmarks, B {update.b_landmarks}."
                )
            self._updates = len(updates)
            self._log_region(recorder, regional)
        if gone := getattr(step, "forgotten", ()):
            forgotten = capability(state, Forgets).forgotten
            where = np.array([forgotten[j] for j in gone])
            labels = [f"L{j}, forgotten at step {index}" for j in gone]  # shown on hover, not a carpet
            recorder.log("world/landmarks/forgotten", rr.Points2D(where, colors=style.FORGOTTEN, radii=style.POINT,
                                                                   labels=labels, show_labels=False))
            recorder.log("world/landmarks/forgotten/hole", rr.Points2D(where, colors=style.BACKGROUND, radii=style.HOLE,
                                                                        draw_order=style.POINT_ORDER + 1))  # above the ring: hollow
            events.append(
                f"Forgotten (marginalised out, their rows and columns of P deleted): {len(gone)} landmarks, "
                f"{', '.join(f'L{j}' for j in gone[:8])}{' ...' if len(gone) > 8 else ''}; seen again, each is a new one."
            )
        self._last = time.perf_counter()
        return events

    def estimates(self, state: State) -> tuple[tuple[int, ...], np.ndarray]:
        """The landmarks whose estimates are drawn at every step, and their means: the region's
        (A) in the compressed form, where B's are drawn dim at each global update (x_B moves by
        P_AB0^T theta between them, a small shift of thousands of points), else all."""
        regional = capability(state, Regional)
        if regional is None:
            return state.landmark_ids, state.landmark_means()
        return regional.a_ids, regional.a_means()

    def _log_region(self, recorder, state: State) -> None:
        """The region's circle and B's landmarks (dim), as the global update left them."""
        circle = ellipse_points(state.centre, np.eye(2) * state.region.radius**2, 1.0)
        recorder.log("world/region", rr.LineStrips2D(circle[None], colors=style.REGION, radii=style.THIN))
        b = set(state.b_ids)
        means = state.landmark_means()
        outside = means[[j in b for j in state.landmark_ids]] if b else np.zeros((0, 2))
        recorder.log("world/landmarks/outside_region", rr.Points2D(outside, colors=style.DIM, radii=style.POINT))
