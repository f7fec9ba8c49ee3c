"""The granlog 0.1.0 archives of ``tests/data/v0_1`` are there, unchanged and readable.

These tests need only xarray, netCDF4 and ``MANIFEST.json``, not granlog: they check the
frozen fixtures themselves (written by granlog 0.1.0 with
``tests/data/make_v0_1_fixtures.py``), not the code that reads them. A sha256 mismatch
means a fixture was regenerated or edited: restore it from git, never update the manifest
with files written by a newer granlog.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
import xarray as xr

DATA = Path(__file__).parent / "data" / "v0_1"
MANIFEST = json.loads((DATA / "MANIFEST.json").read_text())
FILES = MANIFEST["files"]
VERSION = "0.1.0"

#: Every archive the fixtures must hold, with its ``granlog_kind``.
ARCHIVES = {
    "run.nc": "run",
    "run_profiles.nc": "run",
    "run_gap.nc": "run",
    "run_ode.nc": "run",
    "run_cont.nc": "run",
    "sweep.nc": "run",
    "fit_knight.nc": "fit_knight",
    "fit_profile.nc": "fit_profile",
    "compare.nc": "compare",
    "compare_profiles.nc": "compare",
}
#: The scene files the runs were made from.
SCENES = ("run.toml", "run_profiles.toml", "run_gap.toml", "run_ode.toml", "run_cont.toml",
          "sweep.toml")
#: Variables each kind of 0.1 archive holds (``granlog.archive.REQUIRED_VARIABLES`` of 0.1).
REQUIRED = {
    "run": ("density", "H", "mass", "interface", "gap"),
    "fit_knight": ("value", "stderr", "success"),
    "fit_profile": ("value", "stderr", "success"),
    "compare": ("value", "success"),
}
#: Upper bound of the size of all fixtures together (they must stay small).
MAX_TOTAL_BYTES = 1_000_000


def _sha256(path):
    """Hex sha256 of the file at ``path``."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_manifest_is_of_granlog_0_1_0():
    assert MANIFEST["granlog_version"] == VERSION
    assert all(entry["granlog_version"] == VERSION for entry in FILES.values())


def test_manifest_lists_every_archive_and_scene_with_its_kind():
    assert {name: FILES[name]["kind"] for name in ARCHIVES if name in FILES} == ARCHIVES
    assert all(FILES[name]["kind"] == "scene" for name in SCENES if name in FILES)
    assert set(FILES) == set(ARCHIVES) | set(SCENES)


def test_folder_holds_only_the_listed_files():
    on_disk = {p.name for p in DATA.iterdir()} - {"MANIFEST.json", "README.md", ".gitattributes"}
    assert on_disk == set(FILES)


@pytest.mark.parametrize("name", sorted(FILES))
def test_fixture_is_unchanged(name):
    path = DATA / name
    assert path.is_file(), f"{name} is missing"
    assert path.stat().st_size == FILES[name]["bytes"]
    assert _sha256(path) == FILES[name]["sha256"], (
        f"{name} differs from the file granlog 0.1.0 wrote: restore it with git, do not "
        "regenerate it"
    )


def test_fixtures_stay_small():
    total = sum((DATA / name).stat().st_size for name in FILES)
    assert total < MAX_TOTAL_BYTES


@pytest.mark.parametrize("name", sorted(ARCHIVES))
def test_archive_opens_and_says_granlog_0_1_0(name):
    with xr.open_dataset(DATA / name, engine="netcdf4") as ds:
        assert ds.attrs["granlog_version"] == VERSION
        assert ds.attrs["granlog_kind"] == FILES[name]["kind"]
        missing = [v for v in REQUIRED[ds.attrs["granlog_kind"]] if v not in ds.variables]
        assert not missing, f"{name}: {missing} missing"
        ds.load()  # every variable decodes


def test_raw_archives_hold_what_they_are_kept_for():
    with xr.open_dataset(DATA / "run_profiles.nc", engine="netcdf4") as ds:
        assert ds["rho"].dims == ("seed", "time", "z")
        assert ds.sizes["time"] >= 12  # enough for granlog compare
    with xr.open_dataset(DATA / "run_gap.nc", engine="netcdf4") as ds:
        assert ds.attrs["origin"] == "gap"
        assert ds["t_origin"].dims == ("seed",)
    with xr.open_dataset(DATA / "run_ode.nc", engine="netcdf4") as ds:
        assert ds.attrs["solver"] == "ode"
    with xr.open_dataset(DATA / "sweep.nc", engine="netcdf4") as ds:
        assert ds.attrs["sweep_dims"] == "gamma D"
        assert ds["density"].dims == ("gamma", "D", "seed", "time")
        assert sorted(ds["status"].values.ravel().tolist()) == ["failed", "ok", "ok", "ok"]
    with xr.open_dataset(DATA / "fit_knight.nc", engine="netcdf4") as ds:
        assert bool(ds["success"].any())
        assert ds["param"].values.tolist() == ["rho_inf", "delta_rho_inf", "G", "tau"]
