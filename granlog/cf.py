"""The CF conventions of granlog archives: global attributes, history and file encoding.

One place for what makes an archive readable by CF tools (checked with the IOOS
compliance-checker, ``--test=cf:1.11``, in ``tests/test_compliance.py``):

* :func:`global_attrs`: ``title``, ``institution``, ``source``, ``references``,
  ``Conventions``, and granlog's own ``granlog_version``, ``granlog_format`` and
  ``granlog_kind``, set by every builder of an archive (runs, sweeps, fits, comparisons);
* :func:`history_line` and :func:`append_history`: one time-stamped line per step, the
  newest last (a fit appends its line to the run's history);
* :func:`encode` and :func:`decode`: what the file holds differently from the Dataset in
  memory, undone on reading, so that an archive reopens identical. Booleans are stored
  as CF flags (int8 with ``flag_values = 0, 1`` and ``flag_meanings = "false true"``);
  coordinate variables have no ``_FillValue``; string coordinates (``param``, ``law``,
  ...) are stored as character arrays (a CF label variable), so that
  ``ds.sel(param="G")`` works after reopening; list attributes are named in
  ``granlog_list_attrs`` so that a list of length 1 reopens as a list.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Hashable
from typing import Any

import numpy as np
import xarray as xr

from ._version import __version__

__all__ = [
    "FORMAT", "CONVENTIONS", "REFERENCES", "TITLES", "LIST_ATTRS", "FLAG_MEANINGS", "COORD_META",
    "global_attrs", "history_line", "append_history", "encode", "decode",
]

#: The archive format written by this version (``granlog_format``); see docs/archive.md
#: for what changed in each. Archives without the attribute (granlog 0.1) are format 1.
FORMAT = 2

#: The ``Conventions`` attribute.
CONVENTIONS = "CF-1.11"

#: The ``references`` attribute: the paper granlog implements and the law it tests.
REFERENCES = (
    "G. Peng and T. Ohta, Logarithmic density relaxation in compaction of granular "
    "materials (the lattice model, Eqs. (9)-(10)); J. B. Knight et al., Phys. Rev. E 51, "
    "3957 (1995) (the logarithmic law, Eq. (1))"
)

#: The ``title`` of each kind of archive (``granlog_kind``; a sweep is a run with
#: ``sweep_dims``).
TITLES: dict[str, str] = {
    "run": "granlog run of the Peng-Ohta lattice model of granular compaction",
    "sweep": "granlog sweep of the Peng-Ohta lattice model of granular compaction",
    "fit_knight": "granlog fits of the Knight law Eq. (1) to a run",
    "fit_profile": "granlog fits of the profile law Eq. (13) to a run",
    "fit": "granlog fits to a run",
    "compare": "granlog comparison of fitted laws on a run",
    "calibration": "granlog calibration of the lattice model to a measured density curve",
}

#: Global attribute (in the file only) naming the attributes that hold lists.
LIST_ATTRS = "granlog_list_attrs"

#: long_name and units of the text and index coordinates of fits and comparisons.
COORD_META: dict[str, tuple[str, str | None]] = {
    "param": ("fitted parameter", None),
    "param2": ("fitted parameter (second axis of correl)", None),
    "law": ("fitted law (granlog.laws())", None),
    "window": ("index of the fit window", "1"),
    "window_label": ("fit window", None),
    "window_t_min": ("first time of the fit window", "1"),
    "window_t_max": ("last time of the fit window", "1"),
    "window_decades": ("decades of time in the fit window", "1"),
    "theory": ("theory curve with the theory's c and d (no fit)", None),
}

#: ``flag_meanings`` of a boolean variable stored as a CF flag (values 0, 1).
FLAG_MEANINGS = "false true"


def global_attrs(kind: str, source: str, *, title: str | None = None) -> dict[str, Any]:
    """The global attributes every archive of ``kind`` carries.

    Parameters
    ----------
    kind : str
        ``granlog_kind`` ("run", "fit_knight", "fit_profile", "compare", ...); "sweep"
        gives a sweep's title and ``granlog_kind = "run"``.
    source : str
        What made the data, after "granlog VERSION": e.g. ``"solver map"``.
    title : str, optional
        Default :data:`TITLES` of the kind.

    Returns
    -------
    dict
        ``title``, ``institution`` (empty: granlog does not know it; set it before
        writing), ``source``, ``references``, ``Conventions``, ``granlog_version``,
        ``granlog_format``, ``granlog_kind``.
    """
    return {
        "title": title or TITLES.get(kind, f"granlog {kind} archive"),
        "institution": "",
        "source": f"granlog {__version__}, {source}",
        "references": REFERENCES,
        "Conventions": CONVENTIONS,
        "granlog_version": __version__,
        "granlog_format": np.int64(FORMAT),
        "granlog_kind": "run" if kind == "sweep" else kind,
    }


def history_line(what: str) -> str:
    """``"STAMP granlog VERSION: what"`` (UTC time stamp, to the second)."""
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return f"{stamp} granlog {__version__}: {what}"


def append_history(previous: Any, line: str) -> str:
    """``previous`` (the history so far, may be empty or None) with ``line`` appended."""
    prev = "" if previous is None else str(previous).rstrip("\n")
    return f"{prev}\n{line}" if prev else line


def _is_flag(var: xr.Variable) -> bool:
    values = var.attrs.get("flag_values")
    return (var.dtype == np.int8 and var.attrs.get("flag_meanings") == FLAG_MEANINGS
            and values is not None and np.array_equal(np.asarray(values).ravel(), [0, 1]))


def encode(ds: xr.Dataset) -> tuple[xr.Dataset, dict[Hashable, dict[str, Any]]]:
    """The Dataset as the file holds it, and the per-variable encoding to write it.

    Booleans become int8 CF flags, coordinates get no ``_FillValue``, string
    coordinates are written as character arrays, list attributes are named in
    :data:`LIST_ATTRS`, missing CF global attributes are filled in (``title``,
    ``institution``, ``source``, ``references``, ``Conventions``). ``ds`` is unchanged.
    """
    out = ds.copy(deep=False)
    enc: dict[Hashable, dict[str, Any]] = {}
    for name in list(out.variables):
        var = out.variables[name]
        if var.dtype == bool:
            attrs = {**var.attrs, "flag_values": np.array([0, 1], dtype=np.int8),
                     "flag_meanings": FLAG_MEANINGS}
            new = xr.Variable(var.dims, var.data.astype(np.int8), attrs, dict(var.encoding))
            new.encoding.pop("dtype", None)
            if name in out.coords:
                out = out.assign_coords({name: new})
            else:
                out[name] = new
        if name in out.coords:
            enc[name] = {"_FillValue": None}
            if out.variables[name].dtype.kind in "OUS":
                enc[name]["dtype"] = "S1"
    lists = {k for k, v in out.attrs.items() if isinstance(v, list | tuple | np.ndarray)}
    # a Dataset read without decoding (plain xarray) still names its lists
    lists |= {k for k in str(out.attrs.get(LIST_ATTRS, "")).split() if k in out.attrs}
    attrs = dict(out.attrs)
    attrs.pop(LIST_ATTRS, None)
    if lists:
        attrs[LIST_ATTRS] = " ".join(sorted(lists))
    for key, value in global_attrs(str(attrs.get("granlog_kind", "run")), "").items():
        if key in ("title", "institution", "references", "Conventions"):
            attrs.setdefault(key, value)
    attrs.setdefault("source", f"granlog {attrs.get('granlog_version', __version__)}")
    out.attrs = attrs
    return out, enc


def decode(ds: xr.Dataset) -> xr.Dataset:
    """Undo :func:`encode` on a Dataset read from a file (CF flags back to bool, lists)."""
    out = ds
    flags = [n for n, v in ds.variables.items() if _is_flag(v)]
    if flags or LIST_ATTRS in ds.attrs:
        out = ds.copy(deep=False)
    for name in flags:
        var = out.variables[name]
        attrs = {k: v for k, v in var.attrs.items() if k not in ("flag_values", "flag_meanings")}
        new = xr.Variable(var.dims, var.data.astype(bool), attrs, dict(var.encoding))
        if name in out.coords:
            out = out.assign_coords({name: new})
        else:
            out[name] = new
    if LIST_ATTRS in out.attrs:
        attrs = dict(out.attrs)
        for key in str(attrs.pop(LIST_ATTRS)).split():
            if key in attrs and not isinstance(attrs[key], str):
                attrs[key] = np.atleast_1d(np.asarray(attrs[key]))
        out.attrs = attrs
    return out
