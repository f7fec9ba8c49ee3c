"""granlog's figures: one figure helper and every figure of the package's commands.

matplotlib is an optional extra (``pip install 'granlog[plot]'``). It is imported
inside the functions that draw, never at import time; without it, :func:`figure` (the
one way a figure is made here) raises :class:`MissingPlotExtraError`, which names the
extra. Figures are :class:`matplotlib.figure.Figure` objects built directly (no pyplot,
no backend switching): they work headless and inside notebooks alike.

* :func:`figure`, :func:`save`: make a figure, write it as PNG;
* in the style of the paper: :func:`plot_profiles` (Fig. 1, density profiles at three
  times), :func:`plot_density` (Fig. 2, rho(t) since the origin on a log time axis with
  the fitted Eq. (1), and the residuals), :func:`plot_profile_fits` (Fig. 3, profiles
  of the particle phase with the fitted Eq. (13)) and :func:`plot_run` (all that apply
  to a run, written as PNG files; ``granlog plot``);
* law comparisons (:func:`granlog.compare_laws`, ``granlog compare``):
  :func:`plot_compare` (the data with every fitted law, and the residuals on a log time
  axis, one column per window) and :func:`plot_compare_profiles` (the same for the
  profile laws, over z).

The stress suite draws its figures with :func:`figure` and :func:`save` too
(:mod:`granlog.studies.stress.plots`).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Hashable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt
import xarray as xr

from .errors import MissingExtraError, SceneError
from .fit.core import FloatArray
from .fit.knight import fit_knight
from .fit.profile import fit_profile
from .initial import uniform_profile
from .outputs import check_folder, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "MissingPlotExtraError",
    "PathLike",
    "LAW_STYLE",
    "figure",
    "save",
    "preload",
    "margins",
    "initial_state",
    "plot_profiles",
    "plot_density",
    "plot_profile_fits",
    "plot_run",
    "plot_compare",
    "plot_compare_profiles",
    "plot_calibration",
]

#: A path a figure can be written to (None: do not write).
PathLike = str | os.PathLike[str]

#: Colour and label of each law in the comparison figures.
LAW_STYLE: dict[str, tuple[str, str]] = {
    "knight": ("C3", "Eq. (1) Knight"),
    "two_exp": ("C0", "two exponentials"),
    "power": ("C1", "power law"),
    "stretched": ("C2", "stretched exp."),
    "asymptotic": ("C4", "Eq. (30)"),
    "implicit": ("C5", "Eq. (28)"),
    "step": ("C3", "step Eq. (14)+(13)"),
    "fermi_dirac": ("C0", "Fermi-Dirac"),
}


class MissingPlotExtraError(MissingExtraError):
    """matplotlib is not installed: granlog's figures need the ``plot`` extra."""


# --------------------------------------------------------------------------- helpers
def figure(*, figsize: tuple[float, float],
           layout: Literal["constrained", "compressed", "tight"] | None = "constrained"
           ) -> Figure:
    """A new :class:`matplotlib.figure.Figure` (no pyplot), the one way figures are made.

    Parameters
    ----------
    figsize : (float, float)
        Width and height in inches.
    layout : {"constrained", "compressed", "tight"} or None
        matplotlib layout engine (default ``"constrained"``).

    Returns
    -------
    matplotlib.figure.Figure
        Add axes with ``fig.subplots(...)``.

    Raises
    ------
    MissingPlotExtraError
        matplotlib is not installed (``pip install 'granlog[plot]'``).
    """
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise MissingPlotExtraError(
            f"granlog's figures need matplotlib, which is not installed ({exc}): "
            "pip install 'granlog[plot]'") from exc
    return Figure(figsize=figsize, layout=layout)


#: zlib level of the PNG files written by :func:`save` (see there).
_PNG_COMPRESS_LEVEL = 3


def save(fig: Figure, path: PathLike | None, *, dpi: int = 120) -> Figure:
    """Write ``fig`` to ``path`` (PNG by the suffix) unless ``path`` is None.

    PNG files are written at zlib level 3 (Pillow's default is 6): the same pixels,
    about 30 % less time to encode, files 5-20 % larger.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path, optional
    dpi : int
        Resolution (120: the paper-style figures; the comparison and stress figures
        use 110).

    Returns
    -------
    matplotlib.figure.Figure
        ``fig``, for chaining.
    """
    if path is not None:
        kw: dict[str, Any] = {}
        if Path(os.fspath(path)).suffix.lower() in ("", ".png"):  # PNG (save_figure's default)
            kw["pil_kwargs"] = {"compress_level": _PNG_COMPRESS_LEVEL}
        save_figure(fig, path, dpi=dpi, **kw)  # atomically, by the output policy
    return fig


def preload() -> None:
    """Load matplotlib's Agg backend and fill its font and mathtext caches once.

    For a process about to fork workers that draw (the paper job): they start with
    matplotlib ready instead of each loading it.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = figure(figsize=(1.0, 1.0), layout=None)
    ax = fig.subplots()
    ax.set_ylabel(r"$\rho(t)$")
    ax.set_title("0.5", fontsize=10)
    ax.set_xlabel("t", fontsize=7)
    FigureCanvasAgg(fig).draw()


def margins(fig: Figure, *, left: float = 0.7, right: float = 0.15, bottom: float = 0.55,
            top: float = 0.35, wspace: float | None = None, hspace: float | None = None
            ) -> Figure:
    """Fixed margins in inches (for a figure made with ``layout=None``).

    The layout engines measure every tick label at every draw (for log and
    symmetric-log axes the dominant cost of a figure); fixed margins are computed
    once from the figure size.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    left, right, bottom, top : float
        Margins in inches.
    wspace, hspace : float, optional
        Space between panels in inches (default: matplotlib's).

    Returns
    -------
    matplotlib.figure.Figure
        ``fig``, for chaining.
    """
    w, h = fig.get_size_inches()
    kw: dict[str, float] = {"left": left / w, "right": 1.0 - right / w, "bottom": bottom / h,
                            "top": 1.0 - top / h}
    ncols, nrows = _grid_shape(fig)
    if wspace is not None:
        panel = (w - left - right - wspace * (ncols - 1)) / ncols
        kw["wspace"] = wspace / panel
    if hspace is not None:
        panel = (h - top - bottom - hspace * (nrows - 1)) / nrows
        kw["hspace"] = hspace / panel
    fig.subplots_adjust(**kw)
    return fig


def _grid_shape(fig: Figure) -> tuple[int, int]:
    """(columns, rows) of the grid of the figure's first axes (1, 1 without axes)."""
    for ax in fig.axes:
        spec = ax.get_subplotspec()
        if spec is not None:
            nrows, ncols = spec.get_gridspec().get_geometry()
            return ncols, nrows
    return 1, 1


_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def _power_label(v: float, pos: int | None = None) -> str:
    """``10⁻⁴``, ``2×10⁵``, ``−10³``, ``0``: a power of ten in plain text (no mathtext,
    whose parsing is a large part of a figure's cost)."""
    if v == 0 or not np.isfinite(v):
        return "0"
    sign = "−" if v < 0 else ""
    k = int(np.floor(np.log10(abs(v)) + 1e-9))
    m = abs(v) / 10.0**k
    mant = "" if abs(m - 1.0) < 1e-6 else f"{m:.3g}×"
    return f"{sign}{mant}10{str(k).translate(_SUPERSCRIPT)}"


@functools.cache
def _in_view_class() -> type[Any]:
    """The :class:`matplotlib.ticker.Locator` of :func:`_in_view` (made once, on first use:
    matplotlib is not imported with granlog)."""
    from matplotlib.ticker import Locator

    class InView(Locator):
        """The ticks of ``base`` inside the view interval (end points included).

        matplotlib makes a tick (two lines, a grid line, two labels: the larger part of
        a figure's cost) for every location its locator returns, then draws those in
        view; the default locators return one or more beyond each end.
        """

        def __init__(self, base: Any) -> None:
            self.base = base

        def set_axis(self, axis: Any) -> None:
            super().set_axis(axis)
            self.base.set_axis(axis)

        def __call__(self) -> Any:
            locs = np.asarray(self.base(), dtype=float)
            axis: Any = self.axis
            if axis is None or locs.size == 0:
                return locs
            tr = axis.get_transform()
            lo, hi = sorted(tr.transform(np.asarray(axis.get_view_interval(), float)))
            with np.errstate(invalid="ignore", divide="ignore"):
                at = tr.transform(locs)
            tol = 1e-10 * (hi - lo)  # matplotlib's own test of a tick in view
            return locs[(at >= lo - tol) & (at <= hi + tol)]

        def tick_values(self, vmin: float, vmax: float) -> Any:
            return self.base.tick_values(vmin, vmax)

        def nonsingular(self, v0: float, v1: float) -> tuple[float, float]:
            return self.base.nonsingular(v0, v1)

        def view_limits(self, vmin: float, vmax: float) -> tuple[float, float]:
            return self.base.view_limits(vmin, vmax)

    return InView


def _in_view(*axes: Any) -> None:
    """Restrict the major locator of each axis (``ax.xaxis``, ``ax.yaxis``) to its view.

    The drawn ticks are the same; the ticks beyond the ends are no longer made. The
    axis keeps treating the locator as its default one, so that a later change of
    scale replaces it as before.
    """
    cls = _in_view_class()
    for axis in axes:
        loc = axis.get_major_locator()
        if not isinstance(loc, cls):
            default = axis.isDefault_majloc
            axis.set_major_locator(cls(loc))
            axis.isDefault_majloc = default


def _log_x(ax: Any, lo: float, hi: float) -> None:
    """A log x axis with explicit ticks: decades (every second or third one over many
    decades), with 2 and 5 between as labelled ticks under 1.5 decades and as minor
    ticks under 4. Only the ticks in view are made (the x axes sharing this one get
    the same locators and scale)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter, NullLocator

    in_view = _in_view_class()
    ax.set_xscale("log")
    span = np.log10(hi / lo) if lo > 0 and hi > lo else np.inf
    if span < 1.5:
        ax.xaxis.set_major_locator(in_view(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0))))
        ax.xaxis.set_minor_locator(NullLocator())
    else:
        step = max(1, int(np.ceil(span / 7)))
        ax.xaxis.set_major_locator(in_view(LogLocator(base=10.0 ** step, subs=(1.0,))))
        ax.xaxis.set_minor_locator(in_view(LogLocator(base=10.0, subs=(2.0, 5.0)))
                                   if span < 4 else NullLocator())
    ax.xaxis.set_major_formatter(FuncFormatter(_power_label))
    ax.xaxis.set_minor_formatter(NullFormatter())


def _symlog_y(ax: Any, linthresh: float, values: npt.ArrayLike) -> None:
    """A symmetric-log y axis with ticks at 0 and +-10^k, at most three decades apart
    per side (no minor ticks: each tick of a symmetric-log axis is costly to lay out)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    ax.set_yscale("symlog", linthresh=linthresh)
    v = np.abs(np.asarray(values, dtype=float))
    v = v[np.isfinite(v)]
    top = float(v.max()) if v.size else 10.0 * linthresh
    k_lo = int(np.ceil(np.log10(linthresh)))
    k_hi = max(k_lo, int(np.floor(np.log10(max(top, linthresh)))))
    step = max(1, int(np.ceil((k_hi - k_lo + 1) / 3)))
    ks = list(range(k_hi, k_lo - 1, -step))[::-1]
    ticks = [0.0] + [s * 10.0 ** k for k in ks for s in (1.0, -1.0)]
    ax.yaxis.set_major_locator(FixedLocator(sorted(ticks)))
    ax.yaxis.set_major_formatter(FuncFormatter(_power_label))
    ax.yaxis.set_minor_locator(NullLocator())


def _seed_index(ds: xr.Dataset, seed: int | None) -> dict[str, int]:
    if "seed" not in ds.dims:
        return {}
    if seed is None:
        return {"seed": 0}
    return {"seed": int(np.flatnonzero(ds["seed"].values == seed)[0])}


def _seed_label(ds: xr.Dataset, seed: int | None) -> str:
    if "seed" not in ds.dims:
        return ""
    return f"seed {int(ds['seed'].values[_seed_index(ds, seed)['seed']])}"


def initial_state(ds: xr.Dataset, seed: int | None = None) -> np.ndarray | None:
    """The initial profile of a run (regenerated from its scene), or None.

    Only for ``initial = "uniform"`` runs that did not start from an archive: the
    profile is ``numpy.random.default_rng(seed).uniform(low, high, L)``.

    Parameters
    ----------
    ds : xarray.Dataset
        A run.
    seed : int, optional
        Seed label (default: the first seed of the run).

    Returns
    -------
    numpy.ndarray or None
        Shape (L,).
    """
    if ds.attrs.get("initial") != "uniform" or ds.attrs.get("start_from", "none") != "none":
        return None
    s = int(ds["seed"].values[_seed_index(ds, seed)["seed"]]) if "seed" in ds.dims else 0
    return uniform_profile(s, int(ds.sizes["z"]), float(ds.attrs["low"]),
                           float(ds.attrs["high"]))


# --------------------------------------------------------------------------- the paper's
def plot_profiles(ds: xr.Dataset, *, seed: int | None = None,
                  times: Sequence[float] | None = None, path: PathLike | None = None
                  ) -> Figure:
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
        raise SceneError("the run holds no profiles (run with profiles = true)")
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
    fig = figure(figsize=(4.0 * len(panels), 3.4), layout=None)
    axes = fig.subplots(1, len(panels), sharey=True, squeeze=False)[0]
    margins(fig, left=0.6, right=0.25, bottom=0.5, top=0.6, wspace=0.35)
    for k, (ax, (title, rho)) in enumerate(zip(axes, panels, strict=True)):
        ax.plot(z, rho, lw=0.6, color="k")
        ax.set_title(f"({chr(97 + k)}) {title}", fontsize=9, y=1.0)
        ax.set_xlabel("z")
        ax.set_xlim(0, z[-1] + 1)
        ax.set_ylim(-0.02, 1.05)
        _in_view(ax.xaxis)
    _in_view(axes[0].yaxis)  # shared by the three panels
    axes[0].set_ylabel(r"$\rho(z, t)$")
    fig.suptitle(f"density profiles, L = {ds.sizes['z']}, gamma = {ds.attrs.get('gamma')}, "
                 f"D = {ds.attrs.get('D')}, {_seed_label(ds, seed)}", fontsize=10)
    return save(fig, path)


def plot_density(ds: xr.Dataset, fits: xr.Dataset | None = None, *, seed: int | None = None,
                 path: PathLike | None = None, times: Sequence[float] | np.ndarray | None = None,
                 reference: Mapping[str, Any] | None = None) -> Figure:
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
    path : str or Path, optional
        Write the figure there (PNG).
    times : sequence of float, optional
        Output times drawn as points (default: all).
    reference : dict, optional
        Parameters of Eq. (1) drawn as a dashed reference curve (e.g. the paper's fit),
        with an optional ``"label"`` entry.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .fit.models import knight  # loads lmfit

    if fits is None:
        fits = fit_knight(ds)
    sel = _seed_index(ds, seed)
    d = ds if times is None else ds.sel(time=np.asarray(times, dtype=np.float64))
    t = d["time"].values
    pos = t > 0
    fig = figure(figsize=(6.0, 5.0), layout=None)
    ax, rax = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    margins(fig, left=1.0, right=0.15, bottom=0.5, top=0.35, hspace=0.1)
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
    _log_x(ax, float(tt.min()), float(tt.max()))  # and rax's: shared
    _in_view(ax.yaxis, rax.yaxis)
    ax.set_ylabel(r"$\rho(t)$")
    ax.legend(fontsize=6.5, loc="upper left")
    rax.set_xlabel("t since the origin" if "t_origin" in ds else "t")
    rax.set_ylabel("residual")
    ax.set_title(f"average density, L = {ds.sizes.get('z', ds.attrs.get('L'))}, gamma = "
                 f"{ds.attrs.get('gamma')}, D = {ds.attrs.get('D')}", fontsize=10, y=1.0)
    rax.set_title("", y=1.0)  # fixed title positions: no search for overlapping ticks
    return save(fig, path)


def plot_profile_fits(ds: xr.Dataset, fits: xr.Dataset | None = None, *,
                      seed: int | None = None,
                      times: Sequence[float] | np.ndarray | None = None,
                      path: PathLike | None = None,
                      reference: Mapping[float, Mapping[str, float]] | None = None) -> Figure:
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
        Seed to draw (default: the first).
    times : sequence of float, optional
        Times to draw (default: those of ``fits``).
    path : str or Path, optional
        Write the figure there (PNG).
    reference : dict, optional
        ``{time: {"rho_1": ..., "s": ..., "beta": ...}}`` drawn as dashed curves (e.g.
        the paper's fits), times as in the run's ``time`` coordinate.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .fit.models import profile_law  # loads lmfit

    if fits is None:
        if times is None:
            times = ds["time"].values[-2:]
        fits = fit_profile(ds, times=times)
    times = fits["time"].values if times is None else np.atleast_1d(times)
    sel = _seed_index(ds, seed)
    fig = figure(figsize=(6.0, 4.2), layout=None)
    ax = fig.subplots()
    margins(fig, left=0.8, right=0.15, bottom=0.5, top=0.35)
    t0 = float(ds["t_origin"].isel(sel)) if "t_origin" in ds else 0.0
    span = []
    one = ds[["rho", "interface"]].isel(sel)
    fits_one = fits.isel(sel) if "seed" in fits.dims else fits
    for k, t in enumerate(times):
        prof = one["rho"].sel(time=t).values
        b = int(one["interface"].sel(time=t))
        f = fits_one.sel(time=t)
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
    _in_view(ax.xaxis, ax.yaxis)
    ax.set_xlabel("z (open: sites left out of the fit)")
    ax.set_ylabel(r"$\rho_p(z, t)$")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(f"particle-phase profiles and Eq. (13), gamma = {ds.attrs.get('gamma')}, "
                 f"{_seed_label(ds, seed)}", fontsize=10, y=1.0)
    return save(fig, path)


def plot_run(ds: xr.Dataset, out_dir: PathLike, *, knight: xr.Dataset | None = None,
             profile: xr.Dataset | None = None, seed: int | None = None, prefix: str = ""
             ) -> list[Path]:
    """Write every figure that applies to a run: PNG files in ``out_dir``.

    Parameters
    ----------
    ds : xarray.Dataset
        A run.
    out_dir : str or Path
        Output folder (created).
    knight, profile : xarray.Dataset, optional
        Its Knight and profile fits (made here when not given).
    seed : int, optional
        Seed to draw (default: the first).
    prefix : str
        Prefix of the file names.

    Returns
    -------
    list of Path
        ``density.png`` (always), ``profiles.png`` and ``profile-fits.png`` (runs with
        profiles).
    """
    out = Path(out_dir)
    out = check_folder(out)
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


# --------------------------------------------------------------------------- comparisons
def _extra_index(res: xr.Dataset, seed: int) -> dict[str, int]:
    """Positions selecting one member of the non-fitted, non-seed dims (first of each)."""
    idx = {str(d): 0 for d in res["rms"].dims if d not in ("law", "window", "time", "seed")}
    if "seed" in res.dims:
        idx["seed"] = seed
    return idx


def _setting(res: xr.Dataset) -> str:
    return ", ".join(f"{k} = {res.attrs[f'source_{k}']}" for k in ("L", "gamma", "D")
                     if f"source_{k}" in res.attrs)


def _best_rms(rms: npt.ArrayLike) -> float:
    """The least over laws (first axis) of each law's median RMS over the rest (NaN
    skipped, as xarray's median and min do; NaN when no law has one)."""
    a = np.asarray(rms, dtype=float)
    a = a.reshape(a.shape[0], -1) if a.ndim else a.reshape(1, 1)
    ok = ~np.isnan(a)
    med = [float(np.median(row[k])) for row, k in zip(a, ok, strict=True) if k.any()]
    return min(med) if med else float("nan")


def plot_compare(res: xr.Dataset, ds: xr.Dataset, path: PathLike | None = None, *,
                 seed: int = 0, variable: str = "density") -> Figure:
    """Data with every fitted law, and the residuals on a log time axis.

    One column per fit window. Top: ``variable`` of seed number ``seed`` (position)
    and each law's fit over the window (dashed: the fit was flagged). Bottom: the
    residuals data - law of every seed (symmetric-log axis, linear within twice the
    best law's RMS, so that laws a thousand times apart stay readable).

    Parameters
    ----------
    res : xarray.Dataset
        A :func:`granlog.compare_laws` result of relaxation laws.
    ds : xarray.Dataset
        The run it was fitted to.
    path : str or Path, optional
        Write the figure there (PNG).
    seed : int
        Position of the seed drawn in the data panels.
    variable : str
        The fitted variable of ``ds``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.collections import LineCollection

    from .fit.registry import get_law

    nw = res.sizes.get("window", 1)
    fig = figure(figsize=(3.6 * nw + 0.6, 6.4), layout=None)
    axes = fig.subplots(2, nw, squeeze=False, sharex="col")
    margins(fig, left=0.75, right=0.12, bottom=0.5, top=0.55, wspace=0.55, hspace=0.1)
    y = ds[variable]
    t = ds["time"].values.astype(float)
    seeds = range(res.sizes["seed"]) if "seed" in res.dims else [None]
    extra: dict[Hashable, int] = {d: 0 for d in y.dims if d not in ("time", "seed")}
    # the data once, as numpy: (seed, time), or (1, time) without seeds
    y = y.isel(extra)
    ys_all = (y.transpose("seed", "time").values if "seed" in y.dims
              else y.values[np.newaxis, :]).astype(float)
    seed_label = f" (seed {int(ds['seed'][seed])})" if "seed" in y.dims else ""
    y_drawn = ys_all[seed if "seed" in y.dims else 0]
    # every law's end points, flags and RMS once, as numpy: (law, window[, seed], ...)
    var = "endpoint" if "endpoint" in res else "value"
    pick = {d: i for d, i in _extra_index(res, 0).items() if d != "seed"}
    r = res[[var, "success"]].isel(pick)
    if "window" not in r.dims:
        r = r.expand_dims("window")
    order = ["window", "seed"] if "seed" in r["success"].dims else ["window"]
    laws = [str(n) for n in res["law"].values]
    params = [str(p) for p in res["param"].values]
    has = res["has_param"].transpose("law", "param").values.astype(bool)
    ends = r[var].transpose("law", *order, "param").values
    oks = r["success"].transpose("law", *order).values.astype(bool)
    funcs = [get_law(law).model().func for law in laws]
    rms = res["rms"].transpose(*(["window"] if "window" in res["rms"].dims else []), "law", ...)
    rms_w = rms.values if "window" in rms.dims else np.broadcast_to(rms.values,
                                                                    (nw, *rms.shape))
    t_min, t_max = res["window_t_min"].values, res["window_t_max"].values
    titles = res["window_label"].values if "window_label" in res.coords else None
    for w in range(nw):
        top, bot = axes[0, w], axes[1, w]
        keep = (t >= t_min[w]) & (t <= t_max[w]) & (t > 0)
        tw = t[keep]
        top.plot(tw, y_drawn[keep], "k.", ms=3, label="data" + seed_label)
        resid: list[FloatArray] = []
        # the residuals of one (law, window): one artist per line style (solid: the fit
        # is not flagged), added once the window's curves are in (see below)
        groups: list[tuple[str, str, bool, list[FloatArray]]] = []
        for j, law in enumerate(laws):
            color, label = LAW_STYLE.get(law, (f"C{j}", law))
            names = [p for p, u in zip(params, has[j], strict=True) if u]
            vals = ends[j][..., has[j]]
            lines: dict[bool, list[FloatArray]] = {True: [], False: []}
            for s in seeds:
                at = (w,) if s is None else (w, s)
                ok = bool(oks[j][at])
                curve = funcs[j](tw, **{p: float(v) for p, v in zip(names, vals[at],
                                                                    strict=True)})
                if not np.all(np.isfinite(curve)):
                    continue
                resid.append(ys_all[0 if s is None else s, keep] - curve)
                lines[ok].append(np.column_stack((tw, resid[-1])))
                if s in (seed, None):
                    top.plot(tw, curve, color=color, lw=1.2, ls="-" if ok else "--",
                             label=label + ("" if ok else " (flagged)"))
            groups += [(color, label, ok, segs) for ok, segs in lines.items() if segs]
        if tw.size:
            _log_x(bot, float(tw.min()), float(tw.max()))  # the top axes share x
        # collections drawn as Line2D's are (projecting caps when solid, butt when
        # dashed); they take no part in autoscaling: x is the top's (same times), y is
        # set below
        for color, label, ok, segs in groups:
            bot.add_collection(LineCollection(
                segs, colors=color, linewidths=0.8, linestyles="-" if ok else "--",
                capstyle="projecting" if ok else "butt", joinstyle="round",
                label=label if ok else f"{label} (flagged)"), autolim=False)
        best = _best_rms(rms_w[w])
        lin = best if np.isfinite(best) else 1e-6
        linthresh = max(2.0 * lin, 1e-9)
        allres = np.concatenate(resid) if resid else np.zeros(0)
        _symlog_y(bot, linthresh, allres)
        bot.axhline(0.0, color="0.5", lw=0.5)
        if allres.size:  # the residuals' range and 5 % of it each side (linear margins)
            lo, hi = float(allres.min()), float(allres.max())
            pad = 0.05 * (hi - lo) if hi > lo else max(abs(hi), linthresh)
            bot.set_ylim(lo - pad, hi + pad)
        _in_view(top.yaxis)
        top.set_title(str(titles[w]) if titles is not None else "", fontsize=10,
                      y=1.0)  # fixed: no search for overlapping ticks
        bot.set_title("", y=1.0)
        bot.set_xlabel("t (since the origin)")
        if w == 0:
            top.set_ylabel(r"$\rho(t)$")
            bot.set_ylabel("data - law")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Which law? {_setting(res)}", fontsize=11)
    return save(fig, path, dpi=110)


def plot_compare_profiles(res: xr.Dataset, ds: xr.Dataset, path: PathLike | None = None, *,
                          seed: int = 0) -> Figure:
    """Profiles rho(z) with every fitted profile law, and the residuals, per time.

    Parameters
    ----------
    res : xarray.Dataset
        A :func:`granlog.compare_laws` result of profile laws.
    ds : xarray.Dataset
        The run (with profiles) it was fitted to.
    path : str or Path, optional
        Write the figure there (PNG).
    seed : int
        Position of the seed drawn.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .fit.compare import law_curve  # loads lmfit

    times = res["time"].values if "time" in res.dims else [None]
    fig = figure(figsize=(4.2 * len(times) + 0.6, 6.0))
    axes = fig.subplots(2, len(times), squeeze=False, sharex="col")
    z = ds["z"].values.astype(float)
    for i, tt in enumerate(times):
        top, bot = axes[0, i], axes[1, i]
        sel = {"seed": seed} if "seed" in ds["rho"].dims else {}
        prof = ds["rho"].isel(sel).sel(time=tt).values if tt is not None else \
            ds["rho"].isel(sel).values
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
    setting = _setting(res)
    fig.suptitle(f"Profile laws, {setting}, seed {int(ds['seed'][seed])}"
                 if "seed" in ds.dims else f"Profile laws, {setting}", fontsize=11)
    return save(fig, path, dpi=110)


def plot_calibration(cal: xr.Dataset, path: PathLike | None = None) -> Figure:
    """A calibration (:func:`granlog.calibrate`): the data and the calibrated model on a
    log time axis, and the residuals (data - best fit, in units of sigma when given).

    Parameters
    ----------
    cal : xarray.Dataset
        A calibration result (or its archive reopened).
    path : str or Path, optional
        Write the figure there (PNG).
    """
    t = cal["time"].values
    pos = t > 0
    fig = figure(figsize=(6.0, 5.0))
    ax, rax = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    y = cal["data"].values
    if "sigma" in cal:
        ax.errorbar(t[pos], y[pos], yerr=cal["sigma"].values[pos], fmt="o", ms=3,
                    mfc="none", color="k", lw=0.6, label="data")
    else:
        ax.plot(t[pos], y[pos], "o", ms=3, mfc="none", color="k", label="data")
    values = ", ".join(f"{p} = {v:.5g}" for p, v in zip(cal["param"].values,
                                                        cal["value"].values, strict=True))
    ok = bool(cal["success"])
    best = cal["best_fit"].values
    if np.all(np.isfinite(best)):
        ax.plot(t[pos], best[pos], "-", color="C3" if ok else "C1", lw=1.2,
                label=f"model ({cal.attrs.get('solver')}): {values}")
        res = cal["residual"].values / (cal["sigma"].values if "sigma" in cal else 1.0)
        rax.plot(t[pos], res[pos], "o", ms=2.5, color="C3" if ok else "C1")
    if not ok:
        ax.text(0.02, 0.04, f"not a success: {cal['message'].item()}"[:160],
                transform=ax.transAxes, fontsize=6.5, color="C1", wrap=True)
    rax.axhline(0.0, color="0.5", lw=0.5)
    ax.set_xscale("log")
    ax.set_ylabel("density")
    ax.legend(fontsize=6.5, loc="upper left")
    rax.set_xlabel("observed time")
    rax.set_ylabel("residual / sigma" if "sigma" in cal else "residual")
    ax.set_title(f"calibration of {', '.join(map(str, cal['param'].values))}", fontsize=10)
    return save(fig, path)
