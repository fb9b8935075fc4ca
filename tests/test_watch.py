"""``play --watch``: the files it watches, what it says changed, the config file, and the loop end to
end against a Rerun gRPC server that saves what reaches it (``rerun --serve-grpc --save``), read back."""

from __future__ import annotations

import contextlib
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, consecutive_free_ports, free_port
from inprocess import one_line_error, run_cli
from rerun.chunk import RrdReader
from rrd import rows
from students import CORRECT, _applied

from slamviz.cli.config_file import read_config
from slamviz.errors import DataError
from slamviz.sinks.rerun.output import rerun_command
from slamviz.teaching.watch import changes, folder_modules, signatures, try_document, wait_for_change

LAST_STEP = 58  # the bundled data: steps 0 to 58


# -- the files watched -----------------------------------------------------------------------------
def test_the_student_file_and_what_it_imports_from_its_folder_are_watched(tmp_path):
    (tmp_path / "helpers").mkdir()
    (tmp_path / "helpers" / "__init__.py").write_text("")
    (tmp_path / "helpers" / "jacobians.py").write_text("import numpy as np\nfrom angles import wrap\n")
    (tmp_path / "angles.py").write_text("import math\n")
    (tmp_path / "unrelated.py").write_text("x = 1\n")
    student = tmp_path / "student.py"
    student.write_text("import numpy as np\nfrom helpers import jacobians\n\ndef predict(): pass\n")
    found = folder_modules(student)
    names = {p.relative_to(tmp_path.resolve()).as_posix() for p in found}
    assert names == {"student.py", "helpers/__init__.py", "helpers/jacobians.py", "angles.py"}


def test_a_file_that_does_not_parse_is_watched_alone(tmp_path):
    (tmp_path / "angles.py").write_text("")
    student = tmp_path / "student.py"
    student.write_text("import angles\ndef predict(:\n")
    assert folder_modules(student) == {student.resolve()}


def test_a_save_by_rename_is_seen_and_named(tmp_path):
    watched, other = tmp_path / "a.py", tmp_path / "b.toml"
    watched.write_text("x = 1\n")
    other.write_text("")
    before = signatures([watched, other])

    def save() -> None:
        time.sleep(0.1)
        (tmp_path / "a.py.swp").write_text("x = 2\n")  # as editors do: write aside, rename into place
        os.replace(tmp_path / "a.py.swp", watched)

    threading.Thread(target=save).start()
    assert wait_for_change(before, lambda: False) == [watched]
    assert wait_for_change(signatures([watched]), lambda: True) is None  # a stop ends the wait


def test_what_changed_names_each_verdict_that_did_and_nothing_else():
    before = {"sigma_r": "0.1", "predict": "departs at step 1", "update": "follows the reference"}
    after = {"sigma_r": "0.1", "predict": "follows the reference", "update": "follows the reference"}
    assert changes(before, after) == ["predict: follows the reference (was: departs at step 1)"]
    assert changes(after, after) == []
    text = try_document("12:00:00 student.py saved", 2, changes(before, after), after)
    assert "Try 2: 12:00:00 student.py saved" in text and "- predict: follows the reference (was:" in text
    assert "The first try" in try_document("x", 1, None, after)


# -- the config file -------------------------------------------------------------------------------
def test_the_config_file_is_read_and_checked_line_by_line(tmp_path):
    path = tmp_path / "sigmas.toml"
    path.write_text('# noise\nsigma_r = 0.08\nsigma_beta = 1\nupdate = "batch"\n')
    assert read_config(str(path)) == {"sigma_r": 0.08, "sigma_beta": 1.0, "update": "batch"}
    for text, line, words in [
        ("sigma_r = 0.08\nsigma_q = 1\n", 2, "unknown setting 'sigma_q'"),
        ("\nsigma_r = -1\n", 2, "expected a positive number"),
        ('sigma_r = 0.1\nupdate = "both"\n', 2, "expected one of 'sequential', 'batch'"),
        ("sigma_r = \n", 1, "not TOML"),
        ("sigma_r = true\n", 1, "expected a positive number"),
        ("sigma_r = 1" + "0" * 400 + "\n", 1, "expected a positive number"),  # beyond a float
        ("sigma_r = 1e200\n", 1, "whose square a double holds"),  # R would hold inf
    ]:
        path.write_text(text)
        with pytest.raises(DataError) as error:
            read_config(str(path))
        assert error.value.line == line and words in str(error.value), (text, str(error.value))
        assert str(error.value).startswith(f"{path}:{line}: ")


@pytest.mark.parametrize("nested", ["a = " + "[" * 5000 + "]" * 5000, "a = " + "{b = " * 2000 + "1" + "}" * 2000])
def test_a_config_nested_thousands_deep_is_one_line_not_a_recursion_error(tmp_path, nested):
    path = tmp_path / "deep.toml"
    path.write_text(nested + "\n")
    with pytest.raises(DataError, match="nest too deeply"):
        read_config(str(path))


@pytest.mark.parametrize("kind", ["fifo", "folder"])
def test_a_config_that_is_no_regular_file_is_refused_before_it_is_read(tmp_path, kind):
    path = tmp_path / "sigmas.toml"
    os.mkfifo(path) if kind == "fifo" else path.mkdir()  # a pipe's read would block for good
    with pytest.raises(DataError, match="expected a regular file|found a directory"):
        read_config(str(path))


def test_a_config_with_a_byte_order_mark_is_read(tmp_path):
    path = tmp_path / "sigmas.toml"
    path.write_bytes("\ufeffsigma_r = 0.2\n".encode())  # as Windows editors save
    assert read_config(str(path)) == {"sigma_r": 0.2}


def test_play_takes_the_config_file_over_the_flag_it_names(tmp_path, capsys):
    config = tmp_path / "sigmas.toml"
    config.write_text("sigma_r = 0.3\n")
    out = tmp_path / "r.rrd"
    code, _, err = run_cli(capsys, "play", BUNDLED_DATA, "--config", config, "--sigma-r", "0.01", "--sigma-x", "0.5",
                           "--save", out)
    assert code == 0, err
    about = [r["TextDocument:text"] for _, r in rows(out, "/description")][-1]
    assert "0.3" in str(about) and "0.5" in str(about)  # the file's sigma_r, the flag's sigma_x
    config.write_text("sigma_r = 0\n")
    one_line_error(*run_cli(capsys, "play", BUNDLED_DATA, "--config", config, "--save", out),
                   f"{config}:1:", "sigma_r = 0: expected a positive number")


# -- refused in one line ---------------------------------------------------------------------------
@pytest.mark.parametrize("flags, words", [
    (["--save", "x.rrd"], "drop --save"),
    (["--stdout"], "drop --stdout"),
    (["--headless"], "drop --headless"),
    (["--tum-out", "t.txt"], "--tum-out and --smoother are for one run"),
])
def test_watch_refuses_what_cannot_stay_open(capsys, flags, words, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    one_line_error(*run_cli(capsys, "play", BUNDLED_DATA, "--watch", *flags), words)


@pytest.mark.parametrize("args, words", [
    (["--filter", "examples/student_ekf.py", "--heatmap-every", "5"], "--filter compares with the reference"),
    (["--config", "."], "found a directory"),
    (["--connect", "--url", "garbage"], "--url garbage: expected a viewer's gRPC address"),
    (["--connect", "--url", "rerun+http://127.0.0.1:9/nope"], "rerun+http://HOST:PORT/proxy"),
])
def test_what_no_save_can_mend_stops_the_loop_before_it_starts(capsys, args, words, monkeypatch):
    monkeypatch.chdir(BUNDLED_DATA.parents[1])
    one_line_error(*run_cli(capsys, "play", BUNDLED_DATA, *args, "--watch"), words)


def test_a_named_dataset_alone_gives_nothing_to_watch(capsys):
    pytest.importorskip("gtsam", reason="victoria-park-1k comes with gtsam")
    one_line_error(*run_cli(capsys, "play", "victoria-park-1k", "--watch", "--connect"), "nothing to watch")


def test_watch_without_a_display_or_a_viewer_says_where_to_look(capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    one_line_error(*run_cli(capsys, "play", BUNDLED_DATA, "--watch"), "no display here", "--connect", "--serve")
    port = free_port()
    one_line_error(*run_cli(capsys, "play", BUNDLED_DATA, "--watch", "--connect", "--url",
                            f"rerun+http://127.0.0.1:{port}/proxy"), "nothing answers")


# -- the loop, end to end --------------------------------------------------------------------------
class Capture:
    """``rerun --serve-grpc --save FILE``: a gRPC sink that keeps every recording sent to it."""

    def __init__(self, path: Path) -> None:
        self.path, self.port = path, free_port()
        self.url = f"rerun+http://127.0.0.1:{self.port}/proxy"
        self.process = subprocess.Popen([*rerun_command(), "--serve-grpc", "--port", str(self.port), "--save", str(path)],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 20
        while socket.socket().connect_ex(("127.0.0.1", self.port)) != 0:
            assert time.monotonic() < deadline, "the gRPC server did not start"
            time.sleep(0.05)

    def recordings(self) -> list[dict]:
        return recordings_in(self.path)

    def close(self) -> None:
        self.process.send_signal(signal.SIGINT)
        self.process.wait(timeout=10)


def recordings_in(path: Path) -> list[dict]:
    """Each recording of ``path``: its name, its last step, its log and "This try" texts."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a stream saved as it came has no footer
        reader = RrdReader(str(path))
        out = []
        for store in reader.recordings():
            found = {"name": None, "last": None, "log": [], "try": None}
            for chunk in reader.stream(store=store):
                batch = chunk.to_record_batch()
                names = batch.schema.names
                if "RecordingInfo:name" in names:
                    found["name"] = _one(batch.column("RecordingInfo:name")[0].as_py())
                if "step" in names:
                    found["last"] = max([found["last"] or 0, *batch.column("step").to_pylist()])
                if chunk.entity_path == "/log" and "TextLog:text" in names:
                    found["log"] += [_one(text) for text in batch.column("TextLog:text").to_pylist()]
                if chunk.entity_path == "/watch":
                    found["try"] = _one(batch.column("TextDocument:text")[0].as_py())
            out.append(found)
    return out


def _save(path: Path, text: str) -> None:
    """Save as an editor that writes aside and renames does: the watcher never sees a half-written
    file (a truncate then a write, far apart on a loaded machine, would be two tries)."""
    aside = path.with_name(path.name + ".saving")
    aside.write_text(text)
    os.replace(aside, path)


def _one(value: object) -> object:
    """A row's value: its batch's one element."""
    return value[0] if isinstance(value, list) else value


class Watcher:
    """``slamviz play ARGS --watch`` in ``folder``, its console read line by line."""

    def __init__(self, folder: Path, *args: str) -> None:
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        self.process = subprocess.Popen([sys.executable, "-m", "slamviz", "play", *args, "--watch"], cwd=folder,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.process.stdout:
            self.lines.put(line)

    def wait_for_try(self, number: int) -> None:
        """Until the console says try ``number`` was sent."""
        deadline = time.monotonic() + 60
        while not any(line.startswith(f"slamviz: try {number} (") for line in self.seen):
            assert time.monotonic() < deadline, "".join(self.seen)[-3000:]
            try:
                self.seen.append(self.lines.get(timeout=1))
            except queue.Empty:
                assert self.process.poll() is None, "".join(self.seen)[-3000:]

    @staticmethod
    def end(watcher: Watcher | None) -> None:
        """Kill ``watcher`` if it still runs (a test that failed before stopping it)."""
        if watcher is not None and watcher.process.poll() is None:
            watcher.process.kill()
            watcher.process.wait()

    def stop(self) -> tuple[int, str]:
        self.process.send_signal(signal.SIGINT)
        code = self.process.wait(timeout=30)
        time.sleep(0.2)
        while not self.lines.empty():
            self.seen.append(self.lines.get())
        return code, "".join(self.seen)


def _workers_of(folder: Path) -> list[int]:
    """The processes running slamviz's student worker in ``folder`` (their working folder: the
    watcher's, which names the student's file relative to it)."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            command = (entry / "cmdline").read_bytes().split(b"\0")
            cwd = (entry / "cwd").resolve()
        except OSError:
            continue
        if entry.name.isdigit() and cwd == folder.resolve() and any(part.endswith(b"worker.py") for part in command):
            found.append(int(entry.name))
    return found


@pytest.mark.slow
def test_a_student_file_broken_and_fixed_twenty_times(tmp_path):
    """20 saves, each breaking or fixing the file in another way, then the data broken and mended: 23
    recordings (the first try and one per save) reach the server, each named by its save; a broken
    try is an error line in its log and in the console; at most the next try's worker runs between
    tries; the loop ends on Ctrl-C with exit 0, no slamviz traceback, no worker left."""
    folder = tmp_path / "student"
    folder.mkdir()
    student = folder / "student.py"
    student.write_text(CORRECT)
    (folder / "data.txt").write_bytes(BUNDLED_DATA.read_bytes())
    breaks = [
        ("syntax", CORRECT.replace("def predict(", "def predict(:")),
        ("crash", _applied(CORRECT, "update_raises")),
        ("wrong", _applied(CORRECT, "motion_jacobian_sign")),
        ("exit", CORRECT.replace("def update(X_pre", "import sys\nsys.exit(3)\ndef update(X_pre")),
    ]
    capture, watcher = Capture(tmp_path / "captured.rrd"), None
    try:
        watcher = Watcher(folder, "data.txt", "--filter", "student.py", "--connect", "--url", capture.url)
        watcher.wait_for_try(1)
        for i in range(20):
            kind, text = breaks[(i // 2) % len(breaks)] if i % 2 == 0 else ("fixed", CORRECT)
            _save(student, text)
            watcher.wait_for_try(i + 2)
            assert len(_workers_of(folder)) <= 1  # the next try's, started ahead
        data = folder / "data.txt"
        _save(data, "1 2 3\n")  # no run: the worker prepared for it is ended all the same
        watcher.wait_for_try(22)
        _save(data, BUNDLED_DATA.read_text())
        watcher.wait_for_try(23)
        time.sleep(1.0)  # the next try's worker starts just after the try's line
        assert len(_workers_of(folder)) == 1
        code, console = watcher.stop()
        time.sleep(0.5)
    finally:
        Watcher.end(watcher)
        capture.close()
    assert code == 0, console[-3000:]
    assert "Traceback (most recent call last)" not in console
    assert "slamviz: stopped watching after 23 tries" in console
    assert _workers_of(folder) == []
    recordings = capture.recordings()
    assert len(recordings) == 23, [r["name"] for r in recordings]
    by_name = sorted(recordings, key=lambda r: int(r["try"].split("**Try ")[1].split(":")[0]))[:21]
    assert by_name[0]["name"].endswith("first try") and all(r["name"].endswith("student.py saved") for r in by_name[1:])
    for number, recording in enumerate(by_name[1:], start=1):
        kind = breaks[((number - 1) // 2) % len(breaks)][0] if number % 2 else "fixed"
        text = recording["try"]
        if kind == "fixed":
            assert recording["last"] == LAST_STEP and "- predict: follows the reference" in text
            assert "(was: " in text  # what the fix changed is named
        elif kind == "syntax":
            assert any("SyntaxError" in line for line in recording["log"]) and "the file: importing it raised" in text
        elif kind == "crash":
            assert any("update: raised" in line for line in recording["log"]) and "update: stopped the run" in text
        elif kind == "wrong":
            assert recording["last"] == LAST_STEP and "- predict: departs at step 3 (data line 4)" in text
        else:
            assert any("SystemExit" in line for line in recording["log"])
    assert "predict: follows the reference (was: departs at step 3" in console


@pytest.mark.slow
def test_without_a_student_the_data_and_the_config_file_are_watched(tmp_path):
    folder = tmp_path / "course"
    folder.mkdir()
    data, config = folder / "data.txt", folder / "sigmas.toml"
    data.write_bytes(BUNDLED_DATA.read_bytes())
    config.write_text("sigma_r = 0.08\n")
    capture, watcher = Capture(tmp_path / "captured.rrd"), None
    try:
        watcher = Watcher(folder, "data.txt", "--truth", str(BUNDLED_TRUTH), "--config", "sigmas.toml", "--connect",
                          "--url", capture.url)
        watcher.wait_for_try(1)
        _save(config, "sigma_r = 0.3\n")
        watcher.wait_for_try(2)
        _save(data, BUNDLED_DATA.read_text() + "1 2 3\n")  # a line of three numbers: not a record
        watcher.wait_for_try(3)
        _save(data, BUNDLED_DATA.read_text())
        watcher.wait_for_try(4)
        code, console = watcher.stop()
        time.sleep(0.5)
    finally:
        Watcher.end(watcher)
        capture.close()
    assert code == 0 and "Traceback" not in console, console
    texts = {int(r["try"].split("**Try ")[1].split(":")[0]): r for r in capture.recordings()}
    assert set(texts) == {1, 2, 3, 4}
    assert "sigma_r: 0.3 (was: 0.08)" in texts[2]["try"] and "landmark error (mean)" in texts[2]["try"]
    assert texts[2]["name"].endswith("sigmas.toml saved") and texts[2]["last"] == LAST_STEP
    assert any("data.txt:60:" in line for line in texts[3]["log"]) and texts[3]["last"] == 0  # the error, at step 0: no run
    assert "- error: data.txt:60:" in texts[3]["try"] and "none (was:" not in texts[3]["try"]  # no sigma "gone"
    assert texts[4]["last"] == LAST_STEP and "Since the last try that ran: no verdict changed" in texts[4]["try"]
    assert "data.txt:60:" in console



@pytest.mark.slow
def test_a_served_watch_keeps_every_try_for_viewers_that_come_later(tmp_path):
    """The lecture: ``--watch --serve``; a viewer that connects after the first try (a student
    opening the page late) receives it, and the next try as it is made."""
    folder = tmp_path / "lecture"
    folder.mkdir()
    (folder / "data.txt").write_bytes(BUNDLED_DATA.read_bytes())
    config = folder / "sigmas.toml"
    config.write_text("sigma_r = 0.08\n")
    web = consecutive_free_ports(2)  # the page's and, on the next, the recording's
    watcher = Watcher(folder, "data.txt", "--config", "sigmas.toml", "--serve", "--port", str(web))
    saved = tmp_path / "student.rrd"
    try:
        watcher.wait_for_try(1)
        student = subprocess.Popen([*rerun_command(), f"rerun+http://127.0.0.1:{web + 1}/proxy", "--save", str(saved),
                                    "--port", str(free_port())], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(2)
        _save(config, "sigma_r = 0.2\n")
        watcher.wait_for_try(2)
        time.sleep(2)
        student.send_signal(signal.SIGINT)
        student.wait(timeout=10)
        code, console = watcher.stop()
    finally:
        Watcher.end(watcher)
    assert code == 0 and f"open http://127.0.0.1:{web}/?url=" in console, console
    tries = sorted(r["try"].split("**Try ")[1].split(":")[0] for r in recordings_in(saved))
    assert tries == ["1", "2"]


def test_ctrl_c_does_not_wait_out_a_student_file_that_hangs(tmp_path):
    """A file that never finishes importing: Ctrl-C ends the loop at once, not after the import's
    time limit (4 x --timeout)."""
    folder = tmp_path / "hang"
    folder.mkdir()
    (folder / "student.py").write_text("import time\ntime.sleep(600)\n")
    (folder / "data.txt").write_bytes(BUNDLED_DATA.read_bytes())
    capture, watcher = Capture(tmp_path / "captured.rrd"), None
    try:
        watcher = Watcher(folder, "data.txt", "--filter", "student.py", "--connect", "--url", capture.url)
        deadline = time.monotonic() + 30
        while not any(line.startswith("slamviz: watching") for line in watcher.seen):
            assert time.monotonic() < deadline and watcher.process.poll() is None, "".join(watcher.seen)
            with contextlib.suppress(queue.Empty):
                watcher.seen.append(watcher.lines.get(timeout=1))
        time.sleep(1.0)  # inside the import
        began = time.monotonic()
        code, console = watcher.stop()
        took = time.monotonic() - began
    finally:
        Watcher.end(watcher)
        capture.close()
    assert code == 0 and took < 5, (took, console)
    assert "stopped watching after 1 try" in console and "Traceback" not in console
    assert _workers_of(folder) == []
