"""The typed public API: mypy is clean on granlog/, and the public names are annotated.

mypy reads its configuration from pyproject.toml ([tool.mypy]), which holds every
granlog module to ``disallow_untyped_defs``: no override may exempt one (the numba
kernels included; numba ignores the annotations, which stay strings).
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


def _exempt_modules() -> list[str]:
    """Module patterns of any mypy override that allows unannotated functions."""
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["mypy"]
    out: list[str] = []
    for override in config.get("overrides", []):
        if any(override.get(key) is False
               for key in ("disallow_untyped_defs", "disallow_incomplete_defs",
                           "check_untyped_defs")):
            modules = override["module"]
            out += [modules] if isinstance(modules, str) else list(modules)
    return out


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


def test_no_granlog_module_is_exempt_from_annotations() -> None:
    exempt = [p for p in _exempt_modules() if p == "granlog" or p.startswith("granlog.")]
    assert not exempt, f"mypy overrides exempt granlog modules from annotations: {exempt}"


@pytest.mark.parametrize("name", [n for n in granlog.__all__ if n != "__version__"])
def test_public_name_is_annotated(name: str) -> None:
    obj = getattr(granlog, name)
    assert inspect.isfunction(obj) or inspect.isclass(obj), f"{name}: {obj!r}"
    if inspect.isclass(obj):
        init = obj.__init__
        if not inspect.isfunction(init):  # inherited from a builtin (Exception, object)
            return
        missing = _unannotated(init, skip_first=True)
    else:
        missing = _unannotated(obj, skip_first=False)
    assert not missing, f"granlog.{name}: not annotated: {', '.join(missing)}"
