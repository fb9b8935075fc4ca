"""Write output files so that they appear whole or not at all.

Each is written to a temporary file beside its destination, ``.<name>.<pid>.<random>.part<suffix>``
(``.data.rrd.4242.k3j9x_2a.part.rrd``), and renamed into place by ``stopping.commit``. The
temporary file is removed on every exit Python sees; one left by a killed run (SIGKILL) is removed
by the next run to the same destination once no process has its pid. A replaced file keeps its mode.
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

from slamviz.core.files import what_is
from slamviz.errors import SlamvizError
from slamviz.sinks.stopping import commit

PART = ".part"
PROBE_BYTES = 1 << 16


def cannot_write(target: str | os.PathLike[str], reason: str | OSError) -> SlamvizError:
    """The one-line error for an output that could not be written (a full disk, a read-only folder)."""
    if isinstance(reason, OSError):
        reason = reason.strerror or str(reason)
    return SlamvizError(f"{target}: cannot write there: {reason}; nothing written")


@contextlib.contextmanager
def atomic_paths(paths: Sequence[str | os.PathLike[str]]) -> Iterator[list[Path]]:
    """Yield a temporary path beside each of ``paths``; rename them onto ``paths`` only if the
    block succeeds. On any exception (including KeyboardInterrupt and ``Stopped``) the temporary
    files are removed and existing files at ``paths`` are left untouched."""
    targets: list[Path] = []
    temporaries: list[Path] = []
    try:
        for path in paths:
            try:  # a folder on the way that the user may not enter (chmod 000) stops either step
                targets.append(_through_link(Path(path)))
                temporaries.append(_temporary(targets[-1]))
            except OSError as exc:
                raise cannot_write(path, exc) from None
        yield temporaries
        commit(lambda: _put_in_place(temporaries, targets))
    finally:
        for tmp in temporaries:
            tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """``atomic_paths`` for one file."""
    with atomic_paths([path]) as (tmp,):
        yield tmp


def write_texts_atomic(texts: dict[str | os.PathLike[str], str]) -> None:
    """Write each text to its path; the files appear only once all of them are written."""
    with atomic_paths(list(texts)) as temporaries:
        for (path, text), tmp in zip(texts.items(), temporaries):
            try:
                tmp.write_text(text, encoding="utf-8")
            except OSError as exc:
                raise cannot_write(path, exc) from None


def unwritable(tmp: Path) -> str | None:
    """Why ``tmp`` takes no more bytes (a full disk, a quota, a file size limit), found by trying
    to append to it; None if it does. For after a writer we do not control has failed."""
    try:
        with open(tmp, "ab") as f:
            f.write(bytes(PROBE_BYTES))
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def remove_stale(target: Path) -> None:
    """Remove the temporary files of earlier runs to ``target`` whose process is gone."""
    pattern = re.compile(re.escape(f".{target.name}.") + r"(\d+)\.[a-z0-9_]+" + re.escape(PART + target.suffix))
    for entry in os.scandir(target.parent):
        match = pattern.fullmatch(entry.name)
        if match and not _alive(int(match[1])):
            Path(entry.path).unlink(missing_ok=True)


def _through_link(target: Path) -> Path:
    """Where a write to ``target`` goes: through a symbolic link to the file it names (the link
    stays, as with a shell's redirection), else ``target`` itself."""
    return Path(os.path.realpath(target)) if target.is_symlink() else target


def _temporary(target: Path) -> Path:
    if target.exists() and not target.is_file():  # a device or pipe would be replaced, not written to
        raise SlamvizError(f"{target}: expected a file to write, found {what_is(target)}")
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(target)
    # The temporary name keeps the target's suffix: tools infer the format from it.
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=PART + target.suffix, dir=target.parent)
    os.close(fd)
    return Path(tmp)


def _put_in_place(temporaries: list[Path], targets: list[Path]) -> None:
    try:
        for tmp, target in zip(temporaries, targets):
            os.chmod(tmp, _mode_for(target))  # mkstemp made it 0600
            os.replace(tmp, target)
    except OSError as exc:
        raise cannot_write(target, exc) from None


def _mode_for(target: Path) -> int:
    """The replaced file's mode, or a new file's (0666 less the umask)."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def _alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (on this machine)."""
    if os.name == "nt":  # os.kill(pid, 0) would send it CTRL_C_EVENT: keep every file there
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True
