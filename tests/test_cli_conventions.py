"""What every command shares: a progress bar on a terminal for what runs long (drawn on stderr,
erased at the end, never into a pipe), -V, -q and -v before or after the command, and shell
completion that stays off the start-up path."""

from __future__ import annotations

import ctypes.util
import gc
import io
import os
import re
import subprocess
import sys

import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, ROOT, slamviz
from students import student_file

from slamviz import __version__
from slamviz.cli import main
from slamviz.sinks import console

BAR = re.compile(r"\[[#.]{30}\] \d+/\d+ ")
STUDY = ("consistency", "loop", "--landmarks", "8", "--steps", "12", "--runs", "4", "--workers", "2", "--json")


class Terminal(io.StringIO):
    """A stream that says it is a terminal, keeping every byte written to it."""

    def isatty(self) -> bool:
        return True


def screen(text: str) -> list[str]:
    """The lines a terminal shows after ``text``: \\r returns to the line's start, ESC[K erases to its end."""
    lines, line, column = [], [], 0
    for token in re.split(r"(\r|\n|\x1b\[K)", text):
        if token == "\n":
            lines.append("".join(line))
            line, column = [], 0
        elif token == "\r":
            column = 0
        elif token == "\x1b[K":
            del line[column:]
        else:
            line[column:column + len(token)] = token
            column += len(token)
    return lines + (["".join(line)] if line else [])


@pytest.fixture
def at_once(monkeypatch):
    """Every update of a bar drawn, however short the run (the bar otherwise waits for 1 s)."""
    monkeypatch.setattr(console, "DELAY_S", 0.0)
    monkeypatch.setattr(console, "REFRESH_S", 0.0)


def run(monkeypatch, args, stdout=None, stderr=None) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``slamviz ARGS`` in this process, each stream as given (a
    ``Terminal`` or a plain one, the same object for both where a test wants one screen)."""
    stdout, stderr = stdout or io.StringIO(), stderr or io.StringIO()
    monkeypatch.setattr(sys, "stdout", stdout)
    monkeypatch.setattr(sys, "stderr", stderr)
    code = main([str(a) for a in args])
    return code, stdout.getvalue(), stderr.getvalue()


def commands(tmp_path):
    """(command line, what its bar counts) of each command that runs long on big inputs."""
    good, bad = student_file(tmp_path), student_file(tmp_path, "noise_not_rotated")
    sweep = ("sweep", BUNDLED_DATA, "--param", "sigma_r=0.05,0.2", "--json", "--headless", "--save", tmp_path / "s.rrd")
    return {
        "consistency": (STUDY, "4/4 runs"),
        "sweep": (sweep, "2/2 runs"),
        "check": (("check", good, bad), "2/2 submissions"),
        "eval": (("eval", BUNDLED_DATA, "--json"), "59/59 steps"),
        "compare": (("compare", BUNDLED_DATA, "--json", "--headless", "--save", tmp_path / "c.rrd"), "118/118 steps"),
    }


@pytest.mark.parametrize("command", ["consistency", "sweep", "check", "eval", "compare"])
def test_a_long_run_draws_its_bar_on_a_terminal_and_erases_it(command, tmp_path, monkeypatch, at_once):
    if command == "compare":
        pytest.importorskip("gtsam")
    args, count = commands(tmp_path)[command]
    terminal = Terminal()
    code, _, err = run(monkeypatch, args, stderr=terminal)
    assert code in (0, 1), err
    assert BAR.search(err) and f"] {count}" in err, err[-300:]
    assert not any(BAR.search(line) for line in screen(err)), screen(err)  # what is left on the screen


@pytest.mark.skipif(ctypes.util.find_library("vulkan") is None, reason="no Vulkan loader installed")
def test_figures_count_their_figures_on_the_bar(tmp_path, monkeypatch, at_once):
    """figures renders for seconds (7 s for the course's twelve): its bar counts them."""
    recording = tmp_path / "run.rrd"
    assert slamviz("play", BUNDLED_DATA, "--save", recording).returncode == 0
    terminal = Terminal()
    code, _, err = run(monkeypatch, ("figures", recording, "-o", tmp_path / "figures"), stderr=terminal)
    assert code == 0, err
    made = len(list((tmp_path / "figures").iterdir()))
    assert f"] {made}/{made} figures" in err and not any(BAR.search(line) for line in screen(err)), screen(err)


def test_the_class_table_streams_its_rows_under_the_bar_on_one_terminal(tmp_path, monkeypatch, at_once):
    """stdout and stderr the same terminal: each row at the start of its line, the bar after it."""
    good, bad = student_file(tmp_path), student_file(tmp_path, "noise_not_rotated")
    terminal = Terminal()
    code, _, _ = run(monkeypatch, ("check", good, bad), stdout=terminal, stderr=terminal)
    shown = screen(terminal.getvalue())
    assert code == 1 and BAR.search(terminal.getvalue())
    assert [line.split()[0] for line in shown] == ["submission", str(good), str(bad), "2"], shown


@pytest.mark.parametrize("flags, stream", [((), io.StringIO), (("-q",), Terminal)], ids=["not a terminal", "-q"])
def test_no_bar_is_drawn_into_a_pipe_nor_with_q(flags, stream, monkeypatch, at_once):
    code, out, err = run(monkeypatch, (*flags, *STUDY), stderr=stream())
    assert code == 0 and err == "" and out.startswith('{"runs": 4')


def test_a_real_terminal_shows_the_bar_after_a_second_and_a_pipe_nothing():
    """The command as a user starts it, its stderr a pseudo-terminal: the bar appears once the
    runs have taken DELAY_S and is erased before the command ends."""
    # 150 steps: the runs take about 2 s on an idle machine; with 60 they took 0.8 s, under DELAY_S, and no bar was drawn
    study = ("consistency", "loop", "--landmarks", "8", "--steps", "150", "--runs", "8", "--workers", "1", "--json")
    leader, follower = os.openpty()
    with subprocess.Popen([sys.executable, "-m", "slamviz", *study], stdout=subprocess.PIPE, stderr=follower) as child:
        os.close(follower)
        drawn = b""
        while chunk := _read(leader):
            drawn += chunk
        out = child.stdout.read()
    os.close(leader)
    assert child.returncode == 0 and out.startswith(b'{"runs": 8')
    text = drawn.decode()
    assert BAR.search(text) and "/8 runs" in text and text.endswith("\r\x1b[K"), text[-200:]
    piped = slamviz(*STUDY)
    assert piped.returncode == 0 and piped.stderr == ""


def _read(fd: int) -> bytes:
    """What the terminal's other end wrote, b"" once it is closed (Linux says EIO)."""
    try:
        return os.read(fd, 4096)
    except OSError:
        return b""


def test_V_is_version():
    short, long = slamviz("-V"), slamviz("--version")
    assert short.returncode == long.returncode == 0 and short.stdout == long.stdout == f"slamviz {__version__}\n"


@pytest.mark.parametrize("where", ["before", "after"])
def test_q_says_nothing_but_the_results_and_errors(where, tmp_path):
    saved = tmp_path / "a.rrd"
    args = ("play", str(BUNDLED_DATA), "--headless", "--save", str(saved))
    loud = slamviz(*args)
    quiet = slamviz(*(("-q", *args) if where == "before" else (*args, "-q")))
    assert loud.stdout.startswith("slamviz: 59 records processed")
    assert quiet.returncode == 0 and (quiet.stdout, quiet.stderr) == ("", "") and saved.stat().st_size > 0
    missing = slamviz("-q", "eval", str(tmp_path / "none.txt"))
    assert missing.returncode == 2 and missing.stderr.count("\n") == 1 and "none.txt" in missing.stderr


def test_q_keeps_a_plays_result_and_its_warnings(tmp_path):
    """With truth the mean errors are the run's result; a landmark never placed is a warning."""
    quiet = slamviz("-q", "play", str(BUNDLED_DATA), "--truth", str(BUNDLED_TRUTH), "--save", str(tmp_path / "a.rrd"))
    assert quiet.returncode == 0 and quiet.stdout == "slamviz: landmark error mean: Euclidean 0.2222 m, Mahalanobis 0.8070\n"
    log = tmp_path / "bearings.log"  # one bearing of a landmark: never placed, the pose is dead reckoning
    log.write_text("slamviz-log 1\nsetting sensor bearing\nobserve 0 0.5\ncontrol 1.0 0.0\n")
    warned = slamviz("-q", "play", str(log), "--save", str(tmp_path / "b.rrd"))
    assert warned.returncode == 0 and "never placed" in warned.stdout + warned.stderr, warned


def test_v_says_where_the_runs_execute_and_how_long_each_phase_took():
    plain, verbose = slamviz(*STUDY), slamviz("-v", *STUDY)
    assert verbose.returncode == 0 and verbose.stdout == plain.stdout
    lines = verbose.stderr.splitlines()
    assert lines[0] == "slamviz: runs on local: 2 worker processes"
    assert re.fullmatch(r"slamviz: consistency: \d+\.\d\d s, after \d+\.\d\d s importing it and parsing its options", lines[-1])
    read = slamviz("eval", str(BUNDLED_DATA), "-v").stderr.splitlines()[0]
    assert re.fullmatch(rf"slamviz: read {re.escape(str(BUNDLED_DATA))}: 59 records in \d+\.\d\d s", read)


def test_q_and_v_together_is_a_one_line_usage_error():
    result = slamviz("-q", "-v", "eval", str(BUNDLED_DATA))
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "not allowed with" in result.stderr


def complete(line: str, tmp_path, by_fd: bool = False) -> list[str]:
    """What ``slamviz`` offers for ``line`` (the cursor at its end), asked as argcomplete's shell
    hook asks: the line in COMP_LINE and COMP_POINT, the answer on fd 8 or in a named file."""
    pytest.importorskip("argcomplete")
    answer = tmp_path / "completions"
    env = {**os.environ, "_ARGCOMPLETE": "1", "COMP_LINE": line, "COMP_POINT": str(len(line)), "_ARGCOMPLETE_IFS": "\n"}
    if by_fd:  # as bash's hook: the answer on fd 8, opened by the shell
        done = subprocess.run(["bash", "-c", 'exec "$0" -m slamviz 8>"$1"', sys.executable, str(answer)], env=env,
                              capture_output=True)
    else:
        done = subprocess.run([sys.executable, "-m", "slamviz"], env={**env, "_ARGCOMPLETE_STDOUT_FILENAME": str(answer)},
                              capture_output=True)
    assert done.returncode == 0 and done.stdout == b"", done.stderr
    return answer.read_text().split()


def test_completion_offers_the_commands_and_the_chosen_commands_options(tmp_path):
    assert complete("slamviz pl", tmp_path) == ["play"]
    assert complete("slamviz play data.txt --tr", tmp_path, by_fd=True) == ["--truth"]
    assert complete("slamviz -q con", tmp_path) == ["consistency"]
    assert {"--executor", "--quiet", "--verbose"} <= set(complete("slamviz check --", tmp_path))


@pytest.mark.parametrize("hook", [
    {"_ARGCOMPLETE": "abc", "COMP_LINE": "slamviz e", "COMP_POINT": "9"},
    {"_ARGCOMPLETE": "", "COMP_LINE": "slamviz e", "COMP_POINT": "9"},
    {"_ARGCOMPLETE": "1"},  # no COMP_LINE
    {"_ARGCOMPLETE": "1", "COMP_LINE": "slamviz e", "COMP_POINT": "\u00b2"},  # isdigit, yet no int
])
def test_a_hook_whose_variables_are_not_argcompletes_prints_nothing(hook):
    pytest.importorskip("argcomplete")
    env = {k: v for k, v in os.environ.items() if k not in ("COMP_LINE", "COMP_POINT")}
    done = subprocess.run([sys.executable, "-m", "slamviz"], env={**env, **hook}, capture_output=True)
    assert (done.returncode, done.stdout, done.stderr) == (1, b"", b"")


def test_help_does_not_import_argcomplete():
    code = (
        "import sys, runpy\nsys.argv = ['slamviz', '--help']\n"
        "try:\n    runpy.run_module('slamviz', run_name='__main__')\nexcept SystemExit:\n    pass\n"
        "print('argcomplete' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout
    assert out.strip().splitlines()[-1] == "False"


def test_an_unknown_option_is_the_commands_error_pointing_at_its_help():
    result = slamviz("play", str(BUNDLED_DATA), "--bogus")
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr == "slamviz play: unrecognized arguments: --bogus (see slamviz play --help)\n"


def test_only_the_command_as_a_process_freezes_its_objects_before_the_interpreter_ends():
    """The console script's main() ends with gc.freeze (the interpreter's teardown then skips a
    full collection over every object: 0.15-0.2 s of a 1 s play); main(argv) in a caller's process
    leaves the collector as it was."""
    frozen = gc.get_freeze_count()
    assert main(["eval", str(BUNDLED_DATA)]) == 0
    assert gc.get_freeze_count() == frozen
    code = (f"import gc, sys\nsys.argv = ['slamviz', 'eval', {str(BUNDLED_DATA)!r}]\n"
            "from slamviz.cli import main\ncode = main()\nprint(gc.get_freeze_count() > 0, code)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert done.stdout.splitlines()[-1] == "True 0", done.stderr
