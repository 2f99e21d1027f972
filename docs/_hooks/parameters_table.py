"""MkDocs hook: render the default robot's parameter file as tables in ``parameters.md``.

The page holds the marker ``<!-- PARAMETERS_TABLE -->``; it is replaced at build time by one
table per TOML section (key, value, the file's own comment) read from
``par4_pino/params/default_robot.toml`` and by a table of derived quantities computed by the
package itself. So the page cannot drift from the one source of truth.

Values are written as ``json.dumps`` of the TOML value, which ``tests/project/test_docs.py``
relies on.
"""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

MARKER = "<!-- PARAMETERS_TABLE -->"
PAGE = "parameters.md"

_KEY = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=")
_SECTION = re.compile(r"^\s*\[([A-Za-z_.]+)\]\s*$")


def toml_path() -> Path:
    """The default parameter file of the installed package."""
    from par4_pino.params import DEFAULT_ROBOT_FILE

    return Path(DEFAULT_ROBOT_FILE)


def split_comment(line: str) -> tuple[str, str]:
    """(code, comment) of one TOML line; a ``#`` inside a string is not a comment."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            return line[:i], line[i + 1 :].strip()
    return line, ""


def comments(text: str) -> dict[tuple[str, str], str]:
    """{(section, key): note}: a key's trailing comment, else the comment lines just above it
    (section "" is the root table)."""
    out: dict[tuple[str, str], str] = {}
    section, pending = "", []
    for line in text.splitlines():
        code, note = split_comment(line)
        if not code.strip():
            pending = pending + [note] if note else []
            continue
        m = _SECTION.match(code)
        if m:
            section, pending = m.group(1), []
            continue
        m = _KEY.match(code)
        if m:
            out[(section, m.group(1))] = note or " ".join(pending)
        pending = []
    return out


def value_text(value) -> str:
    """How a value is written on the page (and looked for by the tests)."""
    return json.dumps(value, ensure_ascii=False)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def section_tables(path: Path) -> str:
    """One markdown table per section of the TOML file."""
    text = path.read_text(encoding="utf-8")
    data = tomllib.loads(text)
    notes = comments(text)
    root = {k: v for k, v in data.items() if not isinstance(v, dict)}
    parts = []
    for section, table in [("", root)] + [(k, v) for k, v in data.items() if isinstance(v, dict)]:
        title = f"`[{section}]`" if section else "top level"
        rows = ["| key | value | notes (from the file) |", "| --- | --- | --- |"]
        for key, value in table.items():
            name = f"{section}.{key}" if section else key
            note = notes.get((section, key), "")
            rows.append(f"| `{name}` | `{_cell(value_text(value))}` | {_cell(note)} |")
        parts.append(f"### {title}\n\n" + "\n".join(rows))
    return "\n\n".join(parts)


def derived_table(path: Path) -> str:
    """Quantities the models derive from the file, computed by the package."""
    from par4_pino.params import load_robot
    from par4_pino.simplified import SimplifiedModel

    p = load_robot(path)
    sm = SimplifiedModel(p)
    u = "; ".join("(" + ", ".join(f"{c:.4f}" for c in row) + ")" for row in p.u)
    rows = [
        ("pitch h/2π", f"{p.pitch:.6g} m/rad", "rise of the upper sub-platform per radian of φ"),
        ("σ_i (on the upper sub-platform)", str([int(s) for s in p.on_upper]), "limbs 1..4"),
        ("u_i = R_i e_z", u, "actuated axes, R_i = R_z(α_i) R_y(β_i)"),
        ("m′_up = m_up + n_up m_l", f"{sm.m_up:.6g} kg", "eqs 15, 17; n_up limbs on it"),
        ("m′_low = m_low + n_low m_l", f"{sm.m_low:.6g} kg", "eqs 15, 17"),
        ("I_b = m_b b²/3 + m_l b²", f"{sm.i_b:.6g} kg m²", "eq 16"),
        ("m_b/2 + m_l", f"{sm.m_arm:.6g} kg", "eq 14, arm gravity lever b"),
        ("fingerprint", f"`{p.fingerprint()}`", "hash of the parameters (cache keys)"),
    ]
    lines = ["| quantity | value | where |", "| --- | --- | --- |"]
    lines += [f"| {_cell(a)} | {_cell(b)} | {_cell(c)} |" for a, b, c in rows]
    return "### Derived\n\n" + "\n".join(lines)


def on_page_markdown(markdown: str, page, config, files) -> str:
    """MkDocs event: fill the marker of ``parameters.md``."""
    if page.file.src_uri != PAGE:
        return markdown
    if MARKER not in markdown:
        raise ValueError(f"{PAGE} lost its marker {MARKER!r}")
    path = toml_path()
    body = f"{section_tables(path)}\n\n{derived_table(path)}"
    return markdown.replace(MARKER, body)
