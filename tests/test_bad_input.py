"""Bad scene files and bad archives: each gives a clear error naming the file and the problem,
and no output is ever left half written (issue 8, item 5)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import granlog
import granlog.engine
from granlog import ArchiveError, Scene, SceneError, open_archive, to_netcdf
from granlog.cli import main as cli_main


def _scene_file(tmp_path, text, name="scene.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


# ----------------------------------------------------------------------------- scene TOML
@pytest.mark.parametrize(
    "text, message",
    [
        ("L = \n", r"malformed TOML \(.*line 1"),
        ("L = 64\nL = 32\n", r"malformed TOML"),
        ("[gamma\n", r"malformed TOML"),
        ("L = 64\nLx = 5\n", r"unknown key\(s\) Lx; known keys are .*L, "),
        ("[model]\nL = 64\n", r"unknown key\(s\) model"),
        ('L = "64"\n', r"L = '64' is not an integer"),
        ("L = 64.5\n", r"L = 64.5 is not an integer"),
        ('gamma = "one"\n', r"gamma = 'one' is not a real number"),
        ("D = true\n", r"D = True is not a real number"),
        ("profiles = 1\n", r"profiles = 1 is not a boolean"),
        ("mobility = 3\n", r"mobility = 3 is not one of 'exponential', 'fermi'"),
        ('mobility = "Exponential"\n', r"mobility = 'Exponential' is not one of"),
        ("seeds = [1, 1]\n", r"seeds = \[1, 1\] has repeated values"),
        ("seeds = []\n", r"seeds = \[\] is empty"),
        ('seeds = "all"\n', r"seeds = 'all' is neither a count nor a list"),
        ("times = [0, 3, 2]\n", r"is not strictly increasing"),
        ('times = ["a"]\n', r"times = \['a'\] is not a list of numbers"),
        ("L = 4\ninitial = [0.5, 0.5]\n", r"initial has shape \(2,\): allowed \(4,\)"),
        ("L = 2\ninitial = [0.5, 1.5]\n",
         r"initial holds densities from 0.5 to 1.5: allowed \[0, 1\]"),
        ("L = 2\ninitial = [0.0, 0.0]\n", r"initial is all zeros: the column is empty"),
        ("low = 0.0\nhigh = 0.0\n", r"low = high = 0: the column is empty"),
        ("low = 0.8\nhigh = 0.2\n", r"low = 0.8 > high = 0.2"),
        ("t_max = 1979-05-27\n", r"t_max = datetime.date\(1979, 5, 27\) is not a real number"),
        ("gamma = nan\n", r"gamma = nan is not finite"),
        ("gamma = 1e-300\n",
         r"gamma = 1e-300 is out of range: allowed > 0 and within \[1e-100, 1e\+100\]"),
        ("gamma = 3.0\nD = 1.0\n",
         r"D = 1.0 is above the stability bound of the map for gamma = 3.0"),
        # huge sizes
        ("L = 1000000000\n", r"L = 1000000000 is out of range: allowed \[2, 100000000\]"),
        ("L = 100000\nseeds = 100000\n",
         r"seeds x L = 100000 x 100000 = 1e\+10 densities is too large"),
        ("L = 100000\nseeds = 1000\nprofiles = true\nn_times = 100\n",
         r"profiles = true needs seeds x times x L = 1000 x 101 x 100000"),
        ("t_max = 1e300\n", r"t_max = 1e\+300 is out of range: allowed \(0.0, 1e\+15\]"),
        ("n_times = 100000000\n", r"n_times = 100000000 is out of range"),
        ("seeds = 100000000\n", r"seeds = 100000000 is out of range"),
        # negative sizes
        ("L = -5\n", r"L = -5 is out of range: allowed \[2, "),
        ("L = 1\n", r"L = 1 is out of range"),
        ("seeds = -1\n", r"seeds = -1 is out of range: allowed \[1, "),
        ("seeds = [3, -1]\n", r"seeds\[\] = -1 is out of range"),
        ("gamma = -1.0\n", r"gamma = -1.0 is out of range"),
        ("D = -0.5\n", r"D = -0.5 is out of range: allowed > 0"),
        ("t_max = -1\n", r"t_max = -1.0 is out of range"),
        ("times = [-1, 2]\n", r"every time must be finite and in \[0, 1e\+15\]"),
    ],
)
def test_bad_scene_file_names_file_and_problem(tmp_path, text, message):
    path = _scene_file(tmp_path, text)
    with pytest.raises(SceneError, match=re.escape(str(path)) + r".*" + message) as info:
        Scene.from_toml(path)
    assert "Traceback" not in str(info.value)


def test_scene_file_missing_folder_binary(tmp_path):
    with pytest.raises(SceneError, match=r"scene file .*nope.toml: cannot read it \(No such file"):
        Scene.from_toml(tmp_path / "nope.toml")
    with pytest.raises(SceneError, match=r"scene file .*: is a folder, not a TOML file"):
        Scene.from_toml(tmp_path)
    p = tmp_path / "run.nc.toml"
    p.write_bytes(b"\x89HDF\r\n\x1a\n\xff\xfe binary")
    with pytest.raises(SceneError, match=re.escape(str(p)) + r": not UTF-8 text \(byte 0\)"):
        Scene.from_toml(p)
    with pytest.raises(SceneError, match=r"scene source 5 is neither a path nor TOML text"):
        Scene.from_toml(5)


def test_scene_path_with_equals_sign_is_read_as_a_file(tmp_path):
    p = _scene_file(tmp_path, "L = 8\ngamma = 1.5\n", name="gamma=1.5.toml")
    assert Scene.from_toml(str(p)).gamma == 1.5
    # and one-line TOML text still parses as text
    assert Scene.from_toml("L = 8").L == 8


def test_from_dict_rejects_non_tables():
    with pytest.raises(SceneError, match=r"scene <dict>: expected a table of fields, got list"):
        Scene.from_dict([("L", 4)])


def test_numpy_scalars_are_accepted():
    s = Scene(L=np.int64(8), gamma=np.float64(1.0), profiles=np.True_, mobility=np.str_("fermi"))
    assert (s.L, s.profiles, s.mobility) == (8, True, "fermi")
    assert type(s.mobility) is str and type(s.profiles) is bool
    with pytest.raises(SceneError, match=r"mobility = array\(.*is not one of"):
        Scene(mobility=np.array(["fermi", "exponential"]))


def test_cli_run_bad_scene_does_no_work_and_writes_nothing(tmp_path, capsys, monkeypatch):
    path = _scene_file(tmp_path, "L = 64\nLx = 5\n")
    out = tmp_path / "RUN.nc"

    def no_work(*a, **k):  # pragma: no cover - reaching it is the failure
        raise AssertionError("a solver was asked for")

    monkeypatch.setattr(granlog.engine, "get_solver", no_work)
    assert cli_main(["run", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"granlog run: error: scene {path}: unknown key(s) Lx" in err
    assert not out.exists() and list(tmp_path.iterdir()) == [path]


# ----------------------------------------------------------------------------- archives
@pytest.fixture(scope="module")
def run_ds():
    return granlog.run(Scene(L=16, seeds=2, t_max=100, n_times=10, profiles=True),
                       progress=False)


@pytest.fixture
def archive(tmp_path, run_ds):
    return to_netcdf(run_ds, tmp_path / "RUN.nc")


def test_round_trip_and_mode(archive, run_ds):
    back = open_archive(archive, kind="run")
    xr.testing.assert_identical(back.drop_attrs(), run_ds.drop_attrs())
    mask = os.umask(0)
    os.umask(mask)
    assert os.stat(archive).st_mode & 0o777 == 0o666 & ~mask  # not mkstemp's private 0600


@pytest.mark.parametrize("fraction", [0.9, 0.5, 0.05])
def test_truncated_archive(archive, fraction):
    data = archive.read_bytes()
    archive.write_bytes(data[: int(len(data) * fraction)])
    with pytest.raises(ArchiveError, match=re.escape(f"archive {archive}: not a readable "
                                                     "NetCDF file (truncated or damaged)")):
        open_archive(archive)


def test_empty_archive(tmp_path):
    p = tmp_path / "RUN.nc"
    p.write_bytes(b"")
    with pytest.raises(ArchiveError, match=re.escape(f"archive {p}: empty file (0 bytes)")):
        open_archive(p)


def test_text_file_renamed_nc(tmp_path):
    p = tmp_path / "notes.nc"
    p.write_text("density,time\n0.5,1\n")
    with pytest.raises(ArchiveError, match=re.escape(f"archive {p}: not a NetCDF file (it "
                                                     "starts with b'density,")):
        open_archive(p)


@pytest.mark.parametrize("fmt", ["NETCDF4", "NETCDF3_CLASSIC"])
def test_netcdf_from_another_program(tmp_path, fmt):
    p = tmp_path / "other.nc"
    xr.Dataset({"density": (("seed", "time"), np.ones((2, 3)))}).to_netcdf(p, format=fmt)
    with pytest.raises(ArchiveError, match=re.escape(f"archive {p}: not a granlog archive (no "
                                                     "'granlog_version' attribute")):
        open_archive(p)


@pytest.mark.parametrize("var", ["density", "H", "mass", "interface", "gap"])
def test_variable_missing(tmp_path, run_ds, var):
    p = to_netcdf(run_ds.drop_vars(var), tmp_path / "RUN.nc")
    with pytest.raises(ArchiveError, match=re.escape(f"archive {p}: variable(s) {var} missing")):
        open_archive(p)


def test_variable_with_wrong_dims(tmp_path, run_ds):
    bad = run_ds.assign(density=(("time", "seed"), run_ds["density"].values.T))
    p = to_netcdf(bad, tmp_path / "RUN.nc")
    msg = f"archive {p}: variable density has dims ('time', 'seed'), expected ('seed', 'time')"
    with pytest.raises(ArchiveError, match=re.escape(msg)):
        open_archive(p)


def test_wrong_kind_missing_file_and_folder(archive, tmp_path):
    with pytest.raises(ArchiveError, match=re.escape(f"archive {archive}: holds a 'run' archive, "
                                                     "expected 'fit_knight'")):
        open_archive(archive, kind="fit_knight")
    with pytest.raises(FileNotFoundError, match=re.escape(f"archive {tmp_path / 'x.nc'}: no such")):
        open_archive(tmp_path / "x.nc")
    with pytest.raises(ArchiveError, match=re.escape(f"archive {tmp_path}: is a folder")):
        open_archive(tmp_path)


def test_start_from_bad_archive_fails_before_any_work(tmp_path, monkeypatch):
    p = tmp_path / "prev.nc"
    p.write_text("not an archive")
    calls = []
    monkeypatch.setattr(granlog.engine, "get_solver", lambda name: calls.append(name))
    with pytest.raises(ArchiveError, match=re.escape(f"archive {p}: not a NetCDF file")):
        granlog.run(Scene(L=16, start_from=str(p), t_max=10), progress=False)
    assert calls == []


# ----------------------------------------------------------------------------- atomic writes
def _failing_writer(exc):
    real = xr.Dataset.to_netcdf

    def write(self, path, *args, **kwargs):
        real(self, path, *args, **kwargs)  # a whole file under the temporary name...
        with open(path, "r+b") as f:  # ...cut short, then the failure
            f.truncate(100)
        raise exc

    return write


@pytest.mark.parametrize("exc, raised", [
    (OSError(28, "No space left on device"), granlog.OutputError),
    (KeyboardInterrupt(), KeyboardInterrupt),
])
def test_failed_write_leaves_no_file(tmp_path, run_ds, monkeypatch, exc, raised):
    monkeypatch.setattr(xr.Dataset, "to_netcdf", _failing_writer(exc))
    with pytest.raises(raised):
        to_netcdf(run_ds, tmp_path / "RUN.nc")
    assert list(tmp_path.iterdir()) == []  # no final file, no temporary file


def test_failed_write_keeps_the_previous_archive(archive, run_ds, monkeypatch):
    before = archive.read_bytes()
    monkeypatch.setattr(xr.Dataset, "to_netcdf", _failing_writer(OSError(5, "I/O error")))
    with pytest.raises(granlog.OutputError, match="I/O error"):
        to_netcdf(run_ds.isel(time=slice(0, 3)), archive)
    assert archive.read_bytes() == before
    assert [p.name for p in archive.parent.iterdir()] == ["RUN.nc"]
    monkeypatch.undo()
    open_archive(archive)


def test_write_targets(tmp_path, run_ds):
    with pytest.raises(granlog.OutputError, match=re.escape(
            f"archive {tmp_path / 'no' / 'RUN.nc'}: the folder {tmp_path / 'no'} does not exist")):
        to_netcdf(run_ds, tmp_path / "no" / "RUN.nc")
    with pytest.raises(granlog.OutputError, match=re.escape(f"archive {tmp_path}: is a folder")):
        to_netcdf(run_ds, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_scene_to_toml_round_trip(tmp_path):
    s = Scene(L=8, gamma=1.8, seeds=[3, 5], times=[0, 10, 100], profiles=True,
              initial=np.linspace(0.1, 0.9, 8))
    p = Path(tmp_path / "s.toml")
    s.to_toml(p)
    assert Scene.from_toml(p) == s
