"""Progress output: bars only on a terminal or in a notebook, never in redirected output."""

from __future__ import annotations

import subprocess
import sys
import types

from granlog import progress


def test_redirected_stderr_gets_no_bar(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text("L = 64\nt_max = 20000\nn_times = 20\n")
    with open(tmp_path / "log.txt", "w") as log:
        proc = subprocess.run([sys.executable, "-m", "granlog.cli", "run", str(scene), "-o",
                               str(tmp_path / "r.nc")], stderr=log, stdout=subprocess.PIPE,
                              text=True)
    assert proc.returncode == 0
    text = (tmp_path / "log.txt").read_text()
    assert "\r" not in text and "it/s" not in text and "t = " not in text, text


def test_enabled_follows_the_flag_then_the_terminal(monkeypatch):
    assert progress.enabled(True) and not progress.enabled(False)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    assert not progress.enabled(None)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    assert progress.enabled(None)


def test_a_jupyter_kernel_counts_as_interactive(monkeypatch):
    class ZMQInteractiveShell:  # the name IPython's kernel shell has
        pass

    fake = types.SimpleNamespace(get_ipython=lambda: ZMQInteractiveShell())
    monkeypatch.setitem(sys.modules, "IPython", fake)
    monkeypatch.setitem(sys.modules, "ipykernel", types.ModuleType("ipykernel"))
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    assert progress.in_notebook() and progress.enabled(None)
    fake.get_ipython = lambda: None  # plain IPython in a terminal, no kernel shell
    assert not progress.in_notebook()


def test_status_lines_follow_the_same_rule(capsys):
    progress.status("hello", False)
    progress.status("world", True)
    assert capsys.readouterr().err == "world\n"
