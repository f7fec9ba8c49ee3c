"""The asymptotic law Eq. (30) (``solver = "asymptotic"``) and its Knight parameters.

For a = 1 - epsilon, epsilon -> 0, the mean-field Eq. (23) becomes Eq. (24),
d epsilon/dt = -c exp(-1 / (gamma epsilon)) with c = D e^{1/gamma} / B; its integral
Eq. (27) with the expansion Eq. (26) of Ei gives Eq. (28),
gamma epsilon^2 e^{1/(gamma epsilon)} = c t + d with
d = gamma epsilon_0^2 e^{1/(gamma epsilon_0)}, and dropping ln gamma + 2 ln epsilon
against 1 / (gamma epsilon) in Eq. (29) gives the final form Eq. (30)

.. math:: \\rho(t) = 1 - \\frac{1 / (\\gamma \\ln d)}{1 + \\ln(1 + c t / d) / \\ln d},

which is the Knight law Eq. (1) with rho_inf = 1, delta_rho_inf = 1 / (gamma ln d),
G = 1 / ln d and tau = d / c (:func:`knight_parameters`).

granlog's conventions:

- c carries the mean-field prefactor k = ``scene.meanfield_prefactor`` of Eq. (23):
  c = k D e^{1/gamma} / B (k = 1 is Eq. (24)), so that Eq. (30) is the late-time
  form of the same equation the ``meanfield`` solver integrates.
- Fermi law: m(alpha) = 1 / (1 + e^{(alpha - 1)/gamma}) -> e^{1/gamma} e^{-alpha/gamma}
  as alpha = a / (1 - a) -> infinity, i.e. the exponential law with D e^{1/gamma}
  in place of D; so c gains a factor e^{1/gamma} (an extension, not in the paper).
- epsilon_0 = 1 - a(0) with a(0) = B / b(0) as in the mean field
  (:func:`granlog.solvers.meanfield.initial_bulk_density`); with origin = "gap" the
  clock starts where the mean-field a(t) reaches ``gap_threshold``, and
  epsilon_0 = 1 - gap_threshold.
- Eq. (30) needs ln d > 0; it is negative at early times when ln d is small
  (the expansion behind it holds for c t >> d): where it gives rho <= 0 the outputs
  are NaN (interface 0) and ``attrs["valid_from"]`` says from which time it is
  positive. ``density`` maps to the block as in the mean field: H = B^2 / (2 rho),
  interface = ceil(B / rho), gap = rho.

This module holds the mathematics; the solver (``solver = "asymptotic"``) is
:class:`granlog.solvers.closed_form.AsymptoticSolver`.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from ..errors import SceneError

__all__ = ["asymptotic_density", "asymptotic_constants", "knight_parameters"]


def asymptotic_constants(a0: float, B: float, D: float, gamma: float, law: str = "exponential",
                         k: float = 1.0) -> tuple[float, float]:
    """Constants c (Eq. (24)) and d (Eq. (28)) of Eq. (30).

    Parameters
    ----------
    a0 : float
        Bulk density at the start of the clock, 0 < a0 < 1.
    B, D, gamma : float
        Mass, rate constant and tapping parameter.
    law : {"exponential", "fermi"}
        Mobility law (the Fermi law multiplies c by e^{1/gamma}, see the module notes).
    k : float
        Mean-field prefactor (1 in the paper).

    Returns
    -------
    c, d : float
        ``c = k D e^{1/gamma} / B`` and ``d = gamma (1 - a0)^2 e^{1/(gamma (1 - a0))}``.
    """
    if not 0.0 < a0 < 1.0:
        raise SceneError(f"a0 = {a0!r} is out of range for Eq. (30): allowed (0, 1)")
    eps0 = 1.0 - a0
    if law not in ("exponential", "fermi"):
        raise SceneError(f"mobility = {law!r} is not 'exponential' or 'fermi'")
    # c = k D e^{1/gamma} / B (Fermi: e^{2/gamma}), computed from its logarithm
    log_c = math.log(k * D / B) + (2.0 if law == "fermi" else 1.0) / gamma
    if log_c > 709.0:
        raise SceneError(
            f"gamma = {gamma!r}: Eq. (30)'s constant c = k D e^(1/gamma) / B overflows "
            f"float64 ({law} law); use a larger gamma, or solver = 'meanfield' or 'ode'"
        )
    c = math.exp(log_c)
    x0 = 1.0 / (gamma * eps0)
    if x0 > 700:
        raise SceneError(
            f"a0 = {a0!r}: d = gamma (1 - a0)^2 exp(1 / (gamma (1 - a0))) overflows float64"
        )
    d = gamma * eps0**2 * math.exp(x0)
    return c, d


def knight_parameters(a0: float, B: float, D: float, gamma: float, law: str = "exponential",
                      k: float = 1.0) -> dict[str, float]:
    """Knight parameters of Eq. (1) equivalent to Eq. (30).

    Eq. (30) is Eq. (1), rho(t) = rho_inf - delta_rho_inf / (1 + G ln(1 + t / tau)),
    with

    - rho_inf = 1
    - delta_rho_inf = 1 / (gamma ln d)
    - G = 1 / ln d
    - tau = d / c

    and c, d from :func:`asymptotic_constants` (same arguments).

    Returns
    -------
    dict
        ``{"rho_inf", "delta_rho_inf", "G", "tau"}`` (floats); also ``"c"`` and ``"d"``.

    Raises
    ------
    SceneError
        When d <= 1 (ln d <= 0): Eq. (30) then has no Knight form with G > 0.
    """
    c, d = asymptotic_constants(a0, B, D, gamma, law, k)
    ln_d = math.log(d)
    if ln_d <= 0.0:
        raise SceneError(
            f"Eq. (30) needs d > 1, but d = {d:.6g} (ln d = {ln_d:.3g}) for a0 = {a0!r}, "
            f"gamma = {gamma!r}: start the clock at a denser state (origin = 'gap' with a "
            "larger gap_threshold) or use solver = 'meanfield'"
        )
    return {
        "rho_inf": 1.0,
        "delta_rho_inf": 1.0 / (gamma * ln_d),
        "G": 1.0 / ln_d,
        "tau": d / c,
        "c": c,
        "d": d,
    }


def asymptotic_density(t: npt.ArrayLike, a0: float, B: float, D: float, gamma: float,
                       law: str = "exponential", k: float = 1.0) -> npt.NDArray[np.float64]:

    """Eq. (30): rho(t) = 1 - (1 / (gamma ln d)) / (1 + ln(1 + c t / d) / ln d).

    Same arguments as :func:`asymptotic_constants`; ``t`` (array) counted from the time
    at which the bulk density is ``a0``. Values are returned as the formula gives them
    (they may be <= 0 at early times when ln d is small).
    """
    p = knight_parameters(a0, B, D, gamma, law, k)
    t = np.asarray(t, dtype=np.float64)
    return p["rho_inf"] - p["delta_rho_inf"] / (1.0 + p["G"] * np.log1p(t / p["tau"]))
