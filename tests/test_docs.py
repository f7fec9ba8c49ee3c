"""The documentation site: generated references complete, nav without orphans, packaging files.

The full strict build (``mkdocs build --strict``, examples executed) is run by
``make docs``, which ``make test`` runs; these tests are the fast checks of what it
builds from.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import importlib.util
import re
import tomllib
from pathlib import Path

import pytest

import granlog
from granlog.cli import COMMANDS, build_parser
from granlog.fields import N_TIMES_LIMIT, SCENE_FIELDS, SEEDS_LIMIT

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
HOOK = DOCS / "_hooks" / "reference.py"


def _hook():
    spec = importlib.util.spec_from_file_location("granlog_docs_reference", HOOK)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def hook():
    return _hook()


def _yaml():
    return pytest.importorskip("yaml")


def _mkdocs_config():
    # mkdocs.yml uses no python tags: plain YAML
    return _yaml().safe_load((ROOT / "mkdocs.yml").read_text())


def _nav_pages(node):
    if isinstance(node, str):
        yield node
    elif isinstance(node, list):
        for item in node:
            yield from _nav_pages(item)
    elif isinstance(node, dict):
        for value in node.values():
            yield from _nav_pages(value)


def _pages_on_disk():
    return sorted(p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")
                  if "_hooks" not in p.parts)


# ------------------------------------------------------------------------ structure
def test_nav_lists_every_page_and_only_pages_that_exist():
    cfg = _mkdocs_config()
    assert cfg["docs_dir"] == "docs" and cfg["strict"] is True
    nav = list(_nav_pages(cfg["nav"]))
    assert len(nav) == len(set(nav)), "a page is listed twice"
    assert sorted(nav) == _pages_on_disk()


def test_nav_has_the_four_kinds_of_page():
    sections = [next(iter(item)) for item in _mkdocs_config()["nav"]
                if isinstance(item, dict)]
    for kind in ("Tutorial", "How-to", "Reference", "Explanation"):
        assert kind in sections


def test_index_links_every_page():
    text = (DOCS / "index.md").read_text()
    linked = set(re.findall(r"\]\(([^)#]+\.md)", text))
    assert linked == set(_pages_on_disk()) - {"index.md"}


def test_markers_are_known_and_where_expected(hook):
    expected = {"reference/api.md": {"api"}, "reference/cli.md": {"cli"},
                "reference/scene.md": {"scene-fields", "bundled-scenes"}}
    found: dict[str, set[str]] = {}
    for page in _pages_on_disk():
        keys = set(re.findall(r"<!-- granlog:([a-z-]+) -->", (DOCS / page).read_text()))
        assert keys <= set(hook.GENERATORS), (page, keys)
        if keys:
            found[page] = keys
    assert found == expected


def test_tutorial_and_howtos_are_executed():
    pages = ["getting-started.md", *(p for p in _pages_on_disk() if p.startswith("howto/"))]
    assert len(pages) >= 5
    for page in pages:
        assert 'exec="on"' in (DOCS / page).read_text(), page
    assert 'Scene.bundled("getting_started")' in (DOCS / "getting-started.md").read_text()


def test_the_build_is_strict_and_offline():
    cfg = _mkdocs_config()
    assert cfg["theme"]["font"] is False  # no web fonts fetched by the pages
    names = [next(iter(p)) if isinstance(p, dict) else p for p in cfg["plugins"]]
    assert set(names) <= {"search", "mkdocstrings", "markdown-exec"}
    make = (ROOT / "Makefile").read_text()
    assert "mkdocs build --strict" in make
    recipe = make.split("\ntest:", 1)[1].split("\n\n", 1)[0]
    assert "docs" in recipe  # make test builds the site


# ------------------------------------------------------------------------ references
def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


def test_cli_reference_covers_every_command_and_option(hook):
    text = hook.cli_reference()
    parser = build_parser()
    subs = dict(_subparsers(parser))
    assert set(subs) == set(COMMANDS)
    for name, sub in subs.items():
        assert f"## `granlog {name}`" in text, name
        section = text.split(f"## `granlog {name}`", 1)[1].split("\n## ", 1)[0]
        for action in sub._actions:
            for opt in action.option_strings:
                assert opt in section, (name, opt)
            if not action.option_strings and action.help is not argparse.SUPPRESS:
                assert (action.metavar or action.dest) in section, (name, action.dest)


def _field_section(text, name):
    return text.split(f"### `{name}` ", 1)[1].split("\n### ", 1)[0]


def test_scene_reference_covers_every_field(hook):
    assert [f.name for f in dataclasses.fields(granlog.Scene)] == [
        f.name for f in SCENE_FIELDS]
    text = hook.scene_reference()
    rows = {line.split("`")[1]: line for line in text.splitlines() if line.startswith("| [`")}
    assert list(rows) == [f.name for f in SCENE_FIELDS]
    for f in SCENE_FIELDS:
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", rows[f.name])[1:-1]]
        assert cells[1] == f.type_text
        assert cells[3] == ("yes" if f.sweepable else "no")
        section = _field_section(text, f.name)
        assert f.doc[1:] in section
        assert f"allowed: {f.allowed or 'any'}" in section


@pytest.mark.parametrize(("field", "limit", "shown", "extra"), [
    ("n_times", N_TIMES_LIMIT, "1000000", {}),
    ("seeds", SEEDS_LIMIT, "1e+07", {"L": 2}),
    ("L", 100_000_000, "100000000", {}),
])
def test_scene_reference_shows_the_enforced_limits(hook, field, limit, shown, extra):
    """The documented upper limit is the one the scene enforces (the limit is accepted,
    one more is refused, naming the field)."""
    allowed = next(line for line in _field_section(hook.scene_reference(), field).splitlines()
                   if line.startswith("- allowed: "))
    assert shown in allowed
    granlog.Scene(**extra, **{field: limit})
    with pytest.raises(granlog.SceneError, match=field):
        granlog.Scene(**extra, **{field: limit + 1})


def test_api_reference_covers_all_public_names(hook):
    text = hook.api_reference()
    for name in granlog.__all__:
        assert f'heading: "{name}"' in text, name
    targets = re.findall(r"^::: (\S+)$", text, flags=re.M)
    assert sorted(t.rpartition(".")[2] for t in targets) == sorted(granlog.__all__)
    assert "## Other" not in text  # every name sits in a named section
    for target in targets:
        module, _, name = target.rpartition(".")
        value = getattr(importlib.import_module(module), name)
        assert value is getattr(granlog, name) or value == getattr(granlog, name)


def test_bundled_scenes_are_listed(hook):
    from granlog import scenes

    text = hook.bundled_scenes()
    for name in scenes.names():
        assert f"| `{name}` |" in text
    assert "getting_started" in (DOCS / "scenes.md").read_text()


# ------------------------------------------------------------------------ packaging
def _keys(node):
    if isinstance(node, dict):
        return set(node) | set().union(*(_keys(v) for v in node.values()))
    if isinstance(node, list):
        return set().union(*(_keys(v) for v in node))
    return set()


def test_citation_file():
    cff = _yaml().safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0"
    for key in ("message", "title", "authors", "type", "license", "references"):
        assert cff[key], key
    assert cff["license"] == "BSD-3-Clause"
    assert "version" not in cff  # the version is written once, in granlog/_version.py
    assert not _keys(cff) & {"doi", "identifiers"}  # no DOI is made up
    refs = {r["title"]: r for r in cff["references"]}
    paper = refs["Logarithmic density relaxation in compaction of granular materials"]
    assert [(a["given-names"], a["family-names"]) for a in paper["authors"]] == [
        ("Gongwen", "Peng"), ("Takao", "Ohta")]
    (knight,) = [r for r in cff["references"] if r is not paper]
    assert knight["authors"][0]["family-names"] == "Knight"
    assert (knight["journal"], knight["volume"], knight["start"], knight["year"]) == (
        "Phys. Rev. E", 51, 3957, 1995)
    for ref in cff["references"]:
        assert {"type", "title", "authors"} <= set(ref)


def test_licence_is_bsd_3_clause():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("BSD 3-Clause License")
    assert "Copyright (c)" in text and "granlog developers" in text
    for phrase in ("Redistributions of source code must retain",
                   "Redistributions in binary form must reproduce",
                   "Neither the name of the copyright holder"):
        assert phrase in text
    with open(ROOT / "pyproject.toml", "rb") as f:
        assert tomllib.load(f)["project"]["license"] == "BSD-3-Clause"


def test_changelog_and_extras():
    text = (ROOT / "CHANGELOG.md").read_text()
    assert "## 0.1.0" in text and "## Unreleased" in text
    with open(ROOT / "pyproject.toml", "rb") as f:
        extras = tomllib.load(f)["project"]["optional-dependencies"]
    docs = " ".join(extras["docs"])
    for package in ("mkdocs", "mkdocs-material", "mkdocstrings[python]", "markdown-exec"):
        assert package in docs
    (all_extra,) = extras["all"]
    for extra in ("test", "dev", "docs", "validation", "plot", "distributed"):
        assert extra in all_extra
    assert "[ode]" in (DOCS / "index.md").read_text()  # the ode extra is documented


def test_readme_opens_with_the_two_commands():
    lines = (ROOT / "README.md").read_text().splitlines()
    block = lines[lines.index("```sh") + 1:]
    assert [b.split()[:2] for b in block[:2]] == [["make", "demo"], ["make", "test"]]
    assert block[2] == "```"
    assert "make docs" in "\n".join(lines)
