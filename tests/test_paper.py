"""The CLI of the fits (granlog fit, plot, paper) end to end, and the paper's Fig. 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import granlog
from granlog.cli import main
from granlog.fit.models import knight
from granlog.studies.paper import reproduce_paper

PAPER_FIG2 = {"rho_inf": 0.989749, "delta_rho_inf": 0.150325, "G": 0.230741, "tau": 806.443}
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A small run with profiles, from the gap origin (L = 128, t to 2e4)."""
    path = tmp_path_factory.mktemp("run") / "RUN.nc"
    scene = granlog.Scene(L=128, seeds=3, origin="gap", t_max=2e4, n_times=40, profiles=True)
    granlog.to_netcdf(granlog.run(scene, progress=False), path)
    return path


def test_fit_cli_writes_archives_that_record_their_run(small_run, tmp_path, capsys):
    out = tmp_path / "FITS.nc"
    rep = tmp_path / "FITS.txt"
    run = granlog.open_archive(small_run)
    t1, t2 = (f"{t:g}" for t in run["time"].values[-2:])
    assert main(["fit", str(small_run), "-o", str(out), "--report", str(rep),
                 "--t-min", "1", "--times", t1, t2]) == 0
    fits = granlog.open_archive(out, kind="fit_knight")
    assert fits.attrs["source_path"] == str(small_run.resolve())
    assert fits.attrs["source_scene_toml"] == run.attrs["scene_toml"]
    assert fits.attrs["source_history"] == run.attrs["history"]
    assert fits.attrs["t_min_requested"] == 1.0 and fits.attrs["t_min"] >= 1.0
    # the archive holds what fit_knight gives for that run and window
    direct = granlog.fit_knight(run, 1.0)
    for name in ("value", "stderr", "correl", "redchi", "success", "nfev", "message"):
        xr.testing.assert_equal(fits[name], direct[name])
    prof = granlog.open_archive(tmp_path / "FITS_profile.nc", kind="fit_profile")
    assert prof["time"].values.tolist() == [float(t1), float(t2)]
    assert prof["value"].dims == ("seed", "time", "param")
    text = rep.read_text()
    assert "±" in text and "[[Variables]]" in text and "Eq. (13)" in text
    assert "wrote" in capsys.readouterr().out


def test_fit_cli_round_trip_is_identical(small_run, tmp_path):
    out = tmp_path / "F.nc"
    assert main(["fit", str(small_run), "-o", str(out), "--no-profile"]) == 0
    a = granlog.open_archive(out)
    b = tmp_path / "G.nc"
    granlog.to_netcdf(a, b)
    xr.testing.assert_identical(a, granlog.open_archive(b))
    assert not (tmp_path / "F_profile.nc").exists()


def test_fit_cli_bad_input(tmp_path, capsys):
    assert main(["fit", str(tmp_path / "missing.nc"), "-o", str(tmp_path / "f.nc")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_plot_cli_draws_the_figures(small_run, tmp_path):
    fits = tmp_path / "F.nc"
    last = f"{float(granlog.open_archive(small_run)['time'][-1]):g}"
    assert main(["fit", str(small_run), "-o", str(fits), "--times", last]) == 0
    out = tmp_path / "figs"
    assert main(["plot", str(small_run), str(fits), str(tmp_path / "F_profile.nc"),
                 "-o", str(out)]) == 0
    for name in ("density.png", "profiles.png", "profile-fits.png"):
        assert (out / name).read_bytes()[:8] == PNG
    # without fit archives the fits are made on the fly
    assert main(["plot", str(small_run), "-o", str(tmp_path / "f2")]) == 0
    assert (tmp_path / "f2" / "density.png").read_bytes()[:8] == PNG


def test_paper_quick_end_to_end(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["paper", "--quick", "--seeds", "2", "-o", str(out), "--no-progress"]) == 0
    assert "[granlog paper" not in capsys.readouterr().err  # no status lines when asked
    assert (out / "laws-fig2.png").read_bytes()[:8] == PNG
    for name in ("fig1-profiles.png", "fig2-density.png", "fig3-profiles.png"):
        assert (out / name).read_bytes()[:8] == PNG
    run2 = granlog.open_archive(out / "fig2-run.nc", kind="run")
    run3 = granlog.open_archive(out / "fig3-run.nc", kind="run")
    assert run2.attrs["origin"] == "gap" and run3.attrs["origin"] == "start"
    assert run3.attrs["gamma"] == 1.8 and "rho" in run3
    k = granlog.open_archive(out / "fig2-knight.nc", kind="fit_knight")
    granlog.open_archive(out / "fig2-knight-log.nc", kind="fit_knight")
    p = granlog.open_archive(out / "fig3-profile.nc", kind="fit_profile")
    assert k.sizes["seed"] == 2 and p["value"].dims == ("seed", "time", "param")
    report = (out / "report.md").read_text()
    assert "| rho_inf | 0.989749 |" in report and "| tau | 806.443 |" in report
    assert "Quick mode" in report
    for img in ("fig1-profiles.png", "fig2-density.png", "fig3-profiles.png"):
        assert f"]({img})" in report
    # every table row of the Fig. 2 table holds a fitted number with an error
    rows = [r for r in report.splitlines() if r.startswith("| rho_inf | 0.989749")]
    assert rows and "±" in rows[0]


@pytest.mark.slow
def test_fig2_setting_lands_near_the_published_fit():
    """The paper's Fig. 2 setting (L = 1024, gamma = 1, D = 1, gap origin, t to 1e6) over
    three seeds, fitted at equally spaced times: each parameter near the published fit."""
    times = np.linspace(0.0, 1e6, 101)
    scene = granlog.Scene(L=1024, gamma=1.0, D=1.0, seeds=3, origin="gap",
                          times=times.tolist())
    ds = granlog.run(scene, progress=False)
    f = granlog.fit_knight(ds)
    assert bool(f["success"].all())
    m = f["value"].mean("seed")
    assert float(m.sel(param="rho_inf")) == pytest.approx(PAPER_FIG2["rho_inf"], abs=1e-3)
    assert float(m.sel(param="delta_rho_inf")) == pytest.approx(PAPER_FIG2["delta_rho_inf"],
                                                                abs=3e-3)
    assert float(m.sel(param="G")) == pytest.approx(PAPER_FIG2["G"], rel=0.05)
    assert float(m.sel(param="tau")) == pytest.approx(PAPER_FIG2["tau"], rel=0.15)
    # and the published curve follows the simulated rho(t) closely over the whole run
    dev = ds["density"].mean("seed").values - knight(times, **PAPER_FIG2)
    assert np.abs(dev).max() < 3e-3


def test_paper_status_lines_go_through_progress(monkeypatch, tmp_path):
    """Every stage line of the paper job is a granlog.progress.status call with its flag."""
    from granlog.studies import paper

    calls = []
    monkeypatch.setattr(paper, "status", lambda msg, flag: calls.append((msg, flag)))
    paper.reproduce_paper(tmp_path / "p", quick=True, seeds=1, progress=False)
    assert len(calls) >= 5 and all(flag is False for _, flag in calls)
    assert calls[0][0].startswith("[granlog paper") and calls[-1][0].endswith("report.md")


def test_missing_matplotlib_names_the_extra(monkeypatch, small_run):
    from granlog import GranlogError, plotting

    ds = granlog.open_archive(small_run)
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)  # import fails
    with pytest.raises(ImportError, match=r"pip install 'granlog\[plot\]'") as info:
        plotting.plot_profiles(ds)
    assert isinstance(info.value, GranlogError)
    with pytest.raises(plotting.MissingPlotExtraError, match="need matplotlib"):
        plotting.figure(figsize=(1.0, 1.0))


def test_studies_and_plotting_import_light():
    """Importing the studies package or the plotting module loads neither matplotlib nor
    lmfit, and ``granlog.studies`` loads none of its studies."""
    code = ("import sys, granlog.studies, granlog.plotting; "
            "print(sorted(m for m in ('matplotlib', 'lmfit', 'granlog.studies.paper', "
            "'granlog.studies.stress') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_docs_pages_exist():
    root = Path(__file__).resolve().parents[1] / "docs"
    for page in ("fitting.md", "paper.md"):
        text = (root / page).read_text()
        assert "granlog paper" in text or "fit_knight" in text


def test_profile_variants_reuse_known_fits_and_refuse_other_ones(small_run):
    from granlog.errors import SceneError
    from granlog.studies.paper import profile_variants

    ds = granlog.open_archive(small_run).load()
    times = [float(ds["time"].values[-1])]
    made = granlog.fit_profile(ds, times=times, z_min=2)
    fresh = profile_variants(ds, times, z_mins=(2, 3))
    reused = profile_variants(ds, times, z_mins=(2, 3), known={2: made})
    assert reused[2][0] is made  # not fitted again
    for z0 in (2, 3):  # the same fits and summaries as fitting everything (but the
        # history's time stamp: the two may be made in different seconds)
        for a, b in zip(fresh[z0], reused[z0], strict=True):
            xr.testing.assert_identical(_without_provenance(a), _without_provenance(b))
    with pytest.raises(SceneError, match="z_min = 5"):
        profile_variants(ds, times, z_mins=(2, 3), known={5: made})
    with pytest.raises(SceneError, match=r"known\[3\]"):
        profile_variants(ds, times, z_mins=(2, 3), known={3: made})  # made with z_min = 2
    other = granlog.fit_profile(ds, times=[float(ds["time"].values[-2])], z_min=2)
    with pytest.raises(SceneError, match="times"):
        profile_variants(ds, times, z_mins=(2,), known={2: other})


def _without_provenance(ds):
    """An archive without what names its folder or the moment it was made (its run's
    path and the history lines, which carry a time stamp)."""
    drop = ("source_path", "history", "source_history")
    return ds.drop_attrs(deep=False).assign_attrs({k: v for k, v in ds.attrs.items()
                                                    if k not in drop})


def test_paper_job_is_the_same_on_one_process_and_on_two(tmp_path):
    """``--workers 1`` runs the graph of fits and figures in this process, one task after
    the other; on 2 processes every archive, table and figure comes out the same."""
    one, two = tmp_path / "one", tmp_path / "two"
    assert main(["paper", "--quick", "--seeds", "2", "--workers", "1", "-o", str(one),
                 "--no-progress"]) == 0
    reproduce_paper(two, quick=True, seeds=2, progress=False, workers=2)
    names = sorted(p.name for p in one.iterdir())
    assert names == sorted(p.name for p in two.iterdir())
    for name in names:
        a, b = one / name, two / name
        if name.endswith(".nc"):
            xr.testing.assert_identical(_without_provenance(granlog.open_archive(a)),
                                        _without_provenance(granlog.open_archive(b)))
        elif name.endswith((".md", ".txt")):  # but the lines naming the job's time,
            # its folder and the runs' time stamps
            def lines(path):
                return [x for x in path.read_text().splitlines()
                        if not x.startswith(("Made by", "run: ", "run history: "))]
            assert lines(a) == lines(b), name
        else:  # the figures
            assert a.read_bytes() == b.read_bytes(), name


@pytest.mark.parametrize("workers", [0, -1, True, 1.5, "2"])
def test_paper_job_refuses_bad_workers_before_any_work(tmp_path, workers):
    from granlog.errors import SceneError

    out = tmp_path / "never"
    with pytest.raises(SceneError, match=r"workers = .* (is not an integer|is out of "
                                         r"range): allowed >= 1$"):
        reproduce_paper(out, quick=True, workers=workers)
    assert not out.exists()


def test_paper_cli_refuses_bad_workers(tmp_path, capsys):
    assert main(["paper", "--quick", "--workers", "0", "-o", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--workers 0: need at least 1" in err[0]
    assert not (tmp_path / "x").exists()
