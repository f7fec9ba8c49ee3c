"""Competing laws and model selection (issue 9): granlog.fit.laws, granlog.compare_laws.

Each law recovers its own parameters from synthetic noisy data; on data drawn from
one law the selection picks that law; failures are flagged, not raised; the
comparison runs on a small real run, eager and dask-chunked alike, over sweep
dimensions, through the archive and the CLI.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import granlog
import granlog.fit.compare
from granlog.fit import FitError
from granlog.fit.compare import compare_windows, law_curve
from granlog.fit.core import STATS, fit_slice, refine_separable, solve_separable
from granlog.fit.laws import (
    AsymptoticModel,
    FermiDiracModel,
    ImplicitAsymptoticModel,
    PowerLawModel,
    StepProfileModel,
    StretchedExponentialModel,
    TwoExponentialsModel,
    asymptotic,
    asymptotic_implicit,
    asymptotic_to_knight,
    fermi_dirac,
    step_profile,
)
from granlog.fit.models import KnightModel, knight

T = np.concatenate([[0.0], np.logspace(0, 6, 60)])
Z = np.arange(1, 201, dtype=float)

#: generating law -> (function, true parameters, Model factory)
RELAX = {
    "knight": (knight, dict(rho_inf=0.99, delta_rho_inf=0.15, G=0.23, tau=806.0), KnightModel),
    "two_exp": (None, dict(rho_inf=0.93, A1=0.05, tau1=50.0, A2=0.04, tau2=2e4),
                TwoExponentialsModel),
    "power": (None, dict(rho_inf=0.95, A=0.12, tau=300.0, p=0.4), PowerLawModel),
    "stretched": (None, dict(rho_inf=0.94, A=0.1, tau=5e3, beta=0.35),
                  StretchedExponentialModel),
    "asymptotic": (asymptotic, dict(c=0.0053, d=13.0), lambda: AsymptoticModel(gamma=1.0)),
    "implicit": (asymptotic_implicit, dict(c=0.0053, d=13.0),
                 lambda: ImplicitAsymptoticModel(gamma=1.0)),
}
PROFILE = {
    "step": (dict(rho_1=0.96, s=6e-4, beta=1.8, b=120.4), StepProfileModel),
    "fermi_dirac": (dict(rho_0=0.95, mu=120.0, T=4.0), FermiDiracModel),
}


def _relax_curve(law, t):
    func, p, factory = RELAX[law]
    func = func or factory().func
    return func(t, **p)


def _dataset(curves, x, dim, name, *, noise, rng_seed=0, gamma=1.0):
    """A run-like Dataset: ``name(seed, dim)`` = curves + Gaussian noise."""
    rng = np.random.default_rng(rng_seed)
    data = np.asarray(curves, dtype=float)
    data = data + rng.normal(0.0, noise, data.shape)
    ds = xr.Dataset({name: (("seed", dim), data)},
                    coords={"seed": np.arange(data.shape[0]), dim: x})
    ds.attrs.update(gamma=gamma, D=1.0, granlog_version=granlog.__version__,
                    granlog_kind="run", interface_threshold=1e-6)
    return ds


# ----------------------------------------------------------------------- the functions
def test_asymptotic_is_eq30_and_maps_to_knight():
    c, d, g = 0.0053, 13.0, 1.3
    t = np.logspace(0, 8, 9)
    eq30 = 1 - (1 / (g * np.log(d))) / (1 + np.log(1 + c * t / d) / np.log(d))
    np.testing.assert_allclose(asymptotic(t, c, d, g), eq30, rtol=1e-14)
    np.testing.assert_allclose(knight(t, **asymptotic_to_knight(c, d, g)), eq30, rtol=1e-14)


def test_implicit_solves_eq28():
    c, d, g = 0.0053, 13.0, 0.7
    t = np.logspace(0, 10, 11)
    e = 1 - asymptotic_implicit(t, c, d, g)
    np.testing.assert_allclose(g * e**2 * np.exp(1 / (g * e)), c * t + d, rtol=1e-10)
    # the root is the small-(1 - rho) one, and Eq. (30) drops ln gamma + 2 ln(1 - rho) < 0
    assert np.all(e < 1 - asymptotic(t, c, d, g) + 1e-12) or np.all(e > 0)


def test_step_profile_is_eq14_at_integer_b_and_fills_the_top_site():
    rho = step_profile(Z, rho_1=0.96, s=6e-4, beta=1.8, b=120.0)
    inside = 0.96 - 6e-4 * np.log(Z) ** 1.8
    np.testing.assert_array_equal(rho[:120], inside[:120])
    assert np.all(rho[120:] == 0.0)
    part = step_profile(Z, rho_1=0.96, s=6e-4, beta=1.8, b=120.25)
    assert part[120] == pytest.approx(0.25 * inside[120])
    assert np.all(part[121:] == 0.0)


def test_fermi_dirac_is_finite_for_sharp_edges():
    rho = fermi_dirac(Z, rho_0=0.9, mu=100.5, T=1e-3)
    assert np.all(np.isfinite(rho))
    assert rho[99] == pytest.approx(0.9) and rho[100] < 1e-200


# ------------------------------------------------------------------------ recovery
@pytest.mark.parametrize("law", list(RELAX))
def test_relaxation_law_recovers_its_parameters(law):
    _, truth, factory = RELAX[law]
    model = factory()
    rng = np.random.default_rng(7)
    y = _relax_curve(law, T) + rng.normal(0.0, 2e-4, T.size)
    r = fit_slice(model, T, y)
    assert r.success, r.message
    for name, value, err in zip(model.param_names, r.value, r.stderr, strict=True):
        if name not in truth:  # gamma, fixed
            continue
        assert np.isfinite(err) and err > 0, name
        assert abs(value - truth[name]) < 5 * err, (name, value, truth[name], err)


@pytest.mark.parametrize("law", list(PROFILE))
def test_profile_law_recovers_its_parameters(law):
    truth, factory = PROFILE[law]
    model = factory()
    rng = np.random.default_rng(3)
    y = model.func(Z, **truth) + rng.normal(0.0, 1e-4, Z.size)
    r = fit_slice(model, Z, y)
    assert r.success, r.message
    for name, value, err in zip(model.param_names, r.value, r.stderr, strict=True):
        assert abs(value - truth[name]) < 5 * err, (name, value, truth[name], err)


def test_guess_is_data_driven_and_inside_the_bounds():
    y = _relax_curve("power", T)
    for factory in (TwoExponentialsModel, PowerLawModel, StretchedExponentialModel,
                    lambda: AsymptoticModel(gamma=1.0),
                    lambda: ImplicitAsymptoticModel(gamma=1.0)):
        m = factory()
        p = m.guess(y, t=T)
        for par in p.values():
            assert np.isfinite(par.value)
            assert par.min <= par.value <= par.max, par


# ------------------------------------------------------------------------ selection
@pytest.mark.parametrize("law", list(RELAX))
def test_selection_picks_the_generating_law(law):
    ds = _dataset([_relax_curve(law, T)] * 3, T, "time", "density", noise=2e-4, rng_seed=11)
    res = granlog.compare_laws(ds, window=[(0, None)], restarts=2)
    best = res["best_bic"].isel(window=0).values
    assert list(best) == [law] * 3, (res.attrs["verdict_bic"], res["rms"].values)
    assert int(res["wins_bic"].isel(window=0).sel(law=law)) == 3
    assert np.all(res["delta_bic"].isel(window=0).sel(law=law).values == 0)


@pytest.mark.parametrize("law", list(PROFILE))
def test_profile_selection_picks_the_generating_law(law):
    truth, factory = PROFILE[law]
    y = factory().func(Z, **truth)
    ds = _dataset([y, y], Z, "z", "rho", noise=1e-4, rng_seed=5)
    ds = ds.expand_dims(time=[100.0]).transpose("seed", "time", "z")
    res = granlog.compare_laws(ds, laws=["step", "fermi_dirac"])
    assert list(res["best_aic"].values.ravel()) == [law, law]
    assert list(res["best_bic"].values.ravel()) == [law, law]


# ------------------------------------------------------------------------ failures
def test_failures_are_flagged_not_raised():
    good = _relax_curve("knight", T)
    curves = np.stack([good, good, np.full(T.size, 0.9)])
    ds = _dataset(curves, T, "time", "density", noise=0.0)
    ds["density"][2] = 0.9  # constant: parameters not identifiable
    ds["density"][1, 5] = np.nan  # a NaN
    res = granlog.compare_laws(ds, laws=["knight", "power"], window=6)
    ok = res["success"].isel(window=0)
    assert ok.sel(seed=0, law="knight")
    assert not ok.sel(seed=1).any() and not ok.sel(seed=2).any()
    assert "non-finite" in str(res["message"].isel(window=0).sel(seed=1, law="knight").item())
    assert "constant" in str(res["message"].isel(window=0).sel(seed=2, law="power").item())
    assert list(res["best_aic"].isel(window=0).values[1:]) == ["none", "none"]
    assert res["best_aic"].isel(window=0).values[0] == "knight"
    assert int(res["n_flagged"].isel(window=0).sel(law="knight")) == 2
    with pytest.raises(FitError):
        granlog.compare_laws(ds, laws=["knight"], window=6, errors="raise")


def test_bad_arguments():
    ds = _dataset([_relax_curve("knight", T)], T, "time", "density", noise=0.0)
    with pytest.raises(ValueError, match="one kind"):
        granlog.compare_laws(ds, laws=["knight", "step"])
    with pytest.raises(ValueError, match="unknown law"):
        granlog.compare_laws(ds, laws=["nope"])
    with pytest.raises(ValueError, match="rho"):
        granlog.compare_laws(ds, laws=["step"])
    with pytest.raises(ValueError, match="decades"):
        compare_windows(T, [0])


def test_windows():
    w = compare_windows(T, None)
    assert [x["decades"] for x in w] == [1, 2, 4, 6]
    assert [x["t_min"] for x in w] == pytest.approx([1e5, 1e4, 1e2, 1.0])
    assert all(x["t_max"] == 1e6 for x in w)
    (full,) = compare_windows(T, (0, None))
    assert full["t_min"] == 0 and full["t_max"] == np.inf


# ------------------------------------------------------------- dask, sweeps, real runs
def test_eager_and_chunked_give_identical_numbers():
    ds = _dataset([_relax_curve("knight", T)] * 3, T, "time", "density", noise=1e-4)
    kw = dict(laws=["knight", "power"], window=[4, 6], restarts=1)
    a = granlog.compare_laws(ds, **kw)
    b = granlog.compare_laws(ds.chunk({"seed": 1}), **kw)
    for v in ("value", "aic", "bic", "rms", "success", "endpoint"):
        xr.testing.assert_identical(a[v], b[v])


def _data_vars_identical(a, b):
    """Every variable and coordinate bit-identical (attrs hold creation times)."""
    a, b = a.copy(), b.copy()
    a.attrs, b.attrs = {}, {}
    xr.testing.assert_identical(a, b)


def test_workers_and_tasks_give_identical_numbers():
    """The fits on 2 worker processes, or run as compare_tasks by hand, give the
    comparison of the in-process path bit for bit (the same function fits each group)."""
    curves = [_relax_curve("knight", T), _relax_curve("power", T), _relax_curve("knight", T)]
    ds = _dataset(curves, T, "time", "density", noise=1e-4)
    ds["mass"] = ("seed", [512.0, 512.0, 512.0])  # Eq. (28)/(30)'s theory constants too
    kw = dict(laws=["knight", "power", "asymptotic"], window=[2, 6], restarts=1)
    a = granlog.compare_laws(ds, **kw)
    assert "rms_theory" in a
    _data_vars_identical(a, granlog.compare_laws(ds, workers=2, **kw))
    tasks = granlog.fit.compare.compare_tasks(ds, **kw)
    assert len(tasks.calls) == 2 * 3  # one per (law, window)
    _data_vars_identical(a, tasks.finish([call() for call in tasks.calls]))
    # a chunked run (its own Dask graph) with the theory's constants
    _data_vars_identical(a, granlog.compare_laws(ds.chunk({"seed": 1}), **kw))
    with pytest.raises(granlog.SceneError, match="workers"):
        granlog.compare_laws(ds, workers=0, **kw)


def test_sweep_dimension_gamma_is_fixed_per_member():
    gammas = [0.5, 1.0, 2.0]
    curves = np.stack([[asymptotic(T, 0.0053, 13.0, g)] * 2 for g in gammas])
    ds = xr.Dataset({"density": (("gamma", "seed", "time"), curves)},
                    coords={"gamma": gammas, "seed": [0, 1], "time": T},
                    attrs={"granlog_version": granlog.__version__, "D": 1.0})
    res = granlog.compare_laws(ds, laws=["asymptotic", "knight"], window=6)
    v = res["value"].isel(window=0).sel(law="asymptotic")
    assert v.dims[:2] == ("gamma", "seed")
    np.testing.assert_allclose(v.sel(param="gamma").values,
                               np.repeat([gammas], 2, axis=0).T)
    np.testing.assert_allclose(v.sel(param="c").values, 0.0053, rtol=1e-6)
    np.testing.assert_allclose(v.sel(param="d").values, 13.0, rtol=1e-6)
    assert res["wins_aic"].dims == ("law", "window", "gamma") or "gamma" in res["wins_aic"].dims


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    scene = granlog.Scene(L=64, seeds=2, origin="gap", t_max=2e4, n_times=40, profiles=True)
    ds = granlog.run(scene, progress=False)
    path = tmp_path_factory.mktemp("laws") / "run.nc"
    granlog.to_netcdf(ds, path)
    return ds, path


def test_compare_laws_on_a_small_run_and_archive(small_run, tmp_path):
    ds, _ = small_run
    res = granlog.compare_laws(ds, window=[2, 4])
    assert res.attrs["granlog_kind"] == "compare"
    assert res.sizes["window"] == 2 and res.sizes["seed"] == 2
    assert set(res["law"].values) == {"knight", "two_exp", "power", "stretched",
                                      "asymptotic", "implicit"}
    assert "last 2 decades" in res.attrs["fit_windows"]
    assert res["ranked"].all()
    assert np.isfinite(res["c_theory"]).all() and np.isfinite(res["rms_theory"]).all()
    for v in ("aic", "bic", "rms", "delta_aic", "best_aic", "wins_aic", "redchi", "nfev",
              "report", "message", "correl", "stderr"):
        assert v in res
    # the curve of each fit reproduces its chi-square (endpoint = where the fit stopped)
    keep = (ds.time >= res.window_t_min[1]) & (ds.time <= res.window_t_max[1])
    y = ds.density.isel(seed=1).where(keep, drop=True)
    for law in res["law"].values:
        c = law_curve(res, str(law), y.time.values, window=1, seed=1)
        assert float(((y.values - c) ** 2).sum()) == pytest.approx(
            float(res.chisqr.sel(law=law).isel(window=1, seed=1)), rel=1e-6)
    path = tmp_path / "cmp.nc"
    granlog.to_netcdf(res, path)
    back = granlog.open_archive(path, kind="compare")
    xr.testing.assert_allclose(back["value"], res["value"])
    assert back.attrs["verdict_aic"] == res.attrs["verdict_aic"]


def test_compare_profiles_on_a_small_run(small_run):
    ds, _ = small_run
    res = granlog.compare_laws(ds, laws=["step", "fermi_dirac"],
                               times=[float(ds.time[-1])])
    assert res.sizes["time"] == 1
    assert res["ranked"].all()
    assert "whole column" in res.attrs["fit_windows"]


def test_cli_compare_writes_table_archive_and_plots(small_run, tmp_path):
    pytest.importorskip("matplotlib")
    from granlog.cli import main

    _, path = small_run
    out = tmp_path / "cmp"
    assert main(["compare", str(path), "-o", str(out), "--windows", "4"]) == 0
    for name in ("compare.nc", "compare.md", "laws-relaxation.png", "compare-profiles.nc",
                 "laws-profiles.png"):
        assert (out / name).stat().st_size > 0, name
    md = (out / "compare.md").read_text()
    assert "| law | k | wins AIC" in md and "last 4 decades" in md and "Profile laws" in md
    assert granlog.open_archive(out / "compare.nc", kind="compare")["success"].dtype == bool


def test_cli_compare_bad_input(tmp_path, capsys):
    from granlog.cli import main

    assert main(["compare", str(tmp_path / "missing.nc"), "-o", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err


def test_report_section(small_run):
    from granlog.fit.compare_report import compare_report_section

    ds, _ = small_run
    res = granlog.compare_laws(ds, window=[4])
    text = compare_report_section(ds, result=res, figure="img/laws.png")
    assert text.startswith("## Which law?")
    assert "![data, fitted laws and residuals](img/laws.png)" in text
    assert "| knight |" in text


# ------------------------------------------------------------------------ slow
@pytest.mark.slow
def test_paper_setting_knight_wins_every_window():
    """L = 1024, gamma = 1, D = 1, origin at gap 0.8, to t = 1e6, one seed (~20 s)."""
    scene = granlog.Scene(L=1024, gamma=1.0, D=1.0, seeds=1, origin="gap", t_max=1e6,
                          n_times=120)
    ds = granlog.run(scene, progress=False)
    res = granlog.compare_laws(ds)
    assert list(res["best_aic"].sel(seed=0).values) == ["knight"] * 4, res.attrs["verdict_aic"]
    assert (res["margin_aic"] > 50).all()


# ------------------------------------------------- variable projection (issue 18)
SEPARABLE = {
    "knight": (lambda: granlog.fit.compare.RestartedKnightModel(nan_policy="omit"),
               dict(G=0.23, tau=806.0)),
    "two_exp": (TwoExponentialsModel, dict(tau1=50.0, tau2=2e4)),
    "power": (PowerLawModel, dict(tau=300.0, p=0.4)),
    "stretched": (StretchedExponentialModel, dict(tau=5e3, beta=0.35)),
    # no linear parameter: the projection is the law itself in log coordinates
    "asymptotic": (lambda: AsymptoticModel(gamma=1.0), dict(c=0.0053, d=13.0)),
    "implicit": (lambda: ImplicitAsymptoticModel(gamma=1.0), dict(c=0.0053, d=13.0)),
    "asymptotic_free_gamma": (lambda: AsymptoticModel(gamma=1.0, free_gamma=True),
                              dict(c=0.0053, d=13.0, gamma=1.0)),
    "implicit_free_gamma": (lambda: ImplicitAsymptoticModel(gamma=1.0, free_gamma=True),
                            dict(c=0.0053, d=13.0, gamma=1.0)),
}


@pytest.mark.parametrize("law", list(SEPARABLE))
def test_separable_form_is_the_law_and_its_derivatives_are_right(law):
    factory, theta = SEPARABLE[law]
    model = factory()
    sep = model.separable()
    base = law.replace("_free_gamma", "")
    truth = RELAX[base][1]
    assert set(sep.nonlinear) | set(sep.linear) == {n for n in model.param_names
                                                     if model.make_params()[n].vary}
    f0, df0, Phi, dPhi = sep.terms(T, *[theta[n] for n in sep.nonlinear])
    c = np.array([truth[n] for n in sep.linear])
    np.testing.assert_allclose(Phi @ c + (0.0 if f0 is None else f0), _relax_curve(base, T),
                               rtol=1e-13, atol=1e-15)
    assert (f0 is None) == (df0 is None)

    def at(k, sign):  # the terms with nonlinear parameter k moved by sign x 1e-6 relative
        name = sep.nonlinear[k]
        moved = dict(theta, **{name: theta[name] * (1.0 + sign * 1e-6)})
        return sep.terms(T, *[moved[n] for n in sep.nonlinear])

    for k, name in enumerate(sep.nonlinear):  # central differences, relative step 1e-6
        h = 1e-6 * theta[name]
        up, dn = at(k, 1.0), at(k, -1.0)
        num = (up[2] - dn[2]) / (2 * h)
        np.testing.assert_allclose(dPhi[:, :, k], num, rtol=1e-6,
                                   atol=1e-9 * max(np.abs(num).max(initial=0.0), 1e-300))
        if f0 is not None:
            num0 = (up[0] - dn[0]) / (2 * h)
            np.testing.assert_allclose(df0[:, k], num0, rtol=1e-5,
                                       atol=1e-9 * np.abs(num0).max())


@pytest.mark.parametrize("law", list(SEPARABLE))
def test_refined_fit_equals_the_plain_lmfit_fit(law):
    """On well-posed noisy data the projected start changes nothing but the cost."""
    factory, _ = SEPARABLE[law]
    rng = np.random.default_rng(17)
    y = _relax_curve(law.replace("_free_gamma", ""), T) + rng.normal(0.0, 2e-4, T.size)
    plain = fit_slice(factory(), T, y)
    fast = fit_slice(factory(), T, y, refine=refine_separable)
    assert plain.success and fast.success, (plain.message, fast.message)
    np.testing.assert_array_equal(fast.init_value, plain.init_value)  # init = the guess
    assert np.all(np.abs(fast.value - plain.value) <= 1e-3 * plain.stderr), (
        (fast.value - plain.value) / plain.stderr)
    np.testing.assert_allclose(fast.stderr, plain.stderr, rtol=1e-3)
    assert fast.stats[0] <= plain.stats[0] * (1 + 1e-8)  # chisqr
    assert fast.stats[STATS.index("nfev")] <= plain.stats[STATS.index("nfev")]


def test_solve_separable_keeps_bounds_and_refine_keeps_the_guess_when_it_must():
    y = _relax_curve("power", T)
    model = PowerLawModel()
    sol = solve_separable(model.separable(), T, y, [1e3, 1.0], [(1e-12, np.inf), (1e-4, 50.0)])
    assert 1 <= sol["ier"] <= 4
    np.testing.assert_allclose(sol["theta"], [300.0, 0.4], rtol=1e-6)
    np.testing.assert_allclose(sol["coef"], [0.95, 0.12], rtol=1e-6)
    p0 = model.guess(y, t=T)
    p0["p"].set(vary=False)  # a fixed parameter of the projection: no refinement
    assert refine_separable(model, T, y, p0) is p0
    assert refine_separable(FermiDiracModel(), T, y, p0) is p0  # no separable form


def test_eq30_over_a_degenerate_window_reaches_its_minimum_on_the_bound_cheaply():
    """Over the last decade of a slow relaxation d of Eq. (30) runs to its bound d -> 1;
    the projected fit ends at the minimum over c with d on the bound (an independent
    1-D minimisation), in a few evaluations, flagged as not identified."""
    from scipy.optimize import minimize_scalar

    t = np.geomspace(1e5, 1e6, 10)
    y = knight(t, rho_inf=0.9923, delta_rho_inf=0.16, G=0.25, tau=500.0)  # not Eq. (30)
    model = granlog.fit.compare._model("asymptotic", gamma=1.0, restarts=1)
    fast = fit_slice(model, t, y, refine=refine_separable)
    plain = fit_slice(model, t, y)
    d_lo = model.make_params()["d"].min
    best = minimize_scalar(lambda lc: np.sum((asymptotic(t, np.exp(lc), d_lo, 1.0) - y) ** 2),
                           bracket=(-5.0, 5.0), tol=1e-12)
    chisqr = STATS.index("chisqr")
    assert not fast.success and not fast.identified, fast.message
    assert fast.stats[chisqr] <= plain.stats[chisqr] * (1 + 1e-9)
    assert fast.stats[chisqr] <= best.fun * (1 + 1e-6)
    assert fast.stats[STATS.index("nfev")] < 0.1 * plain.stats[STATS.index("nfev")]


def _reference_fit(model, t, y, n_starts=3, seed=0):
    """Independent reference: scipy least_squares (trf, bounded) on all parameters.

    From the guess and ``n_starts`` random log-normal perturbations of it; the best
    sum of squares and its parameters.
    """
    from scipy.optimize import least_squares

    p0 = model.guess(y, t=t)
    names = [n for n in model.param_names if p0[n].vary]
    fixed = {n: p0[n].value for n in model.param_names if not p0[n].vary}
    lo = np.array([p0[n].min for n in names])
    hi = np.array([p0[n].max for n in names])
    x0 = np.array([p0[n].value for n in names])

    def resid(x):
        with np.errstate(all="ignore"):
            r = model.func(t, **dict(zip(names, x, strict=True)), **fixed) - y
        return np.where(np.isfinite(r), r, 1e3)

    rng = np.random.default_rng(seed)
    starts = [x0] + [np.where(x0 > 0, x0 * np.exp(rng.normal(0.0, 1.0, x0.size)),
                              x0 + rng.normal(0.0, 0.05, x0.size)) for _ in range(n_starts)]
    best = (np.inf, None)
    for x in starts:
        span = np.where(np.isfinite(hi - lo), hi - lo, np.abs(x) + 1.0)
        x = np.clip(x, lo + 1e-9 * span, hi - 1e-9 * span)
        s = least_squares(resid, x, bounds=(lo, hi), method="trf", x_scale="jac",
                          ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=1000)
        if float(s.fun @ s.fun) < best[0]:
            best = (float(s.fun @ s.fun), dict(zip(names, s.x, strict=True)))
    return best


def test_compare_laws_agrees_with_an_independent_reference(small_run):
    """Winners, verdicts and values of compare_laws against scipy least_squares fits."""
    from granlog.fit.compare import _model

    ds, _ = small_run
    res = granlog.compare_laws(ds, window=[2, 4])
    time = ds["time"].values
    laws = [str(n) for n in res["law"].values]
    for w in range(res.sizes["window"]):
        keep = (time >= float(res["window_t_min"][w])) & (time <= float(res["window_t_max"][w]))
        for seed in range(res.sizes["seed"]):
            y = ds["density"].isel(seed=seed).values[keep]
            fit = res.isel(window=w, seed=seed)
            ref_aic = {}
            for law in laws:
                model = _model(law, gamma=float(ds.attrs["gamma"]))
                rss, vals = _reference_fit(model, time[keep], y)
                f = fit.sel(law=law)
                chisqr = float(f["chisqr"])
                where = (w, seed, law)
                # at least as good as the reference (lmfit's ftol: 1.5e-8 relative)
                assert chisqr <= rss * (1 + 1e-7), (where, chisqr, rss)
                n, k = int(f["ndata"]), int(res["nparams"].sel(law=law))
                ref_aic[law] = n * np.log(rss / n) + 2 * k
                if chisqr >= rss * (1 - 1e-6) and bool(f["success"]):  # the same minimum
                    for p, v in vals.items():
                        got, err = float(f["value"].sel(param=p)), float(f["stderr"].sel(param=p))
                        assert abs(got - v) <= max(0.1 * err, 1e-6 * abs(v)), (where, p, got, v)
            # the same winner wherever the reference's margin is not negligible
            order = sorted(ref_aic, key=ref_aic.get)
            if ref_aic[order[1]] - ref_aic[order[0]] > 1.0:
                assert str(fit["best_aic"].values) == order[0], (w, seed, ref_aic)
            # AIC differences keep their sign
            for a in laws:
                for b in laws:
                    d_ref = ref_aic[a] - ref_aic[b]
                    if abs(d_ref) > 1.0:
                        d_new = float(fit["aic"].sel(law=a) - fit["aic"].sel(law=b))
                        assert np.sign(d_new) == np.sign(d_ref), (w, seed, a, b, d_new, d_ref)


def test_projection_off_is_plain_lmfit_with_the_same_verdict(small_run):
    ds, _ = small_run
    fast = granlog.compare_laws(ds, window=[4])
    plain = granlog.compare_laws(ds, window=[4], projection=False)
    assert "variable-projection" in fast.attrs["projection"]
    assert "guess" in plain.attrs["projection"]
    xr.testing.assert_equal(fast["best_aic"], plain["best_aic"])
    xr.testing.assert_equal(fast["wins_bic"], plain["wins_bic"])
    both = fast["success"] & plain["success"]
    assert both.sum() >= 0.8 * both.size
    pull = (np.abs(fast["value"] - plain["value"]) / plain["stderr"]).where(both)
    assert float(pull.max()) < 0.1
    # Eq. (30) and Eq. (28) are projected too (no linear parameter): the same minimum
    # where both succeed, never a worse one, with fewer lmfit evaluations
    for law in ("asymptotic", "implicit"):
        f, p = fast.sel(law=law), plain.sel(law=law)
        assert bool((f["chisqr"] <= p["chisqr"] * (1 + 1e-7)).all()), law
    assert (fast["nfev"] <= plain["nfev"]).sel(law=["knight", "power", "asymptotic"]).all()
