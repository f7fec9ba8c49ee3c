"""The typed public API: mypy is clean on granlog/, and the public names are annotated.

mypy reads its configuration from pyproject.toml ([tool.mypy]); the modules not yet
annotated are listed in a temporary override there (``disallow_untyped_defs = false``).
The annotation check below skips the public names defined in those modules, so that
removing a module from the override holds its public names to the check as well.
"""

from __future__ import annotations

import importlib.util
import inspect
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest

import granlog

REPO = Path(__file__).resolve().parents[1]

requires_mypy = pytest.mark.skipif(
    importlib.util.find_spec("mypy") is None, reason="needs mypy (the dev extra)"
)


def _pending_modules() -> list[str]:
    """Module patterns of the temporary override that allows unannotated functions."""
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["mypy"]
    out: list[str] = []
    for override in config.get("overrides", []):
        if override.get("disallow_untyped_defs") is False:
            modules = override["module"]
            out += [modules] if isinstance(modules, str) else list(modules)
    return out


def _matches(module: str, pattern: str) -> bool:
    """mypy's override patterns: ``a.b`` is that module, ``a.*`` is ``a`` and below."""
    if pattern.endswith(".*"):
        base = pattern[:-2]
        return module == base or module.startswith(base + ".")
    return module == pattern


def _unannotated(fn: Any, *, skip_first: bool) -> list[str]:
    """Names of the parameters of ``fn`` without an annotation (``return`` for the result)."""
    sig = inspect.signature(fn)

    params = list(sig.parameters.values())[1 if skip_first else 0:]
    missing = [p.name for p in params if p.annotation is inspect.Parameter.empty]
    if sig.return_annotation is inspect.Signature.empty:
        missing.append("return")
    return missing


@requires_mypy
def test_mypy_is_clean_on_granlog(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(REPO / "pyproject.toml"),
         "--cache-dir", str(tmp_path / "mypy-cache")],
        cwd=REPO, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Success: no issues found" in proc.stdout


def test_granlog_ships_py_typed() -> None:
    assert (REPO / "granlog" / "py.typed").is_file()


def test_temporary_override_names_only_modules_that_are_not_core() -> None:
    pending = _pending_modules()
    for core in ("granlog", "granlog.scene", "granlog.engine", "granlog.api",
                 "granlog.archive", "granlog.solvers.base", "granlog.sweep.api"):
        assert not any(_matches(core, p) for p in pending), core


@pytest.mark.parametrize("name", [n for n in granlog.__all__ if n != "__version__"])
def test_public_name_is_annotated(name: str) -> None:
    obj = getattr(granlog, name)
    assert inspect.isfunction(obj) or inspect.isclass(obj), f"{name}: {obj!r}"
    pending = [p for p in _pending_modules() if _matches(obj.__module__, p)]
    if pending:
        pytest.skip(f"{obj.__module__} is not typed yet (temporary mypy override {pending[0]})")
    if inspect.isclass(obj):
        init = obj.__init__
        if not inspect.isfunction(init):  # inherited from a builtin (Exception, object)
            return
        missing = _unannotated(init, skip_first=True)
    else:
        missing = _unannotated(obj, skip_first=False)
    assert not missing, f"granlog.{name}: not annotated: {', '.join(missing)}"
