"""granlog's studies: jobs built on the library, each writing a report with figures.

* :mod:`granlog.studies.paper`: the reproduction of the paper's Figs. 1-3 (simulate,
  archive, fit Eq. (1) and Eq. (13), compare the laws, plot, ``report.md``); what
  ``granlog paper`` and ``make demo`` run;
* :mod:`granlog.studies.stress`: the numerical stress suite of the map Eq. (10)
  (stability map against the bound, extremes of the scene space, rounding and mass
  drift; ``stress.md``, ``stress.json``); what ``granlog stress`` runs;
* :mod:`granlog.studies.knight_map`: Eq. (1) fitted across the tapping intensity gamma,
  with Eq. (30) beside it; what ``granlog study knight-map`` runs;
* :mod:`granlog.studies.protocols`: tapping protocols through a ``schedule`` of gamma
  (a sudden switch: the memory-effect test; a ramp up and down); what ``granlog study
  protocols`` runs.

The last two modules are callable: ``granlog.studies.knight_map(out_dir, ...)`` is
``granlog.studies.knight_map.knight_map(out_dir, ...)`` and
``granlog.studies.protocols(out_dir, ...)`` is ``run_protocols``
(``import granlog.studies.knight_map`` first, or ``from granlog.studies import
knight_map``).

Studies sit on top of the library (they use :func:`granlog.api.run`, the fits and
:mod:`granlog.plotting`) and nothing in the library imports them. This package imports
none of them: each loads only when it is used.
"""

from __future__ import annotations

__all__: list[str] = []
