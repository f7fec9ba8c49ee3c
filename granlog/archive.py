"""NetCDF archives of runs and fits (netCDF4 engine).

Archives are written to a temporary file in the target folder and renamed, so a
crash never leaves a half-written file under the final name. :func:`open_archive`
reopens an archive identical to what was written and says clearly what is wrong
with a file that is missing, truncated or not a granlog archive.
"""

from __future__ import annotations

import importlib.util
import os
import threading
from collections.abc import Hashable, Iterable
from contextlib import nullcontext
from pathlib import Path
from typing import Any

import xarray as xr

from . import cf
from .errors import ArchiveError, MissingExtraError
from .outputs import atomic_write
from .provenance import check_consistent
from .upgrade import upgrade

__all__ = ["to_netcdf", "open_archive", "read_archive", "ArchiveError", "REQUIRED_VARIABLES",
           "NETCDF_LOCK"]

#: Serialises granlog's NetCDF reads and writes within a process: netCDF4 >= 1.6.1 is not
#: thread-safe, even on different files (pydata/xarray#7079, #9125), and sweep tasks run
#: in threads under the threaded scheduler or a LocalCluster with processes=False.
NETCDF_LOCK = threading.RLock()

#: Variables each kind of archive must hold (``granlog_kind`` attribute).
REQUIRED_VARIABLES: dict[str, tuple[str, ...]] = {
    "run": ("density", "H", "mass", "interface", "gap"),
    "fit_knight": ("value", "stderr", "success"),
    "fit_profile": ("value", "stderr", "success"),
    "compare": ("value", "success"),
    "calibration": ("value", "stderr", "success", "data", "best_fit"),
}


def _encoding(ds: xr.Dataset, complevel: int,
              cf_enc: dict[Hashable, dict[str, Any]]) -> dict[Hashable, dict[str, Any]]:
    enc: dict[Hashable, dict[str, Any]] = {k: dict(v) for k, v in cf_enc.items()}
    batch = {"seed", *str(ds.attrs.get("sweep_dims", "")).split()}  # a chunk per member/seed
    for name, var in ds.variables.items():
        if var.dtype.kind in "OUS" or var.ndim == 0:
            continue
        chunks = tuple(1 if d in batch else n for d, n in zip(var.dims, var.shape, strict=True))
        enc.setdefault(name, {}).update(zlib=complevel > 0, complevel=complevel)
        if name not in ds.coords:
            enc[name]["chunksizes"] = chunks
    return enc


def to_netcdf(ds: xr.Dataset, path: str | os.PathLike[str], *, complevel: int = 4,
              inputs: Iterable[str | os.PathLike[str] | None] = ()) -> Path:
    """Write ``ds`` to ``path`` atomically (temporary file in the same folder, then rename).

    The file holds the CF encoding of :func:`granlog.cf.encode` (booleans as CF flags,
    string coordinates as character arrays, no ``_FillValue`` on coordinates, missing
    CF global attributes filled in); :func:`open_archive` undoes it.

    The output policy of :mod:`granlog.outputs` applies: an existing path must be a
    regular file (a symbolic link is written through), the folder must be writable, and
    on any failure the previous file is intact and no temporary file is left.

    Parameters
    ----------
    ds : xarray.Dataset
        A granlog run or fit dataset.
    path : str or Path
        Final file name (``.nc``).
    complevel : int
        zlib level 0-9 (0: no compression). Data are chunked along ``seed``.
    inputs : paths, optional
        Files the dataset was made from: ``path`` may not be one of them.

    Raises
    ------
    OutputError
        The path may not be written, or writing failed (one line; nothing is lost).
    """
    filed, cf_enc = cf.encode(ds)
    encoding = _encoding(filed, complevel, cf_enc)

    # in memory: nothing to compute, so Dask's synchronous scheduler. Otherwise xarray
    # asks Dask for one, and on a distributed worker (a sweep task storing its part)
    # that connects a client of the worker's own to the scheduler, left open when an
    # interrupted run stops the cluster
    in_memory = all(v.chunks is None for v in filed.variables.values())

    def write(tmp: Path) -> None:
        # dask loaded here, not with the module: reading archives does not need it, and
        # xarray loads it at every write anyway
        import dask

        with NETCDF_LOCK, (dask.config.set(scheduler="synchronous") if in_memory
                           else nullcontext()):
            filed.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=encoding)

    return atomic_write(path, write, inputs=inputs, what="archive")


def open_archive(path: str | os.PathLike[str], *, kind: str | None = None,
                 chunks: dict[str, Any] | None = None) -> xr.Dataset:
    """Open a granlog archive (NetCDF file or Zarr store), in the current layout.

    A Zarr store (a folder, e.g. ``xr.open_dataset("RUN.nc").to_zarr("RUN.zarr")`` or
    the same on object storage mounted as a folder) needs the ``zarr`` extra; it is
    read with the same decoding as NetCDF (CF flags, list attributes, upgrade).

    An archive of an older format (granlog 0.1 wrote format 1, without
    ``granlog_format``) is upgraded in memory (:func:`granlog.upgrade.upgrade`: renamed
    attributes, flags, new variables filled or marked; one ``history`` line says so);
    the data read back unchanged.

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
        Empty, truncated or damaged file, a file that is not NetCDF (checked from its
        first bytes), a NetCDF file not written by granlog (no ``granlog_version``), an
        archive of another kind or of a newer format than this version reads, or a
        required variable missing or with the wrong dims. The message names the file
        and the problem.
    """
    return read_archive(path, kind=kind, chunks=chunks)[0]


def read_archive(path: str | os.PathLike[str], *, kind: str | None = None,
                 chunks: dict[str, Any] | None = None) -> tuple[xr.Dataset, list[str]]:
    """:func:`open_archive`, and what the upgrade to the current format changed.

    Returns
    -------
    (xarray.Dataset, list of str)
        The archive in the current layout and one line per change (empty when the
        archive is of the current format).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"archive {path}: no such file")
    zarr = path.is_dir()
    if zarr and not any((path / m).exists() for m in ZARR_MARKERS):
        raise ArchiveError(f"archive {path}: is a folder, not a NetCDF file or a Zarr store "
                           f"(no {' or '.join(ZARR_MARKERS)} in it)")
    if zarr:
        _require_zarr(path)
    else:
        _check_signature(path)
    what = "Zarr store" if zarr else "NetCDF file"
    ds = None
    try:
        with NETCDF_LOCK:
            ds = xr.open_dataset(path, engine="zarr" if zarr else "netcdf4", chunks=chunks)
            if chunks is None:
                ds.load()
                ds.close()
    except Exception as exc:  # noqa: BLE001 (any failure to decode the file is the file's)
        if ds is not None:
            ds.close()
        raise ArchiveError(
            f"archive {path}: not a readable {what} (truncated or damaged): "
            f"{type(exc).__name__}: {one_line(exc)}"
        ) from None
    try:
        ds = cf.decode(ds)
        _check_granlog(ds, path)
        ds, changes = upgrade(ds, where=f"archive {path}")
        _check_contents(ds, path, kind)
        check_consistent(ds, f"archive {path}")
    except ArchiveError:
        ds.close()
        raise
    return ds, changes


#: Files at the top of a Zarr store (format 2: consolidated or not; format 3).
ZARR_MARKERS = (".zgroup", ".zmetadata", "zarr.json")


def _require_zarr(path: Path) -> None:
    if importlib.util.find_spec("zarr") is None:
        raise MissingExtraError(f"archive {path}: a Zarr store; reading it needs the zarr "
                                "package: pip install 'granlog[zarr]'")


def one_line(exc: BaseException) -> str:
    """The text of ``exc`` on one line."""
    return "; ".join(p.strip() for p in str(exc).splitlines() if p.strip())


#: First bytes of the NetCDF formats: classic / 64-bit offset / CDF-5, and NetCDF-4 (HDF5).
_SIGNATURES = (b"CDF\x01", b"CDF\x02", b"CDF\x05", b"\x89HDF\r\n\x1a\n")


def _check_signature(path: Path) -> None:
    with open(path, "rb") as f:
        head = f.read(8)
    if not head:
        raise ArchiveError(f"archive {path}: empty file (0 bytes); was its writer interrupted?")
    if not any(head.startswith(sig) for sig in _SIGNATURES):
        raise ArchiveError(
            f"archive {path}: not a NetCDF file (it starts with {head!r}, not with the "
            "NetCDF or HDF5 signature)"
        )


#: Dimensions of the run variables that every reader relies on.
_RUN_DIMS: dict[str, tuple[str, ...]] = {
    "density": ("seed", "time"), "H": ("seed", "time"), "interface": ("seed", "time"),
    "gap": ("seed", "time"), "mass": ("seed",),
}


def _check_granlog(ds: xr.Dataset, path: Path) -> None:
    if "granlog_version" not in ds.attrs:
        raise ArchiveError(
            f"archive {path}: not a granlog archive (no 'granlog_version' attribute; "
            "written by another program?)"
        )


def _check_contents(ds: xr.Dataset, path: Path, kind: str | None) -> None:
    found = ds.attrs.get("granlog_kind", "run")
    if kind is not None and found != kind:
        raise ArchiveError(f"archive {path}: holds a {found!r} archive, expected {kind!r}")
    missing = [v for v in REQUIRED_VARIABLES.get(found, ()) if v not in ds.variables]
    if missing:
        raise ArchiveError(f"archive {path}: variable(s) {', '.join(missing)} missing")
    if found == "run":
        for name, dims in _RUN_DIMS.items():
            dims = (*ds.attrs.get("sweep_dims", "").split(), *dims)  # sweeps: leading dims
            if ds[name].dims != dims:
                raise ArchiveError(
                    f"archive {path}: variable {name} has dims {ds[name].dims}, "
                    f"expected {dims}"
                )
