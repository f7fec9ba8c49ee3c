"""``granlog calibrate``: NetCDF and CSV curves, the outputs, one-line errors before work."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import granlog
from granlog.calibration.data import read_curve
from granlog.cli import main

SCENE = 'L = 16\nseeds = 1\nt_max = 10000.0\nsolver = "map"\n'
NOISE = 1e-4


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("calibrate")
    (d / "s.toml").write_text(SCENE)
    scene = granlog.Scene.from_toml(d / "s.toml")
    t = np.unique(np.round(np.geomspace(1, 5e3, 20)))
    run = granlog.run(scene.replace(times=list(t), gamma=0.8, D=0.6), progress=False)
    y = run["density"].mean("seed").values + NOISE * np.random.default_rng(0).normal(size=t.size)
    with open(d / "d.csv", "w") as f:
        f.write("# a measured curve\ntime,density,sigma\n")
        for a, b in zip(t, y, strict=True):
            f.write(f"{float(a)!r},{float(b)!r},{NOISE!r}\n")
    xr.Dataset({"density": ("time", y)}, coords={"time": t}).to_netcdf(d / "d.nc")
    return d


def test_csv_and_netcdf_give_the_same_calibration(files, capsys):
    d = files
    assert main(["calibrate", str(d / "d.csv"), "--scene", str(d / "s.toml"), "--solver", "map",
                 "-o", str(d / "a.nc"), "--report", str(d / "a.txt"), "--plot",
                 str(d / "a.png"), "--no-progress", "--strict"]) == 0
    assert main(["calibrate", str(d / "d.nc"), "--scene", str(d / "s.toml"), "--solver", "map",
                 "--sigma", str(NOISE), "-o", str(d / "b.nc"), "--no-progress"]) == 0
    a = granlog.open_archive(d / "a.nc", kind="calibration")
    b = granlog.open_archive(d / "b.nc", kind="calibration")
    np.testing.assert_array_equal(a["value"], b["value"])
    np.testing.assert_array_equal(a["sigma"], b["sigma"])
    assert bool(a["success"]) and a.attrs["solver"] == "map"
    # (recovery within 3 stderr is tested in test_calibrate.py; L = 16 is rough)
    assert float(a["value"].sel(param="gamma")) == pytest.approx(0.8, rel=1e-2)
    text = (d / "a.txt").read_text()
    assert "success: yes" in text and "[[Variables]]" in text and "gamma" in text
    assert (d / "a.png").stat().st_size > 1000
    out = capsys.readouterr().out
    assert "wrote" in out and "gamma" in out


def test_not_identified_is_reported_and_strict_fails(files, capsys):
    d = files
    argv = ["calibrate", str(d / "d.csv"), "--scene", str(d / "s.toml"), "--vary",
            "D,time_scale", "-o", str(d / "c.nc"), "--no-progress"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "not a success" in err and "D t" in err
    assert main([*argv, "--strict"]) == 1


@pytest.mark.parametrize(("extra", "words"), [
    (["--vary", "gamma,L"], "'L' cannot be varied"),
    (["--bounds", "gamma=2:3"], "excludes the start"),
    (["--bounds", "gamma=2"], "NAME=MIN:MAX"),
    (["--initial", "gamma"], "NAME=VALUE"),
    (["--initial", "gamma=abc"], "not a number"),
    (["--initial", "low=0.1"], "not varied"),
])
def test_bad_options_one_line_rc2(files, capsys, extra, words):
    d = files
    out = d / "never.nc"
    rc = main(["calibrate", str(d / "d.csv"), "--scene", str(d / "s.toml"), "-o", str(out),
               "--no-progress", *extra])
    err = capsys.readouterr().err
    assert rc == 2 and words in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_bad_files_one_line_rc2(files, capsys, tmp_path):
    d = files
    (tmp_path / "bad.csv").write_text("time,rho\n1,0.5\n")
    (tmp_path / "text.csv").write_text("time,density\n1,abc\n")
    (tmp_path / "junk.nc").write_bytes(b"not netcdf")
    xr.Dataset({"density": (("seed", "time"), np.ones((2, 3)))},
               coords={"time": [1.0, 2.0, 3.0]}).to_netcdf(tmp_path / "seeds.nc")
    cases = [(tmp_path / "bad.csv", "time,density"), (tmp_path / "text.csv", "line 2"),
             (tmp_path / "junk.nc", "not a readable NetCDF"), (tmp_path / "seeds.nc", "one curve"),
             (tmp_path / "missing.nc", "no such file")]
    for path, words in cases:
        out = tmp_path / "out.nc"
        rc = main(["calibrate", str(path), "--scene", str(d / "s.toml"), "-o", str(out),
                   "--no-progress"])
        err = capsys.readouterr().err
        assert rc == 2 and words in err and len(err.strip().splitlines()) == 1, (path, err)
        assert not out.exists()


def test_outputs_checked_before_work(files, capsys, tmp_path):
    d = files
    rc = main(["calibrate", str(d / "d.csv"), "--scene", str(d / "s.toml"), "-o",
               str(tmp_path / "no" / "such" / "cal.nc"), "--no-progress"])
    assert rc == 2 and "does not exist" in capsys.readouterr().err
    rc = main(["calibrate", str(d / "d.csv"), "--scene", str(d / "s.toml"), "-o",
               str(d / "d.csv"), "--no-progress"])
    assert rc == 2 and len(capsys.readouterr().err.strip().splitlines()) == 1


def test_read_curve_csv_columns(tmp_path):
    (tmp_path / "c.csv").write_text("density,time\n0.5,2\n0.4,1\n")
    ds = read_curve(tmp_path / "c.csv")
    assert list(ds["time"].values) == [2.0, 1.0] and "sigma" not in ds
