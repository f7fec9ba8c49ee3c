"""The task store of a sweep: one small NetCDF file per finished task, next to the archive.

A sweep written to ``OUT.nc`` keeps its finished tasks in the folder ``OUT.nc.parts/``:

- ``manifest.json``: the sweep scene (TOML), the seed chunking and the task names,
  written once when the store is created (atomically);
- ``<task>.nc``: one file per finished task (a member and a chunk of its seeds), written
  by the task itself with :func:`granlog.to_netcdf` (temporary file + rename), so a
  file under its final name is always complete, and each file has exactly one writer;
- ``lock``: an advisory ``flock`` held by the process driving the sweep, so that two
  drivers never fill one store; the kernel drops it when the driver dies (even SIGKILL).

A task that failed for a reason of the model (stability bound, blow-up, solver failure)
is stored too, as a file without variables whose attributes say why: it would fail
again. A task that failed for any other reason (a bug, a dead worker) is not stored, so
that ``--resume`` runs it again.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import xarray as xr

from ..archive import NETCDF_LOCK
from ..errors import ExecutionError
from ..outputs import write_text

__all__ = ["TaskStore", "store_path", "read_part_attrs", "STATUS_ATTR", "REASON_ATTR",
           "SECONDS_ATTR", "ERROR_ATTR", "DETAILS_ATTR", "NETCDF_LOCK"]

STATUS_ATTR = "granlog_task_status"
REASON_ATTR = "granlog_task_reason"
SECONDS_ATTR = "granlog_task_seconds"
#: Class name of the model failure of a failed task, and its details (JSON).
ERROR_ATTR = "granlog_task_error"
DETAILS_ATTR = "granlog_task_details"
MANIFEST = "manifest.json"
#: Sub-folder where damaged parts are set aside (kept for inspection, never read).
DAMAGED = "damaged"
LOCK = "lock"


def store_path(output: str | os.PathLike[str]) -> Path:
    """The task store folder of archive ``output``: ``OUT.nc`` -> ``OUT.nc.parts``."""
    output = Path(output)
    return output.with_name(output.name + ".parts")


class TaskStore:
    """Per-task files of one sweep (see the module docstring for the layout)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path).resolve()

    # ------------------------------------------------------------------ state
    def exists(self) -> bool:
        """True when the store holds a manifest (a sweep was started here)."""
        return (self.path / MANIFEST).exists()

    def part(self, name: str) -> Path:
        return self.path / f"{name}.nc"

    def manifest(self) -> dict[str, Any]:
        try:
            return json.loads((self.path / MANIFEST).read_text())
        except (OSError, ValueError) as exc:
            raise ExecutionError(f"task store {self.path}: unreadable manifest ({exc})") from None

    def write_manifest(self, data: dict[str, Any]) -> None:
        write_text(self.path / MANIFEST, json.dumps(data, indent=1), what="task store manifest")

    def holds_tasks(self) -> bool:
        """True when at least one task file is stored."""
        return any(p.name[0] != "." for p in self.path.glob("*.nc"))

    def set_aside(self, name: str) -> Path:
        """Move the part of task ``name`` (damaged) to ``damaged/`` in the store; its path."""
        folder = self.path / DAMAGED
        folder.mkdir(exist_ok=True)
        dst = folder / f"{name}.nc"
        k = 1
        while dst.exists():
            dst = folder / f"{name}.{k}.nc"
            k += 1
        os.replace(self.part(name), dst)
        return dst

    def remove_manifest(self) -> None:
        (self.path / MANIFEST).unlink(missing_ok=True)

    def clean_temporaries(self) -> None:
        """Remove temporary files left by a writer that was killed mid-write."""
        for p in self.path.glob(".*.tmp"):
            p.unlink(missing_ok=True)

    # ------------------------------------------------------------------ lock
    @contextmanager
    def locked(self) -> Iterator[TaskStore]:
        """Create the folder if needed and hold its lock; ExecutionError if another run holds it."""
        self.path.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ExecutionError(
                    f"task store {self.path} is in use by another granlog run (its lock is "
                    "held); wait for it to finish"
                ) from None
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}@{os.uname().nodename}\n".encode())
            yield self
        finally:
            os.close(fd)

    def remove(self) -> None:
        """Delete the store (after its tasks were combined into the archive)."""
        shutil.rmtree(self.path, ignore_errors=True)


def read_part_attrs(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The attributes of a part file, or None when it cannot be read."""
    try:
        with NETCDF_LOCK, xr.open_dataset(path, engine="netcdf4") as ds:
            return dict(ds.attrs)
    except (OSError, ValueError, RuntimeError, KeyError):
        return None
