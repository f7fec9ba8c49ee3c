"""What a calibration may vary: the parameters, their starting values and bounds.

Seven parameters can be fitted (:data:`PARAMETERS`): five scene fields that enter the
model (``gamma``, ``D``, ``low``, ``high``, ``meanfield_prefactor``) and two parameters
of the observation:

* ``density_scale``: observed density = density_scale x (mean over seeds of the model
  density), e.g. volume fractions measured against a close packing that is not 1;
* ``time_scale``: model time = time_scale x observed time, e.g. taps counted in units
  other than the model's steps.

Starting values come from the scene (1 for the observation parameters); bounds from
the fields' valid ranges (:data:`granlog.fields.FIELDS_BY_NAME`), for ``D`` under the
map also from the stability bound (:func:`granlog.mobility.stability_bound`).

:func:`structural_degeneracies` names the combinations that no data can identify,
whatever the noise: under the continuous-time solvers the model time enters only
through ``D t`` (Eq. (9)) or ``k D t`` (the mean field Eq. (23) and Eq. (30)), so at
most one of ``D``, ``time_scale`` (and ``meanfield_prefactor`` for the closed forms)
can be fitted; ``meanfield_prefactor`` has no effect on the map and Eq. (9).
"""

from __future__ import annotations

import math

import numpy as np

from ..fields import FIELDS_BY_NAME, GAMMA_RANGE, MASS_MIN
from ..mobility import stability_bound

__all__ = [
    "SCENE_PARAMETERS",
    "OBSERVATION_PARAMETERS",
    "PARAMETERS",
    "CALIBRATION_SOLVERS",
    "DEFAULT_SOLVER",
    "field_bounds",
    "map_D_bound",
    "structural_degeneracies",
]

#: Scene fields a calibration may vary.
SCENE_PARAMETERS = ("gamma", "D", "low", "high", "meanfield_prefactor")
#: Parameters of the observation (not scene fields).
OBSERVATION_PARAMETERS = ("density_scale", "time_scale")
#: Everything a calibration may vary, in the order of the result's ``param``.
PARAMETERS = SCENE_PARAMETERS + OBSERVATION_PARAMETERS
#: Solvers a calibration can evaluate the model with (``auto`` picks per run, so the
#: curve would not be one function of the parameters).
CALIBRATION_SOLVERS = ("ode", "map", "meanfield", "asymptotic")
#: The solver used unless the call or the CLI names another one.
DEFAULT_SOLVER = "ode"

#: Lower bounds of fields that are open at 0: the smallest value a scene accepts.
_OPEN_LOW = {"gamma": GAMMA_RANGE[0], "high": MASS_MIN}


def field_bounds(name: str) -> tuple[float, float]:
    """Default ``(min, max)`` of parameter ``name`` from the fields' valid ranges.

    Open lower bounds at 0 (gamma, D, meanfield_prefactor, the observation parameters)
    become the smallest positive float64 (gamma: the smallest gamma a scene accepts;
    high: the smallest mass of a uniform start); missing upper bounds become inf (not
    the largest gamma a scene accepts, 1e100: lmfit maps a two-sided range onto a sine,
    and over 100 decades its steps would be astronomical).
    """
    if name in OBSERVATION_PARAMETERS:
        return (float(np.finfo(np.float64).tiny), math.inf)
    spec = FIELDS_BY_NAME[name]
    lo = 0.0 if spec.lo is None else float(spec.lo)
    hi = math.inf if spec.hi is None else float(spec.hi)
    if name in _OPEN_LOW:
        lo = max(lo, _OPEN_LOW[name])
    elif spec.lo_open:
        lo = float(np.finfo(np.float64).tiny)
    return lo, hi


def map_D_bound(gamma_lo: float, gamma_hi: float, mobility: str) -> float:
    """Largest stability bound of the map over gamma in [gamma_lo, gamma_hi].

    The upper bound of ``D`` under the map: a trial (gamma, D) above the bound at its own
    gamma is run unchecked and rejected if it leaves [0, 1]. For the exponential law the
    bound is ``min(1, e / gamma)`` (largest at the smallest gamma); for the Fermi law it
    is found on a log grid of gamma.
    """
    if gamma_lo == gamma_hi:
        return stability_bound(gamma_lo, mobility)
    if mobility == "exponential":
        return stability_bound(gamma_lo, mobility)
    lo = max(gamma_lo, 1e-3)
    hi = max(min(gamma_hi, 1e3), lo)
    grid = np.geomspace(lo, hi, 61)
    return max(stability_bound(float(g), mobility) for g in grid)


def structural_degeneracies(vary: tuple[str, ...], solver: str) -> list[str]:
    """Reasons why ``vary`` cannot be identified by any data under ``solver``.

    Returns
    -------
    list of str
        One reason per problem (empty when the combination is identifiable in
        principle), e.g. ``"D and time_scale enter Eq. (9) only as D x time_scale"``.
    """
    reasons: list[str] = []
    if solver in ("ode", "meanfield", "asymptotic"):
        group = ["D", "time_scale"]
        if solver != "ode":
            group.insert(1, "meanfield_prefactor")
        hit = [p for p in group if p in vary]
        if len(hit) > 1:
            where = {"ode": "Eq. (9) depends on time only through D t",
                     "meanfield": "Eq. (23) depends on time only through k D t",
                     "asymptotic": "Eq. (30) depends on time only through k D t"}[solver]
            product = " x ".join(hit)
            reasons.append(f"{' and '.join(hit)} are not separately identifiable under "
                           f"solver {solver!r}: {where}, so only {product} is fixed by "
                           "the data")
    if "meanfield_prefactor" in vary and solver in ("map", "ode"):
        reasons.append(f"meanfield_prefactor has no effect under solver {solver!r} (it is "
                       "the prefactor of the mean-field Eq. (23))")
    return reasons
