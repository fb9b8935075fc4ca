"""Write an output file so that it appears whole or not at all."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from slamviz.errors import SlamvizError


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds.

    On any exception (including KeyboardInterrupt) the temporary file is removed and an
    existing file at ``path`` is left untouched.
    """
    target = Path(path)
    if target.is_dir():
        raise SlamvizError(f"{target}: expected a file to write, found a directory")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        # The temporary name keeps the target's suffix: tools infer the format from it.
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=f".part{target.suffix}", dir=target.parent)
    except OSError as exc:
        raise SlamvizError(f"{target}: cannot write there: {exc.strerror}") from None
    os.close(fd)
    tmp_path = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)  # mkstemp makes 0600; the result should look like any new file
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    finally:
        tmp_path.unlink(missing_ok=True)


def write_texts_atomic(texts: dict[str | os.PathLike[str], str]) -> None:
    """Write each text to its path; the files appear only once all of them are written."""
    with contextlib.ExitStack() as stack:
        temporaries = {path: stack.enter_context(atomic_path(path)) for path in texts}
        for path, tmp in temporaries.items():
            tmp.write_text(texts[path], encoding="utf-8")
