"""Read a recording back with ``rerun.chunk.RrdReader``: rows of one entity, ordered by step."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from rerun.chunk import RrdReader


def rows(path: Path, entity: str) -> list[tuple[int | None, dict]]:
    """(step, {component column: value}) for every row logged at ``entity``; step None if static."""
    out = []
    for chunk in RrdReader(str(path)).stream().filter(content=entity):
        batch = chunk.to_record_batch()
        names = batch.schema.names
        steps = batch.column("step").to_pylist() if "step" in names else [None] * chunk.num_rows
        components = [n for n in names if ":" in n]
        for i in range(chunk.num_rows):
            out.append((steps[i], {n: batch.column(n)[i].as_py() for n in components}))
    return sorted(out, key=lambda row: -1 if row[0] is None else row[0])


def latest_at(path: Path, entity: str, step: int, component: str) -> object:
    """What the viewer shows of ``component`` at ``entity`` at ``step``: the value of the last row
    at or before it that has the component (static rows count as before every step)."""
    found = [r[component] for s, r in rows(path, entity) if (s is None or s <= step) and component in r]
    assert found, f"nothing of {component} at {entity} by step {step}"
    return found[-1]


def timeline_values(path: Path, entity: str, timelines: tuple[str, ...]) -> list[tuple]:
    """For every row of ``entity`` that has all of ``timelines`` (static rows have none), its value on each."""
    out = []
    for chunk in RrdReader(str(path)).stream().filter(content=entity):
        batch = chunk.to_record_batch()
        if not set(timelines) <= set(batch.schema.names):
            continue
        out += zip(*(batch.column(name).to_pylist() for name in timelines))
    return out


def entities(path: Path) -> set[str]:
    return {chunk.entity_path for chunk in RrdReader(str(path)).stream()}


def static_entities(path: Path) -> set[str]:
    return {chunk.entity_path for chunk in RrdReader(str(path)).stream().filter(is_static=True)}


def blueprint_views(path: Path) -> dict[str, str]:
    """{view display name: view class} from the blueprint the recording shows (the last sent)."""
    reader = RrdReader(str(path))
    views = {}
    for chunk in reader.stream(store=sent(reader)[-1]):
        batch = chunk.to_record_batch()
        if "ViewBlueprint:class_identifier" in batch.schema.names:
            for i in range(chunk.num_rows):
                name = batch.column("ViewBlueprint:display_name")[i].as_py()
                kind = batch.column("ViewBlueprint:class_identifier")[i].as_py()
                views[name[0] if isinstance(name, list) else name] = kind[0] if isinstance(kind, list) else kind
    return views


def blueprint_stores(path: Path) -> list:
    return sent(RrdReader(str(path)))


def sent(reader: RrdReader) -> list:
    """The recording's blueprints in the order they were sent (the viewer shows the last): by the
    log time of their first row; the reader's own order is not that."""
    def first(store) -> object:
        batches = [chunk.to_record_batch() for chunk in reader.stream(store=store)]
        return min(t for b in batches if "log_time" in b.schema.names for t in b.column("log_time").to_pylist() if t is not None)

    return sorted(reader.blueprints(), key=first)


def view_bounds(path: Path, store: int = -1) -> dict[str, dict]:
    """{view display name: {"x_range": [...], "y_range": [...]}} of the 2D views with bounds in the
    recording's ``store``-th blueprint in the order sent (default: the last, the one shown)."""
    return _view_values(path, store, "VisualBounds2D:")


def plot_ranges(path: Path, store: int = -1) -> dict[str, list[float]]:
    """{plot display name: [low, high]} of the time series views with a set y range, from the
    recording's ``store``-th blueprint in the order sent (default: the last, the one shown)."""
    return _view_values(path, store, "ScalarAxis:range")


def view_contents(path: Path, store: int = -1) -> dict[str, list[str]]:
    """{view display name: its contents query, one line per entity expression} in the recording's
    ``store``-th blueprint sent (default: the last, the one shown)."""
    return _view_values(path, store, "ViewContents:query", whole=True)


def _view_values(path: Path, store: int, component: str, whole: bool = False) -> dict[str, object]:
    """{view display name: the value of its blueprint component whose column starts with
    ``component``}, for the views that set one, in the ``store``-th blueprint sent (``whole``: a
    list value as it is, else its first item)."""
    reader = RrdReader(str(path))
    names, values = {}, {}
    for chunk in reader.stream(store=sent(reader)[store]):
        batch = chunk.to_record_batch()
        view = chunk.entity_path.split("/")[2] if chunk.entity_path.startswith("/view/") else None
        if "ViewBlueprint:display_name" in batch.schema.names:
            name = batch.column("ViewBlueprint:display_name")[0].as_py()
            names[view] = name[0] if isinstance(name, list) else name
        for column in batch.schema.names:
            if column.startswith(component):
                value = batch.column(column)[0].as_py()
                values[view] = value[0] if isinstance(value, list) and not whole else value
    return {names[v]: value for v, value in values.items() if v in names}


def rgba(packed: int) -> tuple[int, int, int, int]:
    """Rerun's packed 0xRRGGBBAA colour as a tuple."""
    return (packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255, packed & 255


def strips(row: dict) -> list[np.ndarray]:
    return [np.array(s, dtype=np.float64) for s in row["LineStrips2D:strips"]]


def tensor(row: dict) -> np.ndarray:
    data = row["Tensor:data"][0]
    return np.array(data["buffer"]).reshape(data["shape"])


def verify(path: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "rerun_cli", "rrd", "verify", str(path)], capture_output=True, text=True
    )
