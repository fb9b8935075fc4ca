"""``slamviz.explore``: the notebook's sliders, in the kernel and end to end in a browser.

End to end: JupyterLab on 127.0.0.1 and Debian's Chromium, headless, driven by Playwright, offline
(the viewer's code inlined: ``RERUN_NOTEBOOK_ASSET=inline``, explore's default). sigma_r is typed
into its slider; the viewer's History must change and the evaluation table must be ``slamviz
eval``'s with that sigma. Skips in one line where Chromium or Playwright is not installed.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, consecutive_free_ports, machine_lock, slamviz

import slamviz as api
from slamviz.errors import SlamvizError
from slamviz.sinks.rerun.lifetime import end

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
WEBGL = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--no-sandbox"]


def eval_table(sigma_r: float) -> list[str]:
    """``slamviz eval``'s landmark table with ``--sigma-r``."""
    done = slamviz("eval", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--sigma-r", f"{sigma_r}")
    assert done.returncode == 0, done.stderr
    return done.stdout.strip().splitlines()[1:]


def test_the_sliders_run_the_filter_again_and_the_table_follows():
    pytest.importorskip("ipywidgets")
    explorer = api.explore(api.load(BUNDLED_DATA, truth=str(BUNDLED_TRUTH)))
    assert set(explorer.sliders) == {"sigma_x", "sigma_y", "sigma_alpha", "sigma_beta", "sigma_r"}
    slider = explorer.sliders["sigma_r"]
    assert slider.min == pytest.approx(np.log10(0.08) - 2) and slider.max == pytest.approx(np.log10(0.08) + 2)
    assert _table(explorer.table.value) == eval_table(0.08)
    slider.value = 0.2
    assert explorer.runs == 2 and explorer.config.sigmas.sigma_r == 0.2
    assert _table(explorer.table.value) == eval_table(0.2)
    before, after = eval_table(0.08)[-1].split()[1], eval_table(0.2)[-1].split()[1]
    assert f"sigma_r=0.08): mean euclidean {before} → {after}" in explorer.table.value
    explorer.update.value = "batch"
    assert explorer.runs == 3 and explorer.config.update == "batch"
    assert os.environ["RERUN_NOTEBOOK_ASSET"] == "inline"


def test_explore_needs_truth_and_says_so():
    with pytest.raises(SlamvizError, match="no ground truth to evaluate against"):
        api.explore(api.load(BUNDLED_DATA))


def _table(value: str) -> list[str]:
    """The evaluation table of the explorer's HTML (below its header line)."""
    import html

    text = html.unescape(value.split(">", 1)[1].rsplit("</pre>", 1)[0])
    return text.splitlines()[1:-1]  # between the settings and the comparison with the run before


# -- end to end ------------------------------------------------------------------------------------
@pytest.fixture
def lab(tmp_path):
    """JupyterLab serving ``tmp_path`` (with a notebook that explores the bundled data); its URL."""
    if CHROMIUM is None:
        pytest.skip("no chromium here (Debian: apt-get install chromium)")
    pytest.importorskip("playwright", reason="Playwright is not installed")
    pytest.importorskip("jupyterlab", reason="JupyterLab is not installed")
    import nbformat

    notebook = nbformat.v4.new_notebook()
    notebook.cells = [nbformat.v4.new_code_cell(
        f"import slamviz\ndata = slamviz.load({str(BUNDLED_DATA)!r}, truth={str(BUNDLED_TRUTH)!r})\nslamviz.explore(data)")]
    notebook.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(notebook, tmp_path / "explore.ipynb")
    settings = tmp_path / "settings" / "@jupyterlab" / "apputils-extension"
    settings.mkdir(parents=True)
    (settings / "notification.jupyterlab-settings").write_text(json.dumps({"fetchNews": "false", "checkForUpdates": False}))
    token = "slamviz-test"
    env = {**os.environ, "JUPYTERLAB_SETTINGS_DIR": str(tmp_path / "settings"),
           "JUPYTERLAB_WORKSPACES_DIR": str(tmp_path / "workspaces"), "JUPYTER_RUNTIME_DIR": str(tmp_path / "runtime")}
    env.pop("RERUN_NOTEBOOK_ASSET", None)  # explore's own default, inline, is what is tested
    with machine_lock("quiet"):  # not beside the docs' slow pages: see conftest.machine_lock
        port = consecutive_free_ports(1)
        server = subprocess.Popen(
            [sys.executable, "-m", "jupyter", "lab", "--no-browser", "--ip", "127.0.0.1", f"--port={port}",
             f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={tmp_path}", "--allow-root",
             "--LabApp.expose_app_in_browser=True"],
            cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
        try:
            deadline = time.monotonic() + 60
            while socket.socket().connect_ex(("127.0.0.1", port)) != 0:
                assert server.poll() is None and time.monotonic() < deadline, "JupyterLab did not start"
                time.sleep(0.2)
            yield f"http://127.0.0.1:{port}/lab/tree/explore.ipynb?token={token}"
        finally:
            end(server, grace=30)


class ViewerNeverCame(AssertionError):
    """The viewer's canvas never took its cell's width (``_viewer_canvas``)."""


def _viewer_canvas(page):
    """The viewer's canvas (the widest on the page), once it has its size. In a CI run it stayed at
    200 x 200 for 120 s while no other heavy test ran (the "quiet" lock was
    held), the cell's output complete: the viewer never took its cell's width. What a reader would
    do then, resize the window, is done once after 60 s (a pixel and back), since the viewer lays
    itself out on a resize; whether that cures it is for the next CI runs to show: the failure says
    it came after a resize. Then what the page said (its console, the cell's output, the canvases
    there are) is the failure."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    sized = "Math.max(...[...document.querySelectorAll('canvas')].map(c => c.clientWidth), 0) > 400"
    try:
        page.wait_for_function(sized, timeout=60_000)
    except PlaywrightTimeout:
        width, height = page.viewport_size["width"], page.viewport_size["height"]
        page.set_viewport_size({"width": width + 1, "height": height})
        page.set_viewport_size({"width": width, "height": height})
        try:
            page.wait_for_function(sized, timeout=90_000)
        except PlaywrightTimeout:
            canvases = page.evaluate("[...document.querySelectorAll('canvas')].map(c => [c.clientWidth, c.clientHeight])")
            output = page.inner_text(".jp-OutputArea") if page.query_selector(".jp-OutputArea") else "(no output area)"
            said = "\n".join(page.said[-25:])
            raise ViewerNeverCame(f"the viewer's canvas never came in 150 s, a resize between; canvases {canvases}; the cell's "
                                 f"output:\n{output[-1500:]}\nthe page's console (last 25):\n{said}") from None
    return max(page.query_selector_all("canvas"), key=lambda c: c.bounding_box()["width"] if c.bounding_box() else 0)


def _history(page) -> np.ndarray:
    """The viewer's canvas as pixels, cut to its History view (the top left quarter, below the top bar)."""
    from PIL import Image

    # The page's pixels in the canvas's box: an element screenshot waits for the element to hold
    # still over two animation frames, which a starved software renderer did not give in 30 s;
    # _settled compares looks itself.
    box = _viewer_canvas(page).bounding_box()
    shot = np.asarray(Image.open(io.BytesIO(page.screenshot(clip=box))).convert("RGB"), dtype=np.int16)
    height, width = shot.shape[:2]
    return shot[int(0.1 * height):int(0.55 * height), : width // 2]


@pytest.mark.slow
def test_a_slider_moved_in_jupyterlab_shows_the_new_run(lab):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=WEBGL)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 1100})
            page.said = []  # the console's messages and the page's errors, for a failure to show
            page.on("console", lambda message: message.type in ("error", "warning", "info", "log")
                    and page.said.append(f"{message.type}: {message.text[:300]}"))  # not the viewer's debug chatter
            page.on("pageerror", lambda error: page.said.append(f"page error: {str(error)[:300]}"))
            page.goto(lab)
            _run_the_cell(page)
            before = _first_look(page)
            readout = page.locator(".widget-slider", has_text="sigma_r").locator(".widget-readout")
            readout.click()
            page.keyboard.press("Control+A")
            page.keyboard.type("0.2")
            page.keyboard.press("Enter")
            page.wait_for_selector(".slamviz-status:has-text('run 2')", timeout=60_000)
            table = page.inner_text("pre.slamviz-evaluation").splitlines()
            after = _settled(page)
        finally:
            browser.close()
    assert table[0].endswith("sigma_r=0.2") and table[1:-1] == eval_table(0.2)
    changed = np.abs(after - before).max(axis=2) > 40
    assert changed.mean() > 0.005, f"{changed.mean():.4%} of the History view's pixels changed"


def _run_the_cell(page, cleared: bool = False) -> None:
    """Run the notebook through JupyterLab's own command once its kernel is idle (a key press sent
    while the page or the kernel still starts can be lost), its outputs ``cleared`` first (a run
    again). JupyterLab may ask for the kernel when it opens the notebook before it has read the
    kernels' list: its choice, Python 3, is taken; any other dialog is named in the failure."""
    page.wait_for_function("window.jupyterapp !== undefined && document.querySelector('.jp-Notebook') !== null",
                           timeout=90_000)
    if cleared:
        page.evaluate("() => window.jupyterapp.commands.execute('notebook:clear-all-cell-outputs')")
    deadline, started = time.monotonic() + 240, False
    while not page.query_selector("pre.slamviz-evaluation"):
        if (dialog := page.query_selector(".jp-Dialog")) is not None:
            assert "Select Kernel" in dialog.inner_text(), f"JupyterLab asked: {dialog.inner_text()}"
            dialog.query_selector(".jp-mod-accept").click()
        elif not started and page.query_selector(".jp-Notebook-ExecutionIndicator[data-status='idle']"):
            page.evaluate("() => { window.jupyterapp.commands.execute('notebook:run-all-cells'); }")  # not awaited
            started = True
        assert time.monotonic() < deadline, f"the explorer's table never showed: {page.inner_text('.jp-Notebook')[-2000:]}"
        time.sleep(0.5)


def _first_look(page) -> np.ndarray:
    """``_settled`` once the viewer has come. Where its canvas never takes its cell's width (seen
    in CI under load: 200 x 200 for 150 s, a resize between), what a reader would do next is done,
    once: the page reloaded, the cell's output cleared and the cell run again; a second failure
    says both."""
    try:
        return _settled(page)
    except ViewerNeverCame as first:
        page.reload()
        _run_the_cell(page, cleared=True)
        try:
            return _settled(page)
        except ViewerNeverCame as second:
            raise AssertionError(f"after a reload and a second run of the cell: {second}\n\nbefore it: {first}") from None


def _settled(page, tries: int = 20) -> np.ndarray:
    """The History view once two looks a second apart agree (the viewer has drawn what it received)."""
    last = _history(page)
    for _ in range(tries):
        time.sleep(1.0)
        now = _history(page)
        if (np.abs(now - last).max(axis=2) > 40).mean() < 0.0005:
            return now
        last = now
    raise AssertionError("the viewer's History view never held still")
