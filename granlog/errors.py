"""The errors granlog raises, all under one base class, :class:`GranlogError`.

``except granlog.GranlogError`` catches everything granlog raises on purpose; the
subclasses say what went wrong and keep their old bases (``ValueError`` for bad
input, ``RuntimeError`` for failures while running), so code written for 0.1 keeps
working::

    GranlogError
    ├── SceneError        (ValueError)   a scene, option or input is invalid
    ├── ArchiveError      (ValueError)   a file is not a readable granlog archive
    ├── OutputError       (OSError)      an output path cannot or must not be written
    ├── FitError          (RuntimeError) fits failed and errors="raise" was asked
    ├── SolverError       (RuntimeError) the model could not be solved
    │   ├── UnstableRunError              left [0, 1]: seed, step and site
    │   └── SolverFailure                 an adaptive solver could not go on
    ├── ExecutionError    (RuntimeError) scheduler, cluster or task store
    └── MissingExtraError (ImportError)  an optional extra is not installed

Every error carries a one-line message that names the thing and the fix. The model
failures keep their details as attributes (``seed``, ``step``, ``site``, ``time``) and
survive pickling, so that an error raised in a sweep task on a worker process reaches
the caller as the same class with the same attributes.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "GranlogError",
    "SceneError",
    "ArchiveError",
    "OutputError",
    "FitError",
    "SolverError",
    "UnstableRunError",
    "SolverFailure",
    "ExecutionError",
    "MissingExtraError",
    "error_from_record",
]


class GranlogError(Exception):
    """Base class of every error granlog raises on purpose."""


class SceneError(GranlogError, ValueError):
    """A scene (or a solver option, or an input) is invalid; names field, value and range."""


class ArchiveError(GranlogError, ValueError):
    """A file is not a readable granlog archive; the message names file and problem."""


class OutputError(GranlogError, OSError):
    """An output path cannot (or must not) be written; names the path and the fix."""


class FitError(GranlogError, RuntimeError):
    """A fit failed and ``errors="raise"`` was asked for; the message says which and why."""


class ExecutionError(GranlogError, RuntimeError):
    """Running the work failed outside the model: scheduler, cluster or task store."""


class MissingExtraError(GranlogError, ImportError):
    """An optional extra (plot, validation, distributed, ...) is needed and missing.

    The message names the extra to install, e.g. ``pip install 'granlog[plot]'``.
    """

    @classmethod
    def because(cls, what: str, exc: BaseException, install: str) -> MissingExtraError:
        """The error for ``what`` failing with ``exc``, on one line, naming ``install``.

        Parameters
        ----------
        what : str
            What could not be used, e.g. ``"the benchmarks are not importable"``.
        exc : BaseException
            Why (the import error, or whatever a broken package raised).
        install : str
            The command that installs the missing extra.
        """
        reason = " ".join(f"{type(exc).__name__}: {exc}".split())
        return cls(f"{what} ({reason}); install the extras: {install}")


class SolverError(GranlogError, RuntimeError):
    """The model could not be solved (base of the model failures).

    Attributes
    ----------
    seed : int or None
        Seed of the failing run, when known.
    time : float or None
        Model time reached.
    """

    #: Attributes that describe the failure (kept through pickling and task records).
    details: tuple[str, ...] = ("seed", "time")

    def __init__(self, message: str, **details: Any) -> None:
        super().__init__(message)
        unknown = set(details) - set(self.details)
        if unknown:
            raise TypeError(f"{type(self).__name__} has no detail {sorted(unknown)}")
        for name in self.details:
            setattr(self, name, details.get(name))

    def detail_dict(self) -> dict[str, Any]:
        """The details as a dict (None where unknown)."""
        return {name: getattr(self, name) for name in self.details}

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild, (type(self), str(self), self.detail_dict()))


class UnstableRunError(SolverError):
    """A run left 0 <= rho <= 1 or turned non-finite; says seed, step and site."""

    details = ("seed", "step", "site", "time")


class SolverFailure(SolverError):
    """An adaptive solver could not go on; says the time reached and the diagnosis."""


def _rebuild(cls: type[SolverError], message: str, details: dict[str, Any]) -> SolverError:
    return cls(message, **details)


#: Classes that a task record may name (see :func:`error_from_record`).
_BY_NAME: dict[str, type[GranlogError]] = {
    cls.__name__: cls
    for cls in (SceneError, ArchiveError, OutputError, FitError, SolverError,
                UnstableRunError, SolverFailure, ExecutionError)
}


def error_from_record(kind: str, message: str, details: dict[str, Any] | None = None
                      ) -> GranlogError:
    """Rebuild an error from its class name, message and details (a stored task record).

    Unknown class names give an :class:`ExecutionError` that keeps the name.
    """
    cls = _BY_NAME.get(kind)
    if cls is None:
        return ExecutionError(f"{kind}: {message}")
    if issubclass(cls, SolverError):
        known = {k: v for k, v in (details or {}).items() if k in cls.details}
        return cls(message, **known)
    return cls(message)
