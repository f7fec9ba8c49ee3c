"""Attributes of fit datasets: what was fitted, how, and from which run."""

from __future__ import annotations

from collections.abc import Mapping
from importlib.metadata import version
from typing import TYPE_CHECKING, Any

import xarray as xr

from ..cf import append_history, global_attrs, history_line

if TYPE_CHECKING:
    import lmfit

    from .registry import Law

__all__ = ["fit_attrs", "fit_globals", "SOURCE_ATTRS"]

#: Run attributes copied (prefixed ``source_``) into every fit dataset.
SOURCE_ATTRS = ("scene_toml", "history", "granlog_version", "solver", "name")

#: How every fit is made (the ``method`` attribute).
METHOD = ("lmfit Model.fit, leastsq (unweighted least squares); stderr from the "
          "covariance scaled by redchi")


def fit_globals(kind: str, ds: xr.Dataset, what: str) -> dict[str, Any]:
    """The CF and provenance attributes of a fit (or comparison) archive of run ``ds``.

    Parameters
    ----------
    kind : str
        ``granlog_kind`` of the result ("fit_knight", "fit_profile", "compare").
    ds : xarray.Dataset
        The run that was fitted: its history gets the fit's line appended, its file
        name (when it has one) and attributes :data:`SOURCE_ATTRS` are recorded.
    what : str
        The fit's line in ``history`` (after the time stamp and the version).

    Returns
    -------
    dict
        :func:`granlog.cf.global_attrs`, ``source_path``, ``source_*``, ``history``.
    """
    attrs = global_attrs(kind, f"lmfit {version('lmfit')} on a run of solver "
                               f"{ds.attrs.get('solver', 'unknown')}")
    attrs["source_path"] = str(ds.encoding.get("source", "none"))
    for key in SOURCE_ATTRS:
        if key in ds.attrs:
            attrs[f"source_{key}"] = ds.attrs[key]
    attrs["history"] = append_history(ds.attrs.get("history"), history_line(what))
    return attrs


def fit_attrs(law: Law, ds: xr.Dataset, model: lmfit.Model,
              window: Mapping[str, Any]) -> dict[str, Any]:
    """NetCDF-safe attributes of a fit of ``law`` to run ``ds``.

    Parameters
    ----------
    law : Law
    ds : xarray.Dataset
        The run (its scene, history and file name, when it has one, are recorded).
    model : lmfit.Model
    window : dict
        What was fitted (time window, profile times and sites...), str or numbers.

    Returns
    -------
    dict
        The law, its equation and expression, the parameters, the method, the window
        and :func:`fit_globals` (the history is the run's with the fit's line appended).
    """
    attrs: dict[str, Any] = {
        "law": law.name,
        "equation": law.equation,
        "expression": law.expression,
        "params": " ".join(model.param_names),
        "method": METHOD,
    }
    attrs.update(window)
    glob = fit_globals(law.kind_attr, ds, f"fit {law.name} ({law.equation})")
    return {**glob, **attrs, "history": glob["history"]}
