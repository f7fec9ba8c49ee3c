"""The intensity map of the Knight law: Eq. (1) fitted across gamma, next to Eq. (30).

Knight et al. (1995) fitted Eq. (1),
rho(t) = rho_inf - delta_rho_inf / (1 + G ln(1 + t / tau)), at several tapping
intensities. :func:`knight_map` (``granlog study knight-map``) does the same on the
lattice: the map Eq. (10) over a log-spaced range of gamma (default 0.5 .. 3, 12 values)
and several seeds, with one D inside the stability bound of every gamma (the bound of
the largest, min(1, e / gamma_max)), from the random initial state (origin = "start":
the gap origin of the paper falls at very different times across gamma and seeds);
Eq. (1) fitted per gamma and seed over three stated windows (all times, the first and
the second half of the decades); and the paper's theory for the same parameters side
by side: the Knight parameters of Eq. (30) (with c of Eq. (24) and d of Eq. (28),
:func:`granlog.solvers.asymptotic.knight_parameters`) from each seed's initial bulk
density a(0) = B / b(0) and mass B.

Outputs (all through :mod:`granlog.outputs`): ``knight-map.nc`` (the fits, dims
gamma, seed, window, param; the theory, dims gamma, seed, param; the lattice, mean-field
and Eq. (30) densities), ``knight-map.png`` (rho_inf, delta_rho_inf, G and tau against
gamma, seeds as points, theory as lines) and ``knight-map.md`` (the answers in numbers).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .._version import __version__
from ..api import run
from ..archive import to_netcdf
from ..errors import SceneError
from ..fit.identify import identification
from ..fit.knight import fit_knight
from ..initial import initial_profiles
from ..mobility import stability_bound
from ..outputs import check_folder, write_text
from ..plotting import figure, save
from ..progress import status
from ..scene import Scene, log_times
from ..solvers.asymptotic import knight_parameters
from ..solvers.meanfield import initial_bulk_density, meanfield_density

__all__ = ["KnightMapSetup", "knight_map_setup", "knight_map", "PARAMS", "theory_parameters"]

#: The parameters of Eq. (1), in the order of the fits.
PARAMS = ("rho_inf", "delta_rho_inf", "G", "tau")


@dataclass
class KnightMapSetup:
    """What :func:`knight_map` runs and fits.

    Attributes
    ----------
    gammas : tuple of float
        The tapping intensities (log-spaced).
    D : float or None
        One D for every gamma (inside every bound), or None: each gamma at its own
        stability bound.
    L, seeds, t_max, n_times : int, int, float, int
        Lattice, seeds per gamma, last output time and log-spaced output times.
    windows : dict
        ``label -> (t_min, t_max)`` of the fits (inclusive, on the run's time).
    mobility : str
    quick : bool
    """

    gammas: tuple[float, ...]
    D: float | None
    L: int
    seeds: int
    t_max: float
    n_times: int
    windows: dict[str, tuple[float, float]] = field(default_factory=dict)
    mobility: str = "exponential"
    quick: bool = False

    def D_of(self, gamma: float) -> float:
        """The D of the run at ``gamma``."""
        return float(self.D) if self.D is not None else stability_bound(gamma, self.mobility)

    def scene(self, gamma: float) -> Scene:
        """The scene of one gamma (map, origin = "start")."""
        return Scene(L=self.L, gamma=float(gamma), D=self.D_of(gamma), mobility=self.mobility,
                     seeds=self.seeds, times=log_times(self.t_max, self.n_times).tolist(),
                     name=f"knight-map gamma = {gamma:.6g}")


def knight_map_setup(*, quick: bool = False, gammas: Any = None, seeds: int | None = None,
                     D: float | str | None = None, L: int | None = None,
                     t_max: float | None = None) -> KnightMapSetup:
    """The default setting (``quick``: small lattice and short runs, for tests).

    Parameters
    ----------
    quick : bool
        L = 128, 10 gammas, 2 seeds, t up to 2e4 (seconds): the pipeline, not the numbers.
    gammas : sequence of float, optional
        Default: 12 log-spaced values from 0.5 to 3 (10 in quick mode).
    seeds : int, optional
        Seeds per gamma (default 4; 2 in quick mode).
    D : float or "bound", optional
        One D for all gammas (default: the stability bound of the largest gamma, which
        is inside every bound), or ``"bound"``: each gamma at its own bound.
    L, t_max : optional
        Lattice size (default 1024; 128 quick) and last time (1e6; 2e4 quick).

    Raises
    ------
    SceneError
        A gamma that is not positive, fewer than 2 gammas, or a D above the bound of
        one of them (naming it).
    """
    if gammas is None:
        gammas = np.geomspace(0.5, 3.0, 10 if quick else 12)
    g = tuple(float(x) for x in np.ravel(np.asarray(gammas, dtype=np.float64)))
    if len(g) < 2 or not all(x > 0 and math.isfinite(x) for x in g) or len(set(g)) != len(g):
        raise SceneError(f"gammas = {list(g)!r}: need at least 2 distinct values > 0")
    g = tuple(sorted(g))
    L = (128 if quick else 1024) if L is None else int(L)
    t_max = (2e4 if quick else 1e6) if t_max is None else float(t_max)
    n_seeds = (2 if quick else 4) if seeds is None else int(seeds)
    if n_seeds < 1:
        raise SceneError(f"seeds = {n_seeds}: need at least 1")
    if isinstance(D, str):
        if D != "bound":
            raise SceneError(f"D = {D!r}: give a number or 'bound' (each gamma at its bound)")
        D_val: float | None = None
    elif D is None:
        D_val = min(stability_bound(x) for x in g)
    else:
        D_val = float(D)
        for x in g:
            b = stability_bound(x)
            if not 0 < D_val <= b:
                raise SceneError(f"D = {D_val!r} is above the stability bound {b:.6g} of "
                                 f"gamma = {x:.6g}: allowed 0 < D <= {b:.6g} for every gamma "
                                 "(or D = 'bound')")
    windows = {"all": (1.0, t_max), "early": (1.0, t_max / 100.0), "late": (100.0, t_max)}
    return KnightMapSetup(gammas=g, D=D_val, L=L, seeds=n_seeds, t_max=t_max,
                          n_times=40 if quick else 80, windows=windows, quick=quick)


def theory_parameters(rho0: np.ndarray, D: float, gamma: float, mobility: str = "exponential",
                      threshold: float = 1e-6, k: float = 1.0) -> tuple[np.ndarray, np.ndarray,
                                                                       np.ndarray]:
    """Eq. (30)'s Knight parameters per initial profile: (seeds, 4) in :data:`PARAMS` order.

    Returns
    -------
    params, a0, B : ndarrays
        NaN rows where Eq. (30) has no Knight form (d <= 1).
    """
    a0, B, _ = initial_bulk_density(rho0, threshold)
    out = np.full((rho0.shape[0], len(PARAMS)), np.nan)
    for j in range(rho0.shape[0]):
        try:
            p = knight_parameters(float(a0[j]), float(B[j]), D, gamma, mobility, k)
        except SceneError:
            continue
        out[j] = [p[name] for name in PARAMS]
    return out, a0, B


def _identified(fits: xr.Dataset) -> np.ndarray:
    """``identified`` of the fits (the fits' own, or by granlog.fit.identify's rule)."""
    if "identified" in fits:
        return np.asarray(fits["identified"].values, dtype=bool) & np.asarray(
            fits["success"].values, dtype=bool)
    v = fits["value"].transpose(..., "param").values
    e = fits["stderr"].transpose(..., "param").values
    c = fits["correl"].transpose(..., "param", "param2").values
    ok = fits["success"].values
    out = np.zeros(ok.shape, dtype=bool)
    for idx in np.ndindex(ok.shape):
        if ok[idx]:
            out[idx] = identification(PARAMS, v[idx], e[idx], c[idx])[0]
    return out


def _knight(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    return p[0] - p[1] / (1.0 + p[2] * np.log1p(t / p[3]))


def knight_map(out_dir: str | Path, *, quick: bool = False, gammas: Any = None,
               seeds: int | None = None, D: float | str | None = None,
               progress: bool | None = True) -> dict[str, Any]:
    """Fit Eq. (1) across gamma on the lattice and put Eq. (30) beside it.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created; checked before any work): ``knight-map.nc``,
        ``knight-map.png``, ``knight-map.md``.
    quick, gammas, seeds, D
        See :func:`knight_map_setup`.
    progress : bool, optional
        One status line per stage on stderr (:mod:`granlog.progress`).

    Returns
    -------
    dict
        ``paths``, ``setup``, ``dataset`` (what ``knight-map.nc`` holds), ``slopes``
        (log-log slopes of G and tau against gamma) and ``seconds``.
    """
    t0 = _time.perf_counter()
    out = check_folder(Path(out_dir))
    setup = knight_map_setup(quick=quick, gammas=gammas, seeds=seeds, D=D)

    def say(msg: str) -> None:
        status(f"[granlog study knight-map {_time.perf_counter() - t0:6.1f} s] {msg}", progress)

    runs, theory, a0s, Bs, Ds, fits_by_window = [], [], [], [], [], {}
    for g in setup.gammas:
        sc = setup.scene(g)
        say(f"map Eq. (10), gamma = {g:.4g}, D = {sc.D:.4g}, L = {sc.L}, {sc.n_seeds} seeds, "
            f"t = 0 .. {setup.t_max:g}")
        ds = run(sc, progress=False)
        runs.append(ds)
        th, a0, B = theory_parameters(initial_profiles(sc), sc.D, g, setup.mobility)
        theory.append(th)
        a0s.append(a0)
        Bs.append(B)
        Ds.append(sc.D)
    say(f"fitting Eq. (1): {len(setup.gammas)} gammas x {setup.seeds} seeds x "
        f"{len(setup.windows)} windows")
    gamma_c = np.asarray(setup.gammas)
    density = xr.concat([r["density"] for r in runs], dim="gamma").assign_coords(gamma=gamma_c)
    runs_ds = xr.Dataset({"density": density}, attrs=runs[0].attrs)
    for label, (lo, hi) in setup.windows.items():
        fits_by_window[label] = fit_knight(runs_ds, lo, hi)
    fits = xr.concat(list(fits_by_window.values()), dim="window", combine_attrs="override")
    fits = fits.assign_coords(window=list(setup.windows))
    fits = fits.transpose("gamma", "seed", "window", "param", ...)
    ident = _identified(fits)
    result = _assemble(setup, fits, ident, runs_ds, np.stack(theory), np.stack(a0s),
                       np.stack(Bs), np.asarray(Ds))

    say("figure and report")
    paths: dict[str, Path] = {}
    paths["archive"] = to_netcdf(result, out / "knight-map.nc")
    paths["figure"] = out / "knight-map.png"
    _plot(result, paths["figure"])
    slopes = _slopes(result)
    seconds = _time.perf_counter() - t0
    paths["report"] = out / "knight-map.md"
    write_text(paths["report"], _report(setup, result, slopes, seconds), what="report")
    say(f"done: {paths['report']}")
    return {"paths": paths, "setup": setup, "dataset": result, "slopes": slopes,
            "seconds": seconds}


def _assemble(setup: KnightMapSetup, fits: xr.Dataset, ident: np.ndarray, runs: xr.Dataset,
              theory: np.ndarray, a0: np.ndarray, B: np.ndarray, Ds: np.ndarray) -> xr.Dataset:
    """The fits with the theory and the densities, as one NetCDF-safe dataset."""
    keep = [v for v in fits.data_vars if v not in ("report",)]
    res = fits[keep].copy()
    for k in [k for k in list(res.attrs) if k in ("t_min", "t_max", "t_min_requested",
                                                 "t_max_requested", "n_times", "fit_times")]:
        del res.attrs[k]
    res["identified"] = (("gamma", "seed", "window"), ident, {
        "long_name": "fit converged and its parameters are identified "
                     "(granlog.fit.identify)"})
    res = res.assign_coords(
        window_t_min=("window", [setup.windows[w][0] for w in res["window"].values]),
        window_t_max=("window", [setup.windows[w][1] for w in res["window"].values]))
    res["window_t_min"].attrs.update(long_name="first time of the fit window", units="1")
    res["window_t_max"].attrs.update(long_name="last time of the fit window", units="1")
    res["theory"] = (("gamma", "seed", "param"), theory, {
        "long_name": "Knight parameters of Eq. (30) (c of Eq. (24), d of Eq. (28)) from the "
                     "seed's a(0) = B / b(0), k = 1"})
    res["a0"] = (("gamma", "seed"), a0, {"long_name": "initial bulk density a(0) = B / b(0)",
                                         "units": "1"})
    res["mass"] = (("gamma", "seed"), B, {"long_name": "mass B", "units": "1"})
    res["D"] = (("gamma",), Ds, {"long_name": "rate constant D of the run", "units": "1"})
    t = runs["time"].values
    res["density"] = runs["density"].transpose("gamma", "seed", "time")
    mf = np.empty(res["density"].shape)
    asy = np.empty(res["density"].shape)
    for i, g in enumerate(setup.gammas):
        for j in range(B.shape[1]):
            mf[i, j] = meanfield_density(t, float(a0[i, j]), float(B[i, j]), float(Ds[i]), g,
                                         setup.mobility)
            asy[i, j] = _knight(t, theory[i, j])
    res["density_meanfield"] = (("gamma", "seed", "time"), mf, {
        "long_name": "mean-field density a(t), Eq. (23) with k = 1, from the same a(0)",
        "units": "1"})
    res["density_eq30"] = (("gamma", "seed", "time"), asy, {
        "long_name": "Eq. (30) from the same a(0) (NaN where it has no Knight form)",
        "units": "1"})
    res.attrs.update({
        "granlog_kind": "fit_knight", "study": "knight-map", "granlog_version": __version__,
        "L": setup.L, "mobility": setup.mobility, "t_end": setup.t_max,
        "setting": (f"map Eq. (10), L = {setup.L}, {setup.mobility} mobility, uniform [0, 1] "
                    f"start, origin = start, seeds 0..{setup.seeds - 1}, t = 0 .. "
                    f"{setup.t_max:g} ({setup.n_times} log-spaced times), "
                    + ("D at each gamma's stability bound" if setup.D is None
                       else f"D = {setup.D:.6g} for every gamma")),
        "windows": "; ".join(f"{k}: t in [{a:g}, {b:g}]" for k, (a, b) in setup.windows.items()),
    })
    return res


def _slope(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares slope of log y against log x and its standard error."""
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 3:
        return math.nan, math.nan
    lx, ly = np.log(x[ok]), np.log(y[ok])
    A = np.vstack([lx, np.ones_like(lx)]).T
    coef, res, *_ = np.linalg.lstsq(A, ly, rcond=None)
    n = int(ok.sum())
    resid = ly - A @ coef
    s2 = float(resid @ resid) / max(n - 2, 1)
    cov = s2 * np.linalg.inv(A.T @ A)
    return float(coef[0]), float(math.sqrt(cov[0, 0]))


def _seed_mean(res: xr.Dataset, window: str, param: str) -> np.ndarray:
    v = res["value"].sel(window=window, param=param).where(
        res["identified"].sel(window=window))
    return np.asarray(v.mean("seed", skipna=True).values)


def _slopes(res: xr.Dataset) -> dict[str, dict[str, tuple[float, float]]]:
    g = res["gamma"].values
    out: dict[str, dict[str, tuple[float, float]]] = {}
    for w in res["window"].values:
        out[str(w)] = {p: _slope(g, _seed_mean(res, str(w), p)) for p in ("G", "tau")}
    th = res["theory"].mean("seed")
    out["theory"] = {p: _slope(g, np.asarray(th.sel(param=p).values)) for p in ("G", "tau")}
    return out


def _plot(res: xr.Dataset, path: Path) -> None:
    fig = figure(figsize=(10.0, 7.0))
    axes = fig.subplots(2, 2)
    g = res["gamma"].values
    styles = {"all": ("o", "C0"), "early": ("v", "C2"), "late": ("s", "C3")}
    labels = {"rho_inf": r"$\rho_\infty$", "delta_rho_inf": r"$\Delta\rho_\infty$",
              "G": "G", "tau": r"$\tau$"}
    n_seed = res.sizes["seed"]
    for ax, p in zip(axes.ravel(), PARAMS, strict=True):
        for w in res["window"].values:
            marker, color = styles.get(str(w), ("x", "C7"))
            v = res["value"].sel(window=w, param=p).where(res["identified"].sel(window=w))
            lo = float(res["window_t_min"].sel(window=w))
            hi = float(res["window_t_max"].sel(window=w))
            for j in range(n_seed):
                ax.plot(g, v.isel(seed=j).values, marker, color=color, ms=4, alpha=0.6,
                        ls="none",
                        label=f"fit, window {w} (t {lo:g}..{hi:g})" if j == 0 else None)
        th = res["theory"].sel(param=p)
        ax.plot(g, th.mean("seed").values, "k-", lw=1.5, label="Eq. (30), mean over seeds")
        ax.set_xscale("log")
        if p in ("tau", "G"):
            ax.set_yscale("log")
        ax.set_xlabel(r"$\gamma$")
        ax.set_ylabel(labels[p])
    axes[0, 0].legend(fontsize=7)
    import textwrap

    fig.suptitle("Knight law Eq. (1) across gamma (identified fits only): "
                 + textwrap.fill(str(res.attrs["setting"]), 130), fontsize=8)
    save(fig, path)


def _fmt(x: float) -> str:
    return "–" if not np.isfinite(x) else f"{x:.4g}"


def _range(x: np.ndarray) -> tuple[float, float]:
    """(min, max) over the finite values (NaN, NaN if none)."""
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return (float(x.min()), float(x.max())) if x.size else (math.nan, math.nan)


def _report(setup: KnightMapSetup, res: xr.Dataset, slopes: dict[str, dict[str, tuple[
        float, float]]], seconds: float) -> str:
    g = res["gamma"].values
    quick = ("\n\n**Quick mode** (small lattice, short runs): the pipeline, not the "
             "numbers.") if setup.quick else ""
    lines = [
        "# The intensity map of the Knight law",
        "",
        f"Made by `granlog study knight-map` (granlog {__version__}) in {seconds:.0f} s."
        f"{quick}",
        "",
        "## Setting",
        "",
        f"* {res.attrs['setting']}; gammas {', '.join(f'{x:.3g}' for x in g)}.",
        f"* Eq. (1) fitted per gamma and seed (lmfit, unweighted) over the windows "
        f"{res.attrs['windows']}. A fit counts when it converged and its parameters are "
        "identified (standard errors below the values, no correlation beyond 0.9999, no "
        "parameter on a bound).",
        "* Theory: Eq. (30) = Eq. (1) with rho_inf = 1, delta_rho_inf = 1 / (gamma ln d), "
        "G = 1 / ln d, tau = d / c, c = D e^(1/gamma) / B (Eq. (24)), d = gamma eps0^2 "
        "e^(1/(gamma eps0)) (Eq. (28)), eps0 = 1 - a(0), a(0) = B / b(0) of each seed's "
        "initial profile; the mean field Eq. (23) (k = 1) from the same a(0) in between.",
        "",
        "## Fitted parameters against gamma (mean over the identified seed fits; theory "
        "mean over seeds)",
        "",
        "| gamma | D | window | fits identified | rho_inf | delta_rho_inf | G | tau | "
        "G / theory | tau / theory |",
        "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    th = res["theory"].mean("seed")
    for i, gi in enumerate(g):
        lines.append(f"| {gi:.3g} | {float(res['D'][i]):.4g} | **Eq. (30)** | | "
                     + " | ".join(_fmt(float(th.sel(param=p)[i])) for p in PARAMS) + " | | |")
        for w in res["window"].values:
            w = str(w)
            n_ok = int(res["identified"].sel(window=w).isel(gamma=i).sum())
            m = {p: float(_seed_mean(res, w, p)[i]) for p in PARAMS}
            rg = m["G"] / float(th.sel(param="G")[i])
            rt = m["tau"] / float(th.sel(param="tau")[i])
            lines.append(f"| | | {w} | {n_ok}/{res.sizes['seed']} | "
                         + " | ".join(_fmt(m[p]) for p in PARAMS)
                         + f" | {_fmt(rg)} | {_fmt(rt)} |")
    lines += ["", "![Knight parameters against gamma](knight-map.png)", "",
              "## Answers", ""]
    for w, sl in slopes.items():
        if w == "theory":
            continue
        gm, tm = _seed_mean(res, w, "G"), _seed_mean(res, w, "tau")
        have = np.flatnonzero(np.isfinite(gm) & np.isfinite(tm))
        ident = res["identified"].sel(window=w)
        lo_w = float(res["window_t_min"].sel(window=w))
        hi_w = float(res["window_t_max"].sel(window=w))
        if have.size == 0:
            lines.append(f"* **Lattice, window {w}** (t {lo_w:g} .. {hi_w:g}): no fit "
                         "identifies the four parameters at any gamma.")
        else:
            i0, i1 = int(have[0]), int(have[-1])
            lines.append(
                f"* **Lattice, window {w}** (t {lo_w:g} .. {hi_w:g}): identified at "
                f"{int(ident.sum())} of {ident.size} fits, for gamma {g[i0]:.3g} .. "
                f"{g[i1]:.3g}. There G goes from {_fmt(gm[i0])} to {_fmt(gm[i1])}, log-log "
                f"slope d ln G / d ln gamma = {_fmt(sl['G'][0])} ± {_fmt(sl['G'][1])}; tau "
                f"from {_fmt(tm[i0])} to {_fmt(tm[i1])}, slope d ln tau / d ln gamma = "
                f"{_fmt(sl['tau'][0])} ± {_fmt(sl['tau'][1])} (slopes need 3 gammas).")
        converged = res["value"].sel(window=w).notnull().all("param").values  # kept values
        bad = converged & ~ident.values
        tau_bad = res["value"].sel(window=w, param="tau").values[bad]
        if bad.any():
            lines.append(
                f"  Of the {int(bad.sum())} converged fits that are not identified, "
                f"{int(np.sum(tau_bad > hi_w))} have tau beyond the window's end: there "
                "ln(1 + t / tau) ~ t / tau and Eq. (1) degenerates to rho_inf - "
                "delta_rho_inf / (1 + (G / tau) t), which fixes G / tau but not G and tau.")
    st = slopes["theory"]
    tg, tt = th.sel(param="G").values, th.sel(param="tau").values
    lines.append(
        f"* **Eq. (30)**: G from {_fmt(tg[0])} to {_fmt(tg[-1])} (slope {_fmt(st['G'][0])}), "
        f"tau from {_fmt(tt[0])} to {_fmt(tt[-1])} (slope {_fmt(st['tau'][0])}).")
    ratios = []
    for w in res["window"].values:
        r_g = _seed_mean(res, str(w), "G") / tg
        r_t = _seed_mean(res, str(w), "tau") / tt
        ratios.append((str(w), r_g, r_t))
    for w, r_g, r_t in ratios:
        n_id = int(res["identified"].sel(window=w).sum())
        lo_g, hi_g = _range(r_g)
        lo_t, hi_t = _range(r_t)
        lines.append(
            f"* **Theory against the lattice, window {w}** ({n_id} of "
            f"{res['identified'].sel(window=w).size} fits identified): fitted G / Eq. (30) "
            f"G from {_fmt(lo_g)} to {_fmt(hi_g)}, fitted tau / Eq. (30) tau from "
            f"{_fmt(lo_t)} to {_fmt(hi_t)} over the gammas with identified fits.")
    dens = res["density"]
    t = res["time"].values
    d_last = dens.isel(time=-1).mean("seed").values
    t_dec = t[-1] / 10.0
    d_dec = dens.sel(time=t[t <= t_dec][-1]).mean("seed").values
    mf_last = res["density_meanfield"].isel(time=-1).mean("seed").values
    a_last = res["density_eq30"].isel(time=-1).mean("seed").values
    t_end = float(t[-1])
    lo_a, hi_a = _range(a_last - d_last)
    lo_m, hi_m = _range(mf_last - d_last)
    lines += [
        f"* **Densities at the last time t = {t_end:g}** (mean over seeds): lattice "
        f"{_fmt(float(d_last.min()))} .. {_fmt(float(d_last.max()))}; Eq. (30) minus the "
        f"lattice from {_fmt(lo_a)} to {_fmt(hi_a)}; the mean field Eq. (23) minus the "
        f"lattice from {_fmt(lo_m)} to {_fmt(hi_m)}. The last column shows how much the "
        "lattice density still changed over the last decade of time: where it is tiny "
        "the column has reached its plateau within the run, and no window that ends there "
        "can identify the four parameters of Eq. (1).",
        "",
        "| gamma | lattice rho(t_end) | mean field | Eq. (30) | lattice rho(t_end) - "
        "rho(t_end / 10) |",
        "|---:|---:|---:|---:|---:|",
    ]
    for i, gi in enumerate(g):
        lines.append(f"| {gi:.3g} | {d_last[i]:.5f} | {mf_last[i]:.5f} | {_fmt(a_last[i])} | "
                     f"{d_last[i] - d_dec[i]:.3g} |")
    lines += [
        "",
        "## Caveats",
        "",
        "* The fitted G and tau of Eq. (1) drift with the fit window (compare the windows "
        "above): a reachable-time fit measures the curve over those decades, not an "
        "asymptotic constant. Fits that are not identified (a valley of equal misfit: "
        "standard errors above the values, correlations of +-1) are left out of the "
        "means, the slopes and the figure; their numbers are in the archive.",
        "* Eq. (30) is the late-time expansion of the mean field (rho -> 1); its "
        "parameters depend on where its clock starts (here a(0) of the random initial "
        "state), and its rho_inf = 1 is not what a finite window fits.",
        "* One D for every gamma keeps the clock the same (D sets the time scale); with "
        "`D = 'bound'` each gamma runs at its own stability bound instead.",
        "",
        "## Archive",
        "",
        "`knight-map.nc`: `value`, `stderr`, `correl`, `success`, `identified` (gamma, "
        "seed, window, param), the window bounds `window_t_min`, `window_t_max`, "
        "`theory` (gamma, seed, param), `a0`, `mass` (gamma, seed), `D` (gamma), and the "
        "densities `density`, `density_meanfield`, `density_eq30` (gamma, seed, time).",
        "",
    ]
    return "\n".join(lines)
