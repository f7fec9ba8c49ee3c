"""The shipped scenes give the numbers granlog 0.1.0 gave, bit for bit.

``tests/data/shipped_digests.json`` holds sha256 digests of every numeric variable of
the archives that ``granlog run`` wrote for the four shipped scenes with granlog 0.1.0
(``tests/data/make_shipped_digests.py`` says how). Restructuring must not change a bit.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import xarray as xr
from _digest import digest_dataset

import granlog

DATA = Path(__file__).resolve().parent / "data"
REFERENCE = json.loads((DATA / "shipped_digests.json").read_text())
SCENES = Path(granlog.__file__).resolve().parent / "scenes"


@pytest.mark.parametrize("name", sorted(REFERENCE["scenes"]))
def test_shipped_scene_numbers_unchanged_since_0_1(name, tmp_path):
    out = tmp_path / f"{name}.nc"
    proc = subprocess.run(
        [sys.executable, "-m", "granlog.cli", "run", str(SCENES / f"{name}.toml"), "-o",
         str(out), "--no-progress"], capture_output=True, text=True)
    assert out.exists(), proc.stderr
    with xr.open_dataset(out, engine="netcdf4") as ds:
        got = digest_dataset(ds.load())
    want = REFERENCE["scenes"][name]
    changed = sorted(k for k in want if got.get(k) != want[k])
    assert not changed, f"{name}: variables changed since 0.1.0: {changed}"


def test_digest_sees_a_one_ulp_change():
    import numpy as np

    ds = xr.Dataset({"density": ("time", np.array([0.5, 0.75]))})
    a = digest_dataset(ds)
    ds["density"].values[1] = np.nextafter(0.75, 1.0)
    assert digest_dataset(ds)["density"] != a["density"]
