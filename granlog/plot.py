"""Figures in the style of the paper (matplotlib, imported inside the functions only).

* :func:`plot_profiles`: Fig. 1, density profiles at three times (the initial state,
  the origin where the interface gap reaches 0.8, the last output time);
* :func:`plot_density`: Fig. 2, rho(t) since the origin on a log time axis with the
  fitted Eq. (1), and the residuals;
* :func:`plot_profile_fits`: Fig. 3, profiles of the particle phase with the fitted
  Eq. (13) (the void phase, rho = 0, is not plotted);
* :func:`plot_run`: all that apply to an archive, written as PNG files.

The functions build :class:`matplotlib.figure.Figure` objects directly (no pyplot, no
backend switching): they work headless and inside notebooks alike.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_profiles", "plot_density", "plot_profile_fits", "plot_run", "initial_state"]


def _figure(*, figsize):
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("granlog's figures need matplotlib: pip install 'granlog[plot]'"
                          ) from exc
    return Figure(figsize=figsize, layout="constrained")


def _seed_index(ds, seed):
    if "seed" not in ds.dims:
        return {}
    if seed is None:
        return {"seed": 0}
    return {"seed": int(np.flatnonzero(ds["seed"].values == seed)[0])}


def _seed_label(ds, seed):
    if "seed" not in ds.dims:
        return ""
    return f"seed {int(ds['seed'].values[_seed_index(ds, seed)['seed']])}"


def initial_state(ds, seed=None):
    """The initial profile of a run (regenerated from its scene), or None.

    Only for ``initial = "uniform"`` runs that did not start from an archive: the
    profile is ``numpy.random.default_rng(seed).uniform(low, high, L)``.
    """
    if ds.attrs.get("initial") != "uniform" or ds.attrs.get("start_from", "none") != "none":
        return None
    from .initial import uniform_profile

    s = int(ds["seed"].values[_seed_index(ds, seed)["seed"]]) if "seed" in ds.dims else 0
    return uniform_profile(s, int(ds.sizes["z"]), float(ds.attrs["low"]),
                           float(ds.attrs["high"]))


def _save(fig, path):
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


def plot_profiles(ds, *, seed=None, times=None, path=None):
    """Fig. 1: density profiles rho(z) at three times.

    Parameters
    ----------
    ds : xarray.Dataset
        A run with profiles (``rho``).
    seed : int, optional
        Seed to draw (default: the first).
    times : sequence of float, optional
        Output times (relative to the origin). Default: for ``origin = "gap"`` runs the
        initial state (regenerated), the origin (time 0) and the last time, as the
        paper's panels (a)-(c); otherwise the first, a middle and the last time.
    path : str or Path, optional
        Write the figure there (PNG).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if "rho" not in ds:
        raise ValueError("the run holds no profiles (run with profiles = true)")
    sel = _seed_index(ds, seed)
    one = ds.isel(sel)
    t0 = float(one["t_origin"]) if "t_origin" in one else 0.0
    z = ds["z"].values
    panels = []
    if times is None:
        if "t_origin" in one:
            init = initial_state(ds, seed)
            if init is not None:
                panels.append(("initial state, t = 0", init))
            panels.append((f"origin, t = {t0:g} (gap {float(one['gap'].isel(time=0)):.2f})",
                           one["rho"].isel(time=0).values))
            panels.append((f"t = {t0 + float(ds['time'][-1]):g}",
                           one["rho"].isel(time=-1).values))
        else:
            tt = ds["time"].values
            for k in (0, len(tt) // 2, len(tt) - 1):
                panels.append((f"t = {tt[k] + t0:g}", one["rho"].isel(time=k).values))
    else:
        for t in times:
            panels.append((f"t = {t + t0:g}", one["rho"].sel(time=t).values))
    fig = _figure(figsize=(4.0 * len(panels), 3.4))
    axes = fig.subplots(1, len(panels), sharey=True, squeeze=False)[0]
    for k, (ax, (title, rho)) in enumerate(zip(axes, panels, strict=True)):
        ax.plot(z, rho, lw=0.6, color="k")
        ax.set_title(f"({chr(97 + k)}) {title}", fontsize=9)
        ax.set_xlabel("z")
        ax.set_xlim(0, z[-1] + 1)
        ax.set_ylim(-0.02, 1.05)
    axes[0].set_ylabel(r"$\rho(z, t)$")
    fig.suptitle(f"density profiles, L = {ds.sizes['z']}, gamma = {ds.attrs.get('gamma')}, "
                 f"D = {ds.attrs.get('D')}, {_seed_label(ds, seed)}", fontsize=10)
    return _save(fig, path)


def plot_density(ds, fits=None, *, seed=None, path=None, times=None, reference=None):
    """Fig. 2: rho(t) since the origin, log time axis, with the fitted Eq. (1).

    Parameters
    ----------
    ds : xarray.Dataset
        A run.
    fits : xarray.Dataset, optional
        Its Knight fits (:func:`granlog.fit_knight`); fitted here when not given.
    seed : int, optional
        Seed whose data points and fit are drawn (default: the first); the other
        seeds are drawn as thin lines.
    times : sequence of float, optional
        Output times drawn as points (default: all).
    path : str or Path, optional
    reference : dict, optional
        Parameters of Eq. (1) drawn as a dashed reference curve (e.g. the paper's fit),
        with an optional ``"label"`` entry.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .fit import fit_knight
    from .fit.models import knight

    if fits is None:
        fits = fit_knight(ds)
    sel = _seed_index(ds, seed)
    d = ds if times is None else ds.sel(time=np.asarray(times, dtype=np.float64))
    t = d["time"].values
    pos = t > 0
    fig = _figure(figsize=(6.0, 5.0))
    ax, rax = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    if "seed" in ds.dims:
        for k in range(ds.sizes["seed"]):
            if k != sel.get("seed"):
                ax.plot(t[pos], d["density"].isel(seed=k).values[pos], lw=0.5, color="0.7")
    y = d["density"].isel(sel).values
    ax.plot(t[pos], y[pos], "o", ms=3, mfc="none", color="k", label=f"lattice model, "
            f"{_seed_label(ds, seed) or 'data'}")
    f = fits.isel(sel) if "seed" in fits.dims else fits
    tt = np.geomspace(max(t[pos].min(), 1e-3), t.max(), 400)
    if bool(f["success"]):
        v = dict(zip([str(p) for p in f["param"].values], f["value"].values, strict=True))
        ax.plot(tt, knight(tt, **v), "-", color="C3", lw=1.2,
                label="Eq. (1): " + ", ".join(
                    f"{k} = {val:.6g}" for k, val in v.items()).replace("delta_rho_inf",
                                                                         "δρ∞"))
        rax.plot(t[pos], y[pos] - knight(t[pos], **v), "o", ms=2.5, color="C3")
        lo, hi = fits.attrs.get("t_min", np.nan), fits.attrs.get("t_max", np.nan)
        for edge in (lo, hi):
            if np.isfinite(edge) and edge > 0:
                ax.axvline(edge, color="0.5", lw=0.5, ls=":")
    else:
        ax.text(0.02, 0.9, f"fit failed: {f['message'].item()}", transform=ax.transAxes,
                fontsize=7, color="C3")
    if reference is not None:
        ref = dict(reference)
        label = ref.pop("label", "reference")
        ax.plot(tt, knight(tt, **ref), "--", color="C0", lw=1.0, label=label)
    rax.axhline(0.0, color="0.5", lw=0.5)
    ax.set_xscale("log")
    ax.set_ylabel(r"$\rho(t)$")
    ax.legend(fontsize=6.5, loc="upper left")
    rax.set_xlabel("t since the origin" if "t_origin" in ds else "t")
    rax.set_ylabel("residual")
    ax.set_title(f"average density, L = {ds.sizes.get('z', ds.attrs.get('L'))}, gamma = "
                 f"{ds.attrs.get('gamma')}, D = {ds.attrs.get('D')}", fontsize=10)
    return _save(fig, path)


def plot_profile_fits(ds, fits=None, *, seed=None, times=None, path=None, reference=None):
    """Fig. 3: particle-phase profiles with the fitted Eq. (13).

    Data points are drawn for z <= b (the void phase is not plotted); filled points
    are the fitted sites, open ones the sites left out (z = 1, the top of the
    particle phase); the curve is Eq. (13) with the fitted parameters.

    Parameters
    ----------
    ds : xarray.Dataset
        A run with profiles.
    fits : xarray.Dataset, optional
        Its profile fits (:func:`granlog.fit_profile`); fitted here when not given
        (at ``times``, default: the last two output times).
    seed : int, optional
    times : sequence of float, optional
    path : str or Path, optional
    reference : dict, optional
        ``{time: {"rho_1": ..., "s": ..., "beta": ...}}`` drawn as dashed curves (e.g.
        the paper's fits), times as in the run's ``time`` coordinate.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .fit import fit_profile
    from .fit.models import profile_law

    if fits is None:
        if times is None:
            times = ds["time"].values[-2:]
        fits = fit_profile(ds, times=times)
    times = fits["time"].values if times is None else np.atleast_1d(times)
    sel = _seed_index(ds, seed)
    fig = _figure(figsize=(6.0, 4.2))
    ax = fig.subplots()
    t0 = float(ds["t_origin"].isel(sel)) if "t_origin" in ds else 0.0
    span = []
    for k, t in enumerate(times):
        prof = ds["rho"].isel(sel).sel(time=t).values
        b = int(ds["interface"].isel(sel).sel(time=t))
        f = fits.isel(sel).sel(time=t) if "seed" in fits.dims else fits.sel(time=t)
        z = np.arange(1, b + 1)
        lo, hi = f["z_first"].item(), f["z_last"].item()
        fitted = (z >= lo) & (z <= hi) if np.isfinite(lo) else np.zeros(b, bool)
        color = f"C{k}"
        ax.plot(z[fitted], prof[:b][fitted], "o", ms=2, color=color,
                label=f"t = {t + t0:g}" + (" (from the start)" if t0 == 0 else ""))
        ax.plot(z[~fitted], prof[:b][~fitted], "o", ms=3, mfc="none", color=color)
        if fitted.any():
            span += [prof[:b][fitted].min(), prof[:b][fitted].max()]
        if bool(f["success"]):
            v = dict(zip([str(p) for p in f["param"].values], f["value"].values, strict=True))
            zz = np.linspace(1, b, 400)
            ax.plot(zz, profile_law(zz, **v), "-", lw=1, color="k",
                    label="Eq. (13), this fit" if k == 0 else None)
        if reference is not None and float(t) in reference:
            zz = np.linspace(1, b, 400)
            ax.plot(zz, profile_law(zz, **reference[float(t)]), "--", lw=1, color="C3",
                    label="Eq. (13), paper's parameters" if k == 0 else None)
            ax.text(0.02, 0.04 + 0.06 * k, f"t = {t + t0:g}: ρ1 = {v['rho_1']:.6g}, "
                    f"s = {v['s']:.5g}, β = {v['beta']:.5g}", transform=ax.transAxes,
                    fontsize=7, color=color)
    if span:  # zoom on the particle phase; left-out sites may fall off the frame
        lo, hi = min(span), max(span)
        pad = 0.15 * (hi - lo) + 1e-4
        ax.set_ylim(lo - pad, hi + pad)
    ax.set_xlabel("z (open: sites left out of the fit)")
    ax.set_ylabel(r"$\rho_p(z, t)$")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(f"particle-phase profiles and Eq. (13), gamma = {ds.attrs.get('gamma')}, "
                 f"{_seed_label(ds, seed)}", fontsize=10)
    return _save(fig, path)


def plot_run(ds, out_dir, *, knight=None, profile=None, seed=None, prefix=""):
    """Write every figure that applies to a run: PNG files in ``out_dir``.

    ``profiles.png`` and ``profile-fits.png`` (runs with profiles), ``density.png``
    (always); fits are made here when not given. Returns the list of paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    p = out / f"{prefix}density.png"
    plot_density(ds, knight, seed=seed, path=p)
    paths.append(p)
    if "rho" in ds:
        p = out / f"{prefix}profiles.png"
        plot_profiles(ds, seed=seed, path=p)
        paths.append(p)
        p = out / f"{prefix}profile-fits.png"
        plot_profile_fits(ds, profile, seed=seed, path=p)
        paths.append(p)
    return paths
