"""The registry of fitted laws: one record per law, looked up by name.

A law names an lmfit Model factory and says what it is fitted to: a *relaxation*
law is fitted along ``time`` to a scalar observable of the run (``density`` for
Eq. (1)); a *profile* law is fitted along ``z`` to ``rho`` at chosen times. The fit
routines (:func:`granlog.fit.fit_relaxation`, :func:`granlog.fit.fit_profile`) take a
law by name, so adding a competing law (two exponentials, a power law, ...) is one
Model class and one :func:`register_law` call.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..errors import SceneError

__all__ = ["Law", "LAWS", "register_law", "get_law", "KINDS"]

KINDS = ("relaxation", "profile")


@dataclass(frozen=True)
class Law:
    """A fitted law.

    Parameters
    ----------
    name : str
        Registry key; also the ``law`` attribute of fit datasets.
    kind : {"relaxation", "profile"}
        Fitted along ``time`` (relaxation) or along ``z`` (profile).
    model : callable
        Zero-argument factory returning an lmfit Model with a data-driven ``guess()``
        (a Model class works; a function importing it keeps ``import granlog`` light).
    equation : str
        Where the law comes from, e.g. "Eq. (1)".
    expression : str
        The law in one line of plain text.
    variable : str
        Run variable fitted ("density" for relaxation laws, "rho" for profile laws).
    sites : {"particle", "column"}
        Profile laws: fit the particle phase below the interface (Eq. (13)) or the
        whole column.
    archive_kind : str, optional
        ``granlog_kind`` of the fit dataset (default ``"fit_" + name``).
    """

    name: str
    kind: str
    model: Callable[[], Any]
    equation: str
    expression: str
    variable: str = "density"
    sites: str = "particle"
    archive_kind: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"law {self.name!r}: kind = {self.kind!r}, allowed {KINDS}")
        if self.sites not in ("particle", "column"):
            raise ValueError(f"law {self.name!r}: sites = {self.sites!r}, allowed "
                             "'particle' or 'column'")

    @property
    def kind_attr(self) -> str:
        """The ``granlog_kind`` attribute of this law's fit datasets."""
        return self.archive_kind or f"fit_{self.name}"

    def make_model(self) -> Any:
        """A fresh lmfit Model of the law."""
        return self.model()


#: name -> Law
LAWS: dict[str, Law] = {}


def register_law(law: Law, *, replace: bool = False) -> Law:
    """Add ``law`` to :data:`LAWS` (``replace=True`` to overwrite a name)."""
    if not isinstance(law, Law):
        raise TypeError(f"register_law expects a Law, got {type(law).__name__}")
    if law.name in LAWS and not replace:
        raise ValueError(f"law {law.name!r} is already registered (pass replace=True)")
    LAWS[law.name] = law
    return law


def get_law(name: str | Law, kind: str | None = None) -> Law:
    """The registered law called ``name`` (checked to be of ``kind`` when given)."""
    if isinstance(name, Law):
        law = name
    else:
        try:
            law = LAWS[name]
        except KeyError:
            raise SceneError(f"unknown law {name!r}; registered laws: "
                             f"{', '.join(sorted(LAWS))}") from None
    if kind is not None and law.kind != kind:
        raise SceneError(f"law {law.name!r} is a {law.kind} law, expected a {kind} law")
    return law


def _knight_model() -> Any:
    from .models import KnightModel  # lmfit is imported on first use only

    return KnightModel()


def _profile_model() -> Any:
    from .models import ProfileModel

    return ProfileModel()


register_law(Law(
    name="knight", kind="relaxation", model=_knight_model, equation="Eq. (1)",
    expression="rho(t) = rho_inf - delta_rho_inf / (1 + G ln(1 + t/tau))",
    variable="density", archive_kind="fit_knight",
))
register_law(Law(
    name="profile", kind="profile", model=_profile_model, equation="Eq. (13)",
    expression="rho_p(z) = rho_1 - s (ln z)^beta", variable="rho", sites="particle",
    archive_kind="fit_profile",
))
