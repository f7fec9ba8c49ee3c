"""The ranking step of compare_laws (granlog.fit.ranking) against references built here.

The stacked fits are checked against xarray's own concat of the per-law fits (reindexed
on the union of the parameters), the way granlog 0.1 assembled them; the criteria,
winners, margins, wins and the ensemble statistics against plain numpy from chisqr,
ndata and the laws' parameter counts. The run has a seed whose data are NaN, so that
fits without a chi-square (not ranked, ``best = "none"``) are part of it.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import granlog
from granlog.fit.compare import compare_tasks, verdict_text

#: The varying parameters of the laws compared here (Eq. (30)'s gamma is the run's).
K = {"knight": 4, "power": 4, "asymptotic": 2, "step": 4, "fermi_dirac": 3}
STACKED = ("value", "stderr", "init_value", "correl", "chisqr", "redchi", "ndata", "nfev",
           "success", "identified", "message", "report")


@pytest.fixture(scope="module")
def run():
    scene = granlog.Scene(L=48, seeds=3, origin="gap", t_max=2e4, n_times=30, profiles=True)
    ds = granlog.run(scene, progress=False)
    ds["density"] = ds["density"].where(ds["seed"] != ds["seed"][1])  # no fit for seed 1
    return ds


def _slow_stack(fits, laws):
    """xr.concat of the per-law fits on the union of their parameters (the 0.1 way)."""
    params = []
    for f in fits:
        params += [str(p) for p in f["param"].values if str(p) not in params]
    aligned = [f.reindex(param=params, param2=params) for f in fits]
    return xr.concat(aligned, dim=xr.DataArray(list(laws), dims="law", name="law"),
                     coords="minimal", compat="override", join="outer")


def _numpy_ranking(res, ens="seed"):
    """AIC/BIC and the verdict in plain numpy, on arrays ordered (..., law, ..., seed)."""
    dims = res["chisqr"].dims
    lax, eax = dims.index("law"), dims.index(ens)
    chisqr = res["chisqr"].values
    n = res["ndata"].values.astype(float)
    shape = [1] * len(dims)
    shape[lax] = -1
    k = np.array([K[str(law)] for law in res["law"].values]).reshape(shape)
    out = {}
    with np.errstate(divide="ignore", invalid="ignore"):
        ll = n * np.log(chisqr / n)
        ok = np.isfinite(ll) & (n > 0)
        out["aic"] = np.where(ok, ll + 2 * k, np.nan)
        out["bic"] = np.where(ok, ll + k * np.log(n), np.nan)
    laws = [str(x) for x in res["law"].values]
    for crit in ("aic", "bic"):
        c = np.moveaxis(out[crit], lax, -1)  # (..., law)
        best = np.full(c.shape[:-1], "none", dtype=object)
        delta = np.full(c.shape, np.nan)
        margin = np.full(c.shape[:-1], np.nan)
        for i in np.ndindex(*c.shape[:-1]):
            row = c[i]
            fin = np.isfinite(row)
            if fin.any():
                j = int(np.argmin(np.where(fin, row, np.inf)))
                best[i] = laws[j]
                delta[i] = row - row[j]
                pos = delta[i][delta[i] > 0]
                margin[i] = pos.min() if pos.size else np.nan
        out[f"best_{crit}"] = best
        out[f"delta_{crit}"] = np.moveaxis(delta, -1, lax)
        out[f"margin_{crit}"] = margin
        e = eax if eax < lax else eax - 1  # the seed axis of best (law removed)
        out[f"wins_{crit}"] = np.stack([(best == law).sum(axis=e) for law in laws])
        d = out[f"delta_{crit}"]
        for s, func in (("median", np.median), ("min", np.min), ("max", np.max)):
            val = np.full(np.delete(d.shape, eax), np.nan)
            moved = np.moveaxis(d, eax, -1)
            for i in np.ndindex(*val.shape):
                x = moved[i][np.isfinite(moved[i])]
                if x.size:
                    val[i] = func(x)
            out[f"delta_{crit}_{s}"] = val
    out["n_flagged"] = (~res["success"].values).sum(axis=eax)
    out["ranked"] = ok
    return out


def _check_ranking(res):
    ref = _numpy_ranking(res)
    assert res["nparams"].values.tolist() == [K[str(x)] for x in res["law"].values]
    for name, want in ref.items():
        got = res[name].values
        assert got.shape == want.shape, name
        if got.dtype.kind == "f":
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=0, err_msg=name)
            np.testing.assert_array_equal(np.isnan(got), np.isnan(want), err_msg=name)
        else:
            np.testing.assert_array_equal(got, want, err_msg=name)
    assert (res["best_aic"].values == "none").any()  # seed 1: nothing ranked
    assert not res["ranked"].all() and res["ranked"].any()


def test_relaxation_assembly_matches_xarray_concat_and_numpy_ranking(run, tmp_path):
    laws = ["knight", "power", "asymptotic"]
    tasks = compare_tasks(run, laws=laws, window=[2, 4], restarts=1)
    results = [call() for call in tasks.calls]
    res = tasks.finish(results)
    per_window = [_slow_stack([f for f, _ in results[i * 3:(i + 1) * 3]], laws)
                  for i in range(2)]
    ref = xr.concat(per_window, dim="window", coords="minimal", compat="override",
                    join="outer").rename({"x_first": "t_first", "x_last": "t_last"})
    for v in (*STACKED, "t_first", "t_last"):
        got = res[v].drop_vars([c for c in res[v].coords if c.startswith("window")])
        want = ref[v].astype(object) if v in ("message", "report") else ref[v]
        xr.testing.assert_equal(got, want)
        assert got.dims == want.dims and got.dtype == want.dtype, v
    # endpoint: where the fit stopped when it has a chi-square, else the value
    ran = np.isfinite(ref["chisqr"])
    xr.testing.assert_equal(res["endpoint"].drop_vars(["window", "window_label",
                                                       "window_t_min", "window_t_max",
                                                       "window_decades"]),
                            ref["endpoint"].where(ran, ref["value"]))
    has = np.array([[p in f["param"].values for p in res["param"].values]
                    for f, _ in results[:3]])
    np.testing.assert_array_equal(res["has_param"].values, has)
    assert np.isnan(res["value"].sel(law="asymptotic", param="tau")).all()
    _check_ranking(res)
    # the verdict text is that of the dataset, also after a round trip through an archive
    assert res.attrs["verdict_aic"] == verdict_text(res, "aic")
    back = granlog.open_archive(granlog.to_netcdf(res, tmp_path / "c.nc"), kind="compare")
    assert verdict_text(back, "aic") == res.attrs["verdict_aic"]
    assert verdict_text(back, "bic") == res.attrs["verdict_bic"]
    for w, line in enumerate(res.attrs["verdict_aic"].splitlines()):
        top = str(res["law"].values[np.argmax(res["wins_aic"].isel(window=w).values)])
        assert line.startswith(f"{res['window_label'].values[w]}: {top} wins ")


def test_profile_assembly_matches_xarray_concat_and_numpy_ranking(run):
    laws = ["step", "fermi_dirac"]
    times = [float(t) for t in run["time"].values[-2:]]
    ds = run.copy()
    ds["rho"] = ds["rho"].where(ds["seed"] != ds["seed"][1])
    tasks = compare_tasks(ds, laws=laws, times=times, restarts=1)
    results = [call() for call in tasks.calls]
    res = tasks.finish(results)
    ref = _slow_stack([f for f, _ in results], laws).rename(
        {"x_first": "z_first", "x_last": "z_last"})
    for v in (*STACKED, "z_first", "z_last"):
        want = ref[v].astype(object) if v in ("message", "report") else ref[v]
        xr.testing.assert_equal(res[v], want)
        assert res[v].dims == want.dims and res[v].dtype == want.dtype, v
    assert res["time"].values.tolist() == times
    np.testing.assert_array_equal(res["interface"].values,
                                  ds["interface"].sel(time=times).values)
    _check_ranking(res)
    assert res.attrs["verdict_aic"] == verdict_text(res, "aic")
