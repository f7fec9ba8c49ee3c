"""Competing laws for the density relaxation and the density profile (issue 9).

The paper's claim is comparative: the lattice model relaxes as the Knight law Eq. (1)
(:func:`granlog.fit.models.knight`), not as the laws of the earlier models, and its
profile is the step Eq. (14) holding Eq. (13), not a Fermi-Dirac profile. This module
holds the competitors, in the lmfit style of :mod:`granlog.fit.models`: plain functions
with keyword parameters, each wrapped in a small :class:`lmfit.Model` subclass with
parameter hints (bounds that keep the law defined and physical) and a ``guess()`` that
starts from the data alone.

Relaxation laws, ``rho(t)`` with ``t`` the time since the origin:

- :func:`two_exponentials` (Barker and Mehta):
  ``rho_inf - A1 exp(-t/tau1) - A2 exp(-t/tau2)``, ``tau1 <= tau2``;
- :func:`power_law` (a power-law approach, after Hong et al.):
  ``rho_inf - A (1 + t/tau)^(-p)``;
- :func:`stretched_exponential` (Philippe and Bideau):
  ``rho_inf - A exp(-(t/tau)^beta)``;
- :func:`asymptotic` (the paper's Eq. (30)) with its two constants ``c`` and ``d``:
  ``rho = 1 - (1/(gamma ln d)) / (1 + ln(1 + c t/d) / ln d) = 1 - 1/(gamma ln(d + c t))``;
- :func:`asymptotic_implicit` (the paper's Eq. (28), before it drops ``ln gamma +
  2 ln(1 - rho)``): ``gamma (1 - rho)^2 exp(1/(gamma (1 - rho))) = c t + d``, solved
  for rho with the Lambert W function; same two constants.

Profile laws, ``rho(z)`` over the whole column z = 1..L:

- :func:`fermi_dirac` (Hayakawa and Hong): ``rho_0 / (1 + exp((z - mu)/T))``;
- :func:`step_profile`: Eq. (14) holding Eq. (13) below the interface b,
  ``rho_1 - s (ln z)^beta`` for ``z <= b`` and 0 above (b fitted, continuous).

Decisions, written down once:

- Densities are bounded by 1 (the densest packing of the lattice): every ``rho_inf`` and
  ``rho_0`` has ``max = 1``. A competitor that would need ``rho_inf > 1`` to follow the
  data ends on that bound; the comparison records it (``at_bound``) instead of letting
  the law leave the physical range.
- In Eq. (30) ``gamma`` is the model's tapping parameter, not a free constant: the
  asymptotic law is fitted with ``gamma`` fixed (``vary=False``) at the value of the
  run (``ds.attrs["gamma"]``, or the ``gamma`` coordinate of a sweep), so it has the
  paper's two constants ``(c, d)``. ``AsymptoticModel(free_gamma=True)`` frees it; Eq.
  (30) with free gamma is then exactly Eq. (1) with ``rho_inf = 1`` (three constants).
- The interface ``b`` of :func:`step_profile` is a fitted, continuous parameter: the
  site just above ``floor(b)`` holds the fraction ``b - floor(b)`` of the particle
  phase (the lattice's partly filled top layer is the cell average of the continuum
  step), so that the step and the Fermi-Dirac profile both describe the top site.
- ``guess()`` scans a coarse grid of the nonlinear parameters (times, exponents) and
  solves the linear ones (``rho_inf`` and amplitudes) by least squares at each grid
  point (variable projection), keeping only physical solutions (amplitudes >= 0,
  densities <= 1). No hand-tuned starting values.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any, cast

import lmfit
import numpy as np
import numpy.typing as npt
from scipy.special import expit

from .core import FloatArray, Separable, Terms

__all__ = [
    "two_exponentials",
    "power_law",
    "stretched_exponential",
    "asymptotic",
    "asymptotic_to_knight",
    "asymptotic_implicit",
    "fermi_dirac",
    "step_profile",
    "TwoExponentialsModel",
    "PowerLawModel",
    "StretchedExponentialModel",
    "AsymptoticModel",
    "ImplicitAsymptoticModel",
    "FermiDiracModel",
    "StepProfileModel",
    "EXTRA_PARAMETERS",
    "RestartsMixin",
    "RESTARTS",
    "knight_terms",
    "two_exponentials_terms",
    "power_law_terms",
    "stretched_exponential_terms",
    "KNIGHT_SEPARABLE",
]

#: Parameters read from the data and held fixed in the fit that still count as estimated
#: in AIC/BIC (law name -> number); none at present (the step's interface is fitted).
EXTRA_PARAMETERS: dict[str, int] = {}

_TINY = 1e-12


# ---------------------------------------------------------------------------- functions
def two_exponentials(t: npt.ArrayLike, rho_inf: float = 0.95, A1: float = 0.05,
                     tau1: float = 1e2, A2: float = 0.05, tau2: float = 1e4) -> FloatArray:
    """Sum of two exponential approaches (Barker and Mehta).

    ``rho(t) = rho_inf - A1 exp(-t/tau1) - A2 exp(-t/tau2)``.

    Parameters
    ----------
    t : array_like
        Time since the origin.
    rho_inf : float
        Final density.
    A1, A2 : float
        Amplitudes (>= 0) of the fast and slow modes.
    tau1, tau2 : float
        Relaxation times (> 0), ``tau1 <= tau2`` by convention.
    """
    t = np.asarray(t, dtype=float)
    return rho_inf - A1 * np.exp(-t / tau1) - A2 * np.exp(-t / tau2)


def power_law(t: npt.ArrayLike, rho_inf: float = 0.95, A: float = 0.1, tau: float = 1e3,
              p: float = 0.5) -> FloatArray:
    """Power-law approach to the final density.

    ``rho(t) = rho_inf - A (1 + t/tau)^(-p)``. Hong et al.'s diffusing voids give a
    height reduction ``t^z`` with ``z = 1`` until saturation; this is the general
    algebraic approach (the exponent ``p`` is free).
    """
    t = np.asarray(t, dtype=float)
    return rho_inf - A * (1.0 + t / tau) ** (-p)


def stretched_exponential(t: npt.ArrayLike, rho_inf: float = 0.95, A: float = 0.1,
                          tau: float = 1e3, beta: float = 0.5) -> FloatArray:
    """Stretched exponential (Kohlrausch) approach (Philippe and Bideau).

    ``rho(t) = rho_inf - A exp(-(t/tau)^beta)``, ``0 < beta``.
    """
    t = np.asarray(t, dtype=float)
    return rho_inf - A * np.exp(-((np.maximum(t, 0.0) / tau) ** beta))


def asymptotic(t: npt.ArrayLike, c: float = 5e-3, d: float = 10.0,
               gamma: float = 1.0) -> FloatArray:
    """The paper's asymptotic law Eq. (30).

    ``rho(t) = 1 - [1/(gamma ln d)] / [1 + ln(1 + c t/d) / ln d]``, which is the same
    function as ``1 - 1/(gamma ln(d + c t))``. The paper's theory gives
    ``c = D e^{1/gamma} / B`` and ``d = gamma (1 - rho_0)^2 e^{1/(gamma (1 - rho_0))}``
    (Eq. (28)); here both are fitted constants.

    Parameters
    ----------
    t : array_like
        Time since the origin.
    c : float
        Rate constant (> 0).
    d : float
        Integration constant (> 1, so that ``ln d > 0``).
    gamma : float
        Tapping parameter of the mobility (fixed at the run's value by default).
    """
    t = np.asarray(t, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return 1.0 - 1.0 / (gamma * np.log(d + c * t))


def asymptotic_to_knight(c: float | FloatArray, d: float | FloatArray,
                         gamma: float | FloatArray) -> dict[str, Any]:
    """Eq. (30) in the parameters of Eq. (1).

    Returns ``dict(rho_inf=1, delta_rho_inf=1/(gamma ln d), G=1/ln d, tau=d/c)``.
    """
    ln_d = np.log(d)
    return {"rho_inf": 1.0 + 0.0 * ln_d, "delta_rho_inf": 1.0 / (gamma * ln_d),
            "G": 1.0 / ln_d, "tau": d / c}


def asymptotic_implicit(t: npt.ArrayLike, c: float = 5e-3, d: float = 10.0,
                        gamma: float = 1.0) -> FloatArray:
    """The paper's Eq. (28) solved for rho: ``gamma (1-rho)^2 e^{1/(gamma (1-rho))} = c t + d``.

    With ``u = 1/(gamma (1 - rho))`` the equation reads ``e^u / (gamma u^2) = Y`` with
    ``Y = c t + d``, whose large root is ``u = -2 W_{-1}(-1 / (2 sqrt(gamma Y)))``
    (Lambert W, lower branch). Eq. (30) keeps only ``u = ln Y``; this keeps the
    ``ln gamma + 2 ln(1 - rho)`` terms that Eq. (30) neglects. Below the branch point
    ``gamma Y < e^2/4`` there is no solution; the function returns the branch point's
    ``u = 2`` (rho = 1 - 1/(2 gamma)) there, which keeps it continuous.

    Parameters
    ----------
    t : array_like
        Time since the origin.
    c, d : float
        The constants of Eq. (28) (theory: ``c = D e^{1/gamma}/B``, ``d`` from rho(0)).
    gamma : float
        Tapping parameter (fixed at the run's value by default).
    """
    from scipy.special import lambertw

    t = np.asarray(t, dtype=float)
    Y = c * t + d
    with np.errstate(invalid="ignore", divide="ignore"):
        arg = -1.0 / (2.0 * np.sqrt(gamma * np.maximum(Y, 0.0)))
        arg = np.maximum(arg, -1.0 / math.e)
        u = -2.0 * np.real(lambertw(arg, k=-1))
        u = np.where(np.isfinite(u), u, np.inf)
        return 1.0 - 1.0 / (gamma * u)


def fermi_dirac(z: npt.ArrayLike, rho_0: float = 0.9, mu: float = 500.0,
                T: float = 1.0) -> FloatArray:
    """Generalised Fermi-Dirac profile (Hayakawa and Hong) over the whole column.

    ``rho(z) = rho_0 / (1 + exp((z - mu)/T))``: a smooth boundary layer of width ``T``
    around ``mu`` instead of a sharp interface.
    """
    z = np.asarray(z, dtype=float)
    return rho_0 * expit(-(z - mu) / T)


def step_profile(z: npt.ArrayLike, rho_1: float = 0.95, s: float = 5e-4, beta: float = 2.0,
                 b: float = 500.0) -> FloatArray:
    """Eq. (14) holding Eq. (13) on the lattice: ``rho_1 - s (ln z)^beta`` below b, 0 above.

    ``b`` is the interface position, continuous: sites ``z <= floor(b)`` hold the
    particle phase, the next site holds the fraction ``b - floor(b)`` of it (the cell
    average of the continuum step at b), the sites above are empty. For integer ``b``
    this is exactly Eq. (14): ``rho = rho_p(z)`` for ``z <= b``, 0 for ``z > b``.

    Parameters
    ----------
    z : array_like
        Sites, z >= 1.
    rho_1, s, beta : float
        Eq. (13): density at z = 1, amplitude (>= 0), exponent.
    b : float
        Interface position (a fitted parameter).
    """
    z = np.asarray(z, dtype=float)
    inside = rho_1 - s * np.log(np.maximum(z, 1.0)) ** beta
    fill = np.clip(b - z + 1.0, 0.0, 1.0)
    return inside * fill


# ------------------------------------------------------------- separable forms
# Each relaxation law with a final density is linear in rho_inf and its amplitudes:
# rho(t) = Phi(t; theta) @ c with the columns below. ``*_terms(t, *theta)`` returns
# (f0, df0, Phi, dPhi) as :class:`granlog.fit.core.Separable` wants them, dPhi the
# derivatives of the columns with respect to theta (n, m, q).
def knight_terms(t: FloatArray, G: float, tau: float) -> Terms:
    """Eq. (1) as ``rho_inf * 1 + delta_rho_inf * (-1 / (1 + G ln(1 + t/tau)))``."""
    u = np.log1p(t / tau)
    f = 1.0 / (1.0 + G * u)
    Phi = np.stack([np.ones_like(t), -f], axis=-1)
    dPhi = np.zeros((t.size, 2, 2))
    dPhi[:, 1, 0] = u * f * f
    dPhi[:, 1, 1] = -G * t / (tau * (tau + t)) * f * f
    return None, None, Phi, dPhi


def two_exponentials_terms(t: FloatArray, tau1: float, tau2: float) -> Terms:
    """:func:`two_exponentials` as ``rho_inf - A1 e^{-t/tau1} - A2 e^{-t/tau2}``."""
    e1, e2 = np.exp(-t / tau1), np.exp(-t / tau2)
    Phi = np.stack([np.ones_like(t), -e1, -e2], axis=-1)
    dPhi = np.zeros((t.size, 3, 2))
    dPhi[:, 1, 0] = -e1 * t / tau1**2
    dPhi[:, 2, 1] = -e2 * t / tau2**2
    return None, None, Phi, dPhi


def power_law_terms(t: FloatArray, tau: float, p: float) -> Terms:
    """:func:`power_law` as ``rho_inf * 1 + A * (-(1 + t/tau)^(-p))``."""
    w = np.log1p(t / tau)
    g = np.exp(-p * w)
    Phi = np.stack([np.ones_like(t), -g], axis=-1)
    dPhi = np.zeros((t.size, 2, 2))
    dPhi[:, 1, 0] = -p * g * t / (tau * (tau + t))
    dPhi[:, 1, 1] = g * w
    return None, None, Phi, dPhi


def stretched_exponential_terms(t: FloatArray, tau: float, beta: float) -> Terms:
    """:func:`stretched_exponential` as ``rho_inf * 1 + A * (-exp(-(t/tau)^beta))``."""
    tp = np.maximum(t, 0.0)
    ln = np.log(np.where(tp > 0, tp, 1.0) / tau)
    xb = np.where(tp > 0, np.exp(beta * ln), 0.0)
    e = np.exp(-xb)
    Phi = np.stack([np.ones_like(t), -e], axis=-1)
    dPhi = np.zeros((t.size, 2, 2))
    dPhi[:, 1, 0] = -e * xb * beta / tau
    dPhi[:, 1, 1] = np.where(tp > 0, e * xb * ln, 0.0)
    return None, None, Phi, dPhi


def asymptotic_terms(t: FloatArray, c: float, d: float, gamma: float) -> Terms:
    """Eq. (30) as a :class:`~granlog.fit.core.Separable` with no linear parameter.

    ``f0 = 1 - 1/(gamma L)`` with ``L = ln(d + c t)``, and its derivatives with respect
    to ``(c, d, gamma)``: ``t/(gamma L^2 (d + c t))``, ``1/(gamma L^2 (d + c t))``,
    ``1/(gamma^2 L)``. The projection is then Levenberg-Marquardt on (log c, log(d - 1))
    with the analytic Jacobian (:func:`granlog.fit.core.solve_separable`).
    """
    Y = d + c * t
    L = np.log(Y)
    f0 = 1.0 - 1.0 / (gamma * L)
    w = 1.0 / (gamma * L * L * Y)
    df0 = np.stack([t * w, w, 1.0 / (gamma * gamma * L)], axis=-1)
    return f0, df0, np.zeros((t.size, 0)), np.zeros((t.size, 0, 3))


def asymptotic_implicit_terms(t: FloatArray, c: float, d: float, gamma: float) -> Terms:
    """Eq. (28) (:func:`asymptotic_implicit`) as a :class:`~granlog.fit.core.Separable`
    with no linear parameter.

    With ``u = 1/(gamma (1 - rho))`` solving ``u - ln gamma - 2 ln u = ln Y``, ``Y = c t +
    d``: ``du/dY = 1/(Y (1 - 2/u))``, ``du/dgamma = 1/(gamma (1 - 2/u))`` and ``drho =
    du/(gamma u^2) + dgamma/(gamma^2 u)``. Below the branch point (``u = 2``, where the
    function is held constant) the derivatives are 0.
    """
    f0 = asymptotic_implicit(t, c, d, gamma)
    u = 1.0 / (gamma * (1.0 - f0))
    Y = c * t + d
    live = u > 2.0 * (1.0 + 1e-12)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(live, 1.0 / (1.0 - 2.0 / u), 0.0)
        dr_du = 1.0 / (gamma * u * u)
        w = dr_du * k / Y
        dg = np.where(live, 1.0 / (gamma * gamma * u) + dr_du * k / gamma, 0.0)
    df0 = np.stack([np.where(live, t * w, 0.0), np.where(live, w, 0.0), dg], axis=-1)
    return f0, df0, np.zeros((t.size, 0)), np.zeros((t.size, 0, 3))


def _fixed_gamma(terms: Callable[..., Terms], gamma: float) -> Callable[..., Terms]:
    """``terms(t, c, d)`` of a law whose gamma is fixed at ``gamma`` (derivatives in c, d)."""
    def fixed(t: FloatArray, c: float, d: float) -> Terms:
        f0, df0, Phi, _ = terms(t, c, d, gamma)
        assert df0 is not None
        return f0, df0[:, :2], Phi, np.zeros((t.size, 0, 2))
    return fixed


#: Eq. (1) as a separable law (for :func:`granlog.fit.core.refine_separable`).
KNIGHT_SEPARABLE = Separable(nonlinear=("G", "tau"), linear=("rho_inf", "delta_rho_inf"),
                             terms=knight_terms)


# ------------------------------------------------------------------------ guess helpers
def _finite(x: npt.ArrayLike, y: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    return x[ok], y[ok]


def _time_grid(t: FloatArray, n: int = 36) -> FloatArray:
    """Log-spaced candidate times spanning the data (a decade beyond each end)."""
    pos = t[t > 0]
    if pos.size == 0:
        return np.array([1.0])
    return np.logspace(np.log10(pos.min()) - 1.0, np.log10(pos.max()) + 1.0, n)


#: Grid points solved at once by :func:`_varpro` (bounds its memory: 8 bytes x n x m each).
_VARPRO_BATCH_ELEMENTS = 2_000_000


Basis = Callable[..., npt.ArrayLike]
Accept = Callable[[FloatArray], npt.ArrayLike]


def _varpro(y: FloatArray, grid: Iterable[Sequence[float]], basis: Basis,
            ok: Accept | None = None) -> tuple[Sequence[float] | None, FloatArray | None]:
    """Best grid point of a variable-projection scan.

    For each tuple ``q`` of nonlinear parameters in ``grid``, the linear ones come from
    least squares on the design matrix of ``q``. ``basis`` is vectorised: called with one
    array per nonlinear parameter (shape (g,)), it returns the g stacked design matrices
    (g, n, m), solved together by QR, in batches of at most ``_VARPRO_BATCH_ELEMENTS``
    matrix elements (rank-deficient ones, rare, one by one with
    :func:`numpy.linalg.lstsq`). ``ok(coef)`` rejects unphysical solutions (``coef`` of
    shape (m, g), result of shape (g,)). Returns ``(q, coef)`` of the smallest residual
    (the first such grid point), or ``(None, None)``.
    """
    grid = list(grid)
    if not grid:
        return None, None
    cols = [np.array([q[k] for q in grid], dtype=float) for k in range(len(grid[0]))]
    probe = np.asarray(basis(*[c[:1] for c in cols]))
    step = max(1, _VARPRO_BATCH_ELEMENTS // max(1, probe[0].size))
    rss: list[FloatArray] = []
    coefs: list[FloatArray] = []
    for lo in range(0, len(grid), step):
        r, coef = _varpro_batch(y, [c[lo:lo + step] for c in cols], basis, ok)
        rss.append(r)
        coefs.append(coef)
    r, coef = np.concatenate(rss), np.concatenate(coefs)
    if not np.isfinite(r).any():
        return None, None
    k = int(np.argmin(r))
    return grid[k], coef[k]


def _varpro_batch(y: FloatArray, cols: Sequence[FloatArray], basis: Basis,
                  ok: Accept | None) -> tuple[FloatArray, FloatArray]:
    """Residuals (inf where rejected) and coefficients of a batch of grid points."""
    with np.errstate(all="ignore"):
        M = np.asarray(basis(*cols), dtype=float)
    finite = np.all(np.isfinite(M), axis=(1, 2))
    M = np.where(finite[:, None, None], M, 0.0)
    with np.errstate(all="ignore"):
        Q, R = np.linalg.qr(M)
        diag = np.abs(np.diagonal(R, axis1=1, axis2=2))
        full = np.all(diag > 1e-10 * np.maximum(diag.max(axis=1, keepdims=True), 1e-300),
                      axis=1)
        R = np.where(full[:, None, None], R, np.eye(R.shape[-1]))
        coef = np.linalg.solve(R, np.einsum("gnm,n->gm", Q, y)[..., None])[..., 0]
    for k in np.nonzero(finite & ~full)[0]:
        coef[k] = np.linalg.lstsq(M[k], y, rcond=None)[0]
    r = np.sum((np.einsum("gnm,gm->gn", M, coef) - y) ** 2, axis=1)
    good = finite & np.isfinite(r)
    if ok is not None:
        good &= np.asarray(ok(coef.T), dtype=bool)
    return np.where(good, r, np.inf), coef


def _columns(n_grid: int, *cols: npt.ArrayLike) -> FloatArray:
    """Stack design-matrix columns, each (n,) or (g, n), into g matrices (g, n, m)."""
    n = np.shape(cols[0])[-1]
    return np.stack([np.broadcast_to(c, (n_grid, n)) for c in cols], axis=-1)


def _rho_inf_start(y: FloatArray, coef0: float | None = None) -> float:
    """A starting final density: the least-squares one if physical, else just above max y."""
    top = float(np.max(y))
    if coef0 is not None and np.isfinite(coef0) and top <= coef0 <= 1.0:
        return float(coef0)
    return min(1.0 - 1e-6, top + 0.1 * (1.0 - top))


def _physical(coef: FloatArray) -> npt.NDArray[np.bool_]:
    """rho_inf <= 1 and amplitudes >= 0 (``coef`` of shape (m,) or (m, g))."""
    return (coef[0] <= 1.0) & np.all(coef[1:] >= 0.0, axis=0)


def _fallback_amplitude(y: FloatArray) -> float:
    return max(float(np.max(y) - np.min(y)), 1e-6)


#: Default number of restarts of a fit that ends unconverged (see :class:`RestartsMixin`).
RESTARTS = 4


class RestartsMixin:
    """``fit()`` that restarts an unconverged fit from where it stopped.

    Over a short window several of these laws are nearly degenerate (for t >> tau the
    combinations ``A tau^p`` or ``(1/G - ln tau, delta_rho_inf/G)`` are all the data
    fix), and Levenberg-Marquardt crawls along the valley until ``max_nfev``. A fit that
    ends unconverged or without error bars is restarted from its end point (fresh
    damping) up to ``restarts`` times; the result of smallest chi-square is returned,
    a converged one preferred at equal chi-square. The judgement (success, bounds) is
    left to :func:`granlog.fit.core.fit_slice`.
    """

    restarts = RESTARTS

    def fit(self, data: npt.ArrayLike, params: Any = None, **kwargs: Any) -> Any:
        """lmfit's ``Model.fit``, restarted from its end point while unconverged."""
        fit = cast(Any, super()).fit  # the Model this is mixed into
        best = fit(data, params, **kwargs)
        for _ in range(int(self.restarts)):
            if best.success and best.errorbars:
                break
            try:
                r = fit(data, best.params, **kwargs)
            except Exception:  # noqa: BLE001 (keep the result we have)
                break
            better = r.chisqr < best.chisqr * (1.0 - 1e-9)
            same_but_ok = (r.success and r.errorbars and r.chisqr <= best.chisqr * (1 + 1e-9))
            if better or same_but_ok:
                best = r
            else:
                break
        return best


class _Law(RestartsMixin, lmfit.Model):
    """An lmfit Model with granlog's defaults: independent variable ``t`` or ``z``."""

    _var = "t"

    def __init__(self, func: Callable[..., Any], independent_vars: Sequence[str] | None = None,
                 prefix: str = "", nan_policy: str = "omit", **kwargs: Any) -> None:
        kwargs.update({"prefix": prefix, "nan_policy": nan_policy,
                       "independent_vars": list(independent_vars or [self._var])})
        super().__init__(func, **kwargs)
        self._set_hints()

    def _set_hints(self) -> None:  # pragma: no cover - overridden
        pass

    def _x(self, x: npt.ArrayLike | None, kwargs: dict[str, Any]) -> npt.ArrayLike:
        if x is None:
            x = kwargs.pop(self._var, None)
        if x is None:
            raise TypeError(f"guess() needs the independent variable {self._var!r}")
        return x

    def _params(self, kwargs: dict[str, Any], **values: float) -> Any:
        pars = self.make_params()
        for name, v in values.items():
            p = pars[self.prefix + name]
            lo, hi = p.min, p.max
            v = float(v)
            if np.isfinite(lo):
                v = max(v, lo + _TINY * max(1.0, abs(lo)))
            if np.isfinite(hi):
                v = min(v, hi - _TINY * max(1.0, abs(hi)))
            p.set(value=v)
        return lmfit.models.update_param_vals(pars, self.prefix, **kwargs)


# ------------------------------------------------------------------------ relaxation
class TwoExponentialsModel(_Law):
    """lmfit Model of :func:`two_exponentials`; ``guess`` keeps ``tau1 < tau2``."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(two_exponentials, **kwargs)

    def _set_hints(self) -> None:
        self.set_param_hint("rho_inf", min=0.0, max=1.0)
        for k in ("A1", "A2"):
            self.set_param_hint(k, min=0.0)
        for k in ("tau1", "tau2"):
            self.set_param_hint(k, min=_TINY)

    @staticmethod
    def separable() -> Separable:
        """The law as a :class:`~granlog.fit.core.Separable` (rho_inf, A1, A2 linear)."""
        return Separable(nonlinear=("tau1", "tau2"), linear=("rho_inf", "A1", "A2"),
                         terms=two_exponentials_terms)

    def guess(self, data: npt.ArrayLike, t: npt.ArrayLike | None = None, **kwargs: Any) -> Any:
        """Scan ``tau1 < tau2`` on a log grid; ``rho_inf``, ``A1``, ``A2`` by least squares."""
        t, y = _finite(self._x(t, kwargs), data)
        taus = _time_grid(t, 30)
        grid = [(a, b) for a, b in itertools.combinations(taus, 2)]
        q, coef = _varpro(
            y, grid,
            lambda a, b: _columns(a.size, np.ones_like(t), -np.exp(-t / a[:, None]),
                                  -np.exp(-t / b[:, None])),
            ok=_physical,
        )
        if q is None or coef is None:
            amp = _fallback_amplitude(y)
            return self._params(kwargs, rho_inf=_rho_inf_start(y), A1=amp / 2, A2=amp / 2,
                                tau1=taus[len(taus) // 3], tau2=taus[2 * len(taus) // 3])
        return self._params(kwargs, rho_inf=coef[0], A1=max(coef[1], 1e-9),
                            A2=max(coef[2], 1e-9), tau1=q[0], tau2=q[1])


class PowerLawModel(_Law):
    """lmfit Model of :func:`power_law`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(power_law, **kwargs)

    def _set_hints(self) -> None:
        self.set_param_hint("rho_inf", min=0.0, max=1.0)
        self.set_param_hint("A", min=0.0)
        self.set_param_hint("tau", min=_TINY)
        self.set_param_hint("p", min=1e-4, max=50.0)

    @staticmethod
    def separable() -> Separable:
        """The law as a :class:`~granlog.fit.core.Separable` (rho_inf, A linear)."""
        return Separable(nonlinear=("tau", "p"), linear=("rho_inf", "A"),
                         terms=power_law_terms)

    def guess(self, data: npt.ArrayLike, t: npt.ArrayLike | None = None, **kwargs: Any) -> Any:
        """Scan ``(tau, p)`` on a grid; ``rho_inf`` and ``A`` by least squares."""
        t, y = _finite(self._x(t, kwargs), data)
        grid = list(itertools.product(_time_grid(t, 30), np.logspace(-2, 1, 25)))
        q, coef = _varpro(
            y, grid, lambda tau, p: _columns(tau.size, np.ones_like(t),
                                             -(1 + t / tau[:, None]) ** -p[:, None]),
            ok=_physical,
        )
        if q is None or coef is None:
            return self._params(kwargs, rho_inf=_rho_inf_start(y), A=_fallback_amplitude(y),
                                tau=np.median(t[t > 0]) if np.any(t > 0) else 1.0, p=0.5)
        return self._params(kwargs, rho_inf=coef[0], A=max(coef[1], 1e-9), tau=q[0], p=q[1])


class StretchedExponentialModel(_Law):
    """lmfit Model of :func:`stretched_exponential`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(stretched_exponential, **kwargs)

    def _set_hints(self) -> None:
        self.set_param_hint("rho_inf", min=0.0, max=1.0)
        self.set_param_hint("A", min=0.0)
        self.set_param_hint("tau", min=_TINY)
        self.set_param_hint("beta", min=1e-3, max=3.0)

    @staticmethod
    def separable() -> Separable:
        """The law as a :class:`~granlog.fit.core.Separable` (rho_inf, A linear)."""
        return Separable(nonlinear=("tau", "beta"), linear=("rho_inf", "A"),
                         terms=stretched_exponential_terms)

    def guess(self, data: npt.ArrayLike, t: npt.ArrayLike | None = None, **kwargs: Any) -> Any:
        """Scan ``(tau, beta)`` on a grid; ``rho_inf`` and ``A`` by least squares."""
        t, y = _finite(self._x(t, kwargs), data)
        tp = np.maximum(t, 0.0)
        grid = list(itertools.product(_time_grid(t, 30), np.logspace(-2, np.log10(2.0), 25)))
        q, coef = _varpro(
            y, grid,
            lambda tau, beta: _columns(tau.size, np.ones_like(t),
                                       -np.exp(-((tp / tau[:, None]) ** beta[:, None]))),
            ok=_physical,
        )
        if q is None or coef is None:
            return self._params(kwargs, rho_inf=_rho_inf_start(y), A=_fallback_amplitude(y),
                                tau=np.median(t[t > 0]) if np.any(t > 0) else 1.0, beta=0.5)
        return self._params(kwargs, rho_inf=coef[0], A=max(coef[1], 1e-9), tau=q[0],
                            beta=q[1])


class AsymptoticModel(_Law):
    """lmfit Model of Eq. (30), :func:`asymptotic`, with ``gamma`` fixed by default.

    Parameters
    ----------
    gamma : float
        The run's tapping parameter (starting value when ``free_gamma``).
    free_gamma : bool
        Fit ``gamma`` too (Eq. (30) becomes Eq. (1) with ``rho_inf = 1``).
    """

    def __init__(self, gamma: float = 1.0, free_gamma: bool = False, **kwargs: Any) -> None:
        self.gamma = float(gamma)
        self.free_gamma = bool(free_gamma)
        super().__init__(asymptotic, **kwargs)

    def _set_hints(self) -> None:
        self.set_param_hint("c", min=_TINY)
        self.set_param_hint("d", min=1.0 + 1e-9)
        self.set_param_hint("gamma", value=self.gamma, min=_TINY, vary=self.free_gamma)

    #: The law's value and derivatives in (c, d, gamma) (see :meth:`separable`).
    _terms = staticmethod(asymptotic_terms)

    def separable(self) -> Separable:
        """The law as a :class:`~granlog.fit.core.Separable` without linear parameters.

        Its projection (:func:`granlog.fit.core.refine_separable`) is Levenberg-Marquardt
        in logarithmic coordinates with the analytic Jacobian: over a short window ``c``
        and ``d`` are nearly degenerate and lmfit, from the guess, crawls along the
        valley for thousands of evaluations. Nonlinear parameters ``(c, d)``, with the
        model's fixed ``gamma``, or ``(c, d, gamma)`` when ``free_gamma``.
        """
        if self.free_gamma:
            return Separable(nonlinear=("c", "d", "gamma"), linear=(), terms=self._terms)
        return Separable(nonlinear=("c", "d"), linear=(),
                         terms=_fixed_gamma(self._terms, self.gamma))

    def guess(self, data: npt.ArrayLike, t: npt.ArrayLike | None = None,
              gamma: float | None = None, **kwargs: Any) -> Any:
        """From ``u = 1/(gamma (1 - rho)) = ln(d + c t)``.

        ``exp(u)`` is linear in ``t`` under Eq. (30): a least-squares line through
        ``(t, exp(u))`` (on a log grid of ``tau = d/c`` when the line is unphysical)
        gives ``c`` and ``d``.
        """
        t, y = _finite(self._x(t, kwargs), data)
        g = self.gamma if gamma is None else float(gamma)
        c, d = _guess_cd(t, y, g, self._log_y, self.func, self._d_min(g))
        vals = {"c": c, "d": d}
        if gamma is not None:
            vals["gamma"] = g
        return self._params(kwargs, **vals)

    @staticmethod
    def _log_y(e: FloatArray, g: float) -> FloatArray:
        """ln(c t + d) as a function of e = 1 - rho under Eq. (30)."""
        return 1.0 / (g * e)

    @staticmethod
    def _d_min(g: float) -> float:
        return 1.0


class ImplicitAsymptoticModel(AsymptoticModel):
    """lmfit Model of Eq. (28), :func:`asymptotic_implicit`; gamma fixed by default.

    ``d`` is bounded below by the branch point ``e^2 / (4 gamma)`` of Eq. (28) (at the
    run's gamma; when ``free_gamma`` the bound is that of the starting gamma).
    """

    def __init__(self, gamma: float = 1.0, free_gamma: bool = False, **kwargs: Any) -> None:
        self.gamma = float(gamma)
        self.free_gamma = bool(free_gamma)
        _Law.__init__(self, asymptotic_implicit, **kwargs)

    def _set_hints(self) -> None:
        self.set_param_hint("c", min=_TINY)
        self.set_param_hint("d", min=self._d_min(self.gamma))
        self.set_param_hint("gamma", value=self.gamma, min=_TINY, vary=self.free_gamma)

    _terms = staticmethod(asymptotic_implicit_terms)

    @staticmethod
    def _log_y(e: FloatArray, g: float) -> FloatArray:
        """ln(c t + d) as a function of e = 1 - rho under Eq. (28)."""
        return np.log(g) + 2.0 * np.log(e) + 1.0 / (g * e)

    @staticmethod
    def _d_min(g: float) -> float:
        return math.e**2 / (4.0 * g) * (1.0 + 1e-9)


def _guess_cd(t: FloatArray, y: FloatArray, g: float,
              log_y: Callable[[FloatArray, float], FloatArray],
              func: Callable[..., FloatArray], d_min: float) -> tuple[float, float]:
    """(c, d) of Eq. (28)/(30) from the data: ``ln(c t + d) = log_y(1 - rho)``.

    For each ``tau = d/c`` on a log grid, ``ln d = mean(log_y - ln(1 + t/tau))``; the
    pair of smallest squared residual in rho is returned.
    """
    with np.errstate(all="ignore"):
        ly = log_y(np.clip(1.0 - y, 1e-300, None), g)
    best = np.inf
    c: float | None = None
    d: float | None = None
    for tau in _time_grid(t, 60):
        ln_d = float(np.mean(ly - np.log1p(t / tau)))
        if not np.isfinite(ln_d):
            continue
        dd = max(np.exp(min(ln_d, 700.0)), d_min * (1 + 1e-6))
        with np.errstate(all="ignore"):
            r = float(np.sum((func(t, dd / tau, dd, g) - y) ** 2))
        if r < best:
            best, c, d = r, dd / tau, dd
    if c is None or d is None:
        return 1e-3, max(math.e, d_min * 2)
    return c, d


# --------------------------------------------------------------------------- profiles
class FermiDiracModel(_Law):
    """lmfit Model of :func:`fermi_dirac` (independent variable ``z``)."""

    _var = "z"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(fermi_dirac, **kwargs)

    def _set_hints(self) -> None:
        self.set_param_hint("rho_0", min=0.0, max=1.0)
        self.set_param_hint("mu", min=0.0)
        self.set_param_hint("T", min=1e-3)

    def guess(self, data: npt.ArrayLike, z: npt.ArrayLike | None = None, **kwargs: Any) -> Any:
        """``rho_0`` the bulk density, ``mu`` where the profile falls to rho_0/2, ``T = 1``."""
        z, y = _finite(self._x(z, kwargs), data)
        top = float(np.max(y)) if y.size else 1.0
        order = np.argsort(z)
        zs, ys = z[order], y[order]
        above = np.nonzero(ys > 0.5 * top)[0]
        mu = float(zs[above[-1]] + 0.5) if above.size else float(np.median(zs))
        bulk = ys[ys > 0.5 * top]
        rho_0 = float(np.median(bulk)) if bulk.size else top
        return self._params(kwargs, rho_0=rho_0, mu=mu, T=1.0)


class StepProfileModel(_Law):
    """lmfit Model of :func:`step_profile`, Eq. (14) with Eq. (13), the interface fitted.

    ``threshold``: a site counts as occupied when rho > threshold (the run's
    ``interface_threshold``) and rho > 5% of the densest site; the guess starts ``b``
    at the top-most occupied site.
    """

    _var = "z"
    threshold = 1e-6

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(step_profile, **kwargs)

    def _set_hints(self) -> None:
        self.set_param_hint("rho_1", min=0.0, max=1.0)
        self.set_param_hint("s", min=0.0)
        self.set_param_hint("beta", min=1e-3, max=10.0)
        self.set_param_hint("b", min=0.0)

    def guess(self, data: npt.ArrayLike, z: npt.ArrayLike | None = None, **kwargs: Any) -> Any:
        """A scan of ``beta`` with ``rho_1`` and ``s`` by least squares on the bulk
        (sites 2 .. top - 3, the top being the top-most occupied site), then ``b`` from
        the filling of the top site: ``b = top - 1 + rho(top) / rho_p(top)``."""
        z, y = _finite(self._x(z, kwargs), data)
        # occupied: above the run's threshold and above 5% of the densest site (noise-proof)
        occ = z[y > max(self.threshold, 0.05 * float(np.max(y, initial=0.0)))]
        top = float(occ.max()) if occ.size else float(z.max())
        bulk = (z >= 2) & (z <= top - 3)
        if bulk.sum() < 3:
            bulk = z <= top
        zi, yi = z[bulk], y[bulk]
        lz = np.log(np.maximum(zi, 1.0))
        q, coef = _varpro(
            yi, [(beta,) for beta in np.linspace(0.2, 4.0, 39)],
            lambda beta: _columns(beta.size, np.ones_like(zi), -(lz ** beta[:, None])),
            ok=lambda cf: (cf[0] <= 1.0) & (cf[1] >= 0.0),
        )
        if q is None or coef is None:
            rho_1, s_, beta = (float(np.max(yi)) if yi.size else 0.5), 1e-6, 1.0
        else:
            rho_1, s_, beta = coef[0], max(coef[1], 1e-12), q[0]
        at_top = y[z == top]
        rp = rho_1 - s_ * np.log(max(top, 1.0)) ** beta
        frac = float(np.clip(at_top[0] / rp, 0.0, 1.0)) if at_top.size and rp > 0 else 1.0
        return self._params(kwargs, rho_1=rho_1, s=s_, beta=beta, b=top - 1.0 + frac)


# ------------------------------------------------------------------------ registry
def _register() -> None:
    """Add the competing laws to :data:`granlog.fit.registry.LAWS` (idempotent)."""
    from .registry import LAWS, Law, register_law

    entries = [
        Law(name="two_exp", kind="relaxation", model=TwoExponentialsModel,
            equation="Barker and Mehta (two modes)",
            expression="rho(t) = rho_inf - A1 exp(-t/tau1) - A2 exp(-t/tau2)",
            archive_kind="fit_two_exp"),
        Law(name="power", kind="relaxation", model=PowerLawModel,
            equation="power-law approach (after Hong et al.)",
            expression="rho(t) = rho_inf - A (1 + t/tau)^(-p)", archive_kind="fit_power"),
        Law(name="stretched", kind="relaxation", model=StretchedExponentialModel,
            equation="stretched exponential (Philippe and Bideau)",
            expression="rho(t) = rho_inf - A exp(-(t/tau)^beta)",
            archive_kind="fit_stretched"),
        Law(name="asymptotic", kind="relaxation", model=AsymptoticModel,
            equation="Eq. (30)",
            expression="rho(t) = 1 - (1/(gamma ln d)) / (1 + ln(1 + c t/d) / ln d), gamma "
                       "fixed (compare_laws: the run's; fit_relaxation: 1 unless "
                       "guess_kws={'gamma': ...})",
            archive_kind="fit_asymptotic"),
        Law(name="implicit", kind="relaxation", model=ImplicitAsymptoticModel,
            equation="Eq. (28)",
            expression="gamma (1-rho)^2 exp(1/(gamma (1-rho))) = c t + d solved for rho "
                       "(Lambert W), gamma fixed (compare_laws: the run's; fit_relaxation: "
                       "1 unless guess_kws={'gamma': ...})",
            archive_kind="fit_implicit"),
        Law(name="fermi_dirac", kind="profile", model=FermiDiracModel,
            equation="generalised Fermi-Dirac (Hayakawa and Hong)",
            expression="rho(z) = rho_0 / (1 + exp((z - mu)/T)), whole column",
            variable="rho", sites="column", archive_kind="fit_fermi_dirac"),
        Law(name="step", kind="profile", model=StepProfileModel,
            equation="Eq. (14) holding Eq. (13)",
            expression="rho(z) = rho_1 - s (ln z)^beta for z <= b, 0 above; b the fitted "
                       "interface (the site above floor(b) holds the fraction b - floor(b))",
            variable="rho", sites="column", archive_kind="fit_step"),
    ]
    for law in entries:
        if law.name not in LAWS:
            register_law(law)


_register()
