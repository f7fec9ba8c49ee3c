"""Label a :class:`~granlog.solvers.SolverResult` as the xarray Dataset of the data contract.

dims ``seed``, ``time``, ``z``; variables ``density``, ``H``, ``mass``, ``interface``,
``gap``, ``rho`` (only with profiles), ``t_origin`` (origin = "gap"), ``rho_last`` and
``t_last`` (the state to resume from); attrs: every scene field, ``solver``,
``scene_toml``, ``history`` and the CF and granlog global attributes of
:func:`granlog.cf.global_attrs` (``title``, ``source``, ``granlog_format``, ...).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import xarray as xr

from .cf import global_attrs, history_line

if TYPE_CHECKING:
    from .scene import Scene
    from .solvers.base import SolverResult

__all__ = ["to_dataset", "scene_attrs", "attr_value", "schedule_text", "VARIABLE_META"]

#: long_name and units of every variable granlog writes.
VARIABLE_META: dict[str, tuple[str, str]] = {
    "seed": ("random seed of the initial state", "1"),
    "time": ("model time since the origin (map steps; D t for Eq. (9))", "1"),
    "z": ("lattice site, 1 at the bottom", "1"),
    "density": ("average density rho_bar = B^2 / (2 H)", "1"),
    "H": ("centre-of-mass height H = sum_z z rho(z)", "1"),
    "mass": ("conserved mass B = sum_z rho(z)", "1"),
    "interface": ("interface b: top-most site with rho > interface_threshold", "1"),
    "gap": ("density jump at the interface rho(b) - rho(b+1)", "1"),
    "rho": ("density profile rho(z)", "1"),
    "t_origin": ("absolute model time of the origin (gap first rises to gap_threshold)", "1"),
    "rho_last": ("density profile at the last output time (for resuming)", "1"),
    "t_last": ("absolute model time of rho_last", "1"),
}


def schedule_text(schedule: Sequence[dict[str, Any]] | None) -> str:
    """A schedule as readable text: ``"t = 5000: gamma = 0.5; t = 20000: gamma = 1.5, D = 0.8"``.

    ``"none"`` without a schedule; the full entries are in ``scene_toml``.
    """
    if not schedule:
        return "none"
    parts = []
    for e in schedule:
        values = ", ".join(f"{k} = {e[k]!r}" for k in ("gamma", "D") if k in e)
        parts.append(f"t = {e['t']!r}: {values}")
    return "; ".join(parts)


def attr_value(v: Any) -> Any:
    """A NetCDF-safe attribute value (no bool, None, dict or nested lists)."""
    if isinstance(v, list) and v and all(isinstance(e, dict) and "t" in e for e in v):
        return schedule_text(v)  # a schedule: list of {t, gamma?, D?}
    if isinstance(v, bool | np.bool_):
        return np.int8(v)
    if v is None:
        return "none"
    if isinstance(v, np.ndarray) or isinstance(v, list):
        arr = np.asarray(v)
        if arr.ndim == 1 and arr.dtype.kind in "if":
            return arr
        return f"array{list(arr.shape)}"
    if isinstance(v, dict):
        return ", ".join(f"{k}={v[k]}" for k in v) if v else ""
    return v


def scene_attrs(scene: Scene) -> dict[str, Any]:
    """Dataset attributes that record the scene: every field (NetCDF-safe) and its TOML."""
    attrs = {k: attr_value(v) for k, v in scene.to_dict().items()}
    attrs["scene_toml"] = scene.to_toml()
    attrs.update(global_attrs("sweep" if scene.sweep else "run", f"solver {scene.solver}"))
    return attrs


def _var(dims: tuple[str, ...], data: npt.ArrayLike, name: str, **extra: Any) -> xr.Variable:
    long_name, units = VARIABLE_META[name]
    return xr.Variable(dims, data, {"long_name": long_name, "units": units, **extra})


def to_dataset(result: SolverResult, scene: Scene, seeds: Sequence[int], *,
               time: npt.ArrayLike | None = None, solver: str | None = None,
               history: str | None = None) -> xr.Dataset:

    """Build the run Dataset from a solver result.

    Parameters
    ----------
    result : SolverResult
    scene : Scene
    seeds : list of int
        The ``seed`` coordinate.
    time : ndarray, optional
        The ``time`` coordinate (default ``result.time``; a continued run labels its
        outputs with absolute model times).
    solver : str, optional
        Name of the solver that ran (default ``scene.solver``).
    history : str, optional
        Line for the ``history`` attribute (default: time stamp and command).
    """
    L = result.rho_last.shape[-1] if result.rho_last is not None else scene.L
    coords = {
        "seed": _var(("seed",), np.asarray(seeds, dtype=np.int64), "seed"),
        "time": _var(("time",), np.asarray(result.time if time is None else time,
                                           dtype=np.float64), "time"),
        "z": _var(("z",), np.arange(1, L + 1, dtype=np.int64), "z"),
    }
    data = {
        "density": _var(("seed", "time"), result.density, "density"),
        "H": _var(("seed", "time"), result.H, "H"),
        "mass": _var(("seed",), result.mass, "mass"),
        "interface": _var(("seed", "time"), np.asarray(result.interface, np.int64), "interface"),
        "gap": _var(("seed", "time"), result.gap, "gap"),
        "t_last": _var(("seed",), np.asarray(result.t_last, np.float64), "t_last"),
    }
    if result.rho is not None:
        data["rho"] = _var(("seed", "time", "z"), result.rho, "rho")
    if result.t_origin is not None:
        data["t_origin"] = _var(("seed",), result.t_origin, "t_origin")
    if result.rho_last is not None:
        data["rho_last"] = _var(("seed", "z"), result.rho_last, "rho_last")
    for name, (dims, arr, meta) in result.extra.items():
        data[name] = xr.Variable(dims, arr, meta)
    attrs = scene_attrs(scene)
    attrs["solver"] = solver or scene.solver
    attrs["source"] = global_attrs("run", f"solver {attrs['solver']}")["source"]
    for k, v in result.attrs.items():
        attrs[f"solver_{k}" if not k.startswith("solver") else k] = attr_value(v)
    attrs["history"] = history or history_line(f"run ({attrs['solver']})")
    return xr.Dataset(data, coords=coords, attrs=attrs)
