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
