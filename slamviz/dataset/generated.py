"""Named datasets slamviz makes itself: ``course``, the course's world (6 landmarks, its 29-control
loop) simulated with seed 16833, the same bytes as ``slamviz simulate course -o data.txt
--truth-out truth.txt`` and as a clone's ``data/data.txt`` and ``data/truth.txt``.

Wheel users have no clone: the files are written on first use into the user cache
(``$SLAMVIZ_CACHE``, else ``$XDG_CACHE_HOME/slamviz``, else ``~/.cache/slamviz``), and written again
whenever they differ from what this version of the simulator makes (a stale or damaged cache heals).
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

from slamviz.dataset.course import format_truth
from slamviz.errors import SlamvizError

#: name -> what it is (``fetch-path --help`` says it)
GENERATED = {"course": "the course's 6 landmarks and 29-control loop, simulated (seed 16833), with its truth"}
DATA, TRUTH = "data.txt", "truth.txt"


def cache_folder() -> Path:
    """Where generated datasets are kept: ``$SLAMVIZ_CACHE``, ``$XDG_CACHE_HOME/slamviz`` or ``~/.cache/slamviz``."""
    if folder := os.environ.get("SLAMVIZ_CACHE"):
        return Path(folder)
    if (xdg := os.environ.get("XDG_CACHE_HOME", "")) and os.path.isabs(xdg):  # a relative one is ignored (XDG)
        return Path(xdg) / "slamviz"
    try:
        return Path.home() / ".cache" / "slamviz"
    except RuntimeError:  # no HOME and no passwd entry (a container's arbitrary uid)
        raise SlamvizError("no home folder to keep the named datasets in: set SLAMVIZ_CACHE to a writable folder") from None


def generated_paths(name: str) -> tuple[Path, Path]:
    """The named dataset's data file and its truth file, written into the cache if missing or stale."""
    texts = _texts(name)
    folder = cache_folder() / name
    paths = folder / DATA, folder / TRUTH
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for path, text in zip(paths, texts):
            data = text.encode()  # compared as bytes (a damaged file need not decode), the size first (nor fit memory)
            if not path.is_file() or path.stat().st_size != len(data) or path.read_bytes() != data:
                _write(path, data)
    except OSError as exc:
        raise SlamvizError(
            f"{name}: cannot write its files into {folder} ({exc.strerror}); set SLAMVIZ_CACHE to a writable folder"
        ) from None
    return paths


def _texts(name: str) -> tuple[str, str]:
    """The data and truth files' text, simulated now (milliseconds for the course)."""
    from slamviz.dataset.simulate import Scenario, simulation_text  # the simulator only when asked

    scenario = Scenario(name)
    sim = scenario.run()
    return simulation_text(sim, scenario, "course"), format_truth(sim.truth.positions(sorted(sim.truth.landmarks)))


def _write(path: Path, data: bytes) -> None:
    """Write ``data`` beside ``path`` and rename it into place: a reader never sees half a file. The
    file gets 0666 less the umask, as any other (mkstemp's 0600 would keep a shared cache private)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as out:
            out.write(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
