"""The value types of the command line (argparse ``type=``): each reads one text, or says in one
line what it expected. Nothing here imports the filter, so any command can use them cheaply. The
rules shared with the settings' constructors are ``core.checks``' predicates, stated once there."""

from __future__ import annotations

import argparse
import ipaddress
import shutil
from collections.abc import Callable
from pathlib import Path

from slamviz.core.checks import is_count, is_nonnegative, is_open_probability, is_positive


def _parsed(text: str, kind: type, ok: Callable[[float], bool], wanted: str) -> float:
    """``text`` read as ``kind`` (int or float), an argparse error unless ``ok`` holds for it. As in
    the data formats, ASCII digits only: Python's int and float also take ``1_000``, ``' 1'`` and
    Arabic-Indic or fullwidth digits."""
    try:
        if not text.isascii() or "_" in text or text != text.strip():
            raise ValueError(text)
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {'a whole number' if kind is int else 'a number'}, found {text!r}") from None
    if not ok(value):
        raise argparse.ArgumentTypeError(f"expected {wanted}, found {text!r}")
    return value


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    return _parsed(text, float, is_positive, "a positive number")


TIMEOUT_S = (0.01, 86400.0)  # a call's time limit: from a hundredth of a second to a day


def timeout_seconds(text: str) -> float:
    """A time limit in seconds, within ``TIMEOUT_S``."""
    low, high = TIMEOUT_S
    return _parsed(text, float, lambda v: low <= v <= high, f"seconds from {low:g} to {high:g}")


def whole_number_to(high: int) -> Callable[[str], int]:
    """The type of a count from 1 to ``high`` (beyond it a run would take hours or gigabytes)."""

    def count(text: str) -> int:
        return _parsed(text, int, lambda v: 1 <= v <= high, f"a whole number from 1 to {high:,}")

    return count


def number_to(high: float) -> Callable[[str], float]:
    """The type of a positive number at most ``high``."""

    def number(text: str) -> float:
        return _parsed(text, float, lambda v: 0 < v <= high, f"a positive number at most {high:g}")

    return number


def nonnegative_float(text: str) -> float:
    """An argparse type: a finite number >= 0."""
    return _parsed(text, float, is_nonnegative, "a finite number >= 0")


def positive_int(text: str) -> int:
    """An argparse type: a whole number >= 1."""
    return _parsed(text, int, lambda v: is_count(v, 1), "a whole number >= 1")


def whole_number(text: str) -> int:
    """An argparse type: a whole number >= 0."""
    return _parsed(text, int, lambda v: is_count(v, 0), "a whole number >= 0")


def probability(text: str) -> float:
    """An argparse type: a number in (0, 1]."""
    value = positive_float(text)
    if value > 1:
        raise argparse.ArgumentTypeError(f"expected a probability in (0, 1], found {text!r}")
    return value


def open_probability(text: str) -> float:
    """An argparse type: a number strictly between 0 and 1."""
    return _parsed(text, float, is_open_probability, "a probability strictly between 0 and 1")


def port_number(text: str) -> int:
    """A TCP port for a server and the one after it: 1024 (below needs root) to 65534."""
    return _parsed(text, int, lambda v: 1024 <= v <= 65534, "a port from 1024 to 65534")


def ip_address(text: str) -> str:
    """An argparse type: an IPv4 or IPv6 address."""
    try:
        return str(ipaddress.ip_address(text))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected an IP address such as 127.0.0.1 or 0.0.0.0, found {text!r}"
        ) from None


def sigma_triple(text: str) -> tuple[float, float, float]:
    """An argparse type: three positive numbers separated by commas."""
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers SX,SY,STHETA, found {text!r}")
    x, y, theta = (positive_float(p) for p in parts)
    return x, y, theta


def names_from(choices: tuple[str, ...], most: int | None = None) -> Callable[[str], tuple[str, ...]]:
    """An argparse type: names of ``choices`` separated by commas, each once, at most ``most``."""

    def names(text: str) -> tuple[str, ...]:
        picked = tuple(text.split(","))
        if unknown := [name for name in picked if name not in choices]:
            raise argparse.ArgumentTypeError(f"expected one of {', '.join(choices)}, found {unknown[0]!r}")
        if len(set(picked)) != len(picked):
            raise argparse.ArgumentTypeError(f"each name once, found {text!r}")
        if most is not None and len(picked) > most:
            raise argparse.ArgumentTypeError(
                f"this command runs one, found {len(picked)} ({text}): 'slamviz consistency' runs several side by side"
            )
        return picked

    return names


def path(text: str) -> Path:
    """An argparse type: a path that is not empty (an empty one would mean the current folder)."""
    if not text:
        raise argparse.ArgumentTypeError("expected a path, found ''")
    return Path(text)


def interpreter(text: str) -> str:
    """A Python interpreter to run a student's code under: a path, or a name on PATH."""
    found = shutil.which(text)
    if found is None:
        raise argparse.ArgumentTypeError(f"expected a Python interpreter (a path or a name on PATH), found {text!r}")
    return found
