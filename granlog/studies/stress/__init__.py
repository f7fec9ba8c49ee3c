"""The numerical stress suite of the map Eq. (10): stability, extremes, rounding.

``run_stress(out_dir, quick=False)`` runs three studies and writes ``stress.md`` (a
Markdown report), ``stress.json`` (every number) and PNG figures into ``out_dir``;
``granlog stress [--quick] -o DIR`` is its command line and ``docs/stability.md`` shows
its figures. One module per study:

* :mod:`~granlog.studies.stress.bounds`: the sharp one-step bound of the map
  (:func:`sharp_bound`, :func:`worst_alpha`) and the initial packings of the scan
  (:data:`PACKINGS`, :func:`packing`), among them the ``worst`` one that attains it;
* :mod:`~granlog.studies.stress.scan`: **the stability map**. For each mobility law, a
  grid over gamma (0.1 .. 10) and D (0.05 .. 2) and every packing runs granlog's map
  kernel with the range check on and records whether rho stays in [0, 1], stays finite
  and conserves the mass (:func:`classify`); a bisection per (gamma, packing) gives the
  measured critical D (:func:`critical_D`), compared with the bound granlog enforces
  (:func:`granlog.mobility.stability_bound`) and with :func:`sharp_bound`
  (:func:`stability_scan`);
* :mod:`~granlog.studies.stress.extremes`: **extremes**, corners of the scene space
  through :func:`granlog.api.run`: L = 2, 3, 1e5; uniform starts; close packing; an
  almost empty column; tiny and large gamma; the step profile of Eq. (11);
  ``solver = "ode"`` to t = 1e12 (:func:`extremes`);
* :mod:`~granlog.studies.stress.rounding`: **rounding**, the map in float64 (granlog's
  kernel) against the same map in extended precision (``numpy.longdouble``, checked
  against mpmath) and a float64 twin with per-site compensated (TwoSum) updates
  (:func:`rounding`); the mass drift of long runs over several settings
  (:func:`mass_drift`);
* :mod:`~granlog.studies.stress.twin`: the twins of the kernel that these use
  (:func:`twin_step` in plain NumPy, in any float dtype; :func:`twin_advance` in numba);
* :mod:`~granlog.studies.stress.plots`, :mod:`~granlog.studies.stress.report`: the
  figures, the report and :func:`run_stress`.
"""

from __future__ import annotations

from .bounds import PACKINGS, packing, sharp_bound, worst_alpha
from .extremes import extremes, invariants, ode_extreme
from .plots import plot_mass_drift, plot_rounding, plot_stability
from .report import report_markdown, run_stress
from .rounding import mass_drift, mpmath_check, rounding
from .scan import MASS_TOL, classify, critical_D, kernel_advance, stability_scan
from .twin import twin_advance, twin_fluxes, twin_step, twin_stepper

__all__ = [
    "PACKINGS",
    "MASS_TOL",
    "packing",
    "sharp_bound",
    "worst_alpha",
    "twin_fluxes",
    "twin_step",
    "twin_stepper",
    "twin_advance",
    "kernel_advance",
    "classify",
    "critical_D",
    "stability_scan",
    "invariants",
    "extremes",
    "ode_extreme",
    "mpmath_check",
    "rounding",
    "mass_drift",
    "plot_stability",
    "plot_rounding",
    "plot_mass_drift",
    "report_markdown",
    "run_stress",
]
