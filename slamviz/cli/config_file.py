"""``play --config FILE.toml``: the filter's noise sigmas and update mode in a small file, read
again at each save under ``play --watch``. What the file names replaces the flag; the flags (or
their defaults) set the rest. For example::

    # sigmas.toml
    sigma_x = 0.25      # motion noise along the heading (m)
    sigma_r = 0.08      # sensor range noise (m)
    update = "batch"
"""

from __future__ import annotations

import argparse
import re
import tomllib
from dataclasses import fields

from slamviz.core.checks import is_positive, is_sigma, shown
from slamviz.core.filters import UPDATE_MODES
from slamviz.core.models.course import Sigmas
from slamviz.dataset.text import read_lines
from slamviz.errors import DataError

SIGMAS = tuple(f.name for f in fields(Sigmas))
KEYS = (*SIGMAS, "update")
TOML_WHERE = re.compile(r"\s*\(at line (\d+), column \d+\)$")  # how tomllib's errors end


def read_config(path: str) -> dict[str, float | str]:
    """The settings of ``path``, each checked as its flag is; a ``DataError`` naming the line otherwise."""
    text = "\n".join(read_lines(path))  # a regular text file of a sane size, or a DataError saying what it is
    try:
        table = tomllib.loads(text)
    except RecursionError:  # tomllib recurses into nested arrays and tables: a few thousand deep is a stack
        raise DataError(path, None, "not TOML slamviz reads: its arrays or tables nest too deeply") from None
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        where = TOML_WHERE.search(message)
        raise DataError(path, int(where[1]) if where else None, f"not TOML: {TOML_WHERE.sub('', message)}") from None
    for key, value in table.items():
        line = _line_of(text, key)
        if key not in KEYS:
            raise DataError(path, line, f"unknown setting {key!r}: expected {', '.join(KEYS)}")
        if key == "update" and value not in UPDATE_MODES:
            raise DataError(path, line, f"update = {value!r}: expected one of {', '.join(map(repr, UPDATE_MODES))}")
        if key in SIGMAS and not (is_positive(value) and is_sigma(value)):
            raise DataError(path, line, f"{key} = {shown(value)}: expected a positive number whose square a double holds")
    return {key: float(value) if key in SIGMAS else value for key, value in table.items()}


def _line_of(text: str, key: str) -> int | None:
    """The line that sets ``key`` at the top level."""
    setting = re.compile(rf"^\s*[\"']?{re.escape(key)}[\"']?\s*=")
    return next((n for n, line in enumerate(text.splitlines(), start=1) if setting.match(line)), None)


def with_config(args: argparse.Namespace) -> argparse.Namespace:
    """``args`` with ``--config``'s settings in place of the flags they name."""
    if not getattr(args, "config", None):
        return args
    return argparse.Namespace(**{**vars(args), **read_config(args.config)})
