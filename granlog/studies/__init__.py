"""granlog's studies: jobs built on the library, each writing a report with figures.

* :mod:`granlog.studies.paper`: the reproduction of the paper's Figs. 1-3 (simulate,
  archive, fit Eq. (1) and Eq. (13), compare the laws, plot, ``report.md``); what
  ``granlog paper`` and ``make demo`` run;
* :mod:`granlog.studies.stress`: the numerical stress suite of the map Eq. (10)
  (stability map against the bound, extremes of the scene space, rounding and mass
  drift; ``stress.md``, ``stress.json``); what ``granlog stress`` runs;
* :mod:`granlog.studies.intensity`: Eq. (1) fitted across the tapping intensity gamma,
  with Eq. (30) beside it (:func:`knight_map`); what ``granlog study knight-map`` runs;
* :mod:`granlog.studies.tapping`: tapping protocols through a ``schedule`` of gamma
  (a sudden switch: the memory-effect test; a ramp up and down; :func:`protocols`);
  what ``granlog study protocols`` runs;
* :mod:`granlog.studies.calibration`: the paper's Fig. 2 curve calibrated back to the
  map's gamma and D (:func:`~granlog.studies.calibration.fig2_calibration`); what
  ``granlog study fig2-calibration`` runs.

``granlog.studies.knight_map(out_dir, ...)`` and ``granlog.studies.protocols(out_dir,
...)`` load their module on first use.

Studies sit on top of the library (they use :func:`granlog.api.run`, the fits and
:mod:`granlog.plotting`) and nothing in the library imports them. This package imports
none of them: each loads only when it is used.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["knight_map", "protocols"]

#: name -> (module, function) of the studies callable from this package
_STUDIES = {
    "knight_map": ("granlog.studies.intensity", "knight_map"),
    "protocols": ("granlog.studies.tapping", "run_protocols"),
}


def __getattr__(name: str) -> Any:
    if name not in _STUDIES:
        raise AttributeError(f"module 'granlog.studies' has no attribute {name!r}")
    module, func = _STUDIES[name]
    value = getattr(importlib.import_module(module), func)
    globals()[name] = value
    return value
