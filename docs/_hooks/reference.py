"""MkDocs hook: the reference pages generated from the code, so that they cannot drift.

A page asks for a generated part with a marker comment on a line of its own:

- ``<!-- granlog:api -->``: one mkdocstrings block per name of ``granlog.__all__``;
- ``<!-- granlog:cli -->``: the ``--help`` of ``granlog`` and of every sub-command, from
  the argparse parser that the command line itself uses (``granlog.cli.build_parser``);
- ``<!-- granlog:scene-fields -->``: the table of the scene fields, from
  ``granlog.fields.SCENE_FIELDS`` (the table the scene's validation uses);
- ``<!-- granlog:bundled-scenes -->``: the scenes shipped with granlog.

``tests/test_docs.py`` checks what these functions produce (every command, field and
public name) and that the pages carry the markers.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
from collections.abc import Iterator
from typing import Any

MARKERS = ("api", "cli", "scene-fields", "bundled-scenes")

#: width of the rendered --help text (argparse reads COLUMNS)
HELP_WIDTH = 78


# ----------------------------------------------------------------------------- API
def api_names() -> list[str]:
    """The public names, in the order of ``granlog.__all__``."""
    import granlog

    return list(granlog.__all__)


def _api_target(name: str) -> str:
    """The dotted path where the name is defined (mkdocstrings reads it from there)."""
    import granlog

    if name == "__version__":
        return "granlog._version.__version__"
    module = granlog._EXPORTS.get(name)
    if module is None:  # bound eagerly in granlog/__init__.py
        module = getattr(granlog, name).__module__
    return f"{module}.{name}"


#: sections of the API page: (title, prefixes of the defining modules), in page order
API_GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("Scenes and runs", ("granlog.scene.", "granlog.api.", "granlog.solvers.")),
    ("Archives", ("granlog.archive.", "granlog.runs.")),
    ("The model", ("granlog.mobility.",)),
    ("Fits", ("granlog.fit.",)),
    ("Calibration", ("granlog.calibration.",)),
    ("Errors", ("granlog.errors.",)),
    ("Version", ("granlog._version.",)),
)


def _group(target: str) -> str:
    for title, prefixes in API_GROUPS:
        if target.startswith(prefixes):
            return title
    return "Other"


def api_reference() -> str:
    """Markdown: a section per group of names, one ``:::`` block per public name."""
    targets = {name: _api_target(name) for name in api_names()}
    titles = [title for title, _ in API_GROUPS] + ["Other"]
    blocks = []
    for title in titles:
        names = [n for n in api_names() if _group(targets[n]) == title]
        if not names:
            continue
        blocks.append(f"## {title}\n")
        for name in names:
            blocks.append(f"::: {targets[name]}\n    options:\n      heading: \"{name}\"\n"
                          f"      toc_label: \"{name}\"\n      heading_level: 3\n")
    return "\n".join(blocks)


# ----------------------------------------------------------------------------- CLI
@contextlib.contextmanager
def _columns(width: int) -> Iterator[None]:
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(width)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    out: dict[str, argparse.ArgumentParser] = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            out.update(action.choices)
    return out


def cli_commands() -> list[tuple[str, argparse.ArgumentParser]]:
    """``(prog, parser)`` of ``granlog`` and of every sub-command, depth first."""
    from granlog.cli import build_parser

    found: list[tuple[str, argparse.ArgumentParser]] = []

    def walk(prog: str, parser: argparse.ArgumentParser) -> None:
        found.append((prog, parser))
        for name, sub in _subcommands(parser).items():
            walk(f"{prog} {name}", sub)

    walk("granlog", build_parser())
    return found


def cli_reference() -> str:
    """Markdown: a section per command with its ``--help`` text."""
    parts = []
    with _columns(HELP_WIDTH):
        for prog, parser in cli_commands():
            level = "##" if prog.count(" ") <= 1 else "###"
            text = parser.format_help().rstrip()
            parts.append(f"{level} `{prog}`\n\n```text\n{text}\n```\n")
    return "\n".join(parts)


# --------------------------------------------------------------------------- scenes
def _cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _default(value: Any) -> str:
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "`true`" if value else "`false`"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, dict) and not value:
        return "`{}`"
    return f"`{value!r}`"


def scene_reference() -> str:
    """Markdown: every scene field, a summary table and then one section per field.

    The table has a row per field (type, default, sweepable; the name links to the
    field's section); each section gives the meaning and the allowed values.
    """
    from granlog.fields import SCENE_FIELDS

    rows = ["| field | type | default | sweepable |", "|---|---|---|---|"]
    for f in SCENE_FIELDS:
        rows.append(f"| [`{f.name}`](#{_anchor(f.name)}) | {_cell(f.type_text)} | "
                    f"{_cell(_default(f.default))} | {'yes' if f.sweepable else 'no'} |")
    parts = ["\n".join(rows), ""]
    for f in SCENE_FIELDS:
        parts += [f"### `{f.name}` {{#{_anchor(f.name)}}}", "", f"{f.doc[0].upper()}{f.doc[1:]}.",
                  "",
                  f"- type: {f.type_text}; default: {_default(f.default)}; "
                  f"sweepable: {'yes' if f.sweepable else 'no'}",
                  f"- allowed: {f.allowed or 'any'}", ""]
    return "\n".join(parts)


def _anchor(name: str) -> str:
    return "field-" + name.lower().replace("_", "-")


def _first_sentence(text: str) -> str:
    """The leading comment of a scene file up to its first full stop at a line end."""
    words = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        words.append(line.lstrip("# ").strip())
        if words[-1].endswith("."):
            break
    return " ".join(words)


def bundled_scenes() -> str:
    """Markdown: the bundled scenes, with their descriptions (the files' first comment)."""
    from granlog import scenes

    rows = ["| name | what it is |", "|---|---|"]
    for name in scenes.names():
        text = _first_sentence(scenes.path(name).read_text()) or scenes.describe(name)
        rows.append(f"| `{name}` | {_cell(text)} |")
    return "\n".join(rows) + "\n"


GENERATORS = {
    "api": api_reference,
    "cli": cli_reference,
    "scene-fields": scene_reference,
    "bundled-scenes": bundled_scenes,
}


def fill(markdown: str) -> str:
    """Replace every marker line by its generated Markdown."""
    lines = markdown.split("\n")
    for k, line in enumerate(lines):
        stripped = line.strip()
        for key, gen in GENERATORS.items():
            if stripped == f"<!-- granlog:{key} -->":
                lines[k] = gen()
    return "\n".join(lines)


#: a Sphinx role left in a docstring, as Markdown renders it: :func:<code>~a.b</code>
_ROLE = re.compile(r":(?:class|func|meth|mod|data|attr|exc|obj):<code>(~?)([\w.]+)</code>")


def roles_to_code(html: str) -> str:
    """Sphinx roles of the numpydoc docstrings as code, linked when the name is public.

    ``:func:`granlog.fit_knight``` becomes a link to that entry of the API page (the
    docstrings are rendered there only);
    ``:class:`~granlog.fit.FitError``` becomes ``FitError`` (the ``~`` form shows the
    last component, as in Sphinx); other names stay as code.
    """
    targets = {name: _api_target(name) for name in api_names()}

    def sub(m: re.Match[str]) -> str:
        name = m.group(2)
        shown = name.rsplit(".", 1)[-1] if m.group(1) else name
        public = name.removeprefix("granlog.")
        if public in targets:
            return f'<a href="#{targets[public]}"><code>{shown}</code></a>'
        return f"<code>{shown}</code>"

    return _ROLE.sub(sub, html)


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """MkDocs event: fill the markers of a page."""
    return fill(markdown) if "<!-- granlog:" in markdown else markdown


def on_page_content(html: str, page: Any, config: Any, files: Any) -> str:
    """MkDocs event: the Sphinx roles of the docstrings on the API page."""
    return roles_to_code(html) if 'class="doc doc-' in html else html
