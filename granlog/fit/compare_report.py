"""Tables and figures of a law comparison (:func:`granlog.compare_laws`).

* :func:`compare_table`: Markdown, one table per window (or profile time): per law the
  parameters counted, the wins by AIC and BIC, the median dAIC/dBIC, the median
  residual RMS, the flagged fits;
* :func:`parameter_table`: Markdown, the fitted parameters (median and spread over seeds);
* :func:`plot_compare`: the data with every fitted law, and the residuals on a log
  time axis, one column per window;
* :func:`plot_compare_profiles`: the same for the profile laws, over z;
* :func:`compare_report_section`: the section ``granlog paper`` adds to its report.

matplotlib is imported inside the plotting functions only (figures are built as
:class:`matplotlib.figure.Figure`, no pyplot: headless and notebook-safe).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "compare_table",
    "parameter_table",
    "plot_compare",
    "plot_compare_profiles",
    "compare_report_section",
    "LAW_STYLE",
]

#: Colour and label of each law in the figures.
LAW_STYLE = {
    "knight": ("C3", "Eq. (1) Knight"),
    "two_exp": ("C0", "two exponentials"),
    "power": ("C1", "power law"),
    "stretched": ("C2", "stretched exp."),
    "asymptotic": ("C4", "Eq. (30)"),
    "implicit": ("C5", "Eq. (28)"),
    "step": ("C3", "step Eq. (14)+(13)"),
    "fermi_dirac": ("C0", "Fermi-Dirac"),
}


def _fmt(x, digits=3):
    if x is None or not np.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def _groups(res):
    """(label, isel dict) per window (relaxation) or per time (profiles)."""
    if "window" in res.dims:
        return [(str(res["window_label"].values[i]) + f" (t = {res['window_t_min'].values[i]:g}"
                 f" .. {res['window_t_max'].values[i]:g})", {"window": i})
                for i in range(res.sizes["window"])]
    if "time" in res.dims:
        return [(f"t = {t:g}", {"time": i}) for i, t in enumerate(res["time"].values)]
    return [("", {})]


def compare_table(res, *, crit="aic"):
    """Markdown tables of a comparison: one per window (relaxation) or profile time."""
    out = []
    other = "bic" if crit == "aic" else "aic"
    for label, sel in _groups(res):
        r = res.isel(sel)
        n = int(r["n_fits"].max())
        out.append(f"**{label}** ({n} fit{'s' if n != 1 else ''} per law)\n")
        out.append(f"| law | k | wins {crit.upper()} | wins {other.upper()} | median "
                   f"d{crit.upper()} | median d{other.upper()} | median RMS | flagged |")
        out.append("|---|---|---|---|---|---|---|---|")
        order = np.argsort(r[f"delta_{crit}_median"].fillna(np.inf).values
                           if f"delta_{crit}_median" in r else r[f"delta_{crit}"].values)
        seed_dims = [d for d in r["rms"].dims if d != "law"]
        for j in order:
            law = str(r["law"].values[j])
            rr = r.isel(law=j)
            med_rms = float(rr["rms"].median(seed_dims)) if seed_dims else float(rr["rms"])
            d1 = rr.get(f"delta_{crit}_median", rr[f"delta_{crit}"])
            d2 = rr.get(f"delta_{other}_median", rr[f"delta_{other}"])
            out.append(
                f"| {law} | {int(rr['nparams'])} | {int(rr[f'wins_{crit}'])}/{n} | "
                f"{int(rr[f'wins_{other}'])}/{n} | {_fmt(float(d1), 4)} | "
                f"{_fmt(float(d2), 4)} | {_fmt(med_rms)} | {int(rr['n_flagged'])} |"
            )
        out.append("")
    return "\n".join(out)


def parameter_table(res, *, window=-1):
    """Markdown: median (min .. max over seeds) of each law's parameters in one window.

    Uses ``endpoint`` (so flagged fits, marked with their count, show where they ended).
    """
    r = res.isel(window=window) if "window" in res.dims else res
    if "time" in r.dims and "window" not in res.dims:
        r = r.isel(time=-1)
    head = (f"Parameters, {r['window_label'].values.item()}" if "window_label" in r.coords
            else "Parameters")
    lines = [f"{head} (median over seeds, [min, max]):\n", "| law | parameters | flagged |",
             "|---|---|---|"]
    var = "endpoint" if "endpoint" in r else "value"
    seed_dims = [d for d in r[var].dims if d not in ("law", "param")]
    for j, law in enumerate(r["law"].values):
        parts = []
        for p, used in zip(r["param"].values, r["has_param"].isel(law=j).values, strict=True):
            if not used:
                continue
            v = r[var].isel(law=j).sel(param=p)
            if seed_dims:
                med, lo, hi = (float(v.median(seed_dims)), float(v.min(seed_dims)),
                               float(v.max(seed_dims)))
                parts.append(f"{p} = {_fmt(med, 4)} [{_fmt(lo, 3)}, {_fmt(hi, 3)}]")
            else:
                parts.append(f"{p} = {_fmt(float(v), 4)}")
        lines.append(f"| {law} | {'; '.join(parts)} | {int(r['n_flagged'].isel(law=j))} |")
    return "\n".join(lines) + "\n"


def _figure(figsize):
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("granlog's figures need matplotlib: pip install 'granlog[plot]'"
                          ) from exc
    return Figure(figsize=figsize, layout="constrained")


def _extra_index(res, ds, seed):
    """Positions selecting one member of the non-fitted, non-seed dims (first of each)."""
    idx = {d: 0 for d in res["rms"].dims if d not in ("law", "window", "time", "seed")}
    if "seed" in res.dims:
        idx["seed"] = seed
    return idx


def plot_compare(res, ds, path=None, *, seed=0, variable="density"):
    """Data with every fitted law, and the residuals on a log time axis.

    One column per fit window. Top: ``variable`` of seed number ``seed`` (position)
    and each law's fit over the window (dashed: the fit was flagged). Bottom: the
    residuals data - law of every seed (symmetric-log axis, linear within twice the
    best law's RMS, so that laws a thousand times apart stay readable).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .compare import law_curve

    nw = res.sizes.get("window", 1)
    fig = _figure((3.6 * nw + 0.6, 6.4))
    axes = fig.subplots(2, nw, squeeze=False, sharex="col")
    y = ds[variable]
    t = ds["time"].values.astype(float)
    seeds = range(res.sizes["seed"]) if "seed" in res.dims else [None]
    extra = {d: 0 for d in y.dims if d not in ("time", "seed")}
    for w in range(nw):
        top, bot = axes[0, w], axes[1, w]
        keep = (t >= res["window_t_min"].values[w]) & (t <= res["window_t_max"].values[w])
        keep &= t > 0
        tw = t[keep]
        y0 = y.isel(**extra, **({"seed": seed} if "seed" in y.dims else {})).values[keep]
        top.plot(tw, y0, "k.", ms=3, label="data" + (f" (seed {int(ds['seed'][seed])})"
                                                    if "seed" in y.dims else ""))
        for j, law in enumerate(res["law"].values):
            law = str(law)
            color, label = LAW_STYLE.get(law, (f"C{j}", law))
            for s in seeds:
                idx = {"window": w, **_extra_index(res, ds, s if s is not None else 0)}
                if s is None:
                    idx.pop("seed", None)
                ok = bool(res["success"].sel(law=law).isel(idx))
                curve = law_curve(res, law, tw, **idx)
                if not np.all(np.isfinite(curve)):
                    continue
                ys = y.isel(**extra, **({"seed": s} if s is not None else {})).values[keep]
                bot.plot(tw, ys - curve, color=color, lw=0.8, ls="-" if ok else "--",
                         label=label if s in (0, None) else None)
                if s in (seed, None):
                    top.plot(tw, curve, color=color, lw=1.2, ls="-" if ok else "--",
                             label=label + ("" if ok else " (flagged)"))
        top.set_xscale("log")
        bot.set_xscale("log")
        rw = res["rms"].isel(window=w) if "window" in res["rms"].dims else res["rms"]
        best = rw.median([d for d in rw.dims if d != "law"]).min() if rw.ndim > 1 else rw.min()
        lin = float(best) if np.isfinite(best) else 1e-6
        bot.set_yscale("symlog", linthresh=max(2.0 * lin, 1e-9))
        bot.axhline(0.0, color="0.5", lw=0.5)
        top.set_title(str(res["window_label"].values[w]) if "window_label" in res.coords
                      else "", fontsize=10)
        bot.set_xlabel("t (since the origin)")
        if w == 0:
            top.set_ylabel(r"$\rho(t)$")
            bot.set_ylabel("data - law")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    setting = ", ".join(f"{k} = {res.attrs[f'source_{k}']}" for k in ("L", "gamma", "D")
                        if f"source_{k}" in res.attrs)
    fig.suptitle(f"Which law? {setting}", fontsize=11)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def plot_compare_profiles(res, ds, path=None, *, seed=0):
    """Profiles rho(z) with every fitted profile law, and the residuals, per time."""
    from .compare import law_curve

    times = res["time"].values if "time" in res.dims else [None]
    fig = _figure((4.2 * len(times) + 0.6, 6.0))
    axes = fig.subplots(2, len(times), squeeze=False, sharex="col")
    z = ds["z"].values.astype(float)
    for i, tt in enumerate(times):
        top, bot = axes[0, i], axes[1, i]
        sel = {"seed": seed} if "seed" in ds["rho"].dims else {}
        prof = ds["rho"].isel(**sel).sel(time=tt).values if tt is not None else \
            ds["rho"].isel(**sel).values
        b = int(np.max(z[prof > float(ds.attrs.get("interface_threshold", 1e-6))]))
        zr = z[: min(len(z), b + 10)]
        top.plot(zr, prof[: len(zr)], "k.", ms=2, label="data")
        for j, law in enumerate(res["law"].values):
            law = str(law)
            color, label = LAW_STYLE.get(law, (f"C{j}", law))
            idx = {"time": i} if tt is not None else {}
            if "seed" in res.dims:
                idx["seed"] = seed
            curve = law_curve(res, law, zr, **idx)
            if not np.all(np.isfinite(curve)):
                continue
            top.plot(zr, curve, color=color, lw=1.0, label=label)
            bot.plot(zr, prof[: len(zr)] - curve, color=color, lw=0.8)
        lo = np.nanmin(prof[: max(b - 3, 1)])
        top.set_ylim(lo - 0.02, min(1.0, np.nanmax(prof)) + 0.01)
        top.set_title(f"t = {tt:g}" if tt is not None else "", fontsize=10)
        bot.set_yscale("symlog", linthresh=1e-4)
        bot.axhline(0.0, color="0.5", lw=0.5)
        bot.set_xlabel("z")
        if i == 0:
            top.set_ylabel(r"$\rho(z)$")
            bot.set_ylabel("data - law")
    axes[0, 0].legend(fontsize=7, loc="lower left")
    setting = ", ".join(f"{k} = {res.attrs[f'source_{k}']}" for k in ("L", "gamma", "D")
                        if f"source_{k}" in res.attrs)
    fig.suptitle(f"Profile laws, {setting}, seed {int(ds['seed'][seed])}"
                 if "seed" in ds.dims else f"Profile laws, {setting}", fontsize=11)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def compare_report_section(ds, *, result=None, figure=None, level=2, window=None):
    """The Markdown section "Which law?" for a run (``granlog paper`` adds it).

    Parameters
    ----------
    ds : xarray.Dataset
        The run (the Fig. 2 setting in ``granlog paper``).
    result : xarray.Dataset, optional
        A :func:`granlog.compare_laws` result of ``ds`` (computed when not given, with
        the default laws and windows).
    figure : str, optional
        Path (relative to the report) of a figure made with :func:`plot_compare`,
        embedded in the section.
    level : int
        Heading level.
    window : optional
        Passed to :func:`granlog.compare_laws` when ``result`` is not given.

    Returns
    -------
    str
        Markdown: the verdict per window, the tables, the parameters of the widest
        window, how the numbers were made.
    """
    from .compare import compare_laws

    res = compare_laws(ds, window=window) if result is None else result
    h = "#" * level
    nseed = res.sizes.get("seed", 1)
    lines = [f"{h} Which law? Eq. (1) against its rivals\n"]
    lines.append(
        f"Each law fitted per seed ({nseed} seed{'s' if nseed != 1 else ''}) to "
        f"`{res.attrs.get('variable', 'density')}(t)` over the last 1, 2, 4 and 6 decades "
        "of the run (unweighted least squares, `granlog.compare_laws`); ranked by AIC = "
        "n ln(RSS/n) + 2k and BIC = n ln(RSS/n) + k ln n within each window. The data "
        "are deterministic, so dAIC/(2n) is the log of an RMS ratio, not a "
        "significance. Flagged fits (no convergence, no error bars, a parameter on its "
        "bound) are still ranked at the point where the optimiser stopped.\n")
    lines.append("Verdict (AIC):\n")
    lines += [f"- {v}" for v in res.attrs["verdict_aic"].splitlines()]
    lines.append("")
    lines.append(compare_table(res))
    lines.append(parameter_table(res))
    if "rms_theory" in res:
        rt = res["rms_theory"]
        dims = [d for d in rt.dims if d not in ("window", "theory")]
        med = rt.median(dims) if dims else rt
        parts = []
        for w in range(res.sizes["window"]):
            parts.append(f"{res['window_label'].values[w]}: Eq. (30) "
                         f"{_fmt(float(med.isel(window=w).sel(theory='asymptotic')))}, "
                         f"Eq. (28) {_fmt(float(med.isel(window=w).sel(theory='implicit')))}")
        lines.append("Residual RMS of the theory with its own constants (c = D e^(1/gamma)/B, "
                     "d from rho(0); no fit): " + "; ".join(parts) + ".\n")
    if figure:
        lines.append(f"![data, fitted laws and residuals]({figure})\n")
    return "\n".join(lines)
