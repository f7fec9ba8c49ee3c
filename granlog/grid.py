"""The sweep grid of a scene, as plain data: the lists of values and their outer product.

A scene's ``sweep`` table gives lists of values for sweepable fields (:data:`SWEEPABLE`);
the grid is their outer product, in the order of the table. This module checks the
*shape* of the table (which fields, lists of distinct scalars, size) and enumerates the
grid points; it knows nothing of running them. :class:`~granlog.Scene` builds and
validates the member scenes from these points, once, when it is made.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import SceneError
from .fields import SWEEPABLE

__all__ = ["MAX_MEMBERS", "GridPoint", "sweep_lists", "grid_points", "format_values"]

#: Largest number of members of one sweep.
MAX_MEMBERS = 100_000

_NOT_SWEEPABLE_HINT = {
    "seeds": "seeds are already a dimension: give seeds = N or a list",
    "initial": "give initial states per seed as an (n_seeds, L) array instead",
    "start_from": "continue each member from its own archive instead",
    "sweep": "sweeps do not nest",
}


@dataclass(frozen=True)
class GridPoint:
    """One point of the grid: flat ``index``, ``position`` per dim, and the ``values``."""

    index: int
    position: tuple[int, ...]
    values: dict[str, Any]


def format_values(values: Mapping[str, Any]) -> str:
    """``gamma = 1.0, D = 0.5``: a grid point in words."""
    return ", ".join(f"{k} = {v!r}" for k, v in values.items())


def sweep_lists(sweep: Mapping[str, Any], *, start_from: Any = None,
                explicit_initial: bool = False) -> dict[str, list[Any]]:
    """Check the shape of a sweep table; return ``{field: list of raw values}``.

    Raises
    ------
    SceneError
        A field that cannot be swept, a value that is not a non-empty list of scalars,
        too many members, a sweep with ``start_from``, or ``L`` swept with an explicit
        initial array.
    """
    out: dict[str, list[Any]] = {}
    for key, vals in sweep.items():
        if key not in SWEEPABLE:
            hint = _NOT_SWEEPABLE_HINT.get(key, "")
            raise SceneError(
                f"sweep.{key}: {key!r} cannot be swept" + (f" ({hint})" if hint else "")
                + f"; sweepable fields: {', '.join(SWEEPABLE)}"
            )
        if isinstance(vals, np.ndarray):
            vals = vals.tolist()
        if isinstance(vals, str | bytes) or not isinstance(vals, list | tuple):
            raise SceneError(
                f"sweep.{key} = {vals!r} is not a list of values (write {key} = [...] in "
                f"[sweep], or {key} = value outside it)"
            )
        vals = list(vals)
        if not vals:
            raise SceneError(f"sweep.{key} = [] is empty: give at least one value")
        for v in vals:
            if isinstance(v, list | tuple | dict | np.ndarray):
                raise SceneError(f"sweep.{key} = {vals!r}: every value must be a scalar")
        out[key] = vals
    n = math.prod(len(v) for v in out.values())
    if n > MAX_MEMBERS:
        raise SceneError(f"sweep has {n} members: allowed at most {MAX_MEMBERS}")
    if start_from is not None and out:
        raise SceneError(
            f"sweep with start_from = {start_from!r}: a sweep starts from its initial "
            "states; continue single runs with start_from instead"
        )
    if "L" in out and explicit_initial:
        raise SceneError("sweep.L with an explicit initial array: sweeping L needs "
                         "initial = 'uniform'")
    return out


def grid_points(lists: Mapping[str, list[Any]]) -> Iterator[GridPoint]:
    """The outer product of ``lists`` in table order (one point for an empty table)."""
    dims = tuple(lists)
    shape = tuple(len(lists[d]) for d in dims)
    for index, pos in enumerate(itertools.product(*(range(n) for n in shape))):
        yield GridPoint(index, pos, {d: lists[d][i] for d, i in zip(dims, pos, strict=True)})
