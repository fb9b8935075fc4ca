"""The documentation's runnable blocks, read from its Markdown pages.

Run: ``sh`` (each block one bash script, it must exit 0), ``console`` (``$ `` commands, each
followed by the output it shows, compared as doctest compares: ``...`` matches anything, runs of
blank space are equal), ``python`` (executed in one namespace per page) and ``pycon`` (doctest
examples, in that same namespace). Other fences (``text``, ``toml``, a file's contents) are read,
not run.

An HTML comment just above a fence tells the test what a reader would do around it, hidden from
the page:

    <!-- test: setup SHELL -->            run first, in the page's folder (a file the reader has)
    <!-- test: replace OLD => NEW -->     run the block with OLD replaced (a path only Gradescope has)
    <!-- test: interrupt after SECONDS --> then Ctrl-C, as the reader stops a loop; it must exit 0
    <!-- test: exit N -->                 every command of the block exits N (an error shown)
    <!-- test: timeout SECONDS -->        the block's limit (default 300 s)
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

RUN = ("sh", "console", "python", "pycon")
FENCE = re.compile(r"^(?P<indent> *)```(?P<lang>[\w-]*)\s*$")
DIRECTIVE = re.compile(r"^\s*<!-- test: (?P<what>\w+) ?(?P<arg>.*?) -->\s*$")


@dataclass
class Block:
    """One fenced block of a page: where it is, its language, text and directives."""

    page: Path
    line: int  # of the opening fence, 1-based
    lang: str
    text: str
    setup: list[str] = field(default_factory=list)
    replace: list[tuple[str, str]] = field(default_factory=list)
    interrupt: float | None = None
    exit: int = 0
    timeout: float = 300.0

    @property
    def where(self) -> str:
        return f"{self.page.name}:{self.line}"

    def script(self) -> str:
        """The block's text as run: with its replacements made."""
        text = self.text
        for old, new in self.replace:
            text = text.replace(old, new)
        return text


def blocks(page: Path) -> list[Block]:
    """Every fenced block of ``page`` in order, each with the directives just above it."""
    lines = page.read_text(encoding="utf-8").splitlines()
    found, pending, i = [], [], 0
    while i < len(lines):
        if directive := DIRECTIVE.match(lines[i]):
            pending.append((directive["what"], directive["arg"]))
        elif re.search(r"<!--\s*test\b", lines[i]):  # a misspelt directive would silently not apply
            raise ValueError(f"{page.name}:{i + 1}: a test directive this parser does not read: {lines[i].strip()}")
        elif fence := FENCE.match(lines[i]):
            start, indent = i, len(fence["indent"])
            i += 1
            body = []
            while not lines[i].startswith(" " * indent + "```"):
                body.append(lines[i][indent:])
                i += 1
            found.append(_with(Block(page, start + 1, fence["lang"], "\n".join(body) + "\n"), pending))
            pending = []
        elif lines[i].strip():
            pending = []
        i += 1
    return found


def _with(block: Block, directives: list[tuple[str, str]]) -> Block:
    for what, arg in directives:
        if block.lang in ("python", "pycon") and what in ("interrupt", "exit"):
            raise ValueError(f"{block.where}: {what} is for shell blocks; a Python block must run through")
        if what == "setup":
            block.setup.append(arg)
        elif what == "replace":
            old, new = arg.split(" => ")
            block.replace.append((old, new))
        elif what == "interrupt":
            block.interrupt = float(arg.removeprefix("after "))
        elif what in ("exit", "timeout"):
            setattr(block, what, type(getattr(block, what))(arg))
        else:
            raise ValueError(f"{block.where}: unknown test directive {what!r}")
    return block


def console_commands(text: str) -> list[tuple[str, str]]:
    """A console block's ``(command, output shown)`` pairs; a line ending in ``\\`` continues its command."""
    pairs: list[tuple[str, list[str]]] = []
    lines = iter(text.splitlines())
    for line in lines:
        if line.startswith("$ "):
            command = line[2:]
            while command.endswith("\\"):  # bash reads the continuation as written
                command += "\n" + next(lines)
            pairs.append((command, []))
        elif pairs:
            pairs[-1][1].append(line)
        else:
            raise ValueError(f"output before any command: {line!r}")
    return [(command, "\n".join(out).strip() + "\n" if out else "") for command, out in pairs]
