"""A write-up's figures from any slamviz recording, in one headless viewer session: each view
that holds data (in the layout's order) or each named group of views (a sweep's runs of one
parameter, the pose errors) shown on its own at the main timeline's last time, the heatmaps at
the first time too, and for a --substeps recording the first update's corrections one per panel
(on the substep timeline), each composed into a PNG under a title (Pillow: decoding, laying out
and lettering PNGs is its job)."""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

from slamviz.errors import SlamvizError
from slamviz.sinks.atomic import atomic_paths
from slamviz.sinks.console import Progress
from slamviz.sinks.rerun.documents import update_mode
from slamviz.sinks.rerun.recorder import NAMED
from slamviz.sinks.rerun.snapshot import check_output, make_folder, slug, stem_of
from slamviz.sinks.rerun.viewer import SPACER_SHARE, HeadlessViewer, ViewInfo, read_batches

NOT_FIGURES = {"TextLog", "Tensor"}  # the log is read in the viewer; a tensor's numbers are drawn as heatmaps
NOT_FIGURE_NAMES = {"Narration", "About"}  # per-step prose and the recording's own description
#: What each of play's views shows, for its title (the course write-up's words).
CAPTIONS = {
    "History (all past steps)": "The run: the trajectory and the past steps' covariance ellipses (magenta predicted, "
    "blue updated pose; red new, green updated landmarks)",
    "Current step": "The current step: the pose, what each measurement says of its landmark (a ray, a ring or a "
    "line of sight: see the legend) and the landmark estimates",
    "Scan (around the robot)": "The last scan, in a window that follows the robot: each return, the gates it was "
    "judged against, its pairing (crossed where the truth says it is wrong) and the map around it",
    "P": "The covariance P",
    "Correlation": "The correlations of P",
    "Legend": "What the colours of the world views mean",
    "Evaluation": "The landmarks against the truth",
}
#: Said of the world views only when the recording holds the truth (``TRUTH_ENTITY``).
TRUTH_CLAUSE, TRUTH_ENTITY = "; gold crosses the truth", "/world/landmarks/truth"
BACKGROUND, INK = (13, 13, 13), (235, 235, 235)
COLUMNS = 3
SPECK = 3  # pixels a row or column needs to count as content when a panel is trimmed
FIGURE_WINDOW, FIGURE_ZOOM = (1400, 900), 6  # a view of about 1400 x 750 with the viewer's text at 1.7x
MARGIN = 16  # pixels of background kept round a panel's content
TEXT_TOP, TEXT_ROW, MAX_HEIGHT = 220, 40, 6000  # a document's height: its heading, a line (zoomed), at most


#: A --substeps recording's corrections drawn one by one (``updates_corrections``): at most this many.
SUBSTEP_PANELS = 6


def substeps_title(run: tuple[int, ...], first: bool) -> str:
    """The substeps figure's title for its update's corrections ``run`` (the first of
    ``updates_corrections`` with two or more; ``first``: the run's first update too), of which it
    shows the first SUBSTEP_PANELS."""
    which = "The first update" if first else "The first update with two corrections or more"
    shown = min(len(run), SUBSTEP_PANELS)
    part = f" (the first {shown} of its {len(run)})" if shown < len(run) else ""
    return (f"{which}, one sequential correction at a time{part}: after each, the pose, the rays to the points "
            "corrected so far and the landmarks")


@dataclass(frozen=True)
class Figure:
    """One PNG: its file stem, title, the views shown together and when: "first" or "last" on the
    main timeline, or the ``substeps`` of the substep timeline, one panel each."""

    stem: str
    title: str
    views: tuple[ViewInfo, ...]
    when: str = "last"
    substeps: tuple[int, ...] = ()


def layout(blueprint: dict, views: list[ViewInfo]) -> list[tuple[str | None, list[ViewInfo]]]:
    """The layout's views in order, depth first from the root: (a named container's name, its
    views) for a container with a name that holds views alone, (None, [view]) for each other."""
    by_id = {v.view_id: v for v in views}
    root = blueprint.get("/viewport", {}).get("ViewportBlueprint", {}).get("root_container")
    out: list[tuple[str | None, list[ViewInfo]]] = []

    def visit(path: str) -> None:
        path = "/" + path.lstrip("/")  # a container's contents name their paths with or without the root slash
        if path.startswith("/view/"):
            if path[6:] in by_id:
                out.append((None, [by_id[path[6:]]]))
            return
        container = blueprint.get(path, {}).get("ContainerBlueprint", {})
        contents = container.get("contents", [])
        contents = [contents] if isinstance(contents, str) else contents  # the viewer gives one child as itself
        name = container.get("display_name")
        views = [c.lstrip("/")[5:] for c in contents if c.lstrip("/").startswith("view/")]
        if name and contents and len(views) == len(contents):
            out.append((name, [by_id[v] for v in views if v in by_id]))
            return
        for child in contents:
            visit(child)

    if root:
        visit(f"/container/{root}")
    return out


#: The world views whose titles say the run's update mode (``plan``).
SCAN_VIEW = "Scan (around the robot)"
WORLD_VIEWS = ("History (all past steps)", "Current step", SCAN_VIEW)
#: Said in History's title where the layout has a Scan view: at a map's scale the pairings are a
#: few pixels wide and History cannot show them.
SCAN_POINTER = ": the pairings of each scan, a few pixels wide here, are drawn in {}.png"
#: Said in the world views' titles where the map has more landmarks than are named (recorder.NAMED).
FEW_NAMES = "; names only for the landmarks the last update observed, of a map of {}"


def plan(groups: list[tuple[str | None, list[ViewInfo]]], has_data, truth: bool = False,
         mode: str | None = None, landmarks: int = 0) -> list[Figure]:
    """The figures: each group with data, a heatmap at the first time and the last; ``truth``:
    the recording holds the true landmarks, which the History title then names; ``mode``: the
    run's update mode (its description's), which the world views' titles say; ``landmarks``:
    the estimates the last step draws, past NAMED of which the world views name only some."""
    figures = []
    scans = [v for _, group in groups for v in group if v.name == SCAN_VIEW]
    for name, views in groups:
        views = [v for v in views if v.kind not in NOT_FIGURES and v.name not in NOT_FIGURE_NAMES and has_data(v)]
        if not views:
            continue
        if name is not None:
            figures.append(Figure(slug(name), name, tuple(views)))
            continue
        view = views[0]
        title = CAPTIONS.get(view.name, view.name)
        if truth and view.name.startswith("History"):
            title = title[:-1] + TRUTH_CLAUSE + ")"
        if mode and view.name in WORLD_VIEWS:
            title = title.replace(":", f" ({mode} update):", 1)
        if view.name.startswith("History") and scans:
            title += SCAN_POINTER.format(stem_of(scans[0]))
        if landmarks > NAMED and view.name in WORLD_VIEWS[:2]:
            title += FEW_NAMES.format(landmarks)
        stem = stem_of(view)
        if view.origin.startswith("/heatmaps/"):
            figures.append(Figure(f"{stem}-initial", f"{title}, initial", (view,), "first"))
            figures.append(Figure(f"{stem}-final", f"{title}, final", (view,)))
        else:
            figures.append(Figure(stem, title, (view,)))
    return figures


def figures(recording: Path, folder: Path, progress: Progress | None = None) -> list[str]:
    """Every figure of ``recording`` into ``folder`` (made if need be), all written once all are
    made; returns a line per file. The documents are shot in a second viewer whose window is as
    tall as the longest of them needs (a table of 150 landmarks is not cut at the 20th).
    ``progress`` counts the figures as they are shot."""
    progress = progress or Progress(stream=io.StringIO())  # not a terminal: nothing drawn
    if folder.exists() and not folder.is_dir():
        raise SlamvizError(f"{folder}: figures are written to a folder, and this is a file")
    check_output(folder, recording)
    with HeadlessViewer(recording, window=FIGURE_WINDOW, zoom=FIGURE_ZOOM) as viewer:
        entities = viewer.entity_paths()

        def has_data(view: ViewInfo) -> bool:
            origin = view.origin.rstrip("/") + "/"
            return any((e + "/").startswith(origin) for e in entities)

        truth = any(e == TRUTH_ENTITY or e.startswith(TRUTH_ENTITY + "/") for e in entities)
        todo = plan(layout(viewer.blueprint, viewer.views), has_data, truth, update_mode(document(recording, "/description")),
                    estimates_at_end(recording))
        if not todo:
            raise SlamvizError(f"{recording}: the recording has no views with data to make figures of")
        current = [v for v in viewer.views if v.name == "Current step"]
        runs = updates_corrections(recording) if "substep" in viewer.timelines and current else []
        if (run := next((r for r in runs if len(r) >= 2), None)) is not None:
            todo.append(Figure("current-step-substeps", substeps_title(run, run is runs[0]), tuple(current), "substeps",
                               run[:SUBSTEP_PANELS]))
        timeline = viewer.main_timeline
        first, last = viewer.timelines[timeline]
        texts = [f for f in todo if all(v.kind == "TextDocument" for v in f.views)]
        progress.total = len(todo)
        made = {f: shot(viewer, f, timeline, first, last, progress) for f in todo if f not in texts}
    if texts:
        lines = max(document_lines(recording, v.origin) for f in texts for v in f.views)
        window = (FIGURE_WINDOW[0], max(FIGURE_WINDOW[1], min(MAX_HEIGHT, int((TEXT_TOP + TEXT_ROW * lines) / (1 - SPACER_SHARE)))))
        with HeadlessViewer(recording, window=window, zoom=FIGURE_ZOOM, read=True) as tall:
            made |= {f: shot(tall, f, timeline, first, last, progress) for f in texts}
    made = [(f, *made[f]) for f in todo]
    make_folder(folder)
    targets = [folder / f"{figure.stem}.png" for figure, _, _ in made]
    with atomic_paths(targets) as temporaries:
        for (_, _, png), tmp in zip(made, temporaries):
            tmp.write_bytes(png)
    return [f"{target} ({figure.title.split(':')[0]}, {at})" for target, (figure, at, _) in zip(targets, made)]


def shot(viewer: HeadlessViewer, figure: Figure, timeline: str, first: int, last: int,
         progress: Progress) -> tuple[str, bytes]:
    """(the time shown, as "step 58", the figure's PNG)."""
    if figure.when == "substeps":
        panels = [viewer.shoot(list(figure.views), "substep", at)[0] for at in figure.substeps]
        shown = f"substeps {figure.substeps[0]}-{figure.substeps[-1]}"
        progress.update()
        return shown, compose(panels, [f"substep {at}" for at in figure.substeps], f"{figure.title}. {shown.capitalize()}.")
    at = first if figure.when == "first" else last
    panels = viewer.shoot(list(figure.views), timeline, at)
    captions = [v.name for v in figure.views] if len(figure.views) > 1 else []
    progress.update()
    return f"{timeline} {at}", compose(panels, captions, f"{figure.title}. {timeline.capitalize()} {at}.")


def estimates_at_end(recording: Path) -> int:
    """How many landmark estimates the recording's last step draws (0 where it draws none)."""
    last, size = -1, 0
    for batch in read_batches(recording, "/world/landmarks/estimates"):
        if "step" in batch.schema.names and "Points2D:positions" in batch.schema.names:
            sizes = batch.column("Points2D:positions").value_lengths().to_pylist()
            for step, n in zip(batch.column("step").to_pylist(), sizes):
                if step is not None and step >= last:
                    last, size = step, n or 0
    return size


def updates_corrections(recording: Path) -> list[tuple[int, ...]]:
    """The substeps of each update's corrections, in order (play --substeps): each correction's
    narration has a row on the substep timeline alone, and the last one's tick carries its
    update's own row too (with a step), which ends the update; a predict's tick, never a
    correction's, parts two updates as well."""
    alone: set[int] = set()
    ends: set[int] = set()
    for batch in read_batches(recording, "/narration"):
        if "substep" in batch.schema.names:
            steps = batch.column("step").to_pylist() if "step" in batch.schema.names else None
            for i, tick in enumerate(batch.column("substep").to_pylist()):
                (alone if not steps or steps[i] is None else ends).add(tick)
    return runs(sorted(alone), ends)


def runs(ticks: list[int], ends: set[int]) -> list[tuple[int, ...]]:
    """``ticks`` (sorted) cut into runs of consecutive ticks, each run also ending at a tick of ``ends``."""
    out: list[list[int]] = []
    for tick in ticks:
        if out and tick == out[-1][-1] + 1 and out[-1][-1] not in ends:
            out[-1].append(tick)
        else:
            out.append([tick])
    return [tuple(run) for run in out]


def document_lines(recording: Path, origin: str) -> int:
    """The most lines any TextDocument at ``origin`` holds in the recording."""
    return max((text.count("\n") + 1 for text in documents(recording, origin)), default=0)


def document(recording: Path, origin: str) -> str:
    """The last TextDocument at ``origin`` ("" where there is none)."""
    return ([""] + documents(recording, origin))[-1]


def documents(recording: Path, origin: str) -> list[str]:
    """Every TextDocument's text at ``origin``, in the recording's order."""
    out: list[str] = []
    for batch in read_batches(recording, origin):
        if "TextDocument:text" in batch.schema.names:
            out += [t for texts in batch.column("TextDocument:text").to_pylist() for t in (texts or [""])]
    return out


def compose(panels: list[bytes], captions: list[str], title: str) -> bytes:
    """The panels (PNGs) in rows of up to COLUMNS, each under its caption, all under ``title``."""
    from PIL import Image, ImageDraw, ImageFont

    images = _trimmed([Image.open(io.BytesIO(p)).convert("RGB") for p in panels])
    width, height = max(i.width for i in images), max(i.height for i in images)
    columns = min(COLUMNS, len(images))
    rows = -(-len(images) // columns)
    size = max(22, min(48, columns * width // 45))
    font, small = ImageFont.load_default(size=size), ImageFont.load_default(size=int(size * 0.8))
    caption = int(size * 1.4) if captions else 0
    lines = _wrapped(title, font, columns * width - size)
    top = int(size * 1.3) * len(lines) + size // 2
    sheet = Image.new("RGB", (columns * width, top + rows * (caption + height)), BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    for k, line in enumerate(lines):
        draw.text((size // 2, size // 4 + k * int(size * 1.3)), line, fill=INK, font=font)
    for k, image in enumerate(images):
        x, y = (k % columns) * width, top + (k // columns) * (caption + height)
        if captions:
            draw.text((x + size // 2, y + size // 4), captions[k], fill=INK, font=small)
        sheet.paste(image, (x, y + caption))
    out = io.BytesIO()
    sheet.save(out, format="PNG", optimize=True)
    return out.getvalue()


def _trimmed(images: list) -> list:
    """The panels cropped to their content and a margin: all by one box, the union of their
    content boxes, so that panels of one figure keep a common frame (a sweep's grids line up).
    Content: the rows and columns with at least ``SPECK`` pixels that differ from the background at
    the corner, so that a stray pixel of the viewer's (one sits at the bottom left) does not keep a
    blank third of the panel."""
    boxes = [box for box in map(_content_box, images) if box is not None]
    if not boxes:
        return images
    left, top = min(b[0] for b in boxes), min(b[1] for b in boxes)
    right, bottom = max(b[2] for b in boxes), max(b[3] for b in boxes)
    return [image.crop((max(0, left - MARGIN), max(0, top - MARGIN), min(image.width, right + MARGIN),
                        min(image.height, bottom + MARGIN))) for image in images]


def _content_box(image) -> tuple[int, int, int, int] | None:
    """(left, top, right, bottom) of ``image``'s content (``_trimmed``), None for a blank one."""
    import numpy as np

    pixels = np.asarray(image, dtype=np.int16)
    differs = np.abs(pixels - pixels[0, 0]).sum(axis=2) > 12
    columns, rows = np.flatnonzero(differs.sum(axis=0) >= SPECK), np.flatnonzero(differs.sum(axis=1) >= SPECK)
    if len(columns) == 0 or len(rows) == 0:
        return None
    return int(columns[0]), int(rows[0]), int(columns[-1]) + 1, int(rows[-1]) + 1


def _wrapped(text: str, font, width: int) -> list[str]:
    """``text`` in lines of at most ``width`` pixels in ``font``."""
    lines, line = [], ""
    for word in text.split():
        candidate = f"{line} {word}".strip()
        if line and font.getlength(candidate) > width:
            lines.append(line)
            line = word
        else:
            line = candidate
    return [*lines, line]
