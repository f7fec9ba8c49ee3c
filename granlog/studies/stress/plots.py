"""The figures of the stress suite, drawn with :func:`granlog.plotting.figure`.

* :func:`plot_stability`: the stability map (fraction of runs that stay valid over
  gamma and D) with granlog's bound, the sharp bound and the measured critical D;
* :func:`plot_rounding`: density and mass error against the longdouble map;
* :func:`plot_mass_drift`: the mass drift of long runs, kernel and compensated twin.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...mobility import MOBILITIES, stability_bound
from ...plotting import PathLike, figure, save
from .bounds import sharp_bound

__all__ = ["plot_stability", "plot_rounding", "plot_mass_drift"]


def plot_stability(scan: dict[str, Any], path: PathLike) -> PathLike:
    """Stability map PNG: fraction of packings valid over (gamma, D), with both bounds.

    Parameters
    ----------
    scan : dict
        A :func:`~granlog.studies.stress.scan.stability_scan` result.
    path : str or Path
        Where to write the PNG.

    Returns
    -------
    str or Path
        ``path``.
    """
    laws = list(scan["laws"])
    fig = figure(figsize=(5.2 * len(laws), 4.4))
    axes = fig.subplots(1, len(laws), squeeze=False)[0]
    g = np.array(scan["gammas"])
    D = np.array(scan["Ds"])
    gg = np.logspace(math.log10(g.min()), math.log10(g.max()), 200)
    for ax, law in zip(axes, laws, strict=True):
        res = scan["laws"][law]
        frac = np.array(res["valid"]).mean(axis=2)  # (gamma, D)
        mesh = ax.pcolormesh(_edges(g, log=True), _edges(D), frac.T, cmap="RdYlGn", vmin=0,
                             vmax=1, shading="flat")
        ax.plot(gg, [stability_bound(x, law) for x in gg], "k-", lw=2,
                label="granlog bound min(1/m(0), 1/M)")
        if law != "exponential":
            ax.plot(gg, [sharp_bound(x, law) for x in gg], "b--", lw=1.5,
                    label="sharp bound (independent)")
        markers = {"uniform": "o", "loose": "s", "dense": "^", "close": "v", "worst": "x"}
        for p in scan["packings"]:
            xs = [float(k) for k in res["critical_D"]]
            ys = [res["critical_D"][k][p] for k in res["critical_D"]]
            ax.plot(xs, ys, markers.get(p, "."), ms=5, mfc="none", mec="k", ls="none",
                    label=f"critical D: {p}")
        ax.set_xscale("log")
        ax.set_ylim(D.min() - 0.025, D.max() + 0.025)
        ax.set_xlabel("gamma")
        ax.set_ylabel("D")
        ax.set_title(f"{law} mobility: map Eq. (10), L = {scan['L']}, {scan['nsteps']:g} steps")
        ax.legend(fontsize=7, loc="lower left")
    fig.colorbar(mesh, ax=list(axes), label="fraction of (packing, seed) runs that stay valid")
    save(fig, path, dpi=110)
    return path


def _edges(x: Any, log: bool = False) -> np.ndarray:
    """Cell edges around the grid points ``x`` (in log10 when ``log``)."""
    x = np.log10(x) if log else np.asarray(x, float)
    mid = 0.5 * (x[1:] + x[:-1])
    e = np.concatenate([[x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]])
    return 10**e if log else e


def plot_rounding(rnd: dict[str, Any], path: PathLike) -> PathLike:
    """Rounding PNG: density and mass error against the longdouble map, per variant.

    Parameters
    ----------
    rnd : dict
        A :func:`~granlog.studies.stress.rounding.rounding` result.
    path : str or Path
        Where to write the PNG.

    Returns
    -------
    str or Path
        ``path``.
    """
    laws = list(rnd["laws"])
    fig = figure(figsize=(5.2 * len(laws), 6.6))
    axes = fig.subplots(2, len(laws), squeeze=False)
    t = np.array(rnd["checkpoints"], float)
    eps = np.finfo(np.float64).eps
    style = {"granlog": ("k-o", "granlog kernel (float64)"), "twin": ("b--", "float64 twin"),
             "compensated": ("g-s", "twin + compensated update")}
    for j, law in enumerate(laws):
        res = rnd["laws"][law]
        for i, key in enumerate(("density_error", "mass_error")):
            ax = axes[i, j]
            for name, (st, label) in style.items():
                y = np.maximum(np.array(res[name][key]), 1e-22)
                ax.loglog(t, y, st, ms=3, label=label)
            if key == "mass_error":
                y = np.maximum(np.array(res["longdouble reference"]["mass_error"]), 1e-22)
                ax.loglog(t, y, ":", color="gray", label="longdouble reference")
            ax.loglog(t, eps * np.sqrt(rnd["L"] * t), "r:", lw=1, label="eps sqrt(L t)")
            ax.set_xlabel("steps")
            ax.set_ylabel("relative " + key.replace("_", " "))
            ax.set_title(f"{law}, gamma = {rnd['gamma']:g}, D = {rnd['D']:g}, L = {rnd['L']}")
            ax.legend(fontsize=7)
    save(fig, path, dpi=110)
    return path


def plot_mass_drift(md: dict[str, Any], path: PathLike) -> PathLike:
    """Mass drift PNG: granlog's kernel (solid) and the compensated twin (dotted).

    Parameters
    ----------
    md : dict
        A :func:`~granlog.studies.stress.rounding.mass_drift` result.
    path : str or Path
        Where to write the PNG.

    Returns
    -------
    str or Path
        ``path``.
    """
    laws = sorted({c["law"] for c in md["cases"]}, key=list(MOBILITIES).index)
    fig = figure(figsize=(5.2 * len(laws), 4.4))
    axes = fig.subplots(1, len(laws), squeeze=False)[0]
    t = np.array(md["checkpoints"], float)
    from matplotlib import colormaps  # after figure(), which says when matplotlib is missing

    keys = sorted({(c["gamma"], c["packing"]) for c in md["cases"]})
    cmap = colormaps["tab20"]
    colours = {k: cmap(i % 20) for i, k in enumerate(keys)}
    for ax, law in zip(axes, laws, strict=True):
        for c in (c for c in md["cases"] if c["law"] == law):
            col = colours[(c["gamma"], c["packing"])]
            ax.loglog(t, np.maximum(c["granlog"], 1e-19), "-", color=col, lw=1.2,
                      label=f"gamma {c['gamma']:g}, {c['packing']}")
            ax.loglog(t, np.maximum(c["compensated"], 1e-19), ":", color=col, lw=1)
        eps = np.finfo(np.float64).eps
        ax.loglog(t, eps * np.sqrt(md["L"] * t), "k--", lw=1, label="eps sqrt(L t)")
        ax.loglog(t, 1e-17 * t, "k-.", lw=1, label="1e-17 t (systematic)")
        ax.set_ylim(1e-19, None)
        ax.set_xlabel("steps")
        ax.set_ylabel("relative mass drift |sum rho - B| / B")
        ax.set_title(f"{law}: kernel (solid), compensated twin (dotted), L = {md['L']}")
        ax.legend(fontsize=6, ncol=2)
    save(fig, path, dpi=110)
    return path
