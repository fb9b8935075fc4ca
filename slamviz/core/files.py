"""What stands at a path, in words, for the one-line errors of readers and writers alike."""

from __future__ import annotations

import stat
from pathlib import Path

KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a pipe"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def kind_of(mode: int) -> str:
    """What a file of ``mode`` (``st_mode``) is when it is not a regular file, in words ("a pipe",
    "a character device", ...); "" for a regular file."""
    if stat.S_ISREG(mode):
        return ""
    return next((words for test, words in KINDS if test(mode)), "something that is not a file")


def what_is(path: Path) -> str:
    """What is at ``path`` that is not a regular file, in words: "no such file", "a directory", ..."""
    try:
        return kind_of(path.stat().st_mode)
    except OSError as exc:
        return "no such file" if isinstance(exc, FileNotFoundError) else (exc.strerror or str(exc)).lower()
