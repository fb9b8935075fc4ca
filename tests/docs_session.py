"""A page's Python session for the docs test: reads one JSON request a line on stdin (a ``python``
block to execute, or a ``pycon`` block to run as doctest examples), all in one namespace, and
answers each with one JSON line on stdout: ``{"ok": bool, "output": str}``."""

from __future__ import annotations

import contextlib
import doctest
import io
import json
import sys
import traceback

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def main() -> None:
    namespace: dict = {"__name__": "__main__"}
    answers = sys.stdout
    for line in sys.stdin:
        request = json.loads(line)
        captured = io.StringIO()
        with contextlib.redirect_stdout(captured), contextlib.redirect_stderr(captured):
            ok = (_pycon if request["lang"] == "pycon" else _python)(request["text"], request["where"], namespace)
        answers.write(json.dumps({"ok": ok, "output": captured.getvalue()}) + "\n")
        answers.flush()


def _python(text: str, where: str, namespace: dict) -> bool:
    try:
        exec(compile(text, where, "exec"), namespace)
    except BaseException:  # noqa: BLE001 - reported to the test, which fails on it
        traceback.print_exc()
        return False
    return True


def _pycon(text: str, where: str, namespace: dict) -> bool:
    test = doctest.DocTestParser().get_doctest(text, namespace, where, where, 0)
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    runner.run(test, out=sys.stdout.write, clear_globs=False)
    return runner.failures == 0


if __name__ == "__main__":
    main()
