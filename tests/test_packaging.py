"""Packaging: the installed top-level names, the package list, and commands whose extras
are missing or broken.

The folders ``validation/`` and ``benchmarks/`` are installed as ``granlog_validation``
and ``granlog_benchmarks`` (``[tool.setuptools.package-dir]`` in pyproject.toml); no
generic top-level name (``validation``, ``benchmarks``) may come back. The checks of
the installed distribution run in a subprocess started outside the repository, so that
the repository folders (and a ``granlog.egg-info`` left there by a build) are not on
its path.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: The only top-level import names the distribution may install.
TOP_LEVEL = {"granlog", "granlog_validation", "granlog_benchmarks"}
#: Repository folder -> its installed name.
MAPPED = {"validation": "granlog_validation", "benchmarks": "granlog_benchmarks"}
#: Generic names that must not be importable from an installed granlog.
GENERIC = ("validation", "benchmarks", "tests", "docs")

#: Files (owned by others) that still mention ``python -m benchmarks...`` or
#: ``from benchmarks...``; the scan below skips them until they are updated.
PENDING_DOC_UPDATES: set[str] = set()


def _run_outside(code, *args, tmp_path, env=None, isolated=True):
    """Run ``code`` with this interpreter in ``tmp_path`` (not the repository)."""
    cmd = [sys.executable, *(["-I"] if isolated else []), "-c", textwrap.dedent(code), *args]
    p = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, env=env,
                       timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    return p.stdout


def _pyproject():
    with open(ROOT / "pyproject.toml", "rb") as f:
        return tomllib.load(f)["tool"]["setuptools"]


def _package_folders(folder, name):
    """Dotted names of ``folder`` and of its sub-folders that hold files (no caches)."""
    names = {name}
    for sub in sorted(folder.rglob("*")):
        if not sub.is_dir() or "__pycache__" in sub.parts or sub.name.startswith("."):
            continue
        if any(f.is_file() for f in sub.iterdir()):
            names.add(".".join([name, *sub.relative_to(folder).parts]))
    return names


# ---------------------------------------------------------------- pyproject
def test_pyproject_maps_the_folders_to_their_own_names():
    st = _pyproject()
    assert st["package-dir"] == {"granlog": "granlog", **{v: k for k, v in MAPPED.items()}}
    assert {p.split(".")[0] for p in st["packages"]} == TOP_LEVEL
    assert not set(st["packages"]) & set(GENERIC)
    data = st["package-data"]
    assert "py.typed" in data["granlog"]
    assert data["granlog.scenes"] == ["*.toml"] and data["granlog.data"] == ["*.json"]


def test_pyproject_lists_every_package_folder():
    """A folder added to granlog/ (or to validation/, benchmarks/) must be listed too."""
    listed = set(_pyproject()["packages"])
    expected = _package_folders(ROOT / "granlog", "granlog")
    for folder, name in MAPPED.items():
        expected |= _package_folders(ROOT / folder, name)
    assert expected - listed == set(), "add these to [tool.setuptools] packages"
    assert listed - expected == set(), "listed packages without a folder"


# ---------------------------------------------------------------- sources
_ABSOLUTE = re.compile(r"^\s*(?:from|import)\s+(validation|benchmarks)\b", re.MULTILINE)
_MENTION = re.compile(r"python -m (?:validation|benchmarks)\b|(?:from|import) "
                      r"(?:validation|benchmarks)[. ]")


def test_no_module_imports_the_folder_names():
    """Inside the packages imports are relative; outside they use the installed names.

    Code strings run in subprocesses (e.g. ``benchmarks.map_throughput``) count too.
    """
    found = []
    for top in ("granlog", *MAPPED, "tests"):
        for path in sorted((ROOT / top).rglob("*.py")):
            for m in _ABSOLUTE.finditer(path.read_text()):
                line = path.read_text()[: m.start()].count("\n") + 1
                found.append(f"{path.relative_to(ROOT)}:{line}: {m.group(0).strip()}")
    assert found == []


def test_docs_name_the_installed_packages():
    files = [ROOT / "README.md", ROOT / "Makefile", *sorted((ROOT / "docs").glob("*.md"))]
    for top in ("granlog", *MAPPED):
        files += sorted((ROOT / top).rglob("*.py"))
    found = []
    for path in files:
        rel = path.relative_to(ROOT).as_posix()
        if rel in PENDING_DOC_UPDATES:
            continue
        for k, text in enumerate(path.read_text().splitlines(), start=1):
            if _MENTION.search(text):
                found.append(f"{rel}:{k}: {text.strip()}")
    assert found == []


# ---------------------------------------------------------------- installed distribution
def test_installed_distribution_has_no_generic_top_level_names(tmp_path):
    out = _run_outside("""
        import importlib.metadata as md, importlib.util, json, sys
        from pathlib import Path
        dist = md.distribution("granlog")
        top = (dist.read_text("top_level.txt") or "").split()
        files = list(dist.files or ())
        # installed folders (a wheel install; an editable one has only its finder and .pth)
        folders = sorted({f.parts[0] for f in files if len(f.parts) > 1
                          and not f.parts[0].startswith(("..", "__"))
                          and not f.parts[0].endswith(".dist-info")})
        owned = {str(Path(dist.locate_file(f)).resolve()) for f in files}
        generic = {}
        for name in sys.argv[1:]:
            spec = importlib.util.find_spec(name)
            where = [] if spec is None else (
                [spec.origin] if spec.origin else list(spec.submodule_search_locations))
            generic[name] = [str(Path(w).resolve()) for w in where]
        import granlog_benchmarks, granlog_validation, granlog_validation.runner
        mapped = {"granlog_validation": granlog_validation.__file__,
                  "granlog_benchmarks": granlog_benchmarks.__file__}
        print(json.dumps({"top": top, "folders": folders, "owned": sorted(owned),
                          "generic": generic, "mapped": mapped}))
    """, *GENERIC, tmp_path=tmp_path)
    res = json.loads(out)
    assert set(res["top"]) == TOP_LEVEL
    assert set(res["folders"]) <= TOP_LEVEL
    for name, where in res["generic"].items():
        for w in where:  # importable from elsewhere perhaps, but never a granlog file
            assert not Path(w).is_relative_to(ROOT) and w not in res["owned"], (name, w)
    for name, folder in MAPPED.items():
        origin = Path(res["mapped"][folder])
        assert origin.name == "__init__.py"
        assert origin.parent.name in (name, folder)  # editable: the folder; wheel: its name


@pytest.mark.slow
def test_wheel_holds_only_the_granlog_names(tmp_path):
    """Build the wheel (pip, isolated build environment) and list its top-level folders."""
    p = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w",
                        str(tmp_path), str(ROOT)], capture_output=True, text=True,
                       timeout=900)
    assert p.returncode == 0, p.stdout + p.stderr
    (wheel,) = tmp_path.glob("granlog-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == TOP_LEVEL
    for folder, name in MAPPED.items():
        shipped = {n.split("/", 1)[1] for n in names if n.startswith(name + "/")}
        assert shipped == {f.name for f in (ROOT / folder).glob("*.py")}
    for data in ("granlog/scenes/quick.toml", "granlog/data/work_precision.json"):
        assert data in names


# ---------------------------------------------------------------- lazy extras of commands
_DRIVER = """
    import contextlib, io, json, sys
    mode, calls = sys.argv[1], json.loads(sys.argv[2])
    if mode == "missing":
        sys.modules["granlog_validation"] = None
        sys.modules["granlog_benchmarks"] = None
    elif mode == "no-fipy":
        sys.modules["fipy"] = None
    from granlog.cli import main
    results = []
    for argv in calls:
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(argv)
            except SystemExit as exc:
                rc = exc.code
        results.append({"rc": rc, "stdout": out.getvalue(), "stderr": err.getvalue()})
    print(json.dumps(results))
"""


def _cli(mode, calls, tmp_path, env=None):
    out = _run_outside(_DRIVER, mode, json.dumps(calls), tmp_path=tmp_path, env=env,
                       isolated=env is None)
    return json.loads(out.strip().splitlines()[-1])


def test_building_the_parser_imports_no_extra(tmp_path):
    out = _run_outside("""
        import json, sys
        import granlog
        before = set(sys.modules)
        from granlog.cli import build_parser
        build_parser().parse_args(["validate", "--quick"])
        build_parser().parse_args(["bench", "--quick"])
        new = sorted({m.split(".")[0] for m in set(sys.modules) - before})
        seen = sorted({m.split(".")[0] for m in sys.modules})
        print(json.dumps({"new": new, "seen": seen}))
    """, tmp_path=tmp_path)
    res = json.loads(out)
    assert not {"granlog_validation", "granlog_benchmarks", "fipy"} & set(res["seen"])
    # matplotlib and lmfit: nothing the commands add (``import granlog`` is another matter)
    assert not {"matplotlib", "lmfit", "distributed"} & set(res["new"]), res["new"]


def _shadow(tmp_path):
    """A folder that shadows both packages with ones that fail on import."""
    shadow = tmp_path / "shadow"
    for name in MAPPED.values():
        (shadow / name).mkdir(parents=True)
        (shadow / name / "__init__.py").write_text(
            f"raise RuntimeError('{name} broken on purpose')\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(shadow)
    return env


@pytest.mark.parametrize("mode", ["missing", "broken"])
def test_missing_or_broken_suite_stops_only_its_command(mode, tmp_path):
    env = _shadow(tmp_path) if mode == "broken" else None
    helps = [["--help"], ["run", "--help"], ["fit", "--help"], ["validate", "--help"],
             ["bench", "--help"]]
    runs = [["validate", "--quick", "-o", "v"], ["bench", "--quick", "-o", "b"]]
    res = _cli(mode if mode == "missing" else "plain", helps + runs, tmp_path, env=env)
    for argv, r in zip(helps, res, strict=False):
        assert r["rc"] == 0, (argv, r)
        assert "usage: granlog" in r["stdout"]
    val, bench = res[len(helps):]
    for r, extra in ((val, "pip install 'granlog[validation]'"),
                     (bench, "pip install 'granlog[plot,distributed]'")):
        assert r["rc"] == 2 and r["stdout"] == ""
        lines = r["stderr"].splitlines()
        assert len(lines) == 1 and extra in lines[0], r["stderr"]
    if mode == "broken":
        assert "broken on purpose" in val["stderr"] and "RuntimeError" in bench["stderr"]
    assert not (tmp_path / "v").exists() and not (tmp_path / "b").exists()


def test_validate_without_fipy_says_which_extra(tmp_path):
    (r,) = _cli("no-fipy", [["validate", "--quick", "-o", "v"]], tmp_path)
    assert r["rc"] == 2 and r["stdout"] == ""
    assert r["stderr"].count("\n") == 1
    assert "FiPy" in r["stderr"] and "pip install 'granlog[validation]'" in r["stderr"]


def test_one_source_for_the_version():
    import importlib.metadata

    import granlog

    assert importlib.metadata.version("granlog") == granlog.__version__
    with open(ROOT / "pyproject.toml", "rb") as f:
        project = tomllib.load(f)["project"]
    assert "version" not in project and "version" in project["dynamic"]
    for name, url in project.get("urls", {}).items():
        assert url.startswith(("https://", "http://")), (name, url)
