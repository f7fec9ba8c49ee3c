"""Fits of the paper's laws to granlog runs: Eq. (1) over time, Eq. (13) over z.

* :mod:`~granlog.fit.models`: the laws as plain functions (``knight``, ``profile_law``)
  and lmfit Models;
* :mod:`~granlog.fit.registry`: laws by name (add competing laws here);
* :mod:`~granlog.fit.core`: the generic per-slice fit mapped with Dask;
* :mod:`~granlog.fit.knight`, :mod:`~granlog.fit.profile`: the fits of the data contract;
* :mod:`~granlog.fit.summary`: ensemble statistics across seeds;
* :mod:`~granlog.fit.identify`: when a fit's parameters count as identified;
* :mod:`~granlog.fit.interop`: an archived fit as an lmfit ``ModelResult``.

See docs/fitting.md.
"""

from typing import Any

from .core import FitError, fit_along, fit_slice
from .knight import fit_knight, fit_relaxation
from .profile import fit_profile
from .registry import LAWS, Law, get_law, register_law
from .summary import ensemble_summary

_MODELS = ("KnightModel", "ProfileModel")


def __getattr__(name: str) -> Any:
    # the lmfit models load on first use, so that ``import granlog`` stays fast
    if name in _MODELS:
        from . import models

        return getattr(models, name)
    if name == "model_result":
        from . import interop

        return interop.model_result
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "KnightModel",
    "ProfileModel",
    "Law",
    "LAWS",
    "register_law",
    "get_law",
    "fit_along",
    "fit_slice",
    "FitError",
    "fit_knight",
    "fit_relaxation",
    "fit_profile",
    "ensemble_summary",
    "model_result",
]
