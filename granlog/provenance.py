"""Does a run's provenance (its attributes) describe its data?

Concatenating archives with plain xarray (``xr.open_mfdataset([...], combine="nested",
concat_dim="seed")``) keeps the attributes of the first file: ``seeds`` and
``scene_toml`` then describe one run while the data hold several. :func:`check_consistent`
finds that (the recorded seeds against the ``seed`` coordinate, ``L`` against ``z``);
:func:`granlog.combine_runs` is the way to combine runs with correct provenance.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from .errors import ArchiveError

__all__ = ["check_consistent", "recorded_seeds", "FIX"]

#: The fix named by every message.
FIX = ("combine runs with granlog.combine_runs([...]) or granlog combine A.nc B.nc -o C.nc, "
       "not xr.open_mfdataset / xr.concat")


def recorded_seeds(attrs: dict[Any, Any]) -> list[int] | None:
    """The seeds the ``seeds`` attribute records (a count n means 0..n-1), or None."""
    raw = attrs.get("seeds")
    if raw is None or isinstance(raw, str):
        return None
    arr = np.asarray(raw)
    if arr.ndim == 0:
        return list(range(int(arr)))
    return [int(s) for s in arr.ravel()]


def check_consistent(ds: xr.Dataset, where: str = "dataset") -> None:
    """Refuse a run whose ``seeds`` or ``L`` attributes disagree with its data (one line).

    Only runs (``granlog_kind = "run"``) with a ``seed`` dimension are checked; a sweep
    over ``L`` has no single ``L`` to check.

    Raises
    ------
    ArchiveError
        The recorded seeds are not the ``seed`` coordinate, or ``L`` is not the size of
        ``z``; the message names both and the fix.
    """
    if ds.attrs.get("granlog_kind", "run") != "run" or "seed" not in ds.dims:
        return
    seeds = recorded_seeds(ds.attrs)
    have = [int(s) for s in np.asarray(ds["seed"].values).ravel()] if "seed" in ds else None
    if seeds is not None and have is not None and seeds != have:
        raise ArchiveError(
            f"{where}: its attributes record seeds {_short(seeds)} but its data hold seeds "
            f"{_short(have)} (several runs concatenated without their provenance?); {FIX}"
        )
    swept = str(ds.attrs.get("sweep_dims", "")).split()
    L = ds.attrs.get("L")
    if "L" not in swept and L is not None and "z" in ds.dims and not isinstance(L, str):
        if np.asarray(L).size == 1 and int(np.asarray(L).item()) != ds.sizes["z"]:
            raise ArchiveError(
                f"{where}: its attributes record L = {int(np.asarray(L).item())} but its "
                f"data have {ds.sizes['z']} sites z (runs of different L put together?); "
                f"{FIX}"
            )


def _short(values: list[int]) -> str:
    return str(values) if len(values) <= 8 else f"[{values[0]}, ..., {values[-1]}] ({len(values)})"
