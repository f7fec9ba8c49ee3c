"""Text of a law comparison (:func:`granlog.compare_laws`): Markdown tables and sections.

* :func:`compare_table`: Markdown, one table per window (or profile time): per law the
  parameters counted, the wins by AIC and BIC, the median dAIC/dBIC, the median
  residual RMS, the flagged fits;
* :func:`parameter_table`: Markdown, the fitted parameters (median and spread over seeds);
* :func:`compare_report_section`: the section ``granlog paper`` adds to its report.

The figures of a comparison are :func:`granlog.plotting.plot_compare` and
:func:`granlog.plotting.plot_compare_profiles`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

__all__ = [
    "compare_table",
    "parameter_table",
    "compare_report_section",
]


def _fmt(x: float | None, digits: int = 3) -> str:
    if x is None or not np.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def _groups(res: xr.Dataset) -> list[tuple[str, dict[str, int]]]:
    """(label, isel dict) per window (relaxation) or per time (profiles)."""
    if "window" in res.dims:
        return [(str(res["window_label"].values[i]) + f" (t = {res['window_t_min'].values[i]:g}"
                 f" .. {res['window_t_max'].values[i]:g})", {"window": i})
                for i in range(res.sizes["window"])]
    if "time" in res.dims:
        return [(f"t = {t:g}", {"time": i}) for i, t in enumerate(res["time"].values)]
    return [("", {})]


def compare_table(res: xr.Dataset, *, crit: str = "aic") -> str:
    """Markdown tables of a comparison: one per window (relaxation) or profile time."""
    out = []
    other = "bic" if crit == "aic" else "aic"
    used = [v for v in ("n_fits", f"delta_{crit}_median", f"delta_{crit}",
                        f"delta_{other}_median", f"delta_{other}", "rms", "nparams",
                        f"wins_{crit}", f"wins_{other}", "n_flagged") if v in res]
    small = res[used]  # only what the table shows: every isel below is then cheap
    for label, sel in _groups(res):
        r = small.isel(sel)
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


def parameter_table(res: xr.Dataset, *, window: int = -1) -> str:
    """Markdown: median (min .. max over seeds) of each law's parameters in one window.

    Uses ``endpoint`` (so flagged fits, marked with their count, show where they ended).
    """
    var = "endpoint" if "endpoint" in res else "value"
    r = res[[var, "has_param", "n_flagged"]]  # what the table shows
    r = r.isel(window=window) if "window" in res.dims else r
    if "time" in r.dims and "window" not in res.dims:
        r = r.isel(time=-1)
    head = (f"Parameters, {r['window_label'].values.item()}" if "window_label" in r.coords
            else "Parameters")
    lines = [f"{head} (median over seeds, [min, max]):\n", "| law | parameters | flagged |",
             "|---|---|---|"]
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


def compare_report_section(ds: xr.Dataset, *, result: xr.Dataset | None = None,
                           figure: str | None = None, level: int = 2,
                           window: Any = None) -> str:
    """The Markdown section "Which law?" for a run (``granlog paper`` adds it).

    Parameters
    ----------
    ds : xarray.Dataset
        The run (the Fig. 2 setting in ``granlog paper``).
    result : xarray.Dataset, optional
        A :func:`granlog.compare_laws` result of ``ds`` (computed when not given, with
        the default laws and windows).
    figure : str, optional
        Path (relative to the report) of a figure made with
        :func:`granlog.plotting.plot_compare`, embedded in the section (this function
        only links it).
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
        "significance. Flagged fits (no convergence, or parameters the window does "
        "not identify: a standard error above the value, a correlation above 0.9999, a "
        "parameter on its bound) are still ranked at the point where the optimiser "
        "stopped.\n")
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
