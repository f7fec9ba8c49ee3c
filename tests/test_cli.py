"""The granlog command line: --help everywhere, run writes an archive."""

from __future__ import annotations

import subprocess
import sys

import granlog
from granlog.cli import COMMANDS, build_parser, main


def test_help_on_every_command(capsys):
    parser = build_parser()
    names = parser._subparsers._group_actions[0].choices
    assert "run" in names
    for name in names:
        assert main([name, "--help"]) == 0
        assert "usage: granlog " + name in capsys.readouterr().out
    assert set(names) <= set(COMMANDS)


def test_run_writes_archive(tmp_path):
    scene = tmp_path / "s.toml"
    granlog.Scene(L=32, seeds=2, t_max=500, n_times=8).to_toml(scene)
    out = tmp_path / "o.nc"
    assert main(["run", str(scene), "-o", str(out), "--no-progress"]) == 0
    ds = granlog.open_archive(out)
    assert ds.sizes["seed"] == 2 and ds.attrs["L"] == 32


def test_run_bad_scene_exit_code(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text("L = 1\n")
    assert main(["run", str(scene), "-o", str(tmp_path / "o.nc")]) == 2
    err = capsys.readouterr().err
    assert "L = 1 is out of range" in err and "s.toml" in err
    assert not (tmp_path / "o.nc").exists()


def test_set_override(tmp_path):
    scene = tmp_path / "s.toml"
    granlog.Scene(L=32, t_max=100).to_toml(scene)
    out = tmp_path / "o.nc"
    assert main(["run", str(scene), "-o", str(out), "--no-progress", "--set", "seeds=3"]) == 0
    assert granlog.open_archive(out).sizes["seed"] == 3


def test_console_script_runs():
    r = subprocess.run([sys.executable, "-m", "granlog.cli", "--version"], capture_output=True,
                       text=True, check=True)
    assert granlog.__version__ in r.stdout
