"""The documentation site: it builds with ``mkdocs build --strict``, and every shell and Python
block of its quick pages runs as a reader would run it, its shown output checked (tests/docs_blocks.py
says how a page marks what a reader does around a block; test_docs_slow.py runs the slow pages)."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest
from conftest import ROOT

from docs_blocks import blocks
from docs_run import DOCS, SLOW, pages, run_page, run_page_as_a_reader


@pytest.mark.parametrize("page", pages(SLOW, slow=False))
def test_every_block_of_the_page_runs_as_written(page, tmp_path):
    run_page_as_a_reader(page, tmp_path)


def test_the_site_builds_strictly(tmp_path):
    """Every link resolves, every API page's docstring renders, the notebook converts: warnings fail."""
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT, capture_output=True, text=True, env=dict(os.environ, NO_MKDOCS_2_WARNING="1"),
    )
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "site" / "index.html").is_file()


@pytest.mark.parametrize("text, says", [
    ("```console\n$ echo one\ntwo\n```\n", "printed\none"),
    ("```console\n$ false\n```\n", "exited 1, not 0"),
    ("```sh\nexit 3\n```\n", "exited 3, not 0"),
    ("```python\nraise ValueError('a broken example')\n```\n", "a broken example"),
    ("```python\nx = 2\n```\n\n```pycon\n>>> x + 1\n4\n```\n", "Expected:\n    4\nGot:\n    3"),
])
def test_a_page_whose_block_fails_or_prints_otherwise_fails(text, says, tmp_path):
    page = tmp_path / "page.md"
    page.write_text(text)
    with pytest.raises(pytest.fail.Exception, match=re.escape(says)):
        run_page(page, tmp_path)


@pytest.mark.parametrize("directive, says", [
    ("<!-- test: time-out 5 -->", "unknown test directive 'time'"),
    ("<!--test: timeout 5-->", "a test directive this parser does not read"),
])
def test_a_misspelt_directive_is_an_error_not_ignored(directive, says, tmp_path):
    page = tmp_path / "page.md"
    page.write_text(f"{directive}\n```sh\ntrue\n```\n")
    with pytest.raises(ValueError, match=says):
        blocks(page)


def test_the_readmes_main_command_is_the_one_getting_started_runs():
    """The README's first command is run, as written, by the getting-started page's block."""
    readme = (ROOT / "README.md").read_text()
    command = re.search(r"<!-- main-command -->\n```sh\n(.*?)\n```", readme, re.S)[1]
    page = next(b for b in blocks(DOCS / "getting-started.md") if b.lang == "sh")
    assert command in page.text.splitlines()


@pytest.mark.parametrize("shipped", ["core/models/bearing_only.py", "core/filters/joseph.py", "teaching/check/warp2pi.py"])
def test_the_extensions_the_architecture_page_shows_are_the_shipped_ones(shipped):
    """docs/architecture.md's complete model, filter variant and check are the package's files, word for word."""
    text = (ROOT / "slamviz" / shipped).read_text()
    shown = [b.text for b in blocks(DOCS / "architecture.md") if b.lang == "python"]
    assert text.strip() in [block.strip() for block in shown]
