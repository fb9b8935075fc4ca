"""``slamviz snapshot``: a real PNG where a Vulkan driver exists, one clear line where none does."""

from __future__ import annotations

import ctypes.util
import os
import struct
import zlib

import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, slamviz


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("snap") / "run.rrd"
    assert slamviz("play", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--save", str(out)).returncode == 0
    return out


def png_pixels(path):
    """(width, height, distinct byte values in the image data) of an 8-bit PNG."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    chunks, i = [], 8
    while i < len(data):
        length, kind = struct.unpack(">I4s", data[i : i + 8])
        if kind == b"IDAT":
            chunks.append(data[i + 8 : i + 8 + length])
        i += 12 + length
    raw = zlib.decompress(b"".join(chunks))
    return width, height, len(set(raw[:: 97]))


def test_without_a_renderer_one_line_and_nothing_written(recording, tmp_path):
    env = dict(os.environ, VK_ICD_FILENAMES=str(tmp_path / "no-such-driver.json"))
    out = tmp_path / "fig.png"
    result = slamviz("snapshot", str(recording), "-o", str(out), env=env, timeout=120)
    assert result.returncode == 2
    assert result.stderr.strip().startswith("slamviz: no renderer available:")
    assert "mesa-vulkan-drivers" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.skipif(ctypes.util.find_library("vulkan") is None, reason="no Vulkan loader installed")
def test_renders_one_view_at_a_step(recording, tmp_path):
    out = tmp_path / "history.png"
    result = slamviz("snapshot", str(recording), "--step", "10", "--view", "History", "-o", str(out), timeout=180)
    assert result.returncode == 0, result.stderr
    width, height, distinct = png_pixels(out)
    assert 200 < width < 1920 and 200 < height < 1080  # one view, not the whole window
    assert distinct > 10  # drawn content, not a blank frame


def test_unknown_view_lists_the_views(recording, tmp_path):
    if ctypes.util.find_library("vulkan") is None:
        pytest.skip("no Vulkan loader installed")
    result = slamviz("snapshot", str(recording), "--view", "nope", "-o", str(tmp_path / "x.png"), timeout=180)
    assert result.returncode == 2
    assert "no such view; the recording has" in result.stderr and "History (all past steps)" in result.stderr
