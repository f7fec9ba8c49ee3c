"""The layers import only downward and the import graph has no cycle (tests/_layers.py)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from _layers import check_layers, layer_of, module_graph

ROOT = Path(__file__).resolve().parents[1] / "granlog"


def test_granlog_layers_import_only_downward():
    problems = check_layers(ROOT)
    assert not problems, "\n".join(problems)


def test_every_layer_is_populated_and_ordered():
    graph = module_graph(ROOT)
    assert layer_of("granlog.errors") < layer_of("granlog.mobility") < layer_of("granlog.scene")
    assert layer_of("granlog.scene") < layer_of("granlog.kernels.map") < layer_of(
        "granlog.solvers.map") < layer_of("granlog.engine") < layer_of("granlog.sweep.api")
    assert layer_of("granlog.sweep.api") < layer_of("granlog.api") < layer_of("granlog.cli")
    assert "granlog.scene" in graph["granlog.engine"]  # the graph sees real edges


@pytest.fixture
def tree(tmp_path):
    dst = tmp_path / "granlog"
    shutil.copytree(ROOT, dst, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    return dst


@pytest.mark.parametrize("where, line, expect", [
    # an upward import hidden in a function body
    ("mobility.py", "def _f():\n    from .engine import run_scene\n", "upward import"),
    # taking a constant from the package's own __init__
    ("dataset.py", "from . import __version__ as _v\n", "upward import"),
    # an import in a TYPE_CHECKING block counts too
    ("scene.py", "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                 "    from .sweep.plan import SweepPlan\n", "upward import"),
])
def test_a_planted_upward_import_is_caught(tree, where, line, expect):
    path = tree / where
    path.write_text(path.read_text() + "\n\n" + line)
    problems = check_layers(tree)
    assert any(expect in p and Path(where).stem in p for p in problems), problems


def test_a_planted_cycle_within_a_layer_is_caught(tree):
    (tree / "grid.py").write_text((tree / "grid.py").read_text()
                                  + "\n\ndef _f():\n    from .scene import Scene\n")
    problems = check_layers(tree)
    assert any(p.startswith("import cycle") and "granlog.grid" in p for p in problems), problems


def test_a_module_outside_every_layer_is_caught(tree):
    (tree / "newthing.py").write_text('"""New."""\n')
    assert any("granlog.newthing: belongs to no layer" in p for p in check_layers(tree))


def test_script_exit_code():
    proc = subprocess.run([sys.executable, str(Path(__file__).with_name("_layers.py"))],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout
