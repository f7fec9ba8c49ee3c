"""Attributes of fit datasets: what was fitted, how, and from which run."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import lmfit
    import xarray as xr

    from .registry import Law

__all__ = ["fit_attrs", "SOURCE_ATTRS"]

#: Run attributes copied (prefixed ``source_``) into every fit dataset.
SOURCE_ATTRS = ("scene_toml", "history", "granlog_version", "solver", "name")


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
    """
    from .._version import __version__

    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    attrs = {
        "granlog_kind": law.kind_attr,
        "granlog_version": __version__,
        "law": law.name,
        "equation": law.equation,
        "expression": law.expression,
        "params": " ".join(model.param_names),
        "method": "lmfit Model.fit, leastsq (unweighted least squares); stderr from the "
                  "covariance scaled by redchi",
    }
    attrs.update(window)
    attrs["source_path"] = str(ds.encoding.get("source", "none"))
    for key in SOURCE_ATTRS:
        if key in ds.attrs:
            attrs[f"source_{key}"] = ds.attrs[key]
    attrs["Conventions"] = "CF-1.8"
    attrs["history"] = f"{stamp} granlog {__version__}: fit {law.name} ({law.equation})"
    return attrs
