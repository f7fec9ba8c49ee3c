"""Where granlog writes: the one output policy, checked before work and kept while writing.

Every file granlog writes (archives, reports, figures, JSON, Markdown, task-store parts)
goes through this module:

1. **Checked before any work** (:func:`check_output`, :func:`check_folder`): the folder
   exists and is a folder, the name fits the file system, the folder is writable
   (probed by creating and removing a temporary file, which also catches read-only
   file systems as root), and an existing path is a regular file (or, for folder
   outputs, a folder). A device node, FIFO, socket or folder is never replaced. A
   symbolic link is written *through*: the file it points to is replaced, the link
   stays. An output may never be one of the command's inputs (resolved paths).
2. **Written atomically** (:func:`atomic_write`, :func:`write_text`,
   :func:`save_figure`): into a temporary file in the same folder, flushed to disk,
   then renamed over the final name. On any failure (full disk, read-only folder,
   Ctrl-C) the temporary file is removed, the previous file is intact, and the error
   is one line (:class:`~granlog.OutputError`).
3. **Nothing left behind**: temporary files are named
   ``.granlog-<host>-<pid>-<random>.tmp``; a process killed while writing (SIGKILL)
   leaves one, and the next write into that folder removes the temporary files of
   processes of this host that no longer exist.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import socket
import stat
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from .errors import OutputError

__all__ = [
    "check_output",
    "check_folder",
    "atomic_write",
    "write_text",
    "save_figure",
    "clean_stale_temporaries",
    "temporary_name",
    "PathLike",
]

PathLike = str | os.PathLike[str]

_HOST = re.sub(r"[^A-Za-z0-9_.]", "_", socket.gethostname())[:32] or "host"
_TMP = re.compile(r"^\.granlog-(?P<host>[A-Za-z0-9_.]+)-(?P<pid>\d+)-[0-9a-f]+\.tmp$")


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: The process umask, read once at import (os.umask can only be read by setting it, which
#: would race with threads creating files).
_UMASK = _read_umask()


def temporary_name() -> str:
    """A fresh temporary file name of this process (see the module notes)."""
    return f".granlog-{_HOST}-{os.getpid()}-{secrets.token_hex(4)}.tmp"


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device node"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _same(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return a.resolve() == b.resolve()


def _check_name(path: Path, what: str) -> None:
    parent = path.parent
    try:
        name_max = os.pathconf(parent, "PC_NAME_MAX")
        path_max = os.pathconf(parent, "PC_PATH_MAX")
    except (OSError, ValueError):
        name_max, path_max = 255, 4096
    if len(os.fsencode(path.name)) > name_max:
        raise OutputError(f"{what} {path}: the file name is too long ({len(path.name)} "
                          f"characters; this file system allows {name_max}); use a "
                          "shorter name")
    if len(os.fsencode(str(path.absolute()))) >= path_max:
        raise OutputError(f"{what} {path}: the path is too long (this file system allows "
                          f"{path_max} bytes); use a shorter path")


def _probe_folder(folder: Path, what: str, shown: Path) -> None:
    """Create and remove a temporary file in ``folder``: can we write there at all?"""
    probe = folder / temporary_name()
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        raise OutputError(f"{what} {shown}: cannot write in the folder {folder} "
                          f"({exc.strerror}); choose a writable folder") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)


def _check_parent(path: Path, what: str, shown: Path) -> None:
    parent = path.parent
    if not parent.exists():
        # a path under a regular file: "out.nc/x.nc" where out.nc is a file
        for up in parent.parents:
            if up.exists() and not up.is_dir():
                raise OutputError(f"{what} {shown}: {up} is a file, not a folder")
        raise OutputError(f"{what} {shown}: the folder {parent} does not exist; create it "
                          "first")
    if not parent.is_dir():
        raise OutputError(f"{what} {shown}: {parent} is a file, not a folder")


def check_output(path: PathLike, *, inputs: Iterable[PathLike | None] = (),
                 what: str = "output") -> Path:
    """Check, before any work, that a file may be written at ``path``.

    Parameters
    ----------
    path : path
        The file to write.
    inputs : paths
        The command's inputs (None entries are ignored): the output may not be one.
    what : str
        How messages name the file ("output", "archive", "report", ...).

    Returns
    -------
    Path
        The file that will be replaced: ``path`` itself, or the target of a symbolic
        link (written through; the link stays).

    Raises
    ------
    OutputError
        One line naming the path, what is wrong and what to do.
    """
    shown = Path(os.fspath(path))
    final = shown
    if final.is_symlink():
        final = Path(os.path.realpath(final))
    try:
        st = os.stat(final)
    except (FileNotFoundError, NotADirectoryError):
        st = None  # missing, or under a file: the parent checks below say which
    except OSError as exc:
        raise OutputError(f"{what} {shown}: cannot use this path ({exc.strerror})") from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        hint = ("give a file name inside it" if stat.S_ISDIR(st.st_mode)
                else "granlog never replaces it; write to a regular file")
        target = "" if final == shown else f" (the link points to {final})"
        raise OutputError(f"{what} {shown}: is {_kind(st.st_mode)}{target}; {hint}")
    for src in inputs:
        if src is None:
            continue
        src_path = Path(os.fspath(src))
        if src_path.exists() and _same(final, src_path):
            raise OutputError(f"{what} {shown}: is also an input of this command ({src}); "
                              "write to another file")
    _check_parent(final, what, shown)
    _check_name(final, what)
    _probe_folder(final.parent, what, shown)
    return final


def check_folder(path: PathLike, *, inputs: Iterable[PathLike | None] = (),
                 what: str = "output folder", create: bool = True) -> Path:
    """Check (and with ``create`` make) a folder that a command writes files into.

    Raises
    ------
    OutputError
        The path exists and is not a folder, is one of the inputs, its parent is
        missing, or the folder is not writable.
    """
    folder = Path(os.fspath(path))
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{what} {folder}: is a file, not a folder; give a folder name "
                          "(it is created if missing)")
    for src in inputs:
        if src is not None and Path(os.fspath(src)).exists() and folder.exists() \
                and _same(folder, Path(os.fspath(src))):
            raise OutputError(f"{what} {folder}: is also an input of this command")
    if not folder.exists():
        _check_parent(folder, what, folder)
        _check_name(folder, what)
        if not create:
            return folder
        try:
            folder.mkdir()
        except OSError as exc:
            raise OutputError(f"{what} {folder}: cannot create it ({exc.strerror})") from None
    _probe_folder(folder, what, folder)
    return folder


def _fsync(path: Path) -> None:
    """fsync a file or a folder; folders cannot be opened for this on every OS."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale_temporaries(folder: PathLike) -> list[Path]:
    """Remove temporary files left in ``folder`` by dead processes of this host."""
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        m = _TMP.match(entry.name)
        if m is None or m.group("host") != _HOST:
            continue
        pid = int(m.group("pid"))
        if pid == os.getpid() or _alive(pid):
            continue
        with contextlib.suppress(OSError):
            os.unlink(entry.path)
            removed.append(Path(entry.path))
    return removed


@contextlib.contextmanager
def _temporary(final: Path, what: str, shown: Path) -> Iterator[Path]:
    clean_stale_temporaries(final.parent)
    tmp = final.parent / temporary_name()
    try:
        yield tmp
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            reason = exc.strerror or str(exc)
            if exc.errno == errno.ENOSPC:
                reason = "no space left on the device"
            raise OutputError(f"{what} {shown}: cannot write it ({reason}); the previous "
                              "file, if any, is unchanged") from None
        raise


def atomic_write(path: PathLike, write: Callable[[Path], Any], *, inputs: Iterable[
        PathLike | None] = (), what: str = "output") -> Path:
    """Write a file atomically: ``write(tmp)`` fills a temporary file, then it is renamed.

    Parameters
    ----------
    path : path
        The final file (checked with :func:`check_output`).
    write : callable
        ``write(tmp_path)`` writes the whole file at ``tmp_path``.
    inputs, what
        As in :func:`check_output`.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputError
        The path may not be written, or writing failed (the previous file is intact and
        no temporary file is left).
    """
    shown = Path(os.fspath(path))
    final = check_output(shown, inputs=inputs, what=what)
    with _temporary(final, what, shown) as tmp:
        write(tmp)
        if not tmp.exists():
            raise OutputError(f"{what} {shown}: the writer produced no file")
        os.chmod(tmp, 0o666 & ~_UMASK)
        _fsync(tmp)  # the data reach the disk before the name does
        os.replace(tmp, final)
    _fsync(final.parent)
    return shown


def write_text(path: PathLike, text: str, *, inputs: Iterable[PathLike | None] = (),
               what: str = "output") -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_write`)."""

    def write(tmp: Path) -> None:
        with open(tmp, "x", encoding="utf-8") as f:
            f.write(text)
            f.flush()

    return atomic_write(path, write, inputs=inputs, what=what)


def save_figure(fig: Any, path: PathLike, *, what: str = "figure", **kwargs: Any) -> Path:
    """Save a matplotlib figure atomically, in the format of the file's suffix."""
    fmt = Path(os.fspath(path)).suffix.lstrip(".").lower() or "png"

    def write(tmp: Path) -> None:
        fig.savefig(tmp, format=fmt, **kwargs)

    return atomic_write(path, write, what=what)
