"""The documentation's slow pages (venvs installed, clusters started, Victoria Park run), each
block run as a reader would: a module of their own, so that --dist loadfile runs them on another
xdist worker than test_docs.py's quick pages."""

from __future__ import annotations

import pytest

from docs_run import SLOW, pages, run_page_as_a_reader


@pytest.mark.parametrize("page", pages(SLOW, slow=True))
def test_every_block_of_the_slow_page_runs_as_written(page, tmp_path):
    run_page_as_a_reader(page, tmp_path)
