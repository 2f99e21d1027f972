"""Griffe extension: the docstrings' Sphinx markup, rendered by mkdocstrings at build time.

The package's docstrings are written for both readers of the source and the API pages, in
Sphinx's notation (``:class:`Robot```, ``:func:`~par4_pino.complete.urdf.generate_urdf```,
``.. math::`` blocks). Markdown knows none of it, so without this extension the pages show
the roles literally. Loaded by mkdocstrings (``extensions:`` in ``mkdocs.yml``), it rewrites
every docstring of the loaded package once the package is complete, without touching the
source files:

* a role ``:class:`X```, ``:func:``, ``:meth:``, ``:data:``, ``:attr:``, ``:mod:``,
  ``:exc:``, ``:obj:``, ``:const:`` becomes an autorefs cross-reference: ``X`` is resolved
  in the scope of the documented object (its module's names and imports, its class's
  members), so a short name links to its full path; ``~a.b.C`` shows ``C``, functions and
  methods show ``()`` as in Sphinx. References are *optional*: a target that no page
  renders (a private helper, numpy) shows as code instead of failing the strict build;
* ``:math:`...``` becomes inline maths ``\\(...\\)`` and a ``.. math::`` block a display
  ``$$...$$`` block (an ``aligned`` environment when it has ``&`` or ``\\\\``), both
  typeset by arithmatex and MathJax.
"""

from __future__ import annotations

import html
import re
from typing import Any

import griffe

_ROLE = re.compile(
    r":(?:py:)?(?P<role>class|func|meth|data|attr|mod|exc|obj|const):`(?P<target>[^`]+)`"
)
_MATH_ROLE = re.compile(r":math:`(?P<tex>[^`]+)`")
_MATH_BLOCK = re.compile(r"^(?P<indent>[ \t]*)\.\. math::[ \t]*\n")
_CALLABLE = {"func", "meth"}


def _resolve(obj: griffe.Object, target: str) -> str:
    """Full path of ``target`` seen from ``obj`` (``target`` itself if unresolvable)."""
    head, _, rest = target.partition(".")
    try:
        path = obj.resolve(head)
    except (griffe.NameResolutionError, griffe.AliasResolutionError, KeyError):
        return target
    return f"{path}.{rest}" if rest else path


def _role(obj: griffe.Object, m: re.Match) -> str:
    role, target = m["role"], m["target"].strip()
    title = None
    explicit = re.fullmatch(r"(?P<title>.+?)\s*<(?P<target>[^>]+)>", target)
    if explicit:  # :class:`title <target>`
        title, target = explicit["title"], explicit["target"]
    target = re.sub(r"\s+", "", target)  # a role broken over two docstring lines
    short = target.startswith("~")
    target = target.lstrip("~.")
    if title is None:
        title = target.rsplit(".", 1)[-1] if short else target
        if role in _CALLABLE and not title.endswith(")"):
            title += "()"
    identifier = _resolve(obj, target)
    return (
        f'<autoref identifier="{html.escape(identifier)}" optional>'
        f"<code>{html.escape(title)}</code></autoref>"
    )


def _math_blocks(text: str) -> str:
    """``.. math::`` + indented lines → a ``$$`` block at the directive's indentation."""
    lines = text.splitlines(keepends=True)
    out: list[str] = []
    i = 0
    while i < len(lines):
        m = _MATH_BLOCK.match(lines[i])
        if not m:
            out.append(lines[i])
            i += 1
            continue
        indent = m["indent"]
        i += 1
        body: list[str] = []
        while i < len(lines) and (not lines[i].strip() or _indent(lines[i]) > len(indent)):
            body.append(lines[i])
            i += 1
        while body and not body[-1].strip():
            body.pop()
        while body and not body[0].strip():
            body.pop(0)
        cut = min((_indent(b) for b in body if b.strip()), default=0)
        tex = [b[cut:].rstrip() for b in body]
        if any("&" in t or "\\\\" in t for t in tex):
            tex = ["\\begin{aligned}", *tex, "\\end{aligned}"]
        block = ["", "$$", *tex, "$$", ""]
        out.extend(f"{indent}{t}\n" if t else "\n" for t in block)
        if i < len(lines) and lines[i].strip():
            out.append("\n")
    return "".join(out)


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip(" \t"))


def rewrite(obj: griffe.Object, text: str) -> str:
    """The docstring ``text`` of ``obj`` with its Sphinx markup turned into Markdown."""
    text = _math_blocks(text)
    text = _MATH_ROLE.sub(lambda m: f"\\({m['tex']}\\)", text)
    return _ROLE.sub(lambda m: _role(obj, m), text)


class SphinxMarkup(griffe.Extension):
    """Rewrite the Sphinx roles and maths of every docstring of a loaded package."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        """Griffe event: the package is fully loaded (imports known, names resolvable)."""
        stack: list[griffe.Object] = [pkg]
        while stack:
            obj = stack.pop()
            if obj.docstring is not None:
                obj.docstring.value = rewrite(obj, obj.docstring.value)
            stack.extend(m for m in obj.members.values() if not m.is_alias)
