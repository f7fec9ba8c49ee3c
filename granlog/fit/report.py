"""Text and Markdown tables of fit datasets (value +/- standard error per parameter)."""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterator
from typing import Any, Literal

import numpy as np
import xarray as xr

__all__ = ["format_value", "fit_rows", "fit_table", "summary_table", "text_report"]


def format_value(value: float | None, error: float | None = None, *, digits: int = 2) -> str:
    """``value +/- error`` rounded at the error's ``digits`` significant digits.

    Without a (finite, positive) error the value is given to 6 significant digits;
    NaN gives ``"nan"``.
    """
    if value is None or not np.isfinite(value):
        return "nan"
    if error is None or not np.isfinite(error) or error <= 0:
        return f"{value:.6g}"
    exp = math.floor(math.log10(error)) - (digits - 1)
    if abs(value) >= 1e5 or (value != 0 and abs(value) < 1e-3):
        # scientific notation with a shared exponent
        e10 = math.floor(math.log10(abs(value)))
        dec = max(e10 - exp, 0)
        return f"({value / 10**e10:.{dec}f} ± {error / 10**e10:.{dec}f})e{e10:+d}"
    dec = max(-exp, 0)
    return f"{value:.{dec}f} ± {error:.{dec}f}"


def _labels(ds: xr.Dataset, var: str = "success"
            ) -> Iterator[tuple[tuple[int, ...], dict[Hashable, Any]]]:
    dims = ds[var].dims
    shape = ds[var].shape
    for pos in np.ndindex(*shape):
        label = {d: (ds[d].values[i].item() if d in ds.coords else i)
                 for d, i in zip(dims, pos, strict=True)}
        yield pos, label


def fit_rows(fits: xr.Dataset) -> list[dict[str, str]]:
    """One dict per fit slice: its coordinates, ``value +/- stderr`` per parameter, redchi,
    success and (for failures) the message.

    A fit that converged without identifying its parameters shows its values, with
    success "no (not identified)" and the reasons in the message."""
    params = [str(p) for p in fits["param"].values]
    val = fits["value"].transpose(..., "param").values
    err = fits["stderr"].transpose(..., "param").values
    rows = []
    for pos, label in _labels(fits):
        row = {str(k): (f"{v:g}" if isinstance(v, float) else str(v))
               for k, v in label.items()}
        for k, p in enumerate(params):
            row[p] = format_value(val[pos + (k,)], err[pos + (k,)])
        row["redchi"] = f"{float(fits['redchi'].values[pos]):.3g}"
        ok = bool(fits["success"].values[pos])
        unidentified = not ok and bool(np.all(np.isfinite(val[pos])))
        row["success"] = "yes" if ok else ("no (not identified)" if unidentified else "no")
        if not ok:
            row["message"] = str(fits["message"].values[pos])
        rows.append(row)
    return rows


def _table(rows: list[dict[str, str]], fmt: str) -> str:
    cols: list[str] = []
    for r in rows:
        cols += [c for c in r if c not in cols]
    cells = [[r.get(c, "") for c in cols] for r in rows]
    if fmt == "markdown":
        lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
        lines += ["| " + " | ".join(c.replace("|", "/") for c in row) + " |" for row in cells]
        return "\n".join(lines)
    width = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(cols, width, strict=True))]
    lines.append("  ".join("-" * w for w in width))
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, width, strict=True)) for row in cells]
    return "\n".join(lines)


def fit_table(fits: xr.Dataset, *, fmt: Literal["text", "markdown"] = "text") -> str:
    """A table (``fmt = "text"`` or ``"markdown"``) of every fit of ``fits``."""
    return _table(fit_rows(fits), fmt)


def summary_table(summary: xr.Dataset, *, fmt: Literal["text", "markdown"] = "text") -> str:
    """Table of an :func:`~granlog.fit.ensemble_summary`: mean +/- sem, std, and the fit
    of the averaged data, one row per parameter (per index of any kept dimension)."""
    rows: list[dict[str, str]] = []
    keep = [d for d in summary["mean_value"].dims if d != "param"]
    sub = summary["mean_value"].transpose(*keep, "param")
    for pos in np.ndindex(*sub.shape[:-1]):
        label = {d: summary[d].values[i].item() for d, i in zip(keep, pos, strict=True)}
        for k, p in enumerate(summary["param"].values):
            idx: dict[Hashable, int] = {**dict(zip(keep, pos, strict=True)), "param": k}
            row = {str(d): f"{v:g}" if isinstance(v, float) else str(v)
                   for d, v in label.items()}
            row["param"] = str(p)
            m = float(summary["mean_value"].isel(idx))
            s = float(summary["sem_value"].isel(idx))
            row["mean ± sem"] = format_value(m, s)
            row["std"] = f"{float(summary['std_value'].isel(idx)):.3g}"
            n_ok = int(summary["n_success"].isel({d: i for d, i in idx.items() if d != "param"}))
            row["n"] = f"{n_ok}/{int(summary['n_fits'])}"
            if "mean_curve_value" in summary:
                row["fit of mean ± stderr"] = format_value(
                    float(summary["mean_curve_value"].isel(idx)),
                    float(summary["mean_curve_stderr"].isel(idx)))
            rows.append(row)
    return _table(rows, fmt)


def text_report(fits: xr.Dataset, summary: xr.Dataset | None = None, *,
                reports: bool = True) -> str:
    """Plain-text report of a fit dataset: what was fitted, the table, the ensemble
    summary, and lmfit's report of every fit."""
    a = fits.attrs
    lines = [f"granlog fit: {a.get('law')} law, {a.get('equation')}: {a.get('expression')}"]
    lines.append(f"run: {a.get('source_path', 'none')}")
    if "source_history" in a:
        lines.append(f"run history: {a['source_history']}")
    for key in ("t_min", "t_max", "t_min_requested", "t_max_requested", "n_times",
                "site_rule"):
        if key in a:
            v = a[key]
            lines.append(f"{key}: {v}")
    if "time" in fits.coords and "z_min" in a:
        lines.append("times: " + ", ".join(f"{t:g}" for t in fits["time"].values))
    lines.append(f"method: {a.get('method')}")
    n_ok = int(fits["success"].sum())
    lines += ["", f"fits: {n_ok} of {fits['success'].size} succeeded", "", fit_table(fits)]
    if summary is not None:
        lines += ["", "ensemble summary:", "", summary_table(summary)]
    if reports:
        lines += ["", "lmfit reports", "============="]
        for pos, label in _labels(fits):
            lines += ["", f"--- {label}: {fits['message'].values[pos]}",
                      str(fits["report"].values[pos])]
    return "\n".join(lines) + "\n"
