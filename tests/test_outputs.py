"""What is written, and what is said about it: the outcome decided at the rename, temporary files
that never outlive a run, modes kept, a full disk in one line, serving on one address."""

from __future__ import annotations

import os
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path
from urllib.parse import quote

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb
import rrd
from conftest import BUNDLED_DATA, consecutive_free_ports, slamviz

from slamviz.errors import SlamvizError
from slamviz.sinks.atomic import atomic_path, write_texts_atomic
from slamviz.sinks.rerun.serve import GRPC_PORT, WEB_PORT
from slamviz.sinks.stopping import Stopped, StopRequests, commit

ANSI = "\x1b["

# Runs slamviz's CLI with the ``rerun rrd verify`` child replaced by one that first sends SIGNUM
# to slamviz (HOW=pid) or to slamviz's whole process group (HOW=group), then verifies for real.
DURING_VERIFY = """
import sys
import slamviz.sinks.rerun.output as output
how, signum = sys.argv.pop(1), sys.argv.pop(1)
real = output.rerun_binary()
output.rerun_command = lambda: [sys.executable, "-c", SIGNALLER, how, signum, real]
from slamviz.cli import main
sys.exit(main(sys.argv[1:]))
"""
SIGNALLER = """
import os, sys
how, signum, real = sys.argv[1], int(sys.argv[2]), sys.argv[3]
if how == "group":
    os.killpg(os.getpgid(os.getppid()), signum)
else:
    os.kill(os.getppid(), signum)
os.execv(real, [real, *sys.argv[4:]])
"""

# Runs slamviz's CLI with every file it writes limited to LIMIT bytes (RLIMIT_FSIZE): writes past
# it fail with EFBIG, as they fail with ENOSPC on a full disk, and no root is needed.
FILE_SIZE_LIMITED = """
import resource, signal, sys
sys.dont_write_bytecode = True  # Python's .pyc writer would leave caches cut short by the limit
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
limit = int(sys.argv.pop(1))
resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
from slamviz.cli import main
sys.exit(main(sys.argv[1:]))
"""

# Runs slamviz's CLI and says on stderr when a serve has logged everything and waits for Ctrl-C.
SERVING = """
import sys
import slamviz.sinks.rerun.output as output
wait = output.until_stopped
def announced():
    print("test: waiting", file=sys.stderr, flush=True)
    wait()
output.until_stopped = announced
from slamviz.cli import main
sys.exit(main(sys.argv[1:]))
"""


def no_display() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}


def one_line(stderr: str) -> str:
    """The single line of a clean failure: no traceback, no colour codes."""
    assert "Traceback" not in stderr and ANSI not in stderr, stderr
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    return lines[0]


def long_data(tmp_path: Path, copies: int = 200) -> Path:
    """The bundled run's controls and measurements repeated: ~58 records per copy."""
    lines = BUNDLED_DATA.read_text().splitlines()
    path = tmp_path / "long.txt"
    path.write_text("\n".join([lines[0]] + lines[1:] * copies) + "\n")
    return path


# -- the outcome, decided at the rename ----------------------------------------------------------

@pytest.mark.parametrize("how", ["pid", "group"])
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_verification_writes_nothing_and_says_so(tmp_path, how, signum):
    out = tmp_path / "out.rrd"
    out.write_bytes(b"an earlier recording")
    result = subprocess.run(
        [sys.executable, "-c", DURING_VERIFY.replace("SIGNALLER", repr(SIGNALLER)), how, str(int(signum)),
         "play", str(BUNDLED_DATA), "--save", str(out)],
        check=False, capture_output=True, text=True, start_new_session=True,  # a group of its own to signal
    )
    assert result.returncode == 128 + signum
    assert one_line(result.stderr) == f"slamviz: stopped by {signum.name}; no output written"
    assert out.read_bytes() == b"an earlier recording"
    assert [p.name for p in tmp_path.iterdir()] == ["out.rrd"]


def test_a_stop_requested_before_the_commit_keeps_the_old_file(tmp_path):
    out = tmp_path / "out.txt"
    out.write_text("old")
    stopped = pytest.raises(Stopped, match="stopped by SIGTERM; no output written")
    with StopRequests(), stopped, atomic_path(out) as tmp:
        tmp.write_text("new")
        signal.raise_signal(signal.SIGTERM)
    assert out.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_a_signal_once_the_rename_has_begun_is_too_late_to_undo_it():
    renamed = []

    def rename_then_signal():
        renamed.append(True)
        signal.raise_signal(signal.SIGTERM)

    with StopRequests() as stop:
        commit(rename_then_signal)
        signal.raise_signal(signal.SIGINT)
        stop.check()  # nothing raised: the output is written, and nothing will say otherwise
    assert renamed == [True]


def test_a_stop_during_a_stream_does_not_claim_nothing_was_written(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "slamviz", "play", str(long_data(tmp_path)), "--stdout"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    try:
        assert len(proc.stdout.read(1 << 20)) == 1 << 20  # the stream is well under way
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 143
    assert one_line(stderr.decode()) == "slamviz: stopped by SIGTERM; the stream was cut short"


def test_a_stream_whose_reader_stops_reading_still_ends_on_sigterm(tmp_path):
    """``play --stdout | sleeping-reader``: the writes block, and SIGTERM still ends the run."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "slamviz", "play", str(long_data(tmp_path)), "--stdout"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    try:
        assert len(proc.stdout.read(1 << 16)) == 1 << 16  # then nothing more is read
        time.sleep(2)  # the pipe fills and the writes block
        proc.send_signal(signal.SIGTERM)
        stderr = b""
        deadline = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert proc.returncode == 143, "SIGTERM did not end a run whose reader stopped reading"
        stderr = proc.stderr.read()
    finally:
        proc.kill()
    assert one_line(stderr.decode()) == "slamviz: stopped by SIGTERM; the stream was cut short"


def test_a_sigterm_once_the_recording_is_in_place_still_ends_with_its_summary(tmp_path):
    """A signal after the rename (the new file complete and verified) is dropped: the run says what
    it wrote and exits 0, not killed by the default handler with no word (seen at 4.7-5.3 s into a
    1000-tree play). The signal is sent by play's own summary line, just before it prints."""
    out = tmp_path / "x.rrd"
    code = (
        "import os, signal, sys\n"
        "import slamviz.cli.play as play\n"
        "said = play.status\n"
        "def late(*a, **k):\n"
        "    os.kill(os.getpid(), signal.SIGTERM)\n"
        "    said(*a, **k)\n"
        "play.status = late\n"
        "from slamviz.cli import main\n"
        f"sys.exit(main(['play', {str(BUNDLED_DATA)!r}, '--save', {str(out)!r}]))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, (done.returncode, done.stderr)
    assert f"wrote {out}" in done.stdout and rrd.rows(out, "covariance/P")


@pytest.mark.parametrize("signum, code, said", [
    (signal.SIGTERM, 143, "slamviz: stopped by SIGTERM; no output written"),
    (signal.SIGINT, 130, "slamviz: interrupted"),
])
def test_a_signal_to_eval_mid_run_is_one_line(tmp_path, signum, code, said):
    """eval runs no StopRequests: SIGTERM ended it silently (exit 143, no line). (Sent during the
    CLI's own imports, which take a second, a signal was a traceback or silent too; that window is
    answered now from main() on, but a test cannot aim inside it reliably on a busy machine.)"""
    proc = subprocess.Popen([sys.executable, "-m", "slamviz", "eval", str(long_data(tmp_path)), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(5.0)
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == code and err.splitlines() == [said] and out == "", err[-2000:]


# -- verification ------------------------------------------------------------------------------------

def _recording(path: Path) -> bytes:
    from slamviz.sinks.rerun.output import recording_file

    with recording_file(path, rrb.Blueprint()) as rec:
        rec.log("x", rr.Points2D([[0.0, 1.0]]))
    return path.read_bytes()


def test_the_verifier_passes_a_whole_recording_only_and_names_the_first_problem(tmp_path):
    from slamviz.sinks.rerun.output import verify

    whole = _recording(tmp_path / "whole.rrd")
    verify(tmp_path / "whole.rrd", "whole.rrd")
    (tmp_path / "cut.rrd").write_bytes(whole[: len(whole) // 2])
    with pytest.raises(SlamvizError, match=r"^cut\.rrd: the recording failed verification \(.*footer.*\); nothing written$"):
        verify(tmp_path / "cut.rrd", "cut.rrd")


def test_a_verifier_that_ends_early_fails_the_recording_and_keeps_the_old_file(tmp_path, monkeypatch):
    """The verifier's verdict is the answer, in one line."""
    from slamviz.sinks.rerun import output

    monkeypatch.setattr(output, "rerun_command", lambda: [sys.executable, "-c", "print('refused'); raise SystemExit(3)"])
    out = tmp_path / "out.rrd"
    out.write_bytes(b"an earlier recording")
    with pytest.raises(SlamvizError, match=r"out\.rrd: the recording failed verification \(refused\); nothing written"):
        _recording(out)
    assert out.read_bytes() == b"an earlier recording"
    assert [p.name for p in tmp_path.iterdir()] == ["out.rrd"]


def test_a_failure_mid_recording_leaves_no_pump_behind_and_the_old_file_untouched(tmp_path, monkeypatch):
    """The pump's output is closed once the block has failed: by then the abandoned pump has read
    to the end of the pipe (a late write would land in whatever file reused the descriptor). Its
    reads are made slow here, so that the end of the pipe comes well after Rerun's."""
    from slamviz.sinks.rerun import pump
    from slamviz.sinks.rerun.output import recording_file

    class SlowReads:
        def __getattr__(self, name):
            return getattr(os, name)

        def read(self, fd, n):
            time.sleep(0.02)
            return os.read(fd, n)

    monkeypatch.setattr(pump, "os", SlowReads())
    monkeypatch.setattr(pump, "READ_BYTES", 4096)
    out = tmp_path / "out.rrd"
    out.write_bytes(b"an earlier recording")
    points = np.random.default_rng(0).random((2000, 2))
    with pytest.raises(ZeroDivisionError), recording_file(out, rrb.Blueprint()) as rec:
        for i in range(10):
            rec.set_time("step", sequence=i)
            rec.log("points", rr.Points2D(points + i))
        1 / 0
    assert [t for t in threading.enumerate() if t.name == "slamviz-pump"] == []
    assert out.read_bytes() == b"an earlier recording"
    assert [p.name for p in tmp_path.iterdir()] == ["out.rrd"]


def test_a_stop_while_the_pump_writes_the_last_of_the_pipe_leaves_no_pump_behind(tmp_path, monkeypatch):
    """Ctrl-C as the pump writes the pipe's tail to a slow output: the stop is the answer, and the
    pump has stopped writing before the output is closed (found by review: the wait above once
    covered the block's own exceptions only)."""
    from slamviz.sinks.rerun import pump
    from slamviz.sinks.rerun.output import recording_file

    class SlowWrites:
        def __getattr__(self, name):
            return getattr(os, name)

        def write(self, fd, data):
            time.sleep(0.01)
            return os.write(fd, data[:4096])

    finish = pump.Pump.finish

    def stopped_meanwhile(self):
        StopRequests.current().signum = signal.SIGINT
        finish(self)

    monkeypatch.setattr(pump, "os", SlowWrites())
    monkeypatch.setattr(pump.Pump, "finish", stopped_meanwhile)
    out = tmp_path / "out.rrd"
    out.write_bytes(b"an earlier recording")
    points = np.random.default_rng(0).random((2000, 2))
    with StopRequests(), pytest.raises(Stopped, match="stopped by SIGINT"), recording_file(out, rrb.Blueprint()) as rec:
        for i in range(5):
            rec.set_time("step", sequence=i)
            rec.log("points", rr.Points2D(points + i))
    assert [t for t in threading.enumerate() if t.name == "slamviz-pump"] == []
    assert out.read_bytes() == b"an earlier recording"
    assert [p.name for p in tmp_path.iterdir()] == ["out.rrd"]


# -- temporary files ---------------------------------------------------------------------------

def test_a_pipe_or_device_is_refused_not_replaced(tmp_path):
    """A rename would put a regular file where the pipe (or, as root, /dev/null) was."""
    pipe = tmp_path / "pipe"
    os.mkfifo(pipe)
    with pytest.raises(SlamvizError, match=r"pipe: expected a file to write, found a pipe"):
        write_texts_atomic({pipe: "x"})
    assert stat.S_ISFIFO(os.lstat(pipe).st_mode) and sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]


def test_a_write_to_a_symbolic_link_goes_to_the_file_it_names(tmp_path):
    (tmp_path / "real.txt").write_text("old")
    (tmp_path / "link.txt").symlink_to("real.txt")
    write_texts_atomic({tmp_path / "link.txt": "new"})
    assert (tmp_path / "link.txt").is_symlink() and (tmp_path / "real.txt").read_text() == "new"


def test_the_temporary_file_is_beside_the_destination_and_names_it_and_the_writer(tmp_path):
    with atomic_path(tmp_path / "out.rrd") as tmp:
        assert tmp.parent == tmp_path
        prefix, suffix = f".out.rrd.{os.getpid()}.", ".part.rrd"
        assert tmp.name.startswith(prefix) and tmp.name.endswith(suffix) and len(tmp.name) > len(prefix + suffix)
        assert tmp.exists()


@pytest.mark.parametrize("failure", [ValueError("a bug"), KeyboardInterrupt(), SystemExit(3)])
def test_the_temporary_files_are_removed_on_every_exit_python_sees(tmp_path, failure):
    out = tmp_path / "out.txt"
    out.write_text("old")
    with pytest.raises(type(failure)), atomic_path(out) as tmp:
        tmp.write_text("half")
        raise failure
    assert out.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_a_killed_run_leaves_a_temporary_file_that_the_next_run_removes(tmp_path):
    out = tmp_path / "data.txt"
    killed = subprocess.run([sys.executable, "-c", (
        "import os, signal, sys\n"
        "from slamviz.sinks.atomic import atomic_path\n"
        "with atomic_path(sys.argv[1]) as tmp:\n"
        "    tmp.write_text('half')\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
    ), str(out)], check=False)
    assert killed.returncode == -signal.SIGKILL
    (left,) = tmp_path.iterdir()
    assert left.name.startswith(".data.txt.") and left.name.endswith(".part.txt")
    result = slamviz("simulate", "course", "--seed", "16833", "-o", str(out))
    assert result.returncode == 0, result.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["data.txt"]
    assert out.read_bytes() == BUNDLED_DATA.read_bytes()  # the bundled data's own command


def test_only_the_temporary_files_of_gone_processes_are_removed(tmp_path):
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    names = {
        "dead": f".data.txt.{gone.pid}.ab12_xyz.part.txt",
        "live": f".data.txt.{os.getpid()}.ab12_xyz.part.txt",  # a concurrent writer: this process
        "no pid": ".data.txt.ab12_xyz.part.txt",
        "other file": f".data.txt.5.txt.{gone.pid}.ab12_xyz.part.txt",  # data.txt.5.txt's
    }
    for name in names.values():
        (tmp_path / name).write_text("partial")
    write_texts_atomic({tmp_path / "data.txt": "new\n"})
    left = {p.name for p in tmp_path.iterdir()}
    assert left == {"data.txt"} | (set(names.values()) - {names["dead"]})


# -- modes -------------------------------------------------------------------------------------

@pytest.mark.parametrize("mode", [0o444, 0o640, 0o604])
def test_a_replaced_recording_keeps_its_mode(tmp_path, mode):
    out = tmp_path / "out.rrd"
    out.write_bytes(b"old")
    out.chmod(mode)
    result = slamviz("play", str(BUNDLED_DATA), "--save", str(out))
    assert result.returncode == 0, result.stderr
    assert stat.S_IMODE(out.stat().st_mode) == mode
    assert rrd.verify(out).returncode == 0


def test_a_replaced_text_keeps_its_mode_and_a_new_one_follows_the_umask(tmp_path):
    old, new = tmp_path / "old.txt", tmp_path / "new.txt"
    old.write_text("old")
    old.chmod(0o444)
    umask = os.umask(0o027)
    try:
        write_texts_atomic({old: "replaced\n", new: "new\n"})
    finally:
        os.umask(umask)
    assert old.read_text() == "replaced\n" and stat.S_IMODE(old.stat().st_mode) == 0o444
    assert stat.S_IMODE(new.stat().st_mode) == 0o640


# -- a full disk -------------------------------------------------------------------------------

def limited(limit: int, *args: str, **kwargs) -> subprocess.CompletedProcess[str]:
    kwargs.setdefault("stdout", subprocess.PIPE)
    return subprocess.run(
        [sys.executable, "-c", FILE_SIZE_LIMITED, str(limit), *args],
        check=False, stderr=subprocess.PIPE, text=True, **kwargs,
    )


@pytest.mark.parametrize("limit", [0, 500, 100_000], ids=["full from the start", "no room for the blueprint",
                                                       "fills mid-run"])
def test_a_recording_that_does_not_fit_is_one_line_and_keeps_the_old_file(tmp_path, limit):
    out = tmp_path / "out.rrd"
    out.write_bytes(b"an earlier recording")
    result = limited(limit, "play", str(BUNDLED_DATA), "--save", str(out), timeout=120)
    assert result.returncode == 2
    assert one_line(result.stderr) == f"slamviz: {out}: cannot write there: File too large; nothing written"
    assert out.read_bytes() == b"an earlier recording"
    assert [p.name for p in tmp_path.iterdir()] == ["out.rrd"]


STUDIES = {
    "sweep": ["sweep", str(BUNDLED_DATA), "--param", "sigma_x=0.1,0.2", "--workers", "1"],
    "consistency": ["consistency", "course", "--runs", "2", "--workers", "1"],
}


@pytest.mark.parametrize("limit", [500, 20_000], ids=["no room for the blueprint", "fills mid-run"])
@pytest.mark.parametrize("study", STUDIES)
def test_a_study_recording_that_does_not_fit_is_one_line(tmp_path, study, limit):
    out = tmp_path / f"{study}.rrd"
    result = limited(limit, *STUDIES[study], "--save", str(out), timeout=120)
    assert result.returncode == 2
    assert one_line(result.stderr) == f"slamviz: {out}: cannot write there: File too large; nothing written"
    assert list(tmp_path.iterdir()) == []


def test_simulate_on_a_full_disk_is_one_line(tmp_path):
    result = limited(0, "simulate", "course", "-o", str(tmp_path / "d.txt"), "--truth-out", str(tmp_path / "t.txt"))
    assert result.returncode == 2
    assert one_line(result.stderr) == f"slamviz: {tmp_path / 'd.txt'}: cannot write there: File too large; nothing written"
    assert list(tmp_path.iterdir()) == []


def test_a_stream_to_a_file_at_its_size_limit_is_one_line_before_anything(tmp_path):
    """No room for a first byte: the first step says so (Rerun's own writer would hang there)."""
    with open(tmp_path / "stream.rrd", "w") as stream:
        result = limited(0, "play", str(BUNDLED_DATA), "--stdout", stdout=stream, timeout=120)
    assert result.returncode == 2
    assert one_line(result.stderr) == "slamviz: stdout: cannot write there: File too large; nothing written"


def test_a_stream_to_a_file_that_does_not_fit_is_one_line(tmp_path):
    with open(tmp_path / "stream.rrd", "w") as stream:
        result = limited(100_000, "play", str(BUNDLED_DATA), "--stdout", stdout=stream)
    assert result.returncode == 2
    line = one_line(result.stderr)
    assert line.startswith("slamviz: stdout: cannot write there: ") and line.endswith("; the stream was cut short")


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full here")
def test_a_stream_to_a_full_device_is_one_line():
    """Rerun's own writer, given /dev/full, blocked every later logging call, and SIGTERM with them."""
    with open("/dev/full", "w") as full:
        result = subprocess.run([sys.executable, "-m", "slamviz", "play", str(BUNDLED_DATA), "--stdout"],
                                check=False, stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
    assert result.returncode == 2
    assert one_line(result.stderr) == "slamviz: stdout: cannot write there: No space left on device; nothing written"


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full here")
def test_printed_output_on_a_full_device_is_one_line():
    with open("/dev/full", "w") as full:
        result = subprocess.run([sys.executable, "-m", "slamviz", "eval", str(BUNDLED_DATA), "--json"],
                                check=False, stdout=full, stderr=subprocess.PIPE, text=True)
    assert result.returncode == 2
    assert one_line(result.stderr) == "slamviz: cannot write the output: No space left on device"


# -- a closed pipe -----------------------------------------------------------------------------

def test_a_stream_whose_reader_leaves_ends_at_once(tmp_path):
    """``play --stdout | head -c 100``: the run (about 100 s in full) ends at its next write."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "slamviz", "play", str(long_data(tmp_path)), "--stdout"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    try:
        assert len(proc.stdout.read(100)) == 100
        proc.stdout.close()
        _, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == -signal.SIGPIPE  # as any Unix tool: the shell shows 141
    assert stderr == b""


# -- serving -----------------------------------------------------------------------------------

def listeners(port: int) -> set[str]:
    """The addresses a TCP socket listens on at ``port``, from /proc/net/tcp and tcp6."""
    found = set()
    for table, family in (("/proc/net/tcp", socket.AF_INET), ("/proc/net/tcp6", socket.AF_INET6)):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                raw = bytes.fromhex(address)
                raw = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))  # host-order words
                found.add(socket.inet_ntop(family, raw))
    return found


@pytest.fixture
def free_ports():
    if not Path("/proc/net/tcp").exists():
        pytest.skip("no /proc/net/tcp to read listening sockets from")
    if listeners(GRPC_PORT) or listeners(WEB_PORT):
        pytest.skip(f"ports {GRPC_PORT} and {WEB_PORT} are in use here")


def ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6) as probe:
            probe.bind(("::1", 0))
    except OSError:
        return False
    return True


@pytest.mark.parametrize("bind, host, reach", [
    (None, "127.0.0.1", "to this machine only"),
    ("0.0.0.0", socket.gethostname(), "to the whole network: anyone who can reach this machine can read the recording"),
    pytest.param("::1", "[::1]", "to this machine only",
                 marks=pytest.mark.skipif(not ipv6_loopback(), reason="no IPv6 loopback here")),
])
def test_serve_listens_where_it_says_and_stops_on_ctrl_c(free_ports, bind, host, reach):
    flags = ["--bind", bind] if bind else []
    proc = subprocess.Popen(
        [sys.executable, "-c", SERVING, "play", str(BUNDLED_DATA), "--serve", *flags],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=no_display(),
    )
    try:
        said = [proc.stderr.readline() for _ in range(3)]
        assert said[2] == "test: waiting\n", said
        address = bind or "127.0.0.1"
        assert listeners(GRPC_PORT) == {address} and listeners(WEB_PORT) == {address}
        assert said[0].startswith(f"slamviz: serving the web viewer (port {WEB_PORT}) and the recording "
                                  f"(gRPC, port {GRPC_PORT}) on {address}, {reach}")
        grpc = quote(f"rerun+http://{host}:{GRPC_PORT}/proxy", safe="")
        assert said[1] == f"slamviz: open http://{host}:{WEB_PORT}/?url={grpc}\n"
        page_host = "[::1]" if bind == "::1" else "127.0.0.1"
        with urllib.request.urlopen(f"http://{page_host}:{WEB_PORT}/") as page:
            assert page.status == 200 and b"<html" in page.read()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0 and stderr == ""
    assert stdout == "slamviz: 59 records processed\n"
    assert not listeners(GRPC_PORT) and not listeners(WEB_PORT)


def test_the_web_viewer_does_not_outlive_a_killed_serve(free_ports):
    proc = subprocess.Popen([sys.executable, "-c", SERVING, "play", str(BUNDLED_DATA), "--serve"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=no_display())
    try:
        said = [proc.stderr.readline() for _ in range(3)]
        assert said[2] == "test: waiting\n" and listeners(WEB_PORT) == {"127.0.0.1"}, said
        proc.kill()  # SIGKILL: slamviz can clean nothing up itself
        proc.wait(timeout=30)
    finally:
        proc.kill()
    deadline = time.monotonic() + 10
    while listeners(WEB_PORT) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not listeners(WEB_PORT)  # the port is free for the next --serve


def test_serve_on_a_taken_port_is_one_line(free_ports):
    with socket.socket() as taken:
        taken.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # past a TIME_WAIT of an earlier test
        taken.bind(("127.0.0.1", WEB_PORT))
        taken.listen()
        result = slamviz("play", str(BUNDLED_DATA), "--serve", env=no_display())
    assert result.returncode == 2
    assert one_line(result.stderr) == f"slamviz: --serve: cannot listen on 127.0.0.1 port {WEB_PORT}: Address already in use"
    assert not listeners(GRPC_PORT)


def test_a_second_serve_beside_the_first_on_its_own_port():
    """--port N: the page on N, gRPC on N+1; a serve already holding other ports is no obstacle."""
    if not Path("/proc/net/tcp").exists():
        pytest.skip("no /proc/net/tcp to read listening sockets from")
    first = consecutive_free_ports(4)
    serves = []
    try:
        for web in (first, first + 2):
            serves.append(subprocess.Popen(
                [sys.executable, "-c", SERVING, "play", str(BUNDLED_DATA), "--serve", "--port", str(web)],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=no_display(),
            ))
            said = [serves[-1].stderr.readline() for _ in range(3)]
            assert said[2] == "test: waiting\n", said
            assert said[0].startswith(f"slamviz: serving the web viewer (port {web}) and the recording "
                                      f"(gRPC, port {web + 1}) on 127.0.0.1")
        assert all(listeners(port) == {"127.0.0.1"} for port in range(first, first + 4))
        for proc in serves:
            proc.send_signal(signal.SIGINT)
            assert proc.wait(timeout=60) == 0
    finally:
        for proc in serves:
            proc.kill()
    assert not any(listeners(port) for port in range(first, first + 4))


def test_port_goes_with_serve_and_is_bounded(tmp_path):
    result = slamviz("play", str(BUNDLED_DATA), "--port", "20000", "--save", str(tmp_path / "o.rrd"))
    assert result.returncode == 2
    assert one_line(result.stderr) == "slamviz: --port N says where --serve listens; add --serve or drop --port"
    for beyond in ("80", "65535", "9e9"):
        result = slamviz("play", str(BUNDLED_DATA), "--serve", "--port", beyond)
        assert result.returncode == 2 and "--port: expected" in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_bind_goes_with_serve_and_takes_an_address(tmp_path):
    result = slamviz("play", str(BUNDLED_DATA), "--bind", "0.0.0.0", "--save", str(tmp_path / "o.rrd"))
    assert result.returncode == 2
    assert one_line(result.stderr) == "slamviz: --bind ADDR says where --serve listens; add --serve or drop --bind"
    result = slamviz("play", str(BUNDLED_DATA), "--serve", "--bind", "localhost")
    assert result.returncode == 2 and "--bind: expected an IP address such as 127.0.0.1 or 0.0.0.0, found 'localhost'" in result.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("url, says", [
    ("notaurl", "--url notaurl: invalid endpoint"),
    ("rerun+http://127.0.0.1:99999/proxy", "invalid port number"),
    ("rerun://127.0.0.1:1", "--connect: nothing answers at rerun://127.0.0.1:1 (Connection refused)"),
    (None, "--connect: nothing answers at rerun+http://127.0.0.1:9876/proxy (Connection refused)"),
])
def test_connect_to_a_bad_url_or_to_nothing_is_one_line(free_ports, url, says):
    done = slamviz("play", str(BUNDLED_DATA), "--connect", *(["--url", url] if url else []), timeout=60)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and says in done.stderr, done.stderr
    assert "records processed" not in done.stdout


def test_a_file_gets_longer_columns_than_a_viewer(tmp_path):
    """Nobody watches a file while it is written: its small entities are sent every FILE_TICK
    (fewer arrow conversions), a viewer's every TICK (Rerun's own flush interval)."""
    import rerun as rr
    import rerun.blueprint as rrb

    from slamviz.sinks.rerun.columns import FILE_TICK, TICK, Columns
    from slamviz.sinks.rerun.output import new_stream, recording_file

    with recording_file(tmp_path / "x.rrd", rrb.Blueprint()) as rec:
        columns = Columns(rec)
        assert columns.tick == FILE_TICK > TICK
        columns.add("metric", {"step": 0}, rr.Scalars, scalars=[1.0])
        columns.flush()
    assert rrd.rows(tmp_path / "x.rrd", "metric")
    assert Columns(new_stream()).tick == TICK
