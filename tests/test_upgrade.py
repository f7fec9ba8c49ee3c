"""Archives written by granlog 0.1 (tests/data/v0_1, format 1) open in the current layout.

The reference is the file itself read with plain xarray (``xr.open_dataset``): every
variable and coordinate of the 0.1 archive must read back through ``open_archive``
unchanged, every 0.1 attribute must be there unchanged or under its new name, and the
commands (fit, plot, compare, run --start-from, upgrade) must work on the 0.1 files.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr

import granlog
from granlog import ArchiveError, Scene, open_archive, to_netcdf
from granlog.archive import read_archive
from granlog.cli import main
from granlog.upgrade import IDENTIFIED_FROM_V1, archive_format

DATA = Path(__file__).parent / "data" / "v0_1"
KINDS = {
    "run.nc": "run", "run_profiles.nc": "run", "run_gap.nc": "run", "run_ode.nc": "run",
    "run_cont.nc": "run", "sweep.nc": "run", "fit_knight.nc": "fit_knight",
    "fit_profile.nc": "fit_profile",
    "compare.nc": "compare", "compare_profiles.nc": "compare",
}
#: 0.1 attributes that the upgrade changes on purpose (the rest must stay as they were).
CHANGED = {"Conventions", "history", "seeds", "gamma", "D"}


def _raw(name):
    with xr.open_dataset(DATA / name, engine="netcdf4") as ds:
        return ds.load()


def _same_values(a, b):
    assert a.dims == b.dims
    if a.dtype.kind in "OUS":
        assert [str(x) for x in np.ravel(a.values)] == [str(x) for x in np.ravel(b.values)]
    else:
        np.testing.assert_array_equal(a.values, b.values)  # NaN == NaN here
        assert a.dtype == b.dtype


@pytest.mark.parametrize("name", sorted(KINDS))
def test_fixture_opens_in_the_current_layout(name):
    raw = _raw(name)
    assert "granlog_format" not in raw.attrs and archive_format(raw) == 1
    ds = open_archive(DATA / name, kind=KINDS[name])
    assert int(ds.attrs["granlog_format"]) == granlog.cf.FORMAT
    assert ds.attrs["Conventions"] == "CF-1.11"
    for key in ("title", "source", "references"):
        assert ds.attrs[key]
    assert ds.attrs["institution"] == ""
    assert ds.attrs["granlog_version"] == "0.1.0"  # who wrote the data
    lines = ds.attrs["history"].splitlines()
    assert "upgraded in memory from archive format 1 (granlog 0.1.0) to 2" in lines[-1]
    assert sum("upgraded" in ln for ln in lines) == 1
    assert raw.attrs.get("history", "") in ds.attrs["history"]


@pytest.mark.parametrize("name", sorted(KINDS))
def test_every_value_reads_back_unchanged(name):
    raw = _raw(name)
    ds = open_archive(DATA / name)
    for var in raw.variables:
        _same_values(raw[var].variable, ds[var].variable)
    # 0.1 recorded the scene's seeds for the continued run (not the data's): fixed
    changed = CHANGED | ({"scene_toml"} if name == "run_cont.nc" else set())
    for key, value in raw.attrs.items():
        if key in changed:
            continue
        assert key in ds.attrs, key
        np.testing.assert_array_equal(ds.attrs[key], value)
    new_vars = set(ds.variables) - set(raw.variables)
    assert new_vars <= {"identified"}


def test_renamed_and_restored_attributes():
    sweep = open_archive(DATA / "sweep.nc")
    raw = _raw("sweep.nc")
    assert "gamma" not in sweep.attrs and "D" not in sweep.attrs
    np.testing.assert_array_equal(sweep.attrs["sweep_gamma"], raw.attrs["gamma"])
    np.testing.assert_array_equal(sweep.attrs["sweep_D"], raw.attrs["D"])
    one = open_archive(DATA / "run_ode.nc")  # seeds = [1]: 0.1 stored it as 1
    assert isinstance(one.attrs["seeds"], np.ndarray) and list(one.attrs["seeds"]) == [1]
    assert int(_raw("run_ode.nc").attrs["seeds"]) == 1
    three = open_archive(DATA / "run.nc")  # seeds = 3: a count, kept
    assert int(three.attrs["seeds"]) == 3 and not isinstance(three.attrs["seeds"], np.ndarray)
    assert three.attrs["schedule"] == "none"
    cont = open_archive(DATA / "run_cont.nc")  # 0.1 wrote seeds = 1 with three seeds
    assert int(_raw("run_cont.nc").attrs["seeds"]) == 1
    assert list(cont.attrs["seeds"]) == [0, 1, 2]
    assert Scene.from_toml(cont.attrs["scene_toml"]).seeds == [0, 1, 2]


def test_fits_get_the_run_history_and_a_marked_identified_flag():
    fits = open_archive(DATA / "fit_knight.nc")
    raw = _raw("fit_knight.nc")
    lines = fits.attrs["history"].splitlines()
    assert lines[0] == raw.attrs["source_history"] and lines[1] == raw.attrs["history"]
    np.testing.assert_array_equal(fits["identified"].values, raw["success"].values)
    assert fits["identified"].attrs["long_name"] == IDENTIFIED_FROM_V1
    assert "units" not in fits["message"].attrs and "units" in raw["message"].attrs
    cmp = open_archive(DATA / "compare.nc")
    assert cmp.attrs["history"].splitlines()[0] == _raw("compare.nc").attrs["source_history"]
    assert cmp.sel(param="G", law="knight")["value"].shape == (2, 2)


def test_newer_format_is_refused_in_one_line(tmp_path):
    ds = granlog.run(Scene(L=16, t_max=10, n_times=2), progress=False)
    path = to_netcdf(ds, tmp_path / "new.nc")
    with netCDF4.Dataset(path, "a") as nc:
        nc.granlog_format = np.int64(granlog.cf.FORMAT + 1)
        nc.granlog_version = "9.0"
    with pytest.raises(ArchiveError) as err:
        open_archive(path)
    msg = str(err.value)
    assert "\n" not in msg and f"format {granlog.cf.FORMAT + 1}" in msg
    assert f"(format {granlog.cf.FORMAT})" in msg and "granlog 9.0" in msg


def test_current_archive_needs_no_upgrade(tmp_path):
    ds = granlog.run(Scene(L=16, t_max=10, n_times=2), progress=False)
    back, changes = read_archive(to_netcdf(ds, tmp_path / "c.nc"))
    assert changes == []
    xr.testing.assert_identical(back, ds)


# ------------------------------------------------------------------ commands on 0.1 files
@pytest.fixture
def old(tmp_path):
    """A copy of the fixtures (commands write beside their inputs)."""
    for name in [*KINDS, "run.toml", "run_cont.toml"]:
        shutil.copy(DATA / name, tmp_path / name)
    return tmp_path


def _unstamped(history):
    """The history lines without their UTC time stamps (to the second)."""
    return [line.split(" ", 1)[1] if line[:4].isdigit() and line[10:11] == "T" else line
            for line in history.splitlines()]


def test_upgrade_command(old, capsys):
    out = old / "new.nc"
    assert main(["upgrade", str(old / "sweep.nc"), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "upgraded to archive format 2" in text and "sweep_gamma" in text
    new, changes = read_archive(out)
    assert changes == []  # written in the current format
    again = open_archive(old / "sweep.nc")  # upgraded in memory, maybe a second later
    assert _unstamped(new.attrs.pop("history")) == _unstamped(again.attrs.pop("history"))
    xr.testing.assert_identical(new, again)
    with netCDF4.Dataset(out) as nc:
        assert int(nc.granlog_format) == 2 and "gamma" not in nc.ncattrs()
    before = (old / "fit_knight.nc").read_bytes()
    assert main(["upgrade", str(old / "fit_knight.nc"), "-o", str(old / "fit_knight.nc")]) == 2
    assert (old / "fit_knight.nc").read_bytes() == before
    assert "is also an input" in capsys.readouterr().err


def test_fit_plot_compare_on_0_1_archives(old, capsys):
    pytest.importorskip("matplotlib")
    run = str(old / "run_profiles.nc")
    assert main(["fit", run, "-o", str(old / "f.nc"), "--times", "100", "10000"]) in (0, 1)
    fits = open_archive(old / "f.nc", kind="fit_knight")
    assert "upgraded" in fits.attrs["history"] and fits.sizes["seed"] == 2
    assert main(["plot", run, str(old / "fit_knight.nc"), "-o", str(old / "fig")]) == 0
    assert any((old / "fig").glob("*.png"))
    assert main(["compare", run, "-o", str(old / "cmp"), "--windows", "2",
                 "--no-plot"]) == 0
    assert open_archive(old / "cmp" / "compare.nc", kind="compare").sizes["window"] == 1


def test_continuing_a_0_1_run_gives_the_numbers_0_1_gives(old):
    """``--start-from run.nc`` (0.1) against ``run_cont.nc``: 0.1 continuing it itself."""
    ref = _raw("run_cont.nc")
    out = old / "cont.nc"
    assert main(["run", str(old / "run_cont.toml"), "-o", str(out), "--start-from",
                 str(old / "run.nc"), "--no-progress"]) == 0
    new = open_archive(out, kind="run")
    np.testing.assert_array_equal(new["time"].values, ref["time"].values)
    np.testing.assert_array_equal(new["seed"].values, ref["seed"].values)
    for var in ("density", "H", "mass", "interface", "gap", "rho_last", "t_last"):
        np.testing.assert_array_equal(new[var].values, ref[var].values, err_msg=var)
    # and in Python, from the upgraded Dataset's file
    scene = Scene.from_toml(old / "run_cont.toml").replace(start_from=str(old / "run.nc"))
    np.testing.assert_array_equal(granlog.run(scene, progress=False)["density"].values,
                                  ref["density"].values)
