"""Small helpers that raise clear errors naming the parameter, its value and the range."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Any, TypeVar

import numpy as np

from .errors import SceneError

__all__ = ["check_int", "check_real", "check_choice", "check_bool"]

_T = TypeVar("_T")


def _fmt(value: Any) -> str:
    return repr(value)


def check_bool(name: str, value: Any) -> bool:
    """Return ``value`` as bool; only true/false (Python or NumPy booleans) are accepted."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    raise SceneError(f"{name} = {_fmt(value)} is not a boolean (expected true or false)")


def check_int(name: str, value: Any, *, lo: float | None = None,
              hi: float | None = None) -> int:
    """Return ``value`` as int, raising :class:`SceneError` unless lo <= value <= hi."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            allowed = "" if lo is None and hi is None else f": allowed {_range(lo, hi)}"
            raise SceneError(f"{name} = {_fmt(value)} is not an integer{allowed}")
    value = int(value)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise SceneError(f"{name} = {value} is out of range: allowed {_range(lo, hi)}")
    return value


def check_real(name: str, value: Any, *, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False, hi_open: bool = False) -> float:
    """Return ``value`` as a finite float inside the range, else raise :class:`SceneError`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise SceneError(f"{name} = {_fmt(value)} is not a real number")
    value = float(value)
    if not math.isfinite(value):
        raise SceneError(
            f"{name} = {value} is not finite: allowed {_range(lo, hi, lo_open, hi_open)}"
        )
    bad_lo = lo is not None and (value <= lo if lo_open else value < lo)
    bad_hi = hi is not None and (value >= hi if hi_open else value > hi)
    if bad_lo or bad_hi:
        raise SceneError(
            f"{name} = {value!r} is out of range: allowed {_range(lo, hi, lo_open, hi_open)}"
        )
    return value


def check_choice(name: str, value: Any, choices: Sequence[_T]) -> _T:
    """Return the entry of ``choices`` equal to ``value`` (same type), else raise SceneError."""
    if not isinstance(value, np.ndarray):
        for c in choices:
            try:
                if isinstance(value, type(c)) and value == c:
                    return c
            except (TypeError, ValueError):
                break
    raise SceneError(f"{name} = {_fmt(value)} is not one of {', '.join(map(repr, choices))}")


def _num(x: float) -> str:
    """repr of a bound, but 1e+15 rather than 1000000000000000.0."""
    if isinstance(x, float) and x != 0 and not 1e-4 <= abs(x) < 1e6:
        return f"{x:g}"
    return repr(x)


def _range(lo: float | None, hi: float | None, lo_open: bool = False,
           hi_open: bool = False) -> str:
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    lo_text = None if lo is None else _num(lo)
    hi_text = None if hi is None else _num(hi)
    if lo_text is None and hi_text is None:
        return "any value"
    if hi_text is None:
        return f"{'>' if lo_open else '>='} {lo_text}"
    if lo_text is None:
        return f"{'<' if hi_open else '<='} {hi_text}"
    return f"{left}{lo_text}, {hi_text}{right}"

