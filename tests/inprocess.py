"""The command run in-process (``slamviz.cli.main``), for tests that run it many times, and the
two shapes every run must end in: finite strict JSON with exit 0, or one line with exit 2."""

from __future__ import annotations

import json
import math

from slamviz.cli import main


def run_cli(capsys, *args: str) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``slamviz ARGS``, run in this process."""
    capsys.readouterr()  # drop what came before
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def strict_json(text: str) -> object:
    """Parse JSON that has no NaN or Infinity (Python's json reads both by default) and whose
    every number is finite; an AssertionError otherwise."""

    def refuse(constant: str) -> float:
        raise AssertionError(f"not strict JSON: {constant}")

    def finite(text: str) -> float:
        value = float(text)
        assert math.isfinite(value), f"a number overflows: {text}"
        return value

    return json.loads(text, parse_constant=refuse, parse_float=finite)


def one_line_error(code: int, out: str, err: str, *parts: str) -> str:
    """Assert exit 2, nothing on stdout, one ``slamviz:`` line on stderr containing ``parts``."""
    assert code == 2, (code, err)
    assert out == "", out[:300]
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("slamviz: "), err[:2000]
    assert "Traceback" not in err
    for part in parts:
        assert part in lines[0], lines[0]
    return lines[0]
