"""The generic fit: one lmfit fit per 1-D slice of a DataArray, mapped with Dask.

:func:`fit_along` fits any lmfit Model (with a ``guess()``) along one dimension of a
DataArray, independently for every index of all the other dimensions (``seed``,
``time`` for profiles, sweep dimensions such as ``gamma`` or ``D``...). It runs through
:func:`xarray.apply_ufunc` with ``dask="parallelized"``: an eager input is fitted at
once, a dask-chunked one block by block (the fitted dimension is merged into a single
chunk first), and both give bit-identical numbers because every slice goes through the
same function :func:`fit_slice`.

Failures are data: too few points, non-finite data, constant data, an exception in
lmfit or no convergence give ``success = False``, NaN values and standard errors, and
the reason in ``message``; the other slices are unaffected. A fit that converged but
whose parameters are not identified (the one rule of :mod:`granlog.fit.identify`: a
standard error that is not finite or larger than the value, a correlation above
0.9999 in magnitude, a parameter on a bound) has ``identified = False`` and
``success = False`` too, with the reasons in ``message``; it keeps its values, standard
errors and correlations, which say which combinations the data do fix.

Laws that are linear in some of their parameters (Eq. (1) in rho_inf and delta_rho_inf
once G and tau are fixed, the rivals of :mod:`granlog.fit.laws` in rho_inf and their
amplitudes) can be fitted by variable projection first: :func:`refine_separable`,
passed as ``refine`` to :func:`fit_slice` or :func:`fit_along`, minimises the residual
over the nonlinear parameters only, the linear ones solved by least squares at every
step, with the analytic Jacobian of the projected residual (Kaufman's approximation),
and lmfit then starts from that point; lmfit's fit judges the outcome as without it.
Over a short window, where Levenberg-Marquardt on all the parameters crawls along a
nearly flat valley for thousands of evaluations, the projected problem converges in
tens (see docs/fitting.md).
"""

from __future__ import annotations

import copy
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import xarray as xr

from ..cf import COORD_META
from ..errors import FitError, SceneError
from .identify import identification

__all__ = [
    "fit_along",
    "fit_slice",
    "SliceFit",
    "FitError",
    "STATS",
    "check_errors",
    "Separable",
    "solve_separable",
    "refine_separable",
    "Refine",
    "Errors",
    "Terms",
    "FloatArray",
]

#: A float64 array.
FloatArray = npt.NDArray[np.float64]
#: ``refine(model, x, y, params) -> params``: a better start for lmfit's fit.
Refine = Callable[[Any, FloatArray, FloatArray, Any], Any]
#: What a failed fit does: recorded as data, or raised.
Errors = Literal["coerce", "raise"]
#: ``(f0, df0, Phi, dPhi)`` of a :class:`Separable` law (``f0``, ``df0`` may be None).
Terms = tuple[FloatArray | None, FloatArray | None, FloatArray, FloatArray]
Scalar = Callable[[float], float]

#: Scalar companions of each fit, in the order of the ``stat`` axis of the block output.
STATS = ("chisqr", "redchi", "aic", "bic", "ndata", "nfev", "x_first", "x_last", "success",
         "identified")
_TEXTS = ("message", "report")

#: Serialises the fit blocks of one process (see :func:`_fit_block`).
_FIT_LOCK = threading.Lock()

_META: dict[str, tuple[str, str | None]] = {
    "value": ("best-fit value", None),
    "stderr": ("standard error (covariance scaled by redchi)", None),
    "init_value": ("starting value from the model's guess()", None),
    "correl": ("correlation coefficient of the best-fit parameters", "1"),
    "chisqr": ("sum of squared residuals", "1"),
    "redchi": ("reduced chi-square, chisqr / (ndata - nvarys)", "1"),
    "aic": ("Akaike information criterion", "1"),
    "bic": ("Bayesian information criterion", "1"),
    "ndata": ("number of points fitted", "1"),
    "nfev": ("number of function evaluations", "1"),
    "success": ("fit converged and its parameters are identified (identified = True); only "
                "these fits enter ensemble statistics", "1"),
    "identified": ("every fitted parameter identified: finite stderr <= |value|, |correl| <= "
                   "0.9999, no parameter on a bound (granlog.fit.identify); values kept when "
                   "converged but not identified", "1"),
    "message": ("outcome of the fit", None),
    "report": ("lmfit fit report", None),
    "endpoint": ("parameters where the optimiser stopped (= value when success; also for "
                 "flagged fits)", None),
}


@dataclass
class SliceFit:
    """Outcome of one fit (arrays over the model's parameters).

    ``value``, ``stderr`` and ``correl`` are lmfit's whenever lmfit converged (also when
    the parameters are not identified), NaN otherwise. ``endpoint`` holds the parameters
    where the optimiser stopped, also for a fit that did not converge; NaN when lmfit did
    not run.
    """

    value: FloatArray
    stderr: FloatArray
    init_value: FloatArray
    correl: FloatArray
    stats: FloatArray
    message: str
    report: str
    endpoint: FloatArray | None = None

    @property
    def success(self) -> bool:
        """The fit converged and its parameters are identified."""
        return bool(self.stats[STATS.index("success")])

    @property
    def identified(self) -> bool:
        """Every fitted parameter passed :func:`granlog.fit.identify.identification`."""
        return bool(self.stats[STATS.index("identified")])


def _nan(*shape: int) -> FloatArray:
    return np.full(shape, np.nan)


def _failed(npar: int, message: str, *, init: FloatArray | None = None,
            stats: FloatArray | None = None, report: str = "",
            endpoint: FloatArray | None = None) -> SliceFit:
    st = _nan(len(STATS)) if stats is None else stats
    st[STATS.index("success")] = 0.0
    if np.isnan(st[STATS.index("identified")]):
        st[STATS.index("identified")] = 0.0
    return SliceFit(
        value=_nan(npar),
        stderr=_nan(npar),
        init_value=_nan(npar) if init is None else init,
        correl=_nan(npar, npar),
        stats=st,
        message=message,
        report=report,
        endpoint=_nan(npar) if endpoint is None else endpoint,
    )


def _at_bound(par: Any, tol: float) -> float | None:
    for bound in (par.min, par.max):
        if np.isfinite(bound) and abs(par.value - bound) <= tol * max(1.0, abs(bound)):
            return float(bound)
    return None


def _correl(params: Any, names: Sequence[str]) -> FloatArray:
    """lmfit's correlation matrix of ``names`` (1 on the diagonal, NaN where unknown)."""
    npar = len(names)
    correl = np.eye(npar)
    for i, p in enumerate(names):
        row = params[p].correl or {}
        for j, q in enumerate(names):
            if i != j:
                c = row.get(q)
                correl[i, j] = np.nan if c is None else c
    return correl


def fit_slice(model: Any, x: npt.ArrayLike, y: npt.ArrayLike, *, min_points: int | None = None,
              bound_tol: float = 1e-8, fit_kws: Mapping[str, Any] | None = None,
              guess_kws: Mapping[str, Any] | None = None,
              refine: Refine | None = None) -> SliceFit:
    """Fit ``model`` to one 1-D data set and judge the outcome.

    Parameters
    ----------
    model : lmfit.Model
        With one independent variable and a ``guess(data, <x name>=x)`` method.
    x, y : ndarray, shape (n,)
        Independent variable and data (already restricted to the points to fit).
    min_points : int, optional
        Fewest points accepted (default: number of parameters + 1, so that the
        reduced chi-square and the standard errors are defined).
    bound_tol : float
        A parameter within ``bound_tol * max(1, |bound|)`` of a finite bound counts as
        on the bound: its value is not identified.
    fit_kws : dict, optional
        Extra keywords for :meth:`lmfit.Model.fit` (``method``, ``max_nfev``, ...).
    guess_kws : dict, optional
        Extra keywords for ``model.guess`` (parameter values to impose).
    refine : callable, optional
        ``refine(model, x, y, params) -> params``: a better start than the guess for
        lmfit's fit (e.g. :func:`refine_separable`); ``init_value`` stays the guess.

    Returns
    -------
    SliceFit
        ``success`` when lmfit converged and the fitted (varying) parameters are
        identified (:func:`granlog.fit.identify.identification`); ``identified`` says
        the latter alone. Values, standard errors and correlations are NaN unless lmfit
        converged; a converged fit that is not identified keeps them, with
        ``success = False`` and the reasons in ``message``.
    """
    names = list(model.param_names)
    npar = len(names)
    xname = model.independent_vars[0]
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    need = npar + 1 if min_points is None else int(min_points)
    n = y.size
    stats = _nan(len(STATS))
    stats[STATS.index("ndata")] = n
    stats[STATS.index("identified")] = 0.0
    if n:
        stats[STATS.index("x_first")] = x.min()
        stats[STATS.index("x_last")] = x.max()
    if n < need:
        return _failed(npar, f"too few points: {n} < {need} (parameters: {npar})", stats=stats)
    bad = ~(np.isfinite(y) & np.isfinite(x))
    if bad.any():
        return _failed(npar, f"non-finite data at {int(bad.sum())} of {n} points", stats=stats)
    if np.ptp(y) == 0:
        return _failed(npar, f"constant data (all {n} points equal {y[0]!r}): the "
                       "parameters are not identifiable", stats=stats)
    try:
        params = model.guess(y, **{xname: x}, **(guess_kws or {}))
        init = np.array([params[p].value for p in names], dtype=np.float64)
        if refine is not None:
            params = refine(model, x, y, params)
        result = model.fit(y, params, **{xname: x}, **(fit_kws or {}))
    except Exception as exc:  # noqa: BLE001 (any failure of lmfit is data)
        return _failed(npar, f"lmfit raised {type(exc).__name__}: {exc}", stats=stats)
    stats[STATS.index("chisqr")] = result.chisqr
    stats[STATS.index("redchi")] = result.redchi
    stats[STATS.index("aic")] = result.aic
    stats[STATS.index("bic")] = result.bic
    stats[STATS.index("nfev")] = result.nfev
    try:
        report = str(result.fit_report())
    except Exception as exc:  # noqa: BLE001
        report = f"(no report: {type(exc).__name__}: {exc})"
    value = np.array([result.params[p].value for p in names], dtype=np.float64)
    endpoint = value.copy()
    stderr = np.array([np.nan if result.params[p].stderr is None else result.params[p].stderr
                       for p in names], dtype=np.float64)
    correl = _correl(result.params, names)
    # the rule is applied to the fitted parameters (fixed or constrained ones are data)
    fitted = [k for k, p in enumerate(names)
              if result.params[p].vary and result.params[p].expr is None]
    bounds = {}
    for k in fitted:
        bound = _at_bound(result.params[names[k]], bound_tol)
        if bound is not None:
            bounds[names[k]] = bound
    ix = np.array(fitted, dtype=np.intp)
    identified, why = identification([names[k] for k in fitted], value[ix], stderr[ix],
                                     correl[np.ix_(ix, ix)], on_bound=bounds)
    if not result.errorbars:  # a singular covariance: some standard error is undefined
        identified = False
        why = ["no error bars (singular covariance)"] + [
            w for w in why if not w.endswith(": no finite standard error")]
    stats[STATS.index("identified")] = float(identified)
    converged = bool(result.success) and bool(np.all(np.isfinite(value)))
    reasons = []
    if not result.success:
        reasons.append("did not converge")
    if not np.all(np.isfinite(value)):
        reasons.append("non-finite values")
    if not identified:
        reasons.append("not identified: " + "; ".join(why))
    lm_message = str(result.message)
    if not converged:
        return _failed(npar, "; ".join(reasons) + f" (lmfit: {lm_message})", init=init,
                       stats=stats, report=report, endpoint=endpoint)
    message = lm_message
    if reasons:  # converged, not identified: the values stay, flagged
        message = "; ".join(reasons) + f" (lmfit: {lm_message})"
        stats[STATS.index("success")] = 0.0
    else:
        stats[STATS.index("success")] = 1.0
    return SliceFit(value=value, stderr=stderr, init_value=init, correl=correl, stats=stats,
                    message=message, report=report, endpoint=endpoint)


# ------------------------------------------------------------ variable projection
@dataclass(frozen=True)
class Separable:
    """A law written as ``f0(x; theta) + Phi(x; theta) @ c``, linear in ``c``.

    Parameters
    ----------
    nonlinear : tuple of str
        Names of the nonlinear parameters ``theta`` (q of them).
    linear : tuple of str
        Names of the linear parameters ``c`` (m of them, may be empty), in the order of
        the columns of ``Phi``.
    terms : callable
        ``terms(x, *theta) -> (f0, df0, Phi, dPhi)``: ``f0`` (n,) or None, its
        derivatives ``df0`` (n, q) or None, the design matrix ``Phi`` (n, m) and its
        derivatives ``dPhi`` (n, m, q), all with respect to the parameters themselves
        (not to any internal transform).
    """

    nonlinear: tuple[str, ...]
    linear: tuple[str, ...]
    terms: Callable[..., Terms]


def _transform(lo: float, hi: float) -> tuple[Scalar, Scalar, Scalar]:
    """``(to_external, d external / d internal, to_internal)`` for bounds [lo, hi].

    ``lo + e^s`` for a lower bound, ``hi - e^s`` for an upper one, a logistic for
    both, the identity for none. Logarithmic coordinates suit the time scales and
    exponents of these laws (they span decades); in lmfit's own (Minuit-style)
    coordinates the projected search takes many more steps.
    """
    if np.isfinite(lo) and np.isfinite(hi):
        span = hi - lo

        def ext(s: float) -> float:
            return lo + span / (1.0 + np.exp(-s))

        def dext(s: float) -> float:
            e = 1.0 / (1.0 + np.exp(-s))
            return span * e * (1.0 - e)

        def internal(v: float) -> float:
            u = min(max((v - lo) / span, 1e-12), 1.0 - 1e-12)
            return float(np.log(u / (1.0 - u)))
    elif np.isfinite(lo):
        def ext(s: float) -> float:
            return lo + np.exp(s)

        def dext(s: float) -> float:
            return np.exp(s)

        def internal(v: float) -> float:
            return float(np.log(max(v - lo, 1e-12 * max(1.0, abs(lo)))))
    elif np.isfinite(hi):
        def ext(s: float) -> float:
            return hi - np.exp(s)

        def dext(s: float) -> float:
            return -np.exp(s)

        def internal(v: float) -> float:
            return float(np.log(max(hi - v, 1e-12 * max(1.0, abs(hi)))))
    else:
        def ext(s: float) -> float:
            return s

        def dext(s: float) -> float:
            return 1.0

        def internal(v: float) -> float:
            return float(v)
    return ext, dext, internal


def _orthonormal(Phi: FloatArray) -> tuple[FloatArray, FloatArray, list[int]]:
    """Orthonormal basis ``Q`` (n, r) of the columns of ``Phi`` and ``R`` (r, m).

    Classical Gram-Schmidt with one reorthogonalisation ("twice is enough"): as
    accurate as Householder QR for these few columns, and cheaper for small m. A
    column within 1e-13 (relative) of the span of the previous ones is dropped
    (rank-deficient design; its coefficient is 0).
    """
    n, m = Phi.shape
    cols: list[FloatArray] = []
    rows: list[int] = []
    R = np.zeros((m, m))
    for j in range(m):
        v = Phi[:, j]
        scale = np.sqrt(v @ v)
        if cols:
            Q = np.stack(cols, axis=1)
            h = Q.T @ v
            v = v - Q @ h
            h2 = Q.T @ v
            v = v - Q @ h2
            R[rows, j] = h + h2
        nv = np.sqrt(v @ v)
        if nv > 1e-13 * scale and nv > 0:
            cols.append(v / nv)
            rows.append(j)
            R[j, j] = nv
    Q = np.stack(cols, axis=1) if cols else np.zeros((n, 0))
    return Q, R, rows


class _Projected:
    """The projected residual of a :class:`Separable` law and its Kaufman Jacobian.

    For ``y ~ f0 + Phi c`` with ``Q`` an orthonormal basis of the columns of ``Phi``,
    the projected residual is ``r = P (y - f0)`` with ``P = I - Q Q^T``, and Kaufman's
    Jacobian is ``J_k = -P (d f0/d theta_k + d Phi/d theta_k c)`` (chained with the
    bound transform of each parameter). Evaluations are cached per point: MINPACK
    asks for the Jacobian at the point whose residual it just had.
    """

    def __init__(self, sep: Separable, x: FloatArray, y: FloatArray,
                 bounds: Sequence[tuple[float, float]]) -> None:
        self.sep, self.x, self.y = sep, x, y
        self.tr = [_transform(lo, hi) for lo, hi in bounds]
        self.s: FloatArray | None = None
        self.J: FloatArray | None = None
        self.nev = 0
        self.c: FloatArray = np.zeros(0)
        self.r: FloatArray = np.zeros(0)
        self.parts: tuple[Any, Any, FloatArray, FloatArray] | None = None

    def theta(self, s: npt.ArrayLike) -> list[float]:
        """The nonlinear parameters at internal coordinates ``s``."""
        return [ext(v) for (ext, _, _), v in zip(self.tr, np.asarray(s, dtype=np.float64),
                                                  strict=True)]

    def _eval(self, s: npt.ArrayLike) -> None:
        if self.s is not None and np.array_equal(s, self.s):
            return
        self.nev += 1
        self.s = np.array(s, dtype=np.float64)
        self.J = None
        with np.errstate(all="ignore"):
            f0, df0, Phi, dPhi = self.sep.terms(self.x, *self.theta(s))
            z = self.y if f0 is None else self.y - f0
            m = Phi.shape[1]
            Q, R, rows = _orthonormal(Phi) if m else (np.zeros((z.size, 0)), np.zeros((0, 0)),
                                                      [])
            qz = Q.T @ z
            r = z - Q @ qz
            c = np.zeros(m)
            for i in range(len(rows) - 1, -1, -1):  # back-substitution, R c = Q^T z
                j = rows[i]
                c[j] = (qz[i] - R[j, rows[i + 1:]] @ c[rows[i + 1:]]) / R[j, j]
        self.parts = (df0, dPhi, Q, c)
        self.c = c
        self.r = r if np.all(np.isfinite(r)) else np.full_like(self.y, 1e150)

    def fun(self, s: npt.ArrayLike) -> FloatArray:
        """The projected residual at ``s``."""
        self._eval(s)
        return self.r

    def jac(self, s: npt.ArrayLike) -> FloatArray:
        """Kaufman's Jacobian of the projected residual at ``s``."""
        self._eval(s)
        if self.J is None:
            assert self.parts is not None and self.s is not None
            df0, dPhi, Q, c = self.parts
            chain = np.array([d(v) for (_, d, _), v in zip(self.tr, self.s, strict=True)])
            with np.errstate(all="ignore"):
                A = np.einsum("imk,m->ik", dPhi, c) if c.size else 0.0
                if df0 is not None:
                    A = A + df0
                A = np.broadcast_to(A, (self.y.size, len(self.s)))
                J = -(A - Q @ (Q.T @ A)) * chain
            self.J = J if np.all(np.isfinite(J)) else np.zeros((self.y.size, len(self.s)))
        return self.J


def solve_separable(sep: Separable, x: npt.ArrayLike, y: npt.ArrayLike, start: Sequence[float],
                    bounds: Sequence[tuple[float, float]], *, max_nfev: int | None = None,
                    ftol: float = 1.5e-8, xtol: float = 1.5e-8) -> dict[str, Any]:
    """Least squares of a :class:`Separable` law by variable projection.

    Minimises ``|y - f0 - Phi c|^2`` over the nonlinear parameters only (Levenberg-
    Marquardt, MINPACK's ``lmder`` through :func:`scipy.optimize.leastsq`, with the
    analytic Jacobian of the projected residual), ``c`` solved by least squares at each
    step. Bounds on the nonlinear parameters are kept by a transform (log for one
    bound, logistic for two); the linear ones are free.

    Parameters
    ----------
    sep : Separable
        The law.
    x, y : ndarray, shape (n,)
        Independent variable and data.
    start : sequence of float
        Starting nonlinear parameters (inside their bounds).
    bounds : sequence of (float, float)
        (min, max) of each nonlinear parameter (``-inf`` / ``inf`` when open).
    max_nfev : int, optional
        Evaluations allowed (default 200 (q + 1)).
    ftol, xtol : float
        Relative tolerances of ``lmder`` on the sum of squares and on the parameters.

    Returns
    -------
    dict
        ``theta`` (q,), ``coef`` (m,), ``rss``, ``nfev``, ``ier`` (MINPACK's code; 1-4
        converged).
    """
    from scipy.optimize import leastsq  # keeps ``import granlog.fit`` light

    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    prob = _Projected(sep, x, y, bounds)
    s0 = np.array([t[2](v) for t, v in zip(prob.tr, start, strict=True)])
    q = len(s0)
    if max_nfev is None:
        max_nfev = 200 * (q + 1)
    with np.errstate(all="ignore"):
        s, _, info, _, ier = leastsq(prob.fun, s0, Dfun=prob.jac, full_output=True,
                                     ftol=ftol, xtol=xtol, gtol=0.0, maxfev=int(max_nfev))
    prob._eval(s)
    return {"theta": np.array(prob.theta(s), dtype=np.float64), "coef": prob.c,
            "rss": float(prob.r @ prob.r), "nfev": int(info["nfev"]), "ier": int(ier)}


def _inside(par: Any, v: float) -> float:
    """``v`` moved just inside the bounds of ``par`` (as the laws' guesses do)."""
    lo, hi = par.min, par.max
    if np.isfinite(lo):
        v = max(v, lo + 1e-12 * max(1.0, abs(lo)))
    if np.isfinite(hi):
        v = min(v, hi - 1e-12 * max(1.0, abs(hi)))
    return float(v)


def refine_separable(model: Any, x: FloatArray, y: FloatArray, params: Any) -> Any:
    """A start for lmfit's fit by variable projection (``refine`` of :func:`fit_slice`).

    ``model.separable()`` gives the law as a :class:`Separable` (parameters outside it
    must be fixed: the law's ``terms`` holds their values); :func:`solve_separable`
    minimises from ``params`` (the guess). The solution replaces the start when it
    lowers the sum of squares and every parameter lies inside its bounds (an
    out-of-bounds linear coefficient, e.g. rho_inf > 1, is left to lmfit's bounded fit
    from the guess). The original ``params`` come back whenever the law is not
    separable, a parameter of the law is fixed, or anything fails.

    Parameters
    ----------
    model : lmfit.Model
        With a ``separable()`` method returning a :class:`Separable`.
    x, y : ndarray
        Independent variable and data (finite).
    params : lmfit.Parameters
        The guess.

    Returns
    -------
    lmfit.Parameters
        The refined start (a copy) or ``params`` itself.
    """
    sep_of = getattr(model, "separable", None)
    if sep_of is None:
        return params
    try:
        sep = sep_of()
        pre = model.prefix
        nl = [pre + n for n in sep.nonlinear]
        lin = [pre + n for n in sep.linear]
        if not all(params[n].vary and params[n].expr is None for n in nl + lin):
            return params  # a parameter of the projection is fixed or constrained
        if any(params[n].vary for n in model.param_names if n not in nl + lin):
            return params  # a varying parameter the projection does not know
        start = [params[n].value for n in nl]
        bounds = [(params[n].min, params[n].max) for n in nl]
        sol = solve_separable(sep, x, y, start, bounds)
        xname = model.independent_vars[0]
        with np.errstate(all="ignore"):
            r0 = y - model.eval(params, **{xname: x})
        rss0 = float(r0 @ r0) if np.all(np.isfinite(r0)) else np.inf
        if not (np.isfinite(sol["rss"]) and sol["rss"] <= rss0):
            return params
        values = dict(zip(nl, sol["theta"], strict=True))
        values.update(zip(lin, sol["coef"], strict=True))
        for n, v in values.items():
            if not (np.isfinite(v) and params[n].min <= v <= params[n].max):
                return params
        out = params.copy()
        for n, v in values.items():
            out[n].set(value=_inside(out[n], v))
        return out
    except Exception:  # noqa: BLE001 (a failed refinement keeps the guess)
        return params


def _fit_block(y: FloatArray, x: FloatArray, mask: npt.NDArray[np.bool_], *, model: Any,
               min_points: int | None, bound_tol: float, fit_kws: Mapping[str, Any] | None,
               guess_kws: Mapping[str, Any] | None, refine: Refine | None = None
               ) -> tuple[FloatArray, ...]:
    """Fit every 1-D slice (last axis) of a block; returns the seven stacked outputs.

    Blocks of one process run one at a time (:data:`_FIT_LOCK`): fits of a dask-backed
    run on the threaded scheduler gave other numbers than the same fits in sequence when
    the machine was loaded (a race not yet located), and threads give lmfit's fits no
    speed-up anyway (it holds the GIL); worker processes are not affected.
    """
    with _FIT_LOCK:
        return _fit_block_locked(y, x, mask, model=model, min_points=min_points,
                                 bound_tol=bound_tol, fit_kws=fit_kws, guess_kws=guess_kws,
                                 refine=refine)


def _fit_block_locked(y: FloatArray, x: FloatArray, mask: npt.NDArray[np.bool_], *,
                      model: Any, min_points: int | None, bound_tol: float,
                      fit_kws: Mapping[str, Any] | None, guess_kws: Mapping[str, Any] | None,
                      refine: Refine | None) -> tuple[FloatArray, ...]:
    model = copy.deepcopy(model)  # one private Model per block
    y, x, mask = np.broadcast_arrays(y, x, mask)
    lead = y.shape[:-1]
    npar = len(model.param_names)
    value = np.empty(lead + (npar,))
    stderr = np.empty(lead + (npar,))
    init = np.empty(lead + (npar,))
    endpoint = np.empty(lead + (npar,))
    correl = np.empty(lead + (npar, npar))
    stats = np.empty(lead + (len(STATS),))
    texts = np.empty(lead + (len(_TEXTS),), dtype=object)
    for idx in np.ndindex(*lead):
        sel = mask[idx].astype(bool)
        r = fit_slice(model, x[idx][sel], y[idx][sel], min_points=min_points,
                      bound_tol=bound_tol, fit_kws=fit_kws, guess_kws=guess_kws,
                      refine=refine)
        value[idx], stderr[idx], init[idx] = r.value, r.stderr, r.init_value
        correl[idx], stats[idx], endpoint[idx] = r.correl, r.stats, r.endpoint
        texts[idx + (0,)] = r.message
        texts[idx + (1,)] = r.report
    return value, stderr, init, correl, stats, texts, endpoint


#: The core dimensions of the seven outputs of :func:`_fit_block`.
_OUTPUT_CORE_DIMS = [["param"], ["param"], ["param"], ["param", "param2"], ["stat"],
                     ["text"], ["param"]]
#: Fit in-memory data without ``xarray.apply_ufunc`` (see :func:`_eager_fit`).
_FAST_EAGER = True


def _eager_fit(y: xr.DataArray, x: xr.DataArray, mask: xr.DataArray, dim: str,
               kwargs: Mapping[str, Any]) -> tuple[xr.DataArray, ...] | None:
    """What ``xarray.apply_ufunc(_fit_block, ...)`` returns, for in-memory data.

    The common case of :func:`fit_along` (NumPy-backed ``y``; ``x`` and ``mask`` along
    ``dim`` only, on ``y``'s own ``dim`` index) built directly: the same outputs (dims,
    coordinates, ``y``'s attributes) without apply_ufunc's alignment and merging,
    which cost about as much as the fits of a few seeds. Any other case returns None
    (apply_ufunc then does it; ``tests/test_fit_core.py`` checks both agree).
    """
    if y.chunks is not None or x.dims != (dim,) or mask.dims != (dim,):
        return None
    for other in (x, mask):
        if dim in other.indexes and dim in y.indexes and not other.indexes[dim].equals(
                y.indexes[dim]):
            return None  # apply_ufunc's exact join would refuse: let it say so
        if any(dim not in other[c].dims and c not in y.coords for c in other.coords):
            return None  # a coordinate only x or mask has: apply_ufunc merges it
    yt = y.transpose(..., dim)
    lead = yt.dims[:-1]
    res = _fit_block(np.asarray(yt.values, dtype=np.float64),
                     np.asarray(x.values, dtype=np.float64), np.asarray(mask.values),
                     **kwargs)
    coords = {c: y.coords[c].variable for c in y.coords if dim not in y[c].dims}
    attrs = {} if xr.get_options()["keep_attrs"] is False else dict(y.attrs)
    outs = []
    for arr, core in zip(res, _OUTPUT_CORE_DIMS, strict=True):
        # apply_ufunc keeps the first argument's attributes ("override")
        outs.append(xr.DataArray(arr, dims=(*lead, *core), coords=coords, attrs=attrs))
    return tuple(outs)


def fit_along(y: xr.DataArray, model: Any, *, dim: str, x: xr.DataArray | None = None,
              mask: xr.DataArray | None = None, min_points: int | None = None,
              bound_tol: float = 1e-8, fit_kws: Mapping[str, Any] | None = None,
              guess_kws: Mapping[str, Any] | None = None, errors: Errors = "coerce",
              refine: Refine | None = None, endpoint: bool = False) -> xr.Dataset:
    """Fit ``model`` along ``dim`` of ``y``, once per index of every other dimension.

    Parameters
    ----------
    y : xarray.DataArray
        Data; may be dask-backed (then the result is lazy and ``dim`` is rechunked
        into a single chunk).
    model : lmfit.Model
        One independent variable and a data-driven ``guess()``; its parameter names
        become the ``param`` coordinate.
    dim : str
        The fitted dimension (e.g. ``"time"`` or ``"z"``).
    x : xarray.DataArray, optional
        Independent variable along ``dim`` (default: the ``dim`` coordinate); may vary
        along other dimensions.
    mask : xarray.DataArray of bool, optional
        Points to fit (default: all); may vary along other dimensions (e.g. the sites
        below each profile's interface).
    min_points, bound_tol, fit_kws, guess_kws, refine
        See :func:`fit_slice`.
    errors : {"coerce", "raise"}
        ``"coerce"``: failed fits are recorded (``success = False``, NaN values,
        ``message``); ``"raise"``: raise :class:`FitError` naming every failed slice
        (this computes a lazy result).
    endpoint : bool
        Also return ``endpoint`` (..., param): where the optimiser stopped, defined for
        flagged fits too (default: not part of the output).

    Returns
    -------
    xarray.Dataset
        ``value``, ``stderr``, ``init_value`` (..., param); ``correl`` (..., param,
        param2); ``chisqr``, ``redchi``, ``aic``, ``bic``, ``ndata``, ``nfev``,
        ``x_first``, ``x_last`` (first and last fitted x), ``success``, ``message``,
        ``report`` (...), where ... are the dimensions of ``y`` other than ``dim``;
        with ``endpoint=True`` also ``endpoint`` (..., param).
    """
    if errors not in ("coerce", "raise"):
        raise SceneError(f"errors = {errors!r}: allowed 'coerce' or 'raise'")
    if dim not in y.dims:
        raise SceneError(f"dimension {dim!r} not in the data (dims {y.dims})")
    if x is None:
        x = y[dim]
    x = x.astype(np.float64)
    if mask is None:
        mask = xr.ones_like(y[dim], dtype=bool)
    names = list(model.param_names)
    npar = len(names)
    if y.chunks is not None:
        y = y.chunk({dim: -1})
    kwargs = {"model": model, "min_points": min_points, "bound_tol": bound_tol,
              "fit_kws": fit_kws, "guess_kws": guess_kws, "refine": refine}
    out = _eager_fit(y, x, mask, dim, kwargs) if _FAST_EAGER else None
    if out is None:
        out = xr.apply_ufunc(
            _fit_block, y.astype(np.float64), x, mask,
            input_core_dims=[[dim], [dim], [dim]],
            output_core_dims=_OUTPUT_CORE_DIMS,
            kwargs=kwargs,
            dask="parallelized",
            output_dtypes=[np.float64] * 5 + [object, np.float64],
            dask_gufunc_kwargs={"output_sizes": {"param": npar, "param2": npar,
                                                 "stat": len(STATS), "text": len(_TEXTS)}},
        )
    value, stderr, init, correl, stats, texts, ends = out
    # one Dataset from Variables on the outputs' shared coordinates (building it from
    # twenty DataArrays aligns and merges their coordinates twenty times)
    st, tx = stats.variable, texts.variable  # indexing them gives new Variables
    data: dict[str, xr.Variable] = {"value": value.variable, "stderr": stderr.variable,
                                    "init_value": init.variable, "correl": correl.variable}
    for k, name in enumerate(STATS):
        data[name] = st[..., k]
    for name in ("ndata", "nfev"):
        data[name] = data[name].fillna(0).astype(np.int64)
    for name in ("success", "identified"):
        data[name] = data[name] == 1.0
    data["message"] = tx[..., 0]
    data["report"] = tx[..., 1]
    if endpoint:
        data["endpoint"] = ends.variable
    coords: dict[Any, Any] = {c: value.coords[c].variable for c in value.coords}
    coords["param"] = xr.Variable("param", names, {"long_name": COORD_META["param"][0]})
    coords["param2"] = xr.Variable("param2", names, {"long_name": COORD_META["param2"][0]})
    ds = xr.Dataset(data, coords=coords)
    for name, (long_name, units) in _META.items():
        if name not in ds:
            continue
        ds[name].attrs["long_name"] = long_name
        if units is not None:
            ds[name].attrs["units"] = units
        elif ds[name].dtype.kind in "OUS":  # text has no units (not the data's "1")
            ds[name].attrs.pop("units", None)
    # drop coordinates of the fitted dimension that leaked through (none expected)
    ds = ds.drop_vars([c for c in ds.coords if dim in ds[c].dims], errors="ignore")
    if errors == "raise":
        check_errors(ds)
    return ds


def check_errors(ds: xr.Dataset, limit: int = 5) -> None:
    """Raise :class:`FitError` when any fit of ``ds`` failed, naming them (computes)."""
    ok = ds["success"].values
    if ok.all():
        return
    failed = np.argwhere(~ok)
    dims = ds["success"].dims
    lines = []
    for pos in failed[:limit]:
        where = {d: ds[d].values[i].item() if d in ds.coords else int(i)
                 for d, i in zip(dims, pos, strict=True)}
        msg = ds["message"].values[tuple(pos)]
        lines.append(f"{where}: {msg}")
    more = f" (and {len(failed) - limit} more)" if len(failed) > limit else ""
    raise FitError(f"{len(failed)} of {ok.size} fit(s) failed{more}:\n  " + "\n  ".join(lines))
