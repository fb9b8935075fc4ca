"""Render a recording with the real Rerun viewer, headless, to PNGs: the stored layout or any of
its views, at a time of any timeline (figures for a write-up)."""

from __future__ import annotations

import os
import re
from pathlib import Path

from slamviz.errors import SlamvizError
from slamviz.sinks.atomic import atomic_paths, cannot_write
from slamviz.sinks.rerun.viewer import HeadlessViewer, ViewInfo, pick_view


def slug(name: str) -> str:
    """A file name's stem for a view's name: "History (all past steps)" -> "history-all-past-steps"."""
    return re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-") or "view"


def stem_of(view: ViewInfo) -> str:
    """A view's file stem: the last part of its entity origin (pose-sigma, nis, p, evaluation), or
    its name for a view of the whole world (history-all-past-steps)."""
    last = view.origin.strip("/").split("/")[-1]
    return slug(last) if last else slug(view.name)


def stems_of(views: list[ViewInfo]) -> list[str]:
    """Each view's file stem; where two would share one (P's heatmap and its values both show P),
    each of those by its name (p, p-values)."""
    stems = [stem_of(v) for v in views]
    named = [slug(v.name) if stems.count(stem) > 1 else stem for v, stem in zip(views, stems)]
    if len(set(named)) < len(named):
        raise SlamvizError("--view: two of the views have the same name; they cannot both be written to the folder")
    return named


def check_output(output: Path, recording: Path) -> None:
    """Before any viewer starts: ``output`` is not the recording itself, and its folder (or the
    nearest one that exists) can be written."""
    if output.exists() and output.resolve() == recording.resolve():
        raise SlamvizError(f"{output}: that is the recording being rendered; write the picture elsewhere")
    folder = next(p for p in (output.absolute(), *output.absolute().parents) if p.exists())
    if folder != output.absolute() and not folder.is_dir():
        raise cannot_write(output, f"{folder} is a file, not a folder")
    if folder.is_dir() and not os.access(folder, os.W_OK | os.X_OK):
        raise cannot_write(output, "permission denied")


def make_folder(folder: Path) -> None:
    """``folder`` and its parents, or the one-line error of a folder that cannot be made."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise cannot_write(folder, exc) from None


def snapshot(recording: Path, output: Path, *, views: list[str], timeline: str | None, at: int | None) -> list[str]:
    """Save the stored layout (no ``views``), one view to ``output``, or several, each to
    ``output/<stem>.png``, at ``at`` on ``timeline`` (default: the main timeline's last time).
    Returns what was written, one line each."""
    several = len(views) > 1
    if several and output.exists() and not output.is_dir():
        raise SlamvizError(f"{output}: several --view's are written to a folder, and this is a file")
    check_output(output, recording)
    with HeadlessViewer(recording) as viewer:
        timeline, at = viewer.time_on(timeline, at)
        chosen = [pick_view(viewer.views, name) for name in views]
        if len({v.view_id for v in chosen}) < len(chosen):
            raise SlamvizError("--view: two of the names give the same view; name each once")
        targets = [output / f"{stem}.png" for stem in stems_of(chosen)] if several else [output]
        shots = [viewer.shoot([v], timeline, at)[0] for v in chosen] or viewer.shoot(None, timeline, at)
    if several:
        make_folder(output)
    with atomic_paths(targets) as temporaries:
        for shot, tmp, target in zip(shots, temporaries, targets):
            if not shot:
                raise SlamvizError(f"{target}: the viewer returned an empty screenshot")
            tmp.write_bytes(shot)
    what = [v.name for v in chosen] or ["the whole layout"]
    return [f"{target} ({name}, {timeline} {at})" for target, name in zip(targets, what)]
