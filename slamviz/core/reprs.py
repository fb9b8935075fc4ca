"""Short reprs: what a value is, in one line, whatever the size of the data behind it.

A notebook shows a cell's value by its repr; the dataclasses' own would print every record, every
array and every default. Settings show the fields that differ from their defaults (``changed``),
data and filters count what they hold.
"""

from __future__ import annotations

from dataclasses import MISSING, fields

IDS_SHOWN = 8  # landmark ids a repr lists before it cuts the middle
PATH_SHOWN = 48  # a path's characters a repr shows (the end, where the name is)


def changed(settings: object) -> str:
    """``Name(field=value, ...)`` with the fields of the dataclass ``settings`` that differ from
    their defaults: ``FilterConfig()`` for the defaults, and it evaluates back to an equal value."""
    parts = [f"{f.name}={getattr(settings, f.name)!r}" for f in fields(settings)
             if f.init and not _is_default(getattr(settings, f.name), f.default)]
    return f"{type(settings).__name__}({', '.join(parts)})"


def _is_default(value: object, default: object) -> bool:
    """Whether ``value`` is ``default`` (False where there is none, or the two don't compare:
    an array given for a tuple)."""
    if default is MISSING:
        return False
    try:
        return bool(value == default)
    except (TypeError, ValueError):
        return False


def ids_text(ids: tuple[int, ...] | list[int]) -> str:
    """``ids`` as a tuple, its middle cut beyond ``IDS_SHOWN``: ``(0, 1, 2, 3, 4, 5, ..., 199: 200 ids)``."""
    if len(ids) <= IDS_SHOWN:
        return repr(tuple(ids))
    head = ", ".join(map(str, ids[: IDS_SHOWN - 2]))
    return f"({head}, ..., {ids[-1]}: {len(ids)} ids)"


def path_text(path: str) -> str:
    """``path`` quoted, its start cut beyond ``PATH_SHOWN`` characters (the file's name kept)."""
    text = str(path)
    return repr(text) if len(text) <= PATH_SHOWN else repr("..." + text[3 - PATH_SHOWN:])


def numbers_text(values) -> str:
    """A few numbers, 4 significant digits each: ``(2.897, -0.02996, 0.0267)``."""
    return "(" + ", ".join(f"{float(v):.4g}" for v in values) + ")"
