"""Archives of older formats, presented in the current layout (``granlog_format``).

granlog 0.1 wrote archives without ``granlog_format`` (format 1). :func:`upgrade`
brings a Dataset read from one (after :func:`granlog.cf.decode`) to the layout this
version writes (:data:`granlog.cf.FORMAT`), in memory, without touching a single data
value: attributes are renamed or added, ``units`` is removed from text, fits gain the
``identified`` flag (marked as a copy of ``success``: 0.1 had no identification rule),
and one ``history`` line says what was done. docs/archive.md ("Format history") lists
what changed in each format. An archive of a newer format is refused.
"""

from __future__ import annotations

import tomllib
from typing import Any

import numpy as np
import xarray as xr

from ._version import __version__
from .cf import (
    CONVENTIONS,
    COORD_META,
    FORMAT,
    REFERENCES,
    TITLES,
    append_history,
    history_line,
)
from .dataset import attr_value
from .errors import ArchiveError, SceneError
from .provenance import recorded_seeds
from .scene import Scene

__all__ = ["archive_format", "check_format", "upgrade", "FIT_KINDS"]

#: Kinds of archive that hold fits (``success``, ``message``, ...).
FIT_KINDS = ("fit_knight", "fit_profile", "compare")

#: ``long_name`` of ``identified`` filled in for a format-1 fit.
IDENTIFIED_FROM_V1 = (
    "not recorded by granlog 0.1 (archive format 1): a copy of success (0.1's success: "
    "converged, finite error bars, no parameter at a bound); refit for the "
    "identification rule of granlog.fit.identify"
)


def archive_format(ds: xr.Dataset) -> int:
    """The archive format of ``ds``: ``granlog_format``, or 1 when it has none (0.1).

    Raises
    ------
    ArchiveError
        ``granlog_format`` is not a positive integer.
    """
    raw = ds.attrs.get("granlog_format")
    if raw is None:
        return 1
    try:
        value = int(np.asarray(raw).item())
    except (TypeError, ValueError):
        value = 0
    if value < 1 or np.asarray(raw).size != 1 or float(np.asarray(raw).item()) != value:
        raise ArchiveError(f"granlog_format = {raw!r} is not a positive integer")
    return value


def check_format(ds: xr.Dataset, where: str = "archive") -> int:
    """The format of ``ds``; refuse one newer than this version reads (one line).

    Raises
    ------
    ArchiveError
        The archive's format is newer than :data:`granlog.cf.FORMAT`.
    """
    fmt = archive_format(ds)
    if fmt > FORMAT:
        wrote = ds.attrs.get("granlog_version", "unknown")
        raise ArchiveError(
            f"{where}: archive format {fmt} (written by granlog {wrote}) is newer than "
            f"this granlog ({__version__}) reads (format {FORMAT}); upgrade granlog"
        )
    return fmt


def upgrade(ds: xr.Dataset, where: str = "archive") -> tuple[xr.Dataset, list[str]]:
    """``ds`` in the current layout, and what was changed (empty when it is current).

    Parameters
    ----------
    ds : xarray.Dataset
        An archive as read (with :func:`granlog.cf.decode` applied).
    where : str
        Names the archive in error messages.

    Returns
    -------
    (xarray.Dataset, list of str)
        The upgraded Dataset (``ds`` itself when it is current) and one line per change.

    Raises
    ------
    ArchiveError
        The archive is of a newer format than this version reads.
    """
    fmt = check_format(ds, where)
    if fmt == FORMAT:
        return ds, []
    out = ds.copy(deep=False)
    changes = _from_format_1(out)
    old = ds.attrs.get("granlog_version", "unknown")
    out.attrs["history"] = append_history(out.attrs.get("history"), history_line(
        f"upgraded in memory from archive format {fmt} (granlog {old}) to {FORMAT}"))
    changes.append("history: one line appended (the upgrade)")
    return out, changes


def _scene_of(attrs: dict[str, Any]) -> tuple[dict[str, Any], Scene | None]:
    """The raw TOML table of ``scene_toml`` and the Scene, or ({}, None)."""
    text = attrs.get("scene_toml")
    if not isinstance(text, str):
        return {}, None
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return {}, None
    try:
        return table, Scene.from_toml(text)
    except SceneError:
        return table, None


def _from_format_1(ds: xr.Dataset) -> list[str]:
    """Format 1 (granlog 0.1) -> 2, in place on the shallow copy ``ds``."""
    a = dict(ds.attrs)
    kind = str(a.get("granlog_kind", "run"))
    changes: list[str] = []
    dims = str(a.get("sweep_dims", "")).split()
    if kind == "run":
        table, scene = _scene_of(a)
        # lists in the scene that 0.1 stored as scalars when of length 1 (seeds = [7])
        for key, value in table.items():
            if (key in a and isinstance(value, list) and value and key not in dims
                    and all(isinstance(v, int | float) for v in value)):
                if not isinstance(a[key], np.ndarray):
                    a[key] = np.asarray(value)
                    changes.append(f"{key}: restored as the list {value!r} of scene_toml")
        have = [int(x) for x in np.asarray(ds["seed"].values).ravel()] if "seed" in ds else []
        if (str(a.get("start_from", "none")) != "none" and have
                and recorded_seeds(a) != have):
            # 0.1 recorded the scene's seeds for a continued run, not the archive's it used
            changes.append(f"seeds: {a.get('seeds')!r} was the scene's, not the seeds of "
                           f"{a['start_from']} that the run continued; set to {have}")
            a["seeds"] = np.asarray(have, dtype=np.int64)
            if scene is not None:
                a["scene_toml"] = scene.replace(seeds=have).to_toml()
                changes.append("scene_toml: seeds set to the seeds the data hold")
        for d in dims:  # sweeps: the swept lists under names that do not clash
            if d in a:
                a[f"sweep_{d}"] = a.pop(d)
                changes.append(f"{d}: the swept values renamed sweep_{d}")
        if scene is not None:  # scene fields that 0.1 did not have (e.g. schedule)
            for key, value in scene.to_dict().items():
                if key not in a and key not in dims and key != "sweep":
                    a[key] = attr_value(value)
                    changes.append(f"{key}: added ({a[key]!r}, the field's value)")
        title = TITLES["sweep" if dims else "run"]
        source = f"granlog {a.get('granlog_version', 'unknown')}, solver {a.get('solver')}"
    else:
        title = TITLES.get(kind, f"granlog {kind} archive")
        source = (f"granlog {a.get('granlog_version', 'unknown')}, lmfit on a run of "
                  f"solver {a.get('source_solver', 'unknown')}")
        run_history = a.get("source_history")
        if run_history:  # the fit's history begins with the run's
            own = a.get("history")
            a["history"] = append_history(run_history, own) if own else str(run_history)
            changes.append("history: the run's history (source_history) put before the "
                           "fit's line" if own else "history: the run's history "
                           "(source_history; 0.1 recorded no line for this step)")
    new = {"title": title, "institution": "", "source": source, "references": REFERENCES}
    for key, value in new.items():
        if key not in a:
            a[key] = value
            changes.append(f"{key}: added")
    if a.get("Conventions") != CONVENTIONS:
        changes.append(f"Conventions: {a.get('Conventions')!r} -> {CONVENTIONS!r}")
        a["Conventions"] = CONVENTIONS
    a["granlog_format"] = np.int64(FORMAT)
    changes.append(f"granlog_format: added ({FORMAT}; none means format 1)")
    ds.attrs = a

    for name in list(ds.variables):
        var = ds.variables[name]
        if var.dtype.kind in "OUS" and "units" in var.attrs:
            var.attrs = {k: v for k, v in var.attrs.items() if k != "units"}
            changes.append(f"{name}: units removed (text)")
        if name in COORD_META and "long_name" not in var.attrs:
            long_name, units = COORD_META[str(name)]
            var.attrs = {**var.attrs, "long_name": long_name,
                         **({"units": units} if units else {})}
            changes.append(f"{name}: long_name added")
    if kind in FIT_KINDS and "success" in ds and "identified" not in ds:
        ok = ds["success"]
        ds["identified"] = xr.Variable(ok.dims, ok.data.copy(), {
            "long_name": IDENTIFIED_FROM_V1})
        changes.append("identified: added, a copy of success (0.1 had no identification "
                       "rule)")
    return changes
