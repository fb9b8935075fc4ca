"""MkDocs hook: the CLI reference page made from the argparse parsers themselves, so it cannot
drift from ``slamviz COMMAND --help``. A page holding ``<!-- cli-reference -->`` gets, in its place,
``slamviz --help`` and every command's ``--help`` as printed at 100 columns."""

from __future__ import annotations

import os

MARKER = "<!-- cli-reference -->"
COLUMNS = "100"


def on_page_markdown(markdown: str, page, config, files) -> str:
    if MARKER not in markdown:
        return markdown
    return markdown.replace(MARKER, reference())


def reference() -> str:
    """``slamviz --help`` and a section per command with its full help."""
    from slamviz.cli import COMMANDS, build_parser

    os.environ["COLUMNS"] = COLUMNS  # argparse wraps to it
    parts = ["## slamviz", "", "```text", build_parser(["--help"]).format_help().rstrip(), "```", ""]
    for name in COMMANDS:
        parser = build_parser([name])
        command = next(a for a in parser._actions if a.dest == "command").choices[name]
        parts += [f"## slamviz {name}", "", "```text", command.format_help().rstrip(), "```", ""]
    return "\n".join(parts)
