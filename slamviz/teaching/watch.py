"""``play --watch``: the edit, save, see loop. Each save of a watched file (the student's file and
the modules it imports from its folder, the data, its truth, the ``--config`` file) starts a new
try; each try is summed up as ``{what: verdict}`` so that the next one can say what changed.

Files are watched by polling their status (``os.stat``) every ``POLL_S``: a handful of files
costs nothing to look at, and polling sees saves where file events do not arrive (NFS home
folders of a lab's machines, folders mounted into a container or under WSL).
"""

from __future__ import annotations

import ast
import os
import time
from collections.abc import Callable, Iterable
from pathlib import Path

POLL_S = 0.02  # how often the watched files are looked at; a change is taken once one look sees no more

Signature = tuple[int, int, int] | None  # (inode, size, mtime in ns); None: no such file
Summary = dict[str, str]  # what was judged or set -> its verdict or value, in the order shown


def folder_modules(path: Path) -> set[Path]:
    """``path`` and the modules of its folder it imports, and theirs in turn (read, never run); a
    file that does not parse is watched alone: the save that fixes it brings its imports back."""
    folder = path.resolve().parent
    found: set[Path] = set()
    todo = [path.resolve()]
    while todo:
        module = todo.pop()
        if module in found:
            continue
        found.add(module)
        try:
            tree = ast.parse(module.read_bytes())
        except (SyntaxError, ValueError, OSError):
            continue
        todo += [p for name in _imported(tree) for p in _module_files(folder, name)]
    return found


def _imported(tree: ast.AST) -> Iterable[str]:
    """The absolute module names an ``import`` or ``from ... import`` names (with each name
    imported from a module, which may be a submodule)."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module
            yield from (f"{node.module}.{alias.name}" for alias in node.names)


def _module_files(folder: Path, name: str) -> list[Path]:
    """The files of ``folder`` that importing ``name`` (``a.b.c``) reads: each level's module or package."""
    parts = name.split(".")
    candidates = []
    for depth in range(1, len(parts) + 1):
        base = folder.joinpath(*parts[:depth])
        candidates += [base.with_suffix(".py"), base / "__init__.py"]
    return [p for p in candidates if p.is_file()]


def signature(path: Path) -> Signature:
    try:
        status = os.stat(path)
    except OSError:
        return None
    return status.st_ino, status.st_size, status.st_mtime_ns


def signatures(paths: Iterable[Path]) -> dict[Path, Signature]:
    return {p: signature(p) for p in paths}


def wait_for_change(before: dict[Path, Signature], stopped: Callable[[], bool]) -> list[Path] | None:
    """Block until a file of ``before`` differs from its signature there and then holds still for
    one look (an editor's save may take several writes, or a rename); the files that changed, in
    ``before``'s order. None once ``stopped()``."""
    while not stopped():
        time.sleep(POLL_S)
        now = signatures(before)
        if now == before:
            continue
        while (settled := signatures(before)) != now and not stopped():
            now = settled
            time.sleep(POLL_S)
        return [p for p in before if now[p] != before[p]]
    return None


def changes(before: Summary, after: Summary) -> list[str]:
    """One line per entry of ``after`` whose verdict or value differs from ``before``'s: ``what: now
    (was: then)``, where an entry ``before`` lacks (an error) was "none"."""
    return [f"{what}: {now} (was: {before.get(what, 'none')})" for what, now in after.items() if before.get(what, "none") != now]


def try_document(name: str, number: int, since: list[str] | None, summary: Summary, before: str = "the last try") -> str:
    """The "This try" panel (Markdown): the try's name, what changed since the last try (``None``:
    the first), and every verdict."""
    if since is None:
        changed = "The first try: save a watched file to try again."
    elif since:
        changed = f"Since {before}:\n\n" + "\n".join(f"- {line}" for line in since)
    else:
        changed = f"Since {before}: no verdict changed."
    verdicts = {what: v for what, v in summary.items() if not what.startswith("sigma_")}
    sigmas = ", ".join(f"{what} {v}" for what, v in summary.items() if what.startswith("sigma_"))
    now = "\n".join(f"- {what}: {verdict}" for what, verdict in verdicts.items())
    ran = f"\n\nWith {sigmas}." if sigmas else ""
    return f"**Try {number}: {name}**\n\n{changed}\n\nThis try:\n\n{now}{ran}\n"
