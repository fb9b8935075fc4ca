"""A page's Python session for the docs test: reads one JSON request a line on stdin (a ``python``
block to execute, or a ``pycon`` block to run as doctest examples), all in one namespace, and
answers each with one JSON line: ``{"ok": bool, "output": str}``. The answers go to a copy of
the original stdout; descriptors 1 and 2 point at the capture file meanwhile, so what a block or
a process it starts writes there is output, never a broken answer."""

from __future__ import annotations

import doctest
import json
import os
import sys
import tempfile
import traceback

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def main() -> None:
    namespace: dict = {"__name__": "__main__"}
    answers = os.fdopen(os.dup(1), "w")
    with tempfile.TemporaryFile("w+") as capture:
        for fd in (1, 2):
            os.dup2(capture.fileno(), fd)
        for line in sys.stdin:
            request = json.loads(line)
            capture.seek(0)
            capture.truncate()
            ok = (_pycon if request["lang"] == "pycon" else _python)(request["text"], request["where"], namespace)
            sys.stdout.flush()
            sys.stderr.flush()
            capture.seek(0)
            answers.write(json.dumps({"ok": ok, "output": capture.read()}) + "\n")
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
