"""NetCDF archives: identical round trip, atomic writes, clear errors."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import granlog
from granlog import ArchiveError, Scene, open_archive, to_netcdf


@pytest.fixture(scope="module")
def run_ds():
    return granlog.run(Scene(L=40, seeds=[2, 5], origin="gap", t_max=2000, n_times=12,
                             profiles=True), progress=False)


def test_round_trip_identical(run_ds, tmp_path):
    to_netcdf(run_ds, tmp_path / "r.nc")
    back = open_archive(tmp_path / "r.nc")
    xr.testing.assert_identical(run_ds, back)
    assert back.attrs["Conventions"].startswith("CF")
    assert Scene.from_toml(back.attrs["scene_toml"]) == Scene(
        L=40, seeds=[2, 5], origin="gap", t_max=2000, n_times=12, profiles=True)


def test_contract_names(run_ds):
    assert tuple(run_ds.density.dims) == ("seed", "time")
    assert tuple(run_ds.rho.dims) == ("seed", "time", "z")
    np.testing.assert_array_equal(run_ds.z.values, np.arange(1, 41))
    for v in ("density", "H", "mass", "interface", "gap", "rho", "t_origin"):
        assert "long_name" in run_ds[v].attrs and "units" in run_ds[v].attrs
    for key in ("L", "gamma", "D", "mobility", "solver", "granlog_version", "scene_toml",
                "Conventions", "history", "origin", "gap_threshold"):
        assert key in run_ds.attrs


def test_write_is_atomic(run_ds, tmp_path, monkeypatch):
    target = tmp_path / "r.nc"
    target.write_bytes(b"old")

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        to_netcdf(run_ds, target)
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.nc"]


def test_missing_truncated_foreign(run_ds, tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        open_archive(tmp_path / "nope.nc")
    good = tmp_path / "g.nc"
    to_netcdf(run_ds, good)
    bad = tmp_path / "t.nc"
    bad.write_bytes(good.read_bytes()[:2000])
    with pytest.raises(ArchiveError, match="t.nc: not a readable NetCDF file"):
        open_archive(bad)
    foreign = tmp_path / "f.nc"
    xr.Dataset({"x": ("a", [1.0, 2.0])}).to_netcdf(foreign, engine="netcdf4")
    with pytest.raises(ArchiveError, match="f.nc: not a granlog archive"):
        open_archive(foreign)
    part = tmp_path / "p.nc"
    to_netcdf(run_ds.drop_vars("gap"), part)
    with pytest.raises(ArchiveError, match=r"p.nc: variable\(s\) gap missing"):
        open_archive(part)
    with pytest.raises(ArchiveError, match="expected 'fit_knight'"):
        open_archive(good, kind="fit_knight")


# ------------------------------------------------------------------ CF layout (issue 14)
def test_cf_global_attributes(run_ds):
    a = run_ds.attrs
    assert a["title"] and a["institution"] == "" and "Peng" in a["references"]
    assert a["source"] == f"granlog {granlog.__version__}, solver map"
    assert a["Conventions"] == "CF-1.11" and int(a["granlog_format"]) == 2


def test_file_holds_cf_flags_char_labels_and_no_coordinate_fill(run_ds, tmp_path):
    import netCDF4

    fits = granlog.fit_knight(run_ds)
    path = to_netcdf(fits, tmp_path / "k.nc")
    with netCDF4.Dataset(path) as nc:
        ok = nc["success"]
        assert ok.dtype == np.int8 and list(ok.flag_values) == [0, 1]
        assert ok.flag_meanings == "false true" and "dtype" not in ok.ncattrs()
        assert nc["param"].dtype == "S1" and nc["param"].ndim == 2  # a CF label variable
        assert "_FillValue" not in nc["seed"].ncattrs()
        assert "units" not in nc["message"].ncattrs()
    back = open_archive(path)
    xr.testing.assert_identical(back, fits)
    assert back["success"].dtype == bool
    assert back.sel(param="G")["value"].shape == (2,)
    with netCDF4.Dataset(to_netcdf(run_ds, tmp_path / "r.nc")) as nc:
        assert "_FillValue" not in nc["time"].ncattrs()


def test_length_one_list_attributes_round_trip(tmp_path):
    ds = granlog.run(Scene(L=16, seeds=[7], times=[0.0, 5.0]), progress=False)
    back = open_archive(to_netcdf(ds, tmp_path / "one.nc"))
    assert list(back.attrs["seeds"]) == [7] and list(back.attrs["times"]) == [0.0, 5.0]
    ds = granlog.run(Scene(L=16, seeds=[7], times=[5.0]), progress=False)
    back = open_archive(to_netcdf(ds, tmp_path / "one_t.nc"))
    assert isinstance(back.attrs["seeds"], np.ndarray) and back.attrs["seeds"].shape == (1,)
    assert isinstance(back.attrs["times"], np.ndarray) and back.attrs["times"].shape == (1,)
    xr.testing.assert_identical(back, ds)
    assert "granlog_list_attrs" not in back.attrs


def test_fit_appends_its_line_to_the_run_history(run_ds):
    fits = granlog.fit_knight(run_ds)
    lines = fits.attrs["history"].splitlines()
    assert lines[:-1] == run_ds.attrs["history"].splitlines()
    assert "fit knight (Eq. (1))" in lines[-1]
    cmp = granlog.compare_laws(run_ds, laws=["knight", "power"])
    assert cmp.attrs["history"].splitlines()[0] == run_ds.attrs["history"]
    assert "compare" in cmp.attrs["history"].splitlines()[-1]


def test_sweep_attributes_do_not_clash_with_coordinates():
    ds = granlog.run(Scene(L=16, seeds=2, t_max=50, n_times=4,
                           sweep={"gamma": [1.0, 2.0], "D": [0.5]}), progress=False)
    assert "gamma" not in ds.attrs and "D" not in ds.attrs
    assert list(ds.attrs["sweep_gamma"]) == [1.0, 2.0] and list(ds.attrs["sweep_D"]) == [0.5]
    assert Scene.from_toml(ds.attrs["scene_toml"]).sweep == {"gamma": [1.0, 2.0], "D": [0.5]}
    assert ds.attrs["title"].startswith("granlog sweep")


def test_schedule_attribute_is_readable():
    ds = granlog.run(Scene(L=16, seeds=1, t_max=100, n_times=4, schedule=[
        {"t": 20.0, "gamma": 0.5}, {"t": 60.0, "gamma": 1.5, "D": 0.8}]), progress=False)
    assert ds.attrs["schedule"] == "t = 20.0: gamma = 0.5; t = 60.0: gamma = 1.5, D = 0.8"
    assert granlog.run(Scene(L=16, t_max=10, n_times=2), progress=False).attrs[
        "schedule"] == "none"


# ------------------------------------------------------------------ Zarr stores (issue 14.3)
@pytest.mark.filterwarnings("ignore:::zarr.*")  # zarr's notes on its format-3 data types
def test_zarr_store_opens_like_netcdf(run_ds, tmp_path):
    pytest.importorskip("zarr", reason="the zarr extra (in `all`)")
    fits = granlog.fit_knight(run_ds)
    for name, ds in (("run", run_ds), ("fits", fits)):
        nc = to_netcdf(ds, tmp_path / f"{name}.nc")
        # a copy of the file as plain xarray reads it (CF flags, list marker and all),
        # chunked along seed like the NetCDF file
        with xr.open_dataset(nc, engine="netcdf4") as raw:
            raw.load().chunk({"seed": 1}).to_zarr(tmp_path / f"{name}.zarr", mode="w")
        back = open_archive(tmp_path / f"{name}.zarr")
        xr.testing.assert_identical(back, ds)
        lazy = open_archive(tmp_path / f"{name}.zarr", chunks={"seed": 1})
        assert lazy[next(iter(ds.data_vars))].chunks is not None
        xr.testing.assert_identical(lazy.compute(), ds)
    assert open_archive(tmp_path / "fits.zarr").sel(param="G")["success"].dtype == bool


@pytest.mark.filterwarnings("ignore:::zarr.*")
def test_zarr_of_a_0_1_archive_and_not_a_store(tmp_path):
    pytest.importorskip("zarr", reason="the zarr extra (in `all`)")
    from pathlib import Path

    old = Path(__file__).parent / "data" / "v0_1" / "run_ode.nc"
    with xr.open_dataset(old, engine="netcdf4") as raw:
        raw.load().to_zarr(tmp_path / "old.zarr", mode="w")
    ds = open_archive(tmp_path / "old.zarr", kind="run")
    nc = open_archive(old)
    # identical, but for the time stamp of the history line each open adds (the upgrade
    # from 0.1), which may fall in different seconds
    def unstamped(h):
        return [line.split(" ", 1)[1] for line in h.splitlines()]
    assert unstamped(ds.attrs["history"]) == unstamped(nc.attrs["history"])
    xr.testing.assert_identical(ds.assign_attrs(history=""), nc.assign_attrs(history=""))
    (tmp_path / "plain").mkdir()
    with pytest.raises(ArchiveError, match="is a folder, not a NetCDF file or a Zarr store"):
        open_archive(tmp_path / "plain")


def test_netcdf_opens_lazily(run_ds, tmp_path):
    lazy = open_archive(to_netcdf(run_ds, tmp_path / "r.nc"), chunks={"seed": 1})
    assert lazy["rho"].chunks is not None
    xr.testing.assert_identical(lazy.compute(), run_ds)


def test_list_marker_survives_a_plain_xarray_copy(tmp_path):
    ds = granlog.run(Scene(L=16, seeds=[7], t_max=10, n_times=2), progress=False)
    path = to_netcdf(ds, tmp_path / "a.nc")
    with xr.open_dataset(path, engine="netcdf4") as raw:  # seeds reads as the scalar 7
        copy = to_netcdf(raw.load(), tmp_path / "b.nc")
    xr.testing.assert_identical(open_archive(copy), ds)
