"""Model selection between the Knight law and its rivals: :func:`compare_laws`.

Every law of :mod:`granlog.fit.registry` (Eq. (1) and the competitors of
:mod:`granlog.fit.laws`) is fitted per seed (and per index of any other dimension)
with the generic core :func:`granlog.fit.core.fit_along` (``xarray.apply_ufunc`` with
``dask="parallelized"``), over one or several fit windows, and ranked per fit by an
information criterion.

Information criteria
--------------------
With ``n`` points, residual sum of squares ``RSS`` and ``k`` estimated parameters,
``AIC = n ln(RSS/n) + 2k`` and ``BIC = n ln(RSS/n) + k ln n`` (Gaussian likelihood of
equal, unknown variance; lmfit's definitions). ``k`` counts the varying parameters of
the fit plus any read from the data (:data:`granlog.fit.laws.EXTRA_PARAMETERS`, none at
present: the step profile's interface is fitted); Eq. (30)'s gamma is the run's known
constant and is not counted. The densities of a run are deterministic: the residuals
are the law's systematic misfit, not noise, so a difference ``dAIC`` is best read as
``n ln(RSS_1/RSS_2)``, i.e. a ratio of residual RMS ``exp(dAIC / (2n))`` (the
``rms`` variable gives the RMS itself). AIC and BIC compare laws on the same points
only: compare within a window, never across windows.

Which fits are ranked
---------------------
Every fit whose chi-square is finite is ranked, also those flagged ``success =
False`` by the core: a fit that did not converge (its ``value`` is NaN, data contract)
or whose parameters the window does not identify (``identified = False``: a standard
error above the value, a correlation above 0.9999 in magnitude, a parameter on its
bound; its ``value`` is lmfit's, kept). Their AIC is that of the point where the
optimiser stopped (``endpoint``), an upper bound of the law's best. A flagged law that
wins, wins; a flagged law that loses loses by at most its ``delta_aic``. ``message``
says why each fit was flagged; the ensemble verdict counts the flagged fits per law
(``n_flagged``).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any, TypeAlias, cast

import numpy as np
import numpy.typing as npt
import xarray as xr

from ..cf import COORD_META
from ..errors import SceneError
from ..processes import compute_on_processes
from ..provenance import check_consistent
from .attrs import fit_globals
from .core import Errors, FloatArray, Refine, Separable, fit_along, refine_separable
from .laws import (
    EXTRA_PARAMETERS,
    KNIGHT_SEPARABLE,
    RESTARTS,
    AsymptoticModel,
    ImplicitAsymptoticModel,
    RestartsMixin,
    asymptotic,
    asymptotic_implicit,
)
from .models import KnightModel
from .ranking import Table, computed, criteria, endpoints, stack_laws, stack_windows, verdict
from .registry import get_law

__all__ = [
    "compare_laws",
    "compare_windows",
    "compare_tasks",
    "CompareTasks",
    "law_curve",
    "RELAXATION_LAWS",
    "PROFILE_LAWS",
    "DEFAULT_WINDOWS",
]

#: Relaxation laws compared by default (registry names).
RELAXATION_LAWS = ("knight", "two_exp", "power", "stretched", "asymptotic", "implicit")
#: Laws whose gamma is the run's (fixed by default).
GAMMA_LAWS = {"asymptotic": AsymptoticModel, "implicit": ImplicitAsymptoticModel}
#: Profile laws compared by default.
PROFILE_LAWS = ("step", "fermi_dirac")
#: Default fit windows: the last 1, 2, 4 and 6 decades of the run's time.
DEFAULT_WINDOWS = (1, 2, 4, 6)

#: One fit window: a number of decades, or (t_min, t_max) with None for an open side.
Window: TypeAlias = "float | tuple[float | None, float | None]"


class RestartedKnightModel(RestartsMixin, KnightModel):
    """Eq. (1) with the same restarts as its rivals (:class:`~granlog.fit.laws.RestartsMixin`).

    :func:`granlog.fit_knight` makes one fit from the guess; the comparison gives every
    law the same optimiser, restarts included, so that no law loses by its optimiser:
    like the rivals that are linear in some parameters, Eq. (1) is first solved by
    variable projection (:meth:`separable`, :func:`granlog.fit.core.refine_separable`).
    """

    @staticmethod
    def separable() -> Separable:
        """Eq. (1) as a :class:`~granlog.fit.core.Separable` (rho_inf, delta_rho_inf linear)."""
        return KNIGHT_SEPARABLE


def _model(name: str, *, gamma: float | None = None, free_gamma: bool = False,
           threshold: float | None = 1e-6, restarts: int = RESTARTS) -> Any:
    """A fresh lmfit Model for law ``name`` with the comparison's settings."""
    if name == "knight":
        m = RestartedKnightModel(nan_policy="omit")
    elif name in GAMMA_LAWS:
        m = GAMMA_LAWS[name](gamma=1.0 if gamma is None else gamma, free_gamma=free_gamma)
    elif name == "step":
        m = get_law(name).make_model()
        m.threshold = 1e-6 if threshold is None else float(threshold)
    else:
        m = get_law(name).make_model()
    if isinstance(m, RestartsMixin):
        m.restarts = int(restarts)
    return m


def _n_varying(model: Any) -> int:
    return sum(1 for p in model.make_params().values() if p.vary and p.expr is None)


# ----------------------------------------------------------------------------- windows
def compare_windows(time: npt.ArrayLike, window: Window | Sequence[Window] | None = None
                    ) -> list[dict[str, Any]]:
    """The fit windows of :func:`compare_laws` as a list of dicts.

    Parameters
    ----------
    time : array_like
        The run's output times (since the origin).
    window : None, number, (t_min, t_max) or a list of these
        ``None``: :data:`DEFAULT_WINDOWS`. A number ``k``: the last ``k`` decades,
        ``[t_end 10^-k, t_end]`` with ``t_end`` the last output time (t = 0 is on no
        decade: pass ``(0, None)`` to include the origin). A pair: ``[t_min, t_max]``
        inclusive, ``None`` for an open side.

    Returns
    -------
    list of dict
        ``label``, ``t_min``, ``t_max`` (requested, NaN when open), ``decades``
        (log10(t_max/t_min) of the requested window, NaN if undefined).
    """
    t_end = float(np.nanmax(np.asarray(time, dtype=float)))
    windows: list[Any]
    if window is None:
        windows = list(DEFAULT_WINDOWS)
    elif isinstance(window, int | float | np.integer | np.floating) or (
        isinstance(window, tuple) and len(window) == 2
        and not isinstance(window[0], tuple | list)
    ):
        windows = [window]
    else:
        windows = list(window)
    out = []
    for w in windows:
        if isinstance(w, int | float | np.integer | np.floating):
            k = float(w)
            if not k > 0:
                raise SceneError(f"window = {w!r}: a number of decades must be > 0")
            lo, hi = t_end * 10.0 ** (-k), t_end
            label = f"last {k:g} decade{'s' if k != 1 else ''}"
        else:
            try:
                lo_, hi_ = w
            except (TypeError, ValueError):
                raise SceneError(f"window = {w!r}: expected a number of decades or "
                                 "(t_min, t_max)") from None
            lo = -np.inf if lo_ is None else float(lo_)
            hi = np.inf if hi_ is None else float(hi_)
            if not lo < hi:
                raise SceneError(f"window = {w!r}: need t_min < t_max")
            label = f"t in [{lo:g}, {hi:g}]"
        dec = math.log10(min(hi, t_end) / lo) if lo > 0 else float("nan")
        out.append({"label": label, "t_min": lo, "t_max": hi, "decades": dec})
    return out


# --------------------------------------------------------------------------- fitting
def _gamma_of(ds: xr.Dataset, y: xr.DataArray) -> float | xr.DataArray:
    """The run's gamma: a coordinate of ``y`` (sweeps) or the ``gamma`` attribute."""
    if "gamma" in y.coords:
        return y["gamma"]
    if "gamma" in ds.attrs:
        return float(ds.attrs["gamma"])
    raise SceneError("the dataset records no gamma (attribute or coordinate) for Eq. (30); "
                     "pass asymptotic_gamma='free' or a number")


def _fit(y: xr.DataArray, name: str, *, dim: str, mask: xr.DataArray,
         gamma: float | xr.DataArray | None, free_gamma: bool, threshold: float | None,
         restarts: int, fit_kws: Mapping[str, Any] | None, errors: Errors,
         refine: Refine | None = refine_separable) -> tuple[xr.Dataset, int]:
    """fit_along for one law; Eq. (30) once per distinct gamma of a sweep.

    With ``refine`` (default :func:`~granlog.fit.core.refine_separable`), laws with a
    separable form (``separable()``: Eq. (1), the rivals with a final density, and
    Eq. (30)/(28) without linear parameters) start lmfit from the variable-projection
    solution; the others, or all with ``refine = None``, from their guess.
    """
    def along(data: xr.DataArray, model: Any) -> xr.Dataset:
        return fit_along(data, model, dim=dim, mask=mask, fit_kws=fit_kws, errors=errors,
                         refine=refine, endpoint=True)

    if name not in GAMMA_LAWS or not isinstance(gamma, xr.DataArray):
        one = None if isinstance(gamma, xr.DataArray) else gamma  # only Eq. (28)/(30) use it
        model = _model(name, gamma=one, free_gamma=free_gamma, threshold=threshold,
                       restarts=restarts)
        return along(y, model), _n_varying(model)
    out: xr.Dataset | None = None
    for g in np.unique(np.asarray(gamma.values, dtype=float)):
        model = _model(name, gamma=float(g), free_gamma=free_gamma, restarts=restarts)
        here = gamma == g
        part = along(y.where(here), model)
        out = part if out is None else xr.where(here, part, out)
    assert out is not None  # a DataArray gamma has at least one value
    for v in ("message", "report"):
        if out[v].dtype != object:  # (setting a variable realigns the whole dataset)
            out[v] = out[v].astype(object)
    return out, _n_varying(model)


#: One group of fits: ``call() -> (fits, number of varying parameters)``.
Call: TypeAlias = "Callable[[], tuple[xr.Dataset, int]]"
#: Stacks the results of the calls: ``inner(results) -> (dataset, window attributes)``.
Inner: TypeAlias = "Callable[[Sequence[tuple[xr.Dataset, int]]], tuple[Table, dict[str, str]]]"


def _fit_all(calls: Sequence[Call], workers: int) -> list[tuple[xr.Dataset, int]]:
    """Run the fits of every (law, window) group, in-process or on ``workers`` processes.

    With ``workers > 1`` each group is one task of :func:`dask.compute` with dask's
    processes scheduler (:func:`granlog.processes.compute_on_processes`: forked workers
    on Linux, started in milliseconds with granlog already imported, Ctrl-C left to
    this process). Every group runs the same function either way:
    the numbers are identical, only the wall time changes.
    """
    if workers <= 1 or len(calls) <= 1:
        return [call() for call in calls]
    from dask import delayed  # keeps ``import granlog.fit`` light

    return compute_on_processes([delayed(call, pure=False)() for call in calls], workers)


def _nparams(laws: Sequence[str], nvary: Mapping[str, int]) -> npt.NDArray[np.int64]:
    """k of every law: its varying parameters plus those read from the data."""
    return np.array([nvary[n] + EXTRA_PARAMETERS.get(n, 0) for n in laws], dtype=np.int64)


def _pick(v: xr.Variable, sel: Mapping[Hashable, int]) -> npt.NDArray[Any]:
    """``v.isel(sel)`` as an array (on the remaining dims, in ``v``'s order)."""
    return np.asarray(v.data)[tuple(sel.get(d, slice(None)) for d in v.dims)]


def verdict_text(out: xr.Dataset, crit: str = "aic") -> str:
    """One line per window (and per index of other ensemble-level dims): who wins, by how much.

    Example: ``last 2 decades: knight wins 4/4 seeds; runner-up power by median dAIC
    = 312 (RMS x 12.1)``.
    """
    v = out.variables
    lines = []
    wins = v[f"wins_{crit}"]
    laws = v["law"].values
    group_dims = [d for d in wins.dims if d != "law"]
    labels = {d: v["window_label"].values if d == "window" else
              v[d].values if d in v else np.arange(out.sizes[d]) for d in group_dims}
    med = v.get(f"delta_{crit}_median")
    rms = v["rms"]
    lax = [d for d in rms.dims if d not in group_dims].index("law")
    for idx in np.ndindex(*[wins.sizes[d] for d in group_dims]):
        sel = dict(zip(group_dims, idx, strict=True))
        w = _pick(wins, sel)
        n = int(_pick(v["n_fits"], sel).max())
        order = np.argsort(-w, kind="stable")
        top = str(laws[order[0]])
        head = ", ".join(f"{k}={labels[k][i]}" if k != "window" else str(labels[k][i])
                         for k, i in sel.items())
        if int(w[order[0]]) == 0:
            lines.append(f"{head}: no law ranked (no fit with a finite chi-square; see "
                         "message)")
            continue
        text = f"{head}: {top} wins {int(w[order[0]])}/{n}"
        if med is not None:
            m = _pick(med, sel)
            rest = [i for i in range(len(laws)) if laws[i] != top and not np.isnan(m[i])]
            if rest:
                j = rest[int(np.argmin(m[rest]))]
                ru = str(laws[j])
                dv = float(m[j])
                r = _pick(rms, sel)
                with np.errstate(divide="ignore", invalid="ignore"), \
                        warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    ratio = np.nanmedian(np.take(r, j, axis=lax)
                                         / np.take(r, int(order[0]), axis=lax))
                text += (f"; runner-up {ru}, median d{crit.upper()} = {dv:.3g} "
                         f"(median RMS ratio {float(ratio):.3g})")
        flagged = _pick(v["n_flagged"], sel)
        fl = [f"{law}:{int(k)}" for law, k in zip(laws, flagged, strict=True) if k]
        if fl:
            text += f"; flagged fits {', '.join(fl)}"
        lines.append(text)
    return "\n".join(lines)


def _theory(ds: xr.Dataset, y: xr.DataArray
            ) -> tuple[dict[str, xr.DataArray], float | xr.DataArray] | None:
    """Eq. (28)-(30)'s own constants per seed: c = D e^{1/gamma} / B, d from rho(0)."""
    if "mass" not in ds or "D" not in ds.attrs:
        return None
    gamma = _gamma_of(ds, y)
    D = ds["D"] if "D" in ds.coords else float(ds.attrs["D"])
    B = ds["mass"]
    rho0 = y.sel(time=0.0) if 0.0 in y["time"].values else None
    c = cast(xr.DataArray, D * np.exp(1.0 / gamma) / B)
    out: dict[str, xr.DataArray] = {"c_theory": c}
    if rho0 is not None:
        e = 1.0 - rho0
        out["d_theory"] = gamma * e**2 * np.exp(1.0 / (gamma * e))
    return out, gamma


# ------------------------------------------------------------------------- public API
def compare_laws(ds: xr.Dataset, laws: str | Sequence[str] | None = None,
                 window: Window | Sequence[Window] | None = None, *,
                 times: npt.ArrayLike | None = None, variable: str | None = None,
                 asymptotic_gamma: str | float = "run", restarts: int = RESTARTS,
                 fit_kws: Mapping[str, Any] | None = None, errors: Errors = "coerce",
                 ensemble_dim: str = "seed", projection: bool = True,
                 workers: int = 1) -> xr.Dataset:
    """Fit competing laws to a run and rank them: which law describes the data best?

    Relaxation laws are fitted to ``density(time)`` over each fit window; profile
    laws to ``rho(z)`` over the whole column at each of ``times``. Every fit goes
    through :func:`granlog.fit.core.fit_along` (per seed and per index of any other
    dimension, with Dask when ``ds`` is chunked).

    Parameters
    ----------
    ds : xarray.Dataset
        A run (``granlog.run`` or ``open_archive``). With ``origin = "gap"`` its
        ``time`` counts from each seed's origin (the paper's t = 0).
    laws : sequence of str, optional
        Registry names. Default: all relaxation laws :data:`RELAXATION_LAWS`
        (``knight`` Eq. (1), ``two_exp``, ``power``, ``stretched``, ``asymptotic``
        Eq. (30)); or profile laws (``step`` Eq. (14)+(13), ``fermi_dirac``). One kind
        per call.
    window : None, number, (t_min, t_max) or list
        Fit windows of the relaxation laws (see :func:`compare_windows`); default the
        last 1, 2, 4 and 6 decades.
    times : sequence of float, optional
        Profile laws: output times at which to compare (default: the last).
    variable : str, optional
        Variable fitted (default ``density`` or ``rho``).
    asymptotic_gamma : {"run", "free"} or float
        Eq. (30)'s gamma: fixed at the run's value (default; the law then has its two
        constants c and d), free (three constants), or fixed at a number.
    restarts : int
        Restarts of an unconverged fit (every law gets the same; see
        :class:`~granlog.fit.laws.RestartsMixin`).
    fit_kws : dict, optional
        Extra keywords for ``lmfit.Model.fit``.
    errors : {"coerce", "raise"}
        Failed fits are data (default) or raise :class:`~granlog.fit.FitError`.
    ensemble_dim : str
        Dimension over which the verdict counts wins (default ``seed``).
    projection : bool
        Start the fits of the laws that are linear in some parameters (Eq. (1) and
        the rivals with a final density) from their variable-projection solution, and
        Eq. (30)/(28) from a fit in logarithmic coordinates with their analytic
        Jacobian (:func:`granlog.fit.core.refine_separable`; default), or from their guess alone
        (``False``: lmfit only, as granlog 0.1 did; slower, same criteria). See
        docs/fitting.md.
    workers : int
        Processes for the fits of an in-memory ``ds`` (default 1: in this process).
        With ``workers > 1`` each (law, window) group of fits is a task of dask's
        processes scheduler (forked workers on Linux); the numbers are identical. It
        pays when the fits take seconds (the paper job); a chunked ``ds`` is fitted
        by its own Dask graph instead.

    Returns
    -------
    xarray.Dataset
        ``granlog_kind = "compare"``. Dims ``window`` (relaxation) or ``time``
        (profiles), ``law``, the run's other dims (``seed``, sweep dims), ``param``
        (union of the laws' parameters; ``has_param(law, param)`` says which belong to
        which law), ``param2``. Per fit: ``value``, ``stderr``, ``init_value``,
        ``correl``, ``chisqr``, ``redchi``, ``ndata``, ``nfev``, ``success``,
        ``identified``, ``message``, ``report``, ``aic``, ``bic``, ``rms``, ``delta_aic``,
        ``delta_bic``, ``t_first``/``t_last`` (or ``z_first``/``z_last``); per
        window and seed ``best_aic``, ``best_bic``, ``margin_aic``, ``margin_bic``;
        the ensemble verdict ``wins_aic``, ``wins_bic``, ``delta_aic_median``
        (/min/max), ``n_flagged``, ``n_fits`` per law; ``nparams(law)``. Attributes:
        the windows (``fit_windows``), the verdict text (``verdict_aic``,
        ``verdict_bic``), the laws' expressions. Computed (not lazy): the verdict
        needs the numbers.
    """
    tasks = compare_tasks(ds, laws, window, times=times, variable=variable,
                          asymptotic_gamma=asymptotic_gamma, restarts=restarts,
                          fit_kws=fit_kws, errors=errors, ensemble_dim=ensemble_dim,
                          projection=projection, workers=workers)
    return tasks.finish(_fit_all(tasks.calls, tasks.workers))


@dataclass(frozen=True)
class CompareTasks:
    """The fits of :func:`compare_laws` as independent tasks, and how to finish.

    ``finish([call() for call in calls])`` is ``compare_laws(...)`` (the same numbers
    whichever process runs each call); ``calls`` are picklable, one per (law, window)
    group (per law for profile laws), for a graph of one's own (e.g. dask's processes
    scheduler next to other work). ``labels`` name the groups (``"knight, last 1
    decade"``), ``workers`` is the ``workers`` asked for.
    """

    calls: list[Call]
    finish: Callable[[Sequence[tuple[xr.Dataset, int]]], xr.Dataset]
    workers: int = 1
    labels: list[str] = field(default_factory=list)


def compare_tasks(ds: xr.Dataset, laws: str | Sequence[str] | None = None,
                 window: Window | Sequence[Window] | None = None, *,
                 times: npt.ArrayLike | None = None, variable: str | None = None,
                 asymptotic_gamma: str | float = "run", restarts: int = RESTARTS,
                 fit_kws: Mapping[str, Any] | None = None, errors: Errors = "coerce",
                 ensemble_dim: str = "seed", projection: bool = True,
                 workers: int = 1) -> CompareTasks:
    """:func:`compare_laws` as tasks: its fits, one per group, and the ranking step.

    The parameters are those of :func:`compare_laws`, checked here before any fit.

    Returns
    -------
    CompareTasks
        ``calls`` (one per (law, window) group, or per law for profile laws) and
        ``finish``, which ranks their results into the :func:`compare_laws` dataset.
    """

    check_consistent(ds, "the run")  # e.g. runs concatenated with xr.open_mfdataset
    laws = list(RELAXATION_LAWS if laws is None else ([laws] if isinstance(laws, str)
                                                       else laws))
    if not laws:
        raise SceneError("laws: give at least one law")
    kinds = {get_law(n).kind for n in laws}
    if len(kinds) > 1:
        raise SceneError(f"laws {laws}: mix relaxation and profile laws; compare one kind "
                         "per call")
    kind = kinds.pop()
    if errors not in ("coerce", "raise"):
        raise SceneError(f"errors = {errors!r}: allowed 'coerce' or 'raise'")
    variable = variable or get_law(laws[0]).variable
    if variable not in ds:
        hint = " (run the scene with profiles = true)" if variable == "rho" else ""
        raise SceneError(f"the dataset has no variable {variable!r} to fit{hint}")
    if isinstance(workers, bool) or not isinstance(workers, int | np.integer) or workers < 1:
        raise SceneError(f"workers = {workers!r}: need an integer >= 1")
    y = ds[variable]
    if y.chunks is not None:
        workers = 1  # a chunked run is fitted by its own Dask graph
    refine = refine_separable if projection else None
    if kind == "relaxation":
        calls, inner = _compare_relaxation(ds, y, laws, window, asymptotic_gamma, restarts,
                                           fit_kws, errors, refine)
    else:
        calls, inner = _compare_profiles(ds, y, laws, times, restarts, fit_kws, errors, refine)
    if kind == "relaxation":
        labels = [f"{n}, {w['label']}" for w in compare_windows(ds["time"].values, window)
                  for n in laws]
    else:
        labels = list(laws)
    return CompareTasks(calls, partial(_compare_result, inner=inner, ds=ds, kind=kind,
                                       variable=variable, laws=laws, projection=projection,
                                       ensemble_dim=ensemble_dim), int(workers), labels)


def _compare_result(results: Sequence[tuple[xr.Dataset, int]], *,
                    inner: Inner,
                    ds: xr.Dataset, kind: str, variable: str, laws: Sequence[str],
                    projection: bool, ensemble_dim: str) -> xr.Dataset:
    """The comparison from the fits of every group (see :class:`CompareTasks`)."""
    table, wattrs = inner(results)
    criteria(table)
    verdict(table, ensemble_dim)
    endpoints(table)
    for name, (long_name, units) in COORD_META.items():
        if name in table.coords:
            table.variables[name].attrs.setdefault("long_name", long_name)
            if units:
                table.variables[name].attrs.setdefault("units", units)
    res = table.dataset()
    attrs = {
        "compare_kind": kind,
        "variable": variable,
        "laws": " ".join(laws),
        "criteria": "AIC = n ln(RSS/n) + 2k, BIC = n ln(RSS/n) + k ln n; unweighted "
                    "least squares (lmfit leastsq with restarts); fits with finite RSS are "
                    "ranked, flagged ones included (see message)",
        "projection": ("separable laws started from their variable-projection solution"
                       if projection else "every law started from its guess"),
        "ensemble_dim": ensemble_dim,
    }
    for n in laws:
        law = get_law(n)
        attrs[f"law_{n}"] = f"{law.equation}: {law.expression}"
    attrs.update(wattrs)
    glob = fit_globals("compare", ds, f"compare {kind} laws {' '.join(laws)}")
    attrs = {**glob, **attrs}
    for key in ("L", "gamma", "D", "mobility", "origin", "gap_threshold", "solver"):
        if key in ds.attrs:
            attrs[f"source_{key}"] = ds.attrs[key]
    res.attrs = attrs
    res.attrs["verdict_aic"] = verdict_text(res, "aic")
    res.attrs["verdict_bic"] = verdict_text(res, "bic")
    return res


def _compare_relaxation(ds: xr.Dataset, y: xr.DataArray, laws: Sequence[str],
                        window: Window | Sequence[Window] | None,
                        asymptotic_gamma: str | float, restarts: int,
                        fit_kws: Mapping[str, Any] | None, errors: Errors,
                        refine: Refine | None) -> tuple[list[Call], Inner]:
    """The fit groups of the relaxation laws and the step that stacks their results."""
    if "time" not in y.dims:
        raise SceneError(f"variable {y.name!r} has no 'time' dimension (dims {y.dims})")
    time = ds["time"].values.astype(float)
    wins = compare_windows(time, window)
    needs = any(n in GAMMA_LAWS for n in laws)
    if asymptotic_gamma == "run":
        gamma, free = (_gamma_of(ds, y) if needs else None), False
    elif asymptotic_gamma == "free":
        gamma = _gamma_of(ds, y) if ("gamma" in ds.attrs or "gamma" in y.coords) else 1.0
        free = True
    else:
        gamma, free = float(asymptotic_gamma), False
    calls: list[Call] = []
    for w in wins:
        keep = (time >= w["t_min"]) & (time <= w["t_max"])
        mask = ds["time"].copy(data=keep)
        for name in laws:
            calls.append(partial(_fit, y, name, dim="time", mask=mask, gamma=gamma,
                                 free_gamma=free, threshold=None, restarts=restarts,
                                 fit_kws=fit_kws, errors=errors, refine=refine))
    return calls, partial(_relaxation_result, ds=ds, y=y, laws=laws, wins=wins, needs=needs,
                          gamma=gamma, free=free, asymptotic_gamma=asymptotic_gamma)


def _relaxation_result(results: Sequence[tuple[xr.Dataset, int]], *, ds: xr.Dataset,
                       y: xr.DataArray, laws: Sequence[str], wins: list[dict[str, Any]],
                       needs: bool, gamma: float | xr.DataArray | None, free: bool,
                       asymptotic_gamma: str | float) -> tuple[Table, dict[str, str]]:
    """Stack the relaxation fits (in the order of the calls) per window, add the theory."""
    extras: dict[str, xr.DataArray] = {}
    th = _theory(ds, y) if needs else None
    if th is not None:
        consts, g = th
        for key, const in consts.items():
            extras[key] = const.drop_vars("time", errors="ignore")
        if "d_theory" in consts:
            sels = [(ds["time"] >= w["t_min"]) & (ds["time"] <= w["t_max"]) for w in wins]
            rms = []
            for func in (asymptotic, asymptotic_implicit):
                curve = xr.apply_ufunc(func, ds["time"], consts["c_theory"],
                                       consts["d_theory"], g, dask="parallelized",
                                       output_dtypes=[np.float64])
                sq = (y - curve) ** 2
                rms.append(xr.concat([np.sqrt(sq.where(sel).mean("time")) for sel in sels],
                                     dim="window"))
            extras["rms_theory"] = xr.concat(rms, dim="theory").assign_coords(
                window=np.arange(len(wins)), theory=["asymptotic", "implicit"]
            ).drop_vars("time", errors="ignore")
    # one Dask graph for a chunked run: every law, window and chunk in parallel
    done = iter(computed([f for f, _ in results] + list(extras.values())))
    fits = [next(done) for _ in results]
    extras = {k: next(done) for k in extras}
    nvary = [nv for _, nv in results]
    rename = {"x_first": "t_first", "x_last": "t_last"}
    n = len(laws)
    per_window = [stack_laws(fits[i * n:(i + 1) * n], laws,
                             _nparams(laws, dict(zip(laws, nvary[i * n:(i + 1) * n],
                                                     strict=True))), rename)
                  for i in range(len(wins))]
    res = stack_windows(per_window, {
        "window": np.arange(len(wins)),
        "window_label": [w["label"] for w in wins],
        "window_t_min": [w["t_min"] for w in wins],
        "window_t_max": [w["t_max"] for w in wins],
        "window_decades": [w["decades"] for w in wins],
    })
    res.variables["t_first"].attrs.update(long_name="first time fitted", units="1")
    res.variables["t_last"].attrs.update(long_name="last time fitted", units="1")
    for key in ("c_theory", "d_theory"):
        if key in extras:
            res.put_array(key, extras[key])
            res.variables[key].attrs.update(
                long_name=f"the theory's {key[0]} of Eq. (28)/(30) "
                          "(c = D e^(1/gamma)/B, d from rho(t=0))", units="1")
    if "rms_theory" in extras:
        res.put_array("rms_theory", extras["rms_theory"])
        res.variables["rms_theory"].attrs.update(
            long_name="residual RMS of Eq. (30) (asymptotic) and Eq. (28) (implicit) "
                      "with the theory's c and d, no fit", units="1")
    wattrs = {
        "fit_windows": "; ".join(
            f"{w['label']}: {w['t_min']:g} <= t <= {w['t_max']:g}" for w in wins),
        "asymptotic_gamma": ("free" if free else
                             "fixed at the run's gamma" if asymptotic_gamma == "run"
                             else f"fixed at {gamma:g}"),
        "time_axis": "time since the origin (origin = gap: the paper's t = 0)",
    }
    return res, wattrs


def _compare_profiles(ds: xr.Dataset, y: xr.DataArray, laws: Sequence[str],
                      times: npt.ArrayLike | None, restarts: int,
                      fit_kws: Mapping[str, Any] | None, errors: Errors,
                      refine: Refine | None) -> tuple[list[Call], Inner]:
    """The fit groups of the profile laws and the step that stacks their results."""
    from .profile import select_times

    if "z" not in y.dims:
        raise SceneError(f"variable {y.name!r} has no 'z' dimension (dims {y.dims})")
    if times is None:
        times = [float(ds["time"].values[-1])]
    sub = select_times(ds, times)
    yy = sub[y.name]
    mask = sub["z"] >= 1
    thr = float(ds.attrs.get("interface_threshold", 1e-6))
    calls: list[Call] = [partial(_fit, yy, name, dim="z", mask=mask, gamma=None, free_gamma=False,
                     threshold=thr, restarts=restarts, fit_kws=fit_kws, errors=errors,
                     refine=refine) for name in laws]
    return calls, partial(_profiles_result, ds=ds, sub=sub, laws=laws, times=times)


def _profiles_result(results: Sequence[tuple[xr.Dataset, int]], *, ds: xr.Dataset,
                     sub: xr.Dataset, laws: Sequence[str], times: npt.ArrayLike
                     ) -> tuple[Table, dict[str, str]]:
    """Stack the profile fits (in the order of the calls)."""
    interface = sub["interface"].astype(np.int64) if "interface" in sub else None
    *fits, interface = computed([f for f, _ in results] + [interface])
    nvary = dict(zip(laws, [nv for _, nv in results], strict=True))
    res = stack_laws(fits, laws, _nparams(laws, nvary),
                     {"x_first": "z_first", "x_last": "z_last"})
    if interface is not None:
        res.put_array("interface", interface)
    wattrs = {
        "fit_windows": f"whole column z = 1 .. {int(ds['z'].values.max())} at t = "
                       + ", ".join(f"{t:g}" for t in np.atleast_1d(times)),
        "site_rule": "every site z = 1 .. L (both laws see the same points); the step "
                     "law's interface b is fitted (continuous: the site above floor(b) "
                     "holds the fraction b - floor(b))",
    }
    return res, wattrs


def law_curve(res: xr.Dataset, law: str, x: npt.ArrayLike, **index: int) -> FloatArray:
    """Evaluate the fitted ``law`` of a :func:`compare_laws` result at ``x``.

    ``index`` selects one fit (e.g. ``window=0, seed=3``) by position. The curve uses
    ``endpoint`` (also defined for flagged fits); NaN when the fit did not run.
    """
    law_obj = get_law(law)
    sel = res.sel(law=law).isel({k: v for k, v in index.items() if k in res.dims}) \
        if index else res.sel(law=law)
    names = [p for p, u in zip(res["param"].values, res["has_param"].sel(law=law).values,
                               strict=True) if u]
    var = "endpoint" if "endpoint" in res else "value"
    vals = {p: float(sel[var].sel(param=p)) for p in names}
    func = law_obj.model().func
    return func(np.asarray(x, dtype=float), **vals)
