"""Containers for what the studies hand to the report: tables, checks, curves, text."""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Check", "Table", "Section"]


@dataclass
class Check:
    """One asserted agreement.

    Attributes
    ----------
    name : str
        What is compared with what.
    value : float
        Measured number.
    tolerance : str
        The bound, as text (e.g. ``"<= 1e-4"``).
    passed : bool
        Whether ``value`` meets the bound.
    note : str
        Where and how it was measured.
    """

    name: str
    value: float
    tolerance: str
    passed: bool
    note: str = ""


@dataclass
class Table:
    """A Markdown table: ``headers`` and ``rows`` of already formatted cells."""

    title: str
    headers: list
    rows: list
    note: str = ""


@dataclass
class Section:
    """One study of the report.

    Attributes
    ----------
    key : str
        Short name (NetCDF group, figure prefix).
    title : str
        Heading in the report.
    text : list of str
        Paragraphs (Markdown), e.g. the answers to the issue's questions.
    tables, checks : lists of Table / Check
    curves : dict of str -> Curves
        Every compared curve (written to the NetCDF group ``key``).
    figures : list of (filename, caption)
        Filled in by the report when the plots are drawn.
    extra : dict
        Anything the plots need beyond the curves.
    """

    key: str
    title: str
    text: list = field(default_factory=list)
    tables: list = field(default_factory=list)
    checks: list = field(default_factory=list)
    curves: dict = field(default_factory=dict)
    figures: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)
    seconds: float = 0.0
