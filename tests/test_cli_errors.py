"""The CLI's error boundary over a battery of bad invocations of every command.

Each case runs ``granlog ...`` in-process and checks: the exit status (2 for anything
the user got wrong, 1 for a model failure), exactly one line on standard error, no
"Traceback", the words that name the problem, and that nothing was written or replaced.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pytest

import granlog
from granlog import Scene
from granlog.cli import main

QUICK = "L = 32\nseeds = 2\nt_max = 200.0\nn_times = 12\n"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A scene, a run (with profiles), fits of it, fits of another run, a sweep archive."""
    d = tmp_path_factory.mktemp("cli")
    (d / "q.toml").write_text(QUICK)
    (d / "prof.toml").write_text(QUICK + "profiles = true\n")
    (d / "other.toml").write_text(QUICK.replace("L = 32", "L = 48"))
    assert main(["run", str(d / "q.toml"), "-o", str(d / "r.nc"), "--no-progress"]) == 0
    assert main(["run", str(d / "prof.toml"), "-o", str(d / "prof.nc"), "--no-progress"]) == 0
    assert main(["run", str(d / "other.toml"), "-o", str(d / "other.nc"), "--no-progress"]) == 0
    assert main(["fit", str(d / "other.nc"), "-o", str(d / "other_fits.nc")]) in (0, 1)
    sweep = Scene(L=16, seeds=1, t_max=50, n_times=4, sweep={"gamma": [1.0, 1.5]})
    granlog.to_netcdf(granlog.run(sweep, progress=False), d / "sweep.nc")
    ds = granlog.open_archive(d / "r.nc").drop_vars("t_last")
    granlog.to_netcdf(ds, d / "no_t_last.nc")
    (d / "unstable.toml").write_text(QUICK + "gamma = 3.0\nD = 1.6\ncheck = false\n")
    (d / "never.toml").write_text(QUICK + "origin = 'gap'\ngap_threshold = 1.0\n"
                                          "origin_max = 2000.0\n")
    (d / "empty.toml").write_text("# nothing\n")
    (d / "afile").write_text("x")
    (d / "adir").mkdir()
    os.mkfifo(d / "fifo")
    return d


def _snapshot(folder):
    out = {}
    for p in sorted(Path(folder).rglob("*")):
        st = os.lstat(p)
        out[p.relative_to(folder)] = (stat.S_IFMT(st.st_mode), st.st_size, st.st_mtime_ns)
    return out


CASES = [
    # --- run: outputs
    (["run", "{d}/q.toml", "-o", "/dev/null"], 2, "is a device node"),
    (["run", "{d}/q.toml", "-o", "/dev/full"], 2, "is a device node"),
    (["run", "{d}/q.toml", "-o", "{d}/fifo"], 2, "is a FIFO"),
    (["run", "{d}/q.toml", "-o", "{d}/adir"], 2, "is a folder"),
    (["run", "{d}/q.toml", "-o", "{d}/q.toml"], 2, "is also an input"),
    (["run", "{d}/q.toml", "-o", "{d}/r.nc", "--start-from", "{d}/r.nc"], 2,
     "is also an input"),
    (["run", "{d}/q.toml", "-o", "{d}/missing/r.nc"], 2, "does not exist"),
    (["run", "{d}/q.toml", "-o", "{d}/afile/r.nc"], 2, "is a file, not a folder"),
    (["run", "{d}/q.toml", "-o", "{d}/" + "x" * 300 + ".nc"], 2, "too long"),
    (["run", "{d}/q.toml", "-o", "/proc/granlog-test.nc"], 2, "cannot write in the folder"),
    # --- run: scenes and options
    (["run", "{d}/nope.toml", "-o", "{d}/n.nc"], 2, "no such file"),
    (["run", "L = 64", "-o", "{d}/n.nc"], 2, "no bundled scene"),
    (["run", "{d}/empty.toml", "-o", "{d}/n.nc"], 2, "holds no fields"),
    (["run", "{d}/afile", "-o", "{d}/n.nc"], 2, "malformed TOML"),
    (["run", "{d}/q.toml", "-o", "{d}/n.nc", "--set", "foo=1"], 2, "'foo' is not a scene field"),
    (["run", "{d}/q.toml", "-o", "{d}/n.nc", "--set", "L=abc"], 2, "is not an integer"),
    (["run", "{d}/q.toml", "-o", "{d}/n.nc", "--set", "L=["], 2, "is not an integer"),
    (["run", "{d}/q.toml", "-o", "{d}/n.nc", "--set", "D=5"], 2, "above the stability bound"),
    (["run", "{d}/q.toml", "-o", "{d}/n.nc", "--bogus"], 2, "unrecognized arguments"),
    (["run", "{d}/q.toml"], 2, "required: -o/--output"),
    (["run", "{d}/q.toml", "-o", "{d}/n.nc", "--scheduler", "foo"], 2, "is not a scheduler"),
    (["run", "{d}/q.toml", "-o", "{d}/n.nc", "--scheduler", "{d}/none.json"], 2,
     "scheduler file"),
    (["run", "{d}/q.toml", "-o", "{d}/n.nc", "--start-from", "{d}/no_t_last.nc",
      "--set", "t_max=1000"], 2, "holds no 't_last'"),
    (["run", "{d}/q.toml", "-o", "{d}/n.nc", "--start-from", "{d}/sweep.nc"], 2,
     "a sweep archive"),
    (["run", "{d}/q.toml", "-o", "{d}/n.nc", "--start-from", "{d}/afile"], 2,
     "not a NetCDF file"),
    (["run", "{d}/q.toml", "-o", "{d}/r.nc", "--resume", "--set", "gamma=1.5"], 2,
     "a complete archive of a different scene"),
    # --- run: the model fails
    (["run", "{d}/unstable.toml", "-o", "{d}/n.nc"], 1, "went unstable for seed"),
    (["run", "{d}/never.toml", "-o", "{d}/n.nc"], 1, "did not rise to gap_threshold"),
    # --- fit
    (["fit", "{d}/r.nc", "-o", "{d}/r.nc"], 2, "is also an input"),
    (["fit", "{d}/prof.nc", "-o", "{d}/pf.nc", "--profile-output", "{d}/prof.nc"], 2,
     "is also an input"),
    (["fit", "{d}/r.nc", "-o", "{d}/f.nc", "--report", "{d}/adir"], 2, "is a folder"),
    (["fit", "{d}/nope.nc", "-o", "{d}/f.nc"], 2, "no such file"),
    (["fit", "{d}/q.toml", "-o", "{d}/f.nc"], 2, "not a NetCDF file"),
    (["fit", "{d}/r.nc", "-o", "/dev/null"], 2, "is a device node"),
    # --- plot
    (["plot", "{d}/sweep.nc", "-o", "{d}/figs"], 2, "a sweep archive"),
    (["plot", "{d}/r.nc", "-o", "{d}/afile"], 2, "is a file, not a folder"),
    (["plot", "{d}/r.nc", "{d}/other_fits.nc", "-o", "{d}/figs"], 2, "come from another run"),
    (["plot", "{d}/r.nc", "-o", "{d}/figs", "--seed", "9"], 2, "--seed 9: the run has seeds"),
    (["plot", "{d}/nope.nc", "-o", "{d}/figs"], 2, "no such file"),
    # --- compare
    (["compare", "{d}/r.nc", "-o", "{d}/afile"], 2, "is a file, not a folder"),
    (["compare", "{d}/r.nc", "-o", "{d}/cmp", "--seed", "5"], 2, "must be in [0, 1]"),
    (["compare", "{d}/r.nc", "-o", "{d}/cmp", "--seed", "-1"], 2, "must be in [0, 1]"),
    (["compare", "{d}/r.nc", "-o", "{d}/cmp", "--laws", "nope"], 2, "unknown law"),
    # --- upgrade and combine
    (["upgrade", "{d}/r.nc", "-o", "{d}/r.nc"], 2, "is also an input"),
    (["upgrade", "{d}/nope.nc", "-o", "{d}/u.nc"], 2, "no such file"),
    (["upgrade", "{d}/q.toml", "-o", "{d}/u.nc"], 2, "not a NetCDF file"),
    (["upgrade", "{d}/r.nc", "-o", "{d}/adir"], 2, "is a folder"),
    (["upgrade", "{d}/r.nc"], 2, "required: -o/--output"),
    (["combine", "{d}/r.nc", "-o", "{d}/c.nc"], 2, "at least two"),
    (["combine", "{d}/r.nc", "{d}/r.nc", "-o", "{d}/c.nc"], 2, "seed 0 is in"),
    (["combine", "{d}/r.nc", "{d}/other.nc", "-o", "{d}/c.nc"], 2, "has L = 48"),
    (["combine", "{d}/r.nc", "{d}/prof.nc", "-o", "{d}/c.nc"], 2, "has profiles = True"),
    (["combine", "{d}/r.nc", "{d}/sweep.nc", "-o", "{d}/c.nc"], 2, "is a sweep"),
    (["combine", "{d}/r.nc", "{d}/other_fits.nc", "-o", "{d}/c.nc"], 2, "expected 'run'"),
    (["combine", "{d}/r.nc", "{d}/prof.nc", "-o", "{d}/r.nc"], 2, "is also an input"),
    (["combine", "{d}/r.nc", "{d}/nope.nc", "-o", "{d}/c.nc"], 2, "no such file"),
    # --- the studies and suites
    (["paper", "-o", "{d}/afile"], 2, "is a file, not a folder"),
    (["stress", "-o", "{d}/afile"], 2, "is a file, not a folder"),
    (["bench", "--only", "nope", "-o", "{d}/b"], 2, "known benchmarks are"),
    (["scenes", "--bogus"], 2, "unrecognized arguments"),
    (["nope"], 2, "invalid choice"),
]


@pytest.mark.parametrize("argv, rc, words", CASES, ids=lambda v: " ".join(v)[:60]
                         if isinstance(v, list) else None)
def test_bad_invocation(files, capsys, argv, rc, words):
    d = files
    argv = [a.format(d=d) for a in argv]
    before = _snapshot(d)
    dev = {p: os.stat(p).st_mode for p in ("/dev/null", "/dev/full")}
    got = main(argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert got == rc, err
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert words in lines[0], lines[0]
    assert lines[0].startswith("granlog"), lines[0]
    assert {p: os.stat(p).st_mode for p in dev} == dev  # device nodes stay devices
    after = _snapshot(d)
    changed = {k for k in before if before[k] != after.get(k)}
    new = set(after) - set(before)
    assert not changed, changed  # nothing replaced
    assert not {p for p in new if not p.name.startswith("figs")}, new  # nothing half-made


def test_a_symlink_output_is_written_through(files, tmp_path):
    target = tmp_path / "target.nc"
    target.write_text("old")
    link = tmp_path / "link.nc"
    link.symlink_to(target)
    assert main(["run", str(files / "q.toml"), "-o", str(link), "--no-progress"]) == 0
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert granlog.open_archive(link)["density"].shape == (2, 13)


def test_debug_shows_the_traceback(files, capsys):
    assert main(["--debug", "run", str(files / "unstable.toml"), "-o",
                 str(files / "n.nc")]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith("granlog run: failed")
    assert not (files / "n.nc").exists()


def test_an_internal_error_is_one_line_too(files, capsys, monkeypatch):
    import granlog.commands.scenes as cmd

    monkeypatch.setattr(cmd, "main", lambda args: 1 / 0)
    assert main(["scenes"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: ZeroDivisionError" in err
    assert "--debug" in err


def test_outputs_keep_the_previous_file_on_a_full_disk(tmp_path, monkeypatch):
    import errno

    from granlog import outputs

    p = tmp_path / "report.txt"
    p.write_text("previous")

    def full(src, dst):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(outputs.os, "replace", full)
    with pytest.raises(granlog.OutputError, match=r"no space left on the device\); the previous"):
        outputs.write_text(p, "new text")
    assert p.read_text() == "previous"
    assert [q.name for q in tmp_path.iterdir()] == ["report.txt"]  # no temporary left


def test_a_dead_writers_temporary_is_removed_on_the_next_write(tmp_path):
    from granlog import outputs

    stale = tmp_path / outputs.temporary_name().replace(f"-{os.getpid()}-", "-999999999-")
    stale.write_text("half an archive")
    alive = tmp_path / outputs.temporary_name()  # ours: never removed while we run
    alive.write_text("in progress")
    outputs.write_text(tmp_path / "x.txt", "done")
    assert not stale.exists() and alive.exists()


def test_resume_of_the_same_scene_is_nothing_to_do(files, capsys, tmp_path):
    out = tmp_path / "s.nc"
    sweep = Scene(L=16, seeds=1, t_max=50, n_times=4, sweep={"gamma": [1.0, 1.5]})
    sweep.to_toml(tmp_path / "s.toml")
    assert main(["run", str(tmp_path / "s.toml"), "-o", str(out), "--no-progress"]) == 0
    assert main(["run", str(tmp_path / "s.toml"), "-o", str(out), "--resume"]) == 0
    assert "already holds this sweep" in capsys.readouterr().out
    (tmp_path / "s.nc.parts").write_text("not a folder")
    assert main(["run", str(tmp_path / "s.toml"), "-o", str(tmp_path / "s.nc")]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err


def test_a_damaged_part_is_named_set_aside_and_recomputed(tmp_path, capsys):
    from granlog.sweep.api import sweep_to_archive
    from granlog.sweep.store import store_path

    sweep = Scene(L=16, seeds=2, t_max=50, n_times=4, sweep={"gamma": [1.0, 1.5]})
    out = tmp_path / "s.nc"
    ref = granlog.run(sweep, progress=False)
    sweep_to_archive(sweep, out, scheduler="threads", seeds_per_task=1, keep_parts=True,
                     progress=False)
    out.unlink()
    parts = sorted(store_path(out).glob("m*.nc"))
    parts[0].write_bytes(parts[0].read_bytes()[:200])  # truncated
    rep = sweep_to_archive(sweep, out, scheduler="threads", resume=True, progress=False)
    assert len(rep.damaged) == 1 and parts[0].name in rep.damaged[0]
    assert "damaged part(s)" in rep.summary()
    assert (store_path(out) / "damaged" / parts[0].name).exists()
    np.testing.assert_array_equal(granlog.open_archive(out)["density"].values,
                                  ref["density"].values)
