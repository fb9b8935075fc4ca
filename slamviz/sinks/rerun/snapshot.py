"""Render a recording with the real Rerun viewer, headless, to PNGs: the stored layout or any of
its views, at a time of any timeline (figures for a write-up)."""

from __future__ import annotations

import re
from pathlib import Path

from slamviz.errors import SlamvizError
from slamviz.sinks.atomic import atomic_paths
from slamviz.sinks.rerun.viewer import HeadlessViewer, ViewInfo, pick_view


def slug(name: str) -> str:
    """A file name's stem for a view's name: "History (all past steps)" -> "history-all-past-steps"."""
    return re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-") or "view"


def stem_of(view: ViewInfo) -> str:
    """A view's file stem: the last part of its entity origin (pose-sigma, nis, p, evaluation), or
    its name for a view of the whole world (history-all-past-steps)."""
    last = view.origin.strip("/").split("/")[-1]
    return slug(last) if last else slug(view.name)


def snapshot(recording: Path, output: Path, *, views: list[str], timeline: str | None, at: int | None) -> list[str]:
    """Save the stored layout (no ``views``), one view to ``output``, or several, each to
    ``output/<stem>.png``, at ``at`` on ``timeline`` (default: the main timeline's last time).
    Returns what was written, one line each."""
    with HeadlessViewer(recording) as viewer:
        timeline, at = viewer.time_on(timeline, at)
        chosen = [pick_view(viewer.views, name) for name in views]
        if len(chosen) > 1:
            if output.exists() and not output.is_dir():
                raise SlamvizError(f"{output}: several --view's are written to a folder, and this is a file")
            output.mkdir(parents=True, exist_ok=True)
            targets = [output / f"{stem_of(v)}.png" for v in chosen]
            if len(set(targets)) < len(targets):
                raise SlamvizError("--view: two of the views would be written to the same file; name each once")
        else:
            targets = [output]
        shots = [viewer.shoot([v], timeline, at)[0] for v in chosen] or viewer.shoot(None, timeline, at)
    with atomic_paths(targets) as temporaries:
        for shot, tmp, target in zip(shots, temporaries, targets):
            if not shot:
                raise SlamvizError(f"{target}: the viewer returned an empty screenshot")
            tmp.write_bytes(shot)
    what = [v.name for v in chosen] or ["the whole layout"]
    return [f"{target} ({name}, {timeline} {at})" for target, name in zip(targets, what)]
