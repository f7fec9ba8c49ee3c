"""Reading a measured curve from a file: NetCDF with ``density(time)``, or CSV."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
import xarray as xr

from ..archive import NETCDF_LOCK
from ..errors import SceneError

__all__ = ["read_curve"]


def _csv(path: Path) -> xr.Dataset:
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = [(n, r) for n, r in enumerate(csv.reader(f), start=1)
                    if r and not r[0].lstrip().startswith("#")]
    except UnicodeDecodeError:
        raise SceneError(f"data file {path}: not UTF-8 text; a CSV needs columns time,density "
                         "(optional sigma)") from None
    if not rows:
        raise SceneError(f"data file {path}: empty; a CSV needs a header time,density")
    head = [h.strip().lower() for h in rows[0][1]]
    if "time" not in head or "density" not in head:
        raise SceneError(f"data file {path}: header {','.join(head)!r} lacks the columns "
                         "time,density (optional sigma)")
    cols = {name: head.index(name) for name in ("time", "density", "sigma") if name in head}
    values: dict[str, list[float]] = {k: [] for k in cols}
    for n, row in rows[1:]:
        for name, k in cols.items():
            try:
                values[name].append(float(row[k]))
            except (IndexError, ValueError):
                cell = row[k] if k < len(row) else ""
                raise SceneError(f"data file {path}, line {n}: {name} = {cell!r} is not a "
                                 "number") from None
    if not values["time"]:
        raise SceneError(f"data file {path}: a header but no data rows")
    t = np.array(values["time"])
    ds = xr.Dataset({"density": ("time", np.array(values["density"]))}, coords={"time": t})
    if "sigma" in values:
        ds["sigma"] = ("time", np.array(values["sigma"]))
    return ds


def read_curve(path: str | os.PathLike[str]) -> xr.Dataset:
    """The curve in ``path``: a Dataset with ``density(time)`` (and ``sigma(time)`` when
    the file has one).

    ``*.csv``: columns ``time,density`` (and optionally ``sigma``), a header row, ``#``
    comments. Anything else is read as NetCDF and must hold a ``density`` variable over
    ``time`` (a granlog run archive's ``density(seed, time)`` is refused: select a seed
    or average first).

    Raises
    ------
    FileNotFoundError
        No such file.
    SceneError
        A file that is not a readable curve (one line naming the file and the problem).
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"data file {p}: no such file")
    if p.is_dir():
        raise SceneError(f"data file {p}: is a folder, not a file")
    if p.suffix.lower() == ".csv":
        return _csv(p)
    try:
        with NETCDF_LOCK:
            ds = xr.open_dataset(p, engine="netcdf4").load()
            ds.close()
    except Exception as exc:  # noqa: BLE001 (any failure to decode is the file's)
        raise SceneError(f"data file {p}: not a readable NetCDF file ({type(exc).__name__}); "
                         "give NetCDF with density(time) or a CSV time,density") from None
    if "density" not in ds:
        raise SceneError(f"data file {p}: no 'density' variable (variables: "
                         f"{', '.join(map(str, ds.data_vars)) or 'none'})")
    if ds["density"].dims != ("time",):
        raise SceneError(f"data file {p}: density has dims {tuple(map(str, ds['density'].dims))}"
                         ": give one curve density(time) (select a seed or average first)")
    keep = ["density"] + (["sigma"] if "sigma" in ds and ds["sigma"].dims == ("time",) else [])
    return ds[keep]
