"""MkDocs hook: paste ``par4 COMMAND --help`` into ``cli.md`` at build time.

Every ``<!-- CLI_HELP name -->`` marker of the page is replaced by the help text of that
command (``<!-- CLI_HELP -->`` without a name: the top-level help), taken from the
argument parser of :mod:`par4_pino.cli` itself, so the reference cannot drift from the code.
"""

from __future__ import annotations

import os
import re

PAGE = "cli.md"
_MARKER = re.compile(r"<!-- CLI_HELP ?([a-z_-]*) -->")
WIDTH = "96"


def _parsers():
    from par4_pino.cli import build_parser

    parser = build_parser()
    subs = {}
    for action in parser._actions:  # argparse keeps subparsers here
        if getattr(action, "choices", None) and isinstance(action.choices, dict):
            subs.update(action.choices)
    return parser, subs


def on_page_markdown(markdown: str, page, config, files) -> str:
    """MkDocs event: fill the markers of ``cli.md``."""
    if page.file.src_uri != PAGE:
        return markdown
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = WIDTH  # argparse wraps help at the terminal width
    try:
        parser, subs = _parsers()

        def render(m: re.Match) -> str:
            name = m.group(1)
            if name and name not in subs:
                raise ValueError(f"{PAGE}: no command {name!r}; commands are {sorted(subs)}")
            text = (subs[name] if name else parser).format_help().rstrip()
            return "```text\n" + text + "\n```"

        return _MARKER.sub(render, markdown)
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old
