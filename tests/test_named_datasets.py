"""``course`` by name: made by the simulator into the user cache, the same bytes as the clone's
data/, healed when damaged, one line when the cache cannot be written; ``fetch-path``."""

from __future__ import annotations

import os

import numpy as np
import pytest

from conftest import BUNDLED_DATA, BUNDLED_TRUTH, assert_same_records
from inprocess import one_line_error, run_cli
from slamviz.dataset import generated, load


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("SLAMVIZ_CACHE", str(folder))
    return folder


def test_course_by_name_is_the_bundled_data_with_its_truth(cache, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # from any folder: no clone needed
    named, bundled = load("course"), load(BUNDLED_DATA, truth=str(BUNDLED_TRUTH))
    assert_same_records(bundled.records, named.records)
    ids = sorted(bundled.truth.landmarks)
    assert sorted(named.truth.landmarks) == ids
    np.testing.assert_array_equal(named.truth.positions(ids), bundled.truth.positions(ids))
    assert (cache / "course" / "data.txt").read_bytes() == BUNDLED_DATA.read_bytes()
    assert (cache / "course" / "truth.txt").read_bytes() == BUNDLED_TRUTH.read_bytes()


def test_fetch_path_prints_the_data_and_the_truth_files(cache, capsys):
    code, out, err = run_cli(capsys, "fetch-path", "course")
    assert (code, err) == (0, "") and out == f"{cache / 'course' / 'data.txt'}\n"
    code, out, _ = run_cli(capsys, "fetch-path", "course", "--truth")
    assert code == 0 and open(out.strip(), "rb").read() == BUNDLED_TRUTH.read_bytes()


def test_the_files_get_the_umasks_mode_as_every_output_does(cache):
    previous = os.umask(0o022)
    try:
        load("course")
    finally:
        os.umask(previous)
    assert {oct((cache / "course" / name).stat().st_mode & 0o777) for name in ("data.txt", "truth.txt")} == {"0o644"}


def test_a_damaged_or_stale_cache_is_written_again(cache):
    load("course")
    (cache / "course" / "data.txt").write_bytes(b"\xff\xfe\x00garbage")  # damaged: not even UTF-8
    (cache / "course" / "truth.txt").unlink()
    load("course")
    assert (cache / "course" / "data.txt").read_bytes() == BUNDLED_DATA.read_bytes()
    assert (cache / "course" / "truth.txt").read_bytes() == BUNDLED_TRUTH.read_bytes()
    assert sorted(os.listdir(cache / "course")) == ["data.txt", "truth.txt"]  # no temporary left


def test_a_cache_that_cannot_be_written_is_one_line_naming_the_way_out(tmp_path, monkeypatch, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    monkeypatch.setenv("SLAMVIZ_CACHE", str(blocker / "cache"))
    one_line_error(*run_cli(capsys, "eval", "course"), "course: cannot write its files into", "set SLAMVIZ_CACHE")


def test_the_xdg_cache_is_used_without_slamviz_cache(tmp_path, monkeypatch):
    monkeypatch.delenv("SLAMVIZ_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    load("course")
    assert (tmp_path / "xdg" / "slamviz" / "course" / "data.txt").is_file()


def test_a_relative_xdg_cache_is_ignored_as_the_spec_says(tmp_path, monkeypatch):
    monkeypatch.delenv("SLAMVIZ_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", "relative")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.chdir(tmp_path)
    load("course")
    assert (tmp_path / "home" / ".cache" / "slamviz" / "course" / "data.txt").is_file()
    assert not (tmp_path / "relative").exists()


def test_no_home_folder_is_one_line_naming_slamviz_cache(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("SLAMVIZ_CACHE", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)

    def homeless():
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.setattr(generated.Path, "home", staticmethod(homeless))
    one_line_error(*run_cli(capsys, "fetch-path", "course"), "no home folder", "set SLAMVIZ_CACHE")


def test_its_truth_is_its_own(cache, capsys):
    one_line_error(*run_cli(capsys, "eval", "course", "--truth", "3,6;3,12;7,8;7,14;11,6;11,12"), "its own truth")
    one_line_error(*run_cli(capsys, "fetch-path", "plaza1", "--truth"), "--truth is for course")


def test_a_folder_named_course_does_not_hide_the_dataset(cache, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "course").mkdir()  # a student's course folder
    assert load("course").k == 6


def test_a_file_named_course_wins(cache, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "course").write_text("0.5 3.0 1.0 4.0\n1.0 0.0\n0.5 3.0 1.0 4.0\n")
    assert load("course").k == 2 and not cache.exists()
