"""The rules a setting's value follows, stated once: the settings' constructors (``Sigmas``,
``FilterConfig`` and its parts) raise a ``ConfigError`` naming the field and the value that breaks
one, and the command line's value types can test the same predicates (``is_positive`` ...).

The predicates take any value and say False for what is not a number (a string, a bool, None),
so that a constructor says "expected a positive number, found '0.1'" rather than a TypeError.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable

from slamviz.core.errors import ConfigError

SHOWN = 40  # a value's characters an error shows (a 400-digit integer is cut)


def is_number(value: object) -> bool:
    """A real number (Python's or numpy's), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def is_finite(value: object) -> bool:
    """A finite number."""
    return is_number(value) and abs(_as_float(value)) < math.inf


def is_positive(value: object) -> bool:
    """A finite number > 0 (an integer too big for a float is not finite)."""
    return is_number(value) and 0 < _as_float(value) < math.inf


def is_nonnegative(value: object) -> bool:
    """A finite number >= 0."""
    return is_number(value) and 0 <= _as_float(value) < math.inf


def is_sigma(value: object) -> bool:
    """A standard deviation R, Q or P can hold the square of: 0 (no noise), or a positive number
    whose variance is a positive finite double."""
    sigma = _as_float(value) if is_number(value) else math.nan
    return sigma == 0 or 0 < sigma < math.inf and 0 < sigma * sigma < math.inf


def is_open_probability(value: object) -> bool:
    """A number strictly between 0 and 1."""
    return is_number(value) and 0 < _as_float(value) < 1


def is_count(value: object, least: int) -> bool:
    """A whole number (an int, not a float) >= ``least``."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool) and value >= least


def require(where: str, value: object, ok: Callable[[object], bool], wanted: str) -> None:
    """A ``ConfigError`` "WHERE: expected WANTED, found VALUE" unless ``ok(value)``."""
    if not ok(value):
        raise ConfigError(f"{where}: expected {wanted}, found {shown(value)}")


def require_choice(where: str, value: object, choices: tuple[str, ...]) -> None:
    """A ``ConfigError`` unless ``value`` is one of the names ``choices``."""
    require(where, value, lambda v: v in choices, "one of " + ", ".join(map(repr, choices)))


def require_kind(where: str, value: object, kind: type) -> None:
    """A ``ConfigError`` unless ``value`` is a ``kind`` (a setting given where its parts go)."""
    require(where, value, lambda v: isinstance(v, kind), f"a {kind.__name__}")


def require_sigma(where: str, value: object) -> None:
    """A ``ConfigError`` unless ``is_sigma(value)``, saying which way a variance leaves double precision."""
    require(where, value, is_nonnegative, "a finite number >= 0")
    if not is_sigma(value):
        how = "overflows" if _as_float(value) > 1 else "underflows to zero"
        raise ConfigError(f"{where} = {shown(value)}: its variance {how} in double precision")


def shown(value: object) -> str:
    """``value`` as an error shows it: a string quoted, a number as printed, cut past ``SHOWN``."""
    text = repr(value) if isinstance(value, str) or not is_number(value) else str(value)
    return text if len(text) <= SHOWN else f"{text[:SHOWN]}... ({len(text)} characters)"


def _as_float(value: numbers.Real) -> float:
    """``value`` as a float; infinite, of its sign, where it is too big for one."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf
