"""NetCDF archives of runs and fits (netCDF4 engine).

Archives are written to a temporary file in the target folder and renamed, so a
crash never leaves a half-written file under the final name. :func:`open_archive`
reopens an archive identical to what was written and says clearly what is wrong
with a file that is missing, truncated or not a granlog archive.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import xarray as xr

__all__ = ["to_netcdf", "open_archive", "ArchiveError", "REQUIRED_VARIABLES"]

#: Variables each kind of archive must hold (``granlog_kind`` attribute).
REQUIRED_VARIABLES = {
    "run": ("density", "H", "mass", "interface", "gap"),
    "fit_knight": ("value", "stderr", "success"),
    "fit_profile": ("value", "stderr", "success"),
    "compare": ("value", "success"),
}


class ArchiveError(ValueError):
    """A file is not a readable granlog archive; the message names file and problem."""


def _encoding(ds, complevel):
    enc = {}
    for name, var in ds.variables.items():
        if var.dtype.kind in "OUS" or var.ndim == 0:
            continue
        chunks = tuple(1 if d == "seed" else n for d, n in zip(var.dims, var.shape, strict=True))
        enc[name] = {"zlib": complevel > 0, "complevel": complevel, "chunksizes": chunks}
        if name in ds.coords:
            enc[name].pop("chunksizes")
    return enc


def to_netcdf(ds, path, *, complevel=4):
    """Write ``ds`` to ``path`` atomically (temporary file in the same folder, then rename).

    Parameters
    ----------
    ds : xarray.Dataset
        A granlog run or fit dataset.
    path : str or Path
        Final file name (``.nc``).
    complevel : int
        zlib level 0-9 (0: no compression). Data are chunked along ``seed``.
    """
    path = Path(path)
    if not path.parent.exists():
        raise ArchiveError(f"archive {path}: folder {path.parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=_encoding(ds, complevel))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def open_archive(path, *, kind=None, chunks=None):
    """Open a granlog archive.

    Parameters
    ----------
    path : str or Path
    kind : str, optional
        Expected ``granlog_kind`` ("run", "fit_knight", ...); checked when given.
    chunks : dict, optional
        Open lazily with dask chunks; by default the data are loaded and the file closed.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    ArchiveError
        Truncated or unreadable file, not a granlog archive, or a required variable missing.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"archive {path}: no such file")
    try:
        ds = xr.open_dataset(path, engine="netcdf4", chunks=chunks)
        if chunks is None:
            ds.load()
            ds.close()
    except (OSError, ValueError, RuntimeError, KeyError, IndexError) as exc:
        raise ArchiveError(
            f"archive {path}: not a readable NetCDF file (truncated or another format): {exc}"
        ) from None
    if "granlog_version" not in ds.attrs:
        raise ArchiveError(
            f"archive {path}: not a granlog archive (no 'granlog_version' attribute)"
        )
    found = ds.attrs.get("granlog_kind", "run")
    if kind is not None and found != kind:
        raise ArchiveError(f"archive {path}: holds a {found!r} archive, expected {kind!r}")
    missing = [v for v in REQUIRED_VARIABLES.get(found, ()) if v not in ds.variables]
    if missing:
        raise ArchiveError(f"archive {path}: variable(s) {', '.join(missing)} missing")
    return ds
