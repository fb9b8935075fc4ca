"""Running a documentation page's blocks as a reader would (tests/docs_blocks.py reads them):
each page in a folder of its own as $HOME, its Python blocks in one session (docs_session.py),
console output compared as doctest compares. Used by test_docs.py and test_docs_slow.py, two
modules so that xdist's --dist loadfile runs the pages on two workers."""

from __future__ import annotations

import contextlib
import doctest
import json
import os
import select
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from conftest import ROOT, machine_lock

from docs_blocks import RUN, Block, blocks, console_commands

DOCS = ROOT / "docs"
SESSION = Path(__file__).with_name("docs_session.py")
#: pages whose blocks take over 20 s on an idle 2-core machine: venvs installed, clusters started,
#: Victoria Park run, a Monte Carlo study or a sweep, a served run left for its reader to stop
SLOW = {"getting-started.md", "datasets.md", "interop.md", "smoother.md", "consistency.md", "models.md", "scale.md",
        "teaching.md", "studies.md", "recordings.md"}
#: pages that start a Ray head and end with ``ray stop``, which stops every Ray on the machine
RAY = {"interop.md"}


def pages(names: set[str], slow: bool) -> list:
    """pytest params of the pages with runnable blocks: those in ``names`` (marked slow), or the others."""
    return [
        pytest.param(p, id=str(p.relative_to(DOCS)), marks=[pytest.mark.slow] if slow else [])
        for p in sorted(DOCS.rglob("*.md"))
        if (p.name in names) == slow and any(b.lang in RUN for b in blocks(p))
    ]


def run_page_as_a_reader(page: Path, tmp_path: Path) -> None:
    """``run_page``, holding the machine's Ray lock for a page that starts Ray, and its ``ray stop``
    after; a slow page holds the "quiet" lock shared, so the browser test does not run beside it."""
    with (machine_lock("ray") if page.name in RAY else contextlib.nullcontext(),
          machine_lock("quiet", shared=True) if page.name in SLOW else contextlib.nullcontext()):
        try:
            run_page(page, tmp_path)
        finally:
            if page.name in RAY:  # a block that failed before its own `ray stop`: Ray's daemons outlive the shell
                subprocess.run([Path(sys.executable).with_name("ray"), "stop", "--force"], capture_output=True,
                               timeout=120, env=reader_env(tmp_path))


def reader_env(folder: Path) -> dict[str, str]:
    """A reader's shell: this venv's commands first on PATH, the page's folder as home (``~`` and
    slamviz's cache in it; pip's cache kept warm), no display."""
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    pip_cache = os.environ.get("PIP_CACHE_DIR", str(Path.home() / ".cache" / "pip"))
    env.update(HOME=str(folder), PIP_CACHE_DIR=pip_cache, REPO=str(ROOT), MPLBACKEND="Agg")
    env.pop("SLAMVIZ_CACHE", None)
    env.pop("XDG_CACHE_HOME", None)
    env.pop("DISPLAY", None)
    return env


def run_shell(script: str, block: Block, folder: Path, env: dict[str, str]) -> tuple[int, str]:
    """``script`` in bash from ``folder``, its own process group (killed after: a server it left in
    the background), Ctrl-C if asked. The output goes to a file, not a pipe, whose end a background
    server that inherited it would hold back."""
    with tempfile.TemporaryFile("w+") as out:
        process = subprocess.Popen(["bash", "-euo", "pipefail", "-c", script], cwd=folder, env=env, text=True,
                                   stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            if block.interrupt is not None:
                try:
                    process.wait(timeout=block.interrupt)  # ended before the Ctrl-C: the exit code says so
                except subprocess.TimeoutExpired:
                    os.killpg(process.pid, signal.SIGINT)
            process.wait(timeout=block.timeout)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{block.where}: still running after {block.timeout:g} s", pytrace=False)
        finally:
            try:
                os.killpg(process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            process.wait()
        out.seek(0)
        return process.returncode, out.read()


def check_console(block: Block, folder: Path, env: dict[str, str]) -> None:
    checker = doctest.OutputChecker()
    for command, shown in console_commands(block.script()):
        code, out = run_shell(command, block, folder, env)
        if code != block.exit:
            pytest.fail(f"{block.where}: {command!r} exited {code}, not {block.exit}:\n{out}", pytrace=False)
        if shown and not checker.check_output(shown, out, doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE):
            pytest.fail(f"{block.where}: {command!r} printed\n{out}\nwhere the page shows\n{shown}", pytrace=False)


def run_page(page: Path, tmp_path: Path) -> None:
    """Each runnable block of ``page`` in order, in ``tmp_path``, as a reader runs them."""
    env = reader_env(tmp_path)
    session = subprocess.Popen(
        [sys.executable, str(SESSION)], cwd=tmp_path, env=env, text=True, stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
    )
    try:
        for block in (b for b in blocks(page) if b.lang in RUN):
            for setup in block.setup:
                code, out = run_shell(setup, block, tmp_path, env)
                assert code == 0, f"{block.where}: its setup {setup!r} failed:\n{out}"
            if block.lang in ("python", "pycon"):
                answer = ask(session, block)
                if not answer["ok"]:
                    pytest.fail(f"{block.where}:\n{answer['output']}", pytrace=False)
            elif block.lang == "console":
                check_console(block, tmp_path, env)
            else:
                code, out = run_shell(block.script(), block, tmp_path, env)
                if code != block.exit:
                    pytest.fail(f"{block.where}: exited {code}, not {block.exit}:\n{out}", pytrace=False)
    finally:
        session.stdin.close()
        try:
            session.wait(timeout=60)
        except subprocess.TimeoutExpired:  # a block left a thread running: the failure above is the news
            session.kill()


def ask(session: subprocess.Popen, block: Block) -> dict:
    """The page's Python session's answer to ``block``, within the block's time limit."""
    session.stdin.write(json.dumps({"lang": block.lang, "text": block.script(), "where": block.where}) + "\n")
    session.stdin.flush()
    if not select.select([session.stdout], [], [], block.timeout)[0]:
        session.kill()
        pytest.fail(f"{block.where}: still running after {block.timeout:g} s", pytrace=False)
    return json.loads(session.stdout.readline())
