"""granlog.combine_runs and ``granlog combine``: one run from runs of other seeds.

The reference is a single run of all the seeds: combining the runs of its parts must
give its numbers bit for bit (each seed's trajectory depends on its seed only), with
provenance (seeds, scene_toml, history) that describes the combination. A dataset whose
attributes disagree with its data (what ``xr.open_mfdataset`` makes) is refused by
``open_archive`` and the fits, with the fix named.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import granlog
from granlog import ArchiveError, Scene, SceneError, combine_runs, open_archive, to_netcdf
from granlog.cli import main

BASE = dict(L=24, t_max=500.0, n_times=8)
DATA = Path(__file__).parent / "data" / "v0_1"


@pytest.fixture(scope="module")
def parts(tmp_path_factory):
    d = tmp_path_factory.mktemp("combine")
    a = to_netcdf(granlog.run(Scene(seeds=[0, 1], **BASE), progress=False), d / "a.nc")
    b = to_netcdf(granlog.run(Scene(seeds=[5], **BASE), progress=False), d / "b.nc")
    return d, a, b


def test_combined_equals_one_run_of_all_seeds(parts):
    d, a, b = parts
    out = combine_runs([a, b])
    whole = granlog.run(Scene(seeds=[0, 1, 5], **BASE), progress=False)
    for var in whole.data_vars:
        np.testing.assert_array_equal(out[var].values, whole[var].values, err_msg=var)
    assert list(out.attrs["seeds"]) == [0, 1, 5]
    assert Scene.from_toml(out.attrs["scene_toml"]) == Scene(seeds=[0, 1, 5], **BASE)
    lines = out.attrs["history"].splitlines()
    assert len(lines) == 3 and "combined 2 runs along seed" in lines[-1]
    assert "seeds [5]" in lines[-1] and str(b) in lines[-1]
    back = open_archive(to_netcdf(out, d / "ab.nc"))
    xr.testing.assert_identical(back, out)
    fits = granlog.fit_knight(back)
    assert fits.sizes["seed"] == 3


def test_refuses_duplicate_seeds_and_other_scenes(parts, tmp_path):
    d, a, b = parts
    with pytest.raises(SceneError, match=r"seed 5 is in .*b.nc and in"):
        combine_runs([a, b, b])
    other = to_netcdf(granlog.run(Scene(seeds=[9], **{**BASE, "L": 20}), progress=False),
                      tmp_path / "o.nc")
    with pytest.raises(SceneError, match=r"has L = 20, .* L = 24: runs combine only"):
        combine_runs([a, other])
    gam = to_netcdf(granlog.run(Scene(seeds=[9], gamma=0.8, **BASE), progress=False),
                    tmp_path / "g.nc")
    with pytest.raises(SceneError, match="gamma = 0.8"):
        combine_runs([a, gam])
    with pytest.raises(SceneError, match="at least two"):
        combine_runs([a])


def test_open_mfdataset_result_is_detected(parts, tmp_path):
    d, a, b = parts
    with xr.open_mfdataset([a, b], combine="nested", concat_dim="seed",
                           data_vars="minimal", coords="minimal", compat="override",
                           engine="netcdf4") as mf:
        mf = mf.load()
    with pytest.raises(ArchiveError) as err:
        granlog.fit_knight(mf)
    msg = str(err.value)
    assert "\n" not in msg and "seeds [0, 1]" in msg and "[0, 1, 5]" in msg
    assert "granlog.combine_runs" in msg
    with pytest.raises(ArchiveError, match="granlog.combine_runs"):
        granlog.compare_laws(mf, laws=["knight"])
    bad = tmp_path / "mf.nc"
    mf.to_netcdf(bad)
    with pytest.raises(ArchiveError, match="granlog.combine_runs"):
        open_archive(bad)
    # the fix works on the same inputs
    assert combine_runs([open_archive(a), open_archive(b)]).sizes["seed"] == 3


def test_L_disagreeing_with_z_is_detected(parts):
    _, a, _ = parts
    ds = open_archive(a)
    ds.attrs["L"] = 32
    with pytest.raises(ArchiveError, match="record L = 32 but its data have 24 sites"):
        granlog.fit_knight(ds)


def test_combine_command(parts, capsys):
    d, a, b = parts
    out = d / "cli.nc"
    assert main(["combine", str(a), str(b), "-o", str(out)]) == 0
    assert "3 seed(s) from 2 runs" in capsys.readouterr().out
    ds = open_archive(out)
    assert list(ds.attrs["seeds"]) == [0, 1, 5] and "granlog combine" in ds.attrs["history"]
    before = a.read_bytes()
    assert main(["combine", str(a), str(b), "-o", str(a)]) == 2
    assert a.read_bytes() == before
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "is also an input" in err
    assert main(["combine", str(a), str(a), "-o", str(d / "dup.nc")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "seed 0 is in" in err
    assert not (d / "dup.nc").exists()


def test_combine_0_1_archives(tmp_path):
    """0.1 archives: run.nc and its 0.1 continuation (other times) are refused, and so
    is run.nc with itself (the same seeds); the continuation's seeds, which 0.1 recorded
    wrongly, are those of its data after the upgrade."""
    for name in ("run.nc", "run_cont.nc"):
        shutil.copy(DATA / name, tmp_path / name)
    with pytest.raises(SceneError):
        combine_runs([tmp_path / "run.nc", tmp_path / "run_cont.nc"])
    old = open_archive(tmp_path / "run.nc")
    assert "upgraded" in old.attrs["history"]
    cont = open_archive(tmp_path / "run_cont.nc")  # 0.1 recorded seeds = 1 here
    assert list(cont.attrs["seeds"]) == [0, 1, 2]
    assert main(["combine", str(tmp_path / "run.nc"), str(tmp_path / "run.nc"), "-o",
                 str(tmp_path / "x.nc")]) == 2


def test_combine_a_0_1_run_with_a_current_one(tmp_path):
    """0.1's run.nc (seeds 0..2) and a current run of the same scene with seed 3."""
    shutil.copy(DATA / "run.nc", tmp_path / "run.nc")
    scene = Scene.from_toml(DATA / "run.toml").replace(seeds=[3])
    new = to_netcdf(granlog.run(scene, progress=False), tmp_path / "new.nc")
    assert main(["combine", str(tmp_path / "run.nc"), str(new), "-o",
                 str(tmp_path / "c.nc")]) == 0
    out = open_archive(tmp_path / "c.nc")
    with xr.open_dataset(DATA / "run.nc", engine="netcdf4") as raw:
        np.testing.assert_array_equal(out["density"].sel(seed=[0, 1, 2]).values,
                                      raw["density"].values)
    np.testing.assert_array_equal(out["density"].sel(seed=3).values,
                                  open_archive(new)["density"].isel(seed=0).values)
    assert list(out.attrs["seeds"]) == [0, 1, 2, 3]
    assert int(out.attrs["granlog_format"]) == granlog.cf.FORMAT
    hist = out.attrs["history"]
    assert "granlog 0.1.0: run (map)" in hist and "upgraded" in hist
    assert hist.splitlines()[-1].endswith(f"granlog combine {tmp_path / 'run.nc'} {new}")
