"""Mutated files of every format through the real command (in-process): every run ends in exit 0
with finite strict JSON, or in exit 2 with one line on stderr, no traceback and nothing written.

Seeded (``random.Random``) and bounded (``MUTANTS`` per format, a few seconds each): a
failure names the mutant's number and what was done to it, so it can be replayed. Byte mutations
(flips, inserts, cuts, non-ASCII and control bytes) and token mutations (numbers at the edges of
double precision, non-ASCII digits, huge tokens, keywords out of place, lines repeated, dropped,
swapped) are mixed; some runs add extreme but legal options.
"""

from __future__ import annotations

import random

import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH
from inprocess import one_line_error, run_cli, strict_json

from slamviz.dataset import format_log
from slamviz.dataset.simulate import Scenario, Sensor

SEED = 16
MUTANTS = 300
RECORDED = 3  # mutants per format and ending also run through play --save

ISAM = """\
LANDMARK 0 3 2.0 1.0 0.4 0.1 0.3
ODOMETRY 0 1 1.0 0.0 0.1 0.01 0.001 0.002 0.02 0.003 0.005
LANDMARK 1 7 5.0 1.0 0.4 0.1 0.3
LANDMARK 1 8 4.0 -2.0 0.2 0 0.2
ODOMETRY 1 2 1.0 0.2 -0.05 0.0001 0 0 4e-06 0 4e-06
LANDMARK 2 7 3.1 0.9 0.4 0 0.4
LANDMARK 2 3 1.2 1.1 0.4 0 0.4
"""

#: Numbers the formats read, at the edges of double precision and of the models.
NUMBERS = [
    "0", "-0", "1e308", "-1e308", "1.7976931348623157e308", "1e-320", "1e-170", "1e200", "-1e300", "1e16",
    "-1", "4294967296", "9" * 40, "1e-5", "3.14159", "-3.2", "100", "7",
]
#: Tokens they do not: not finite, not ASCII decimals, huge, keywords out of place.
JUNK = [
    "nan", "inf", "-Infinity", "1e400", "\u0663", "\uff13.\uff15", "1_000", "0x10", "1e", ".", "+", "--1",
    "3.0.0", "9" * 5000, "x" * 100_000, "#", "slamviz-log", "observe", "control", "pose", "landmark", "setting",
    "ODOMETRY", "LANDMARK",
]
BYTES = [b"\x00", b"\xff", b"\r", b"\t", b"\n", b" ", b"\xc2\xa0", b"\xe2\x80\xa8", b"\x0c", b"#", b"-", b"e", b"."]
OPTIONS = [
    ("--update", "batch"), ("--init-cross-cov", "exact"), ("--sigma-x", "1e300"), ("--sigma-r", "1e-300"),
    ("--sigma-beta", "1e-150"), ("--pose-sigmas", "1e-200,1,1e150"), ("--sigma-alpha", "1e154"),
]


def bases() -> dict[str, tuple[bytes, bytes | None]]:
    """The valid files mutated: (data, truth) of each format."""
    scenario = Scenario("loop", landmarks=6, steps=10, sensor=Sensor(9.0), seed=SEED)
    sim = scenario.run()
    course = b"".join(BUNDLED_DATA.read_bytes().splitlines(keepends=True)[:15])
    return {
        "course": (course, BUNDLED_TRUTH.read_bytes()),
        "log": (format_log(sim.first, sim.records, sim.truth, scenario.settings()).encode(), None),
        "isam": (ISAM.encode(), None),
    }


def mutate(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    """One to three mutations of ``data``, and what they were."""
    done = []
    for _ in range(rng.choice([1, 1, 2, 3])):
        kind = rng.choice(["token"] * 6 + ["insert token", "drop token", "line", "flip", "insert bytes", "cut"])
        lines = data.split(b"\n")
        if kind in ("token", "insert token", "drop token") and any(line.split() for line in lines):
            n = rng.choice([i for i, line in enumerate(lines) if line.split()])
            words = lines[n].split()
            i = rng.randrange(len(words))
            new = rng.choice(NUMBERS if rng.random() < 0.7 else JUNK).encode()
            if kind == "token":
                words[i] = new
            elif kind == "insert token":
                words.insert(i, new)
            else:
                del words[i]
            lines[n] = b" ".join(words)
            data = b"\n".join(lines)
            done.append(f"{kind} {new[:20]!r} at line {n + 1} word {i + 1}")
        elif kind == "line" and len(lines) > 1:
            i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
            how = rng.choice(["repeat", "drop", "swap"])
            if how == "repeat":
                lines.insert(j, lines[i])
            elif how == "drop":
                del lines[i]
            else:
                lines[i], lines[j] = lines[j], lines[i]
            data = b"\n".join(lines)
            done.append(f"{how} line {i + 1} (and {j + 1})")
        elif kind == "flip" and data:
            i = rng.randrange(len(data))
            data = data[:i] + bytes([rng.randrange(256)]) + data[i + 1 :]
            done.append(f"flip byte {i}")
        elif kind == "insert bytes":
            i = rng.randrange(len(data) + 1)
            new = rng.choice(BYTES) * rng.randint(1, 3)
            data = data[:i] + new + data[i:]
            done.append(f"insert {new!r} at byte {i}")
        elif kind == "cut" and data:
            i = rng.randrange(len(data))
            data = data[:i] + data[i + rng.randint(1, 40) :]
            done.append(f"cut at byte {i}")
    return data, "; ".join(done)


def assert_clean_end(code: int, out: str, err: str, what: str) -> None:
    """Exit 0 with finite strict JSON and nothing on stderr, or exit 2 with one line."""
    if code == 0:
        assert err == "", f"{what}: exit 0 but stderr: {err[:500]}"
        strict_json(out)
    else:
        one_line_error(code, out, err)


@pytest.mark.filterwarnings("error")  # a numpy RuntimeWarning would be a second line on stderr
@pytest.mark.parametrize("fmt", ["course", "log", "isam"])
def test_mutants_end_in_strict_json_or_one_line(tmp_path, capsys, fmt):
    data, truth = bases()[fmt]
    rng = random.Random(f"{SEED}-{fmt}")
    endings, broke = {0: 0, 2: 0}, 0
    for n in range(MUTANTS):
        folder = tmp_path / str(n)
        folder.mkdir()
        mutant, how = mutate(data, rng)
        (folder / "d.txt").write_bytes(mutant)
        args = ["eval", folder / "d.txt", "--json"]
        if truth is not None and rng.random() < 0.5:
            mutated_truth, truth_how = mutate(truth, rng) if rng.random() < 0.5 else (truth, "as it is")
            (folder / "t.txt").write_bytes(mutated_truth)
            args += ["--truth", folder / "t.txt"]
            how += f"; truth: {truth_how}"
        if rng.random() < 0.3:
            option = rng.choice(OPTIONS)
            args += option
            how += f"; options {option}"
        what = f"{fmt} mutant {n} ({how})"
        code, out, err = run_cli(capsys, *args)
        assert code in endings, f"{what}: exit {code}: {err[:500]}"
        assert_clean_end(code, out, err, what)
        endings[code] += 1
        broke += code == 2 and " at step " in err  # the filter's numbers broke, not the parser
        if code == 2 and endings[2] <= RECORDED:  # recorded too: nothing written, any old file kept
            (folder / "out.rrd").write_bytes(b"an older recording")
            before = sorted(folder.iterdir())
            one_line_error(*run_cli(capsys, "play", *args[1:2], *args[3:], "--save", folder / "out.rrd"))
            assert (folder / "out.rrd").read_bytes() == b"an older recording", f"{what}: play replaced the file"
            assert sorted(folder.iterdir()) == before, f"{what}: play left files behind"
    assert endings[0] >= 10 and endings[2] >= 10 and broke >= 3, (endings, broke)  # every end is reached


def scan_log(sizes: list[int], rng: random.Random) -> str:
    """A log of scans of ``sizes`` returns (random bearings and ranges), a control between each."""
    lines = ["slamviz-log 1"]
    for size in sizes:
        values = [f"{rng.uniform(-3.14159, 3.14159):.6g} {rng.uniform(0.5, 60.0):.6g}" for _ in range(size)]
        lines += [" ".join(["scan", *values]), "control 1 0.05"]
    return "\n".join(lines[:-1]) + "\n"


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("size", [1, 10, 100, 1000, 2001, 10_000])
def test_scans_of_up_to_ten_thousand_returns_end_cleanly(tmp_path, capsys, size):
    """Every size ends in strict JSON or one line; a scan beyond what association takes is
    refused before any work, at its line (once: a first scan of 10^5 returns asked for 298 GiB,
    and one of 1,100 ended in RecursionError)."""
    rng = random.Random(f"{SEED}-scan-{size}")
    data = tmp_path / "d.log"
    data.write_text(scan_log([min(size, 50), size, 3], rng))
    code, out, err = run_cli(capsys, "eval", data, "--json")
    if size > 2000:
        assert one_line_error(code, out, err) == (
            f"slamviz: {data}:4: a scan of {size:,} returns; association (nn, jcbb) takes at most 2,000 per scan"
        )
    else:
        assert code == 0, err
        assert_clean_end(code, out, err, f"a scan of {size}")


@pytest.mark.parametrize("n", range(8))
def test_a_mutated_token_in_a_long_scan_line_is_one_line(tmp_path, capsys, n):
    rng = random.Random(f"{SEED}-long-scan-{n}")
    text = scan_log([5, 10_000], rng)
    lines = text.split("\n")
    words = lines[3].split()
    words[rng.randrange(1, len(words))] = rng.choice(JUNK[:12])
    lines[3] = " ".join(words if n % 2 else words[:-1])  # odd ones also lose their last value
    (tmp_path / "d.log").write_text("\n".join(lines))
    code, out, err = run_cli(capsys, "eval", tmp_path / "d.log", "--json")
    line = one_line_error(code, out, err)
    assert line.startswith(f"slamviz: {tmp_path / 'd.log'}:4: "), line


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("bearing", ["1.7e308", "-1e308", "1e300"])
def test_a_huge_but_finite_bearing_in_a_scan_ends_cleanly(tmp_path, capsys, bearing):
    """Scaled for the gating's k-d tree, 1.7e308 overflowed and cKDTree raised a traceback."""
    data = tmp_path / "d.log"
    data.write_text(f"slamviz-log 1\nscan {bearing} 5.0 0.3 4.0\ncontrol 1 0.05\nscan {bearing} 5.0 0.3 4.0\n")
    for method in ("jcbb", "nn"):
        code, out, err = run_cli(capsys, "eval", data, "--json", "--association", method)
        assert_clean_end(code, out, err, f"bearing {bearing}, {method}")
