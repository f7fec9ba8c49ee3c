"""Combine runs of one scene made with different seeds: :func:`combine_runs`.

The result is one run archive along ``seed`` with provenance that describes it: the
``seeds`` attribute and ``scene_toml`` list every seed, ``history`` holds the histories
of the inputs and a line for the combination. Plain ``xr.open_mfdataset(...,
concat_dim="seed")`` keeps the first file's attributes instead; :func:`open_archive` and
the fits refuse such a dataset (:mod:`granlog.provenance`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
import xarray as xr

from .archive import open_archive
from .cf import FORMAT, append_history, history_line
from .errors import SceneError
from .provenance import check_consistent
from .scene import Scene

__all__ = ["combine_runs"]

Source = str | os.PathLike[str] | xr.Dataset


def _load(item: Source, i: int) -> tuple[xr.Dataset, str]:
    if isinstance(item, xr.Dataset):
        name = str(item.encoding.get("source", f"dataset {i}"))
        ds = item
    else:
        name = str(item)
        ds = open_archive(item, kind="run")
    if ds.attrs.get("granlog_kind", "run") != "run" or "granlog_version" not in ds.attrs:
        raise SceneError(f"combine_runs: {name} is not a granlog run (granlog_kind = "
                         f"{ds.attrs.get('granlog_kind')!r})")
    if str(ds.attrs.get("sweep_dims", "")).strip():
        raise SceneError(f"combine_runs: {name} is a sweep (dims {ds.attrs['sweep_dims']}); "
                         "combine plain runs (select one member of each sweep first)")
    check_consistent(ds, f"combine_runs: {name}")
    return ds, name


def _scene(ds: xr.Dataset, name: str) -> Scene:
    try:
        return Scene.from_toml(str(ds.attrs["scene_toml"]))
    except (KeyError, SceneError) as exc:
        raise SceneError(f"combine_runs: {name} has no readable scene_toml ({exc})") from None


def combine_runs(paths_or_datasets: Sequence[Source], *, history: str | None = None
                 ) -> xr.Dataset:
    """Combine runs of the same scene with different seeds into one run along ``seed``.

    Parameters
    ----------
    paths_or_datasets : sequence of path or xarray.Dataset
        Run archives (any format :func:`granlog.open_archive` reads) or run Datasets,
        at least two. Their scenes must agree in every field except ``seeds``, their
        solvers and output times must be the same, and no seed may appear twice.
    history : str, optional
        Appended to the combination's ``history`` line (e.g. the command).

    Returns
    -------
    xarray.Dataset
        The run with the seeds of all inputs in the given order; ``seeds`` and
        ``scene_toml`` record them, ``history`` is the inputs' histories followed by one
        line naming the inputs.

    Raises
    ------
    SceneError
        Fewer than two runs, a sweep, scenes that differ in another field than seeds,
        different solvers or output times, or a seed in two runs (the message names it).
    ArchiveError
        An input cannot be read, or its attributes disagree with its data.
    """
    items = list(paths_or_datasets)
    if len(items) < 2:
        raise SceneError(f"combine_runs: give at least two runs (got {len(items)})")
    loaded = [_load(item, i) for i, item in enumerate(items)]
    first, first_name = loaded[0]
    base = _scene(first, first_name)
    ref = {k: v for k, v in base.to_dict().items() if k != "seeds"}
    owner: dict[int, str] = {}
    for ds, name in loaded:
        other = {k: v for k, v in _scene(ds, name).to_dict().items() if k != "seeds"}
        for key in ref:
            if other.get(key) != ref[key]:
                raise SceneError(
                    f"combine_runs: {name} has {key} = {other.get(key)!r}, {first_name} "
                    f"{key} = {ref[key]!r}: runs combine only when their scenes differ in "
                    "seeds alone")
        if ds.attrs.get("solver") != first.attrs.get("solver"):
            raise SceneError(f"combine_runs: {name} ran solver {ds.attrs.get('solver')!r}, "
                             f"{first_name} {first.attrs.get('solver')!r}")
        if not np.array_equal(ds["time"].values, first["time"].values):
            raise SceneError(f"combine_runs: {name} has other output times than "
                             f"{first_name}")
        for s in (int(x) for x in ds["seed"].values):
            if s in owner:
                raise SceneError(f"combine_runs: seed {s} is in {owner[s]} and in {name}: "
                                 "each seed may come from one run only")
            owner[s] = name
    seeds = list(owner)
    try:
        out = xr.concat([ds for ds, _ in loaded], dim="seed", data_vars="minimal",
                        coords="minimal", compat="equals", join="exact",
                        combine_attrs="drop")
    except (ValueError, KeyError) as exc:
        raise SceneError(f"combine_runs: the runs do not fit together: {exc}") from None
    attrs: dict[str, Any] = dict(first.attrs)
    attrs["seeds"] = np.asarray(seeds, dtype=np.int64)
    attrs["scene_toml"] = base.replace(seeds=seeds).to_toml()
    attrs["granlog_format"] = np.int64(FORMAT)
    updates = [ds.attrs.get("solver_site_updates") for ds, _ in loaded]
    if all(u is not None for u in updates):
        attrs["solver_site_updates"] = np.int64(np.sum(np.asarray(updates, dtype=np.int64)))
    for key in [k for k in attrs if k.startswith("solver_") and k != "solver_site_updates"]:
        values = [ds.attrs.get(key) for ds, _ in loaded]
        if not all(np.array_equal(np.asarray(v), np.asarray(values[0])) for v in values):
            attrs.pop(key)  # a per-run diagnostic: kept in the inputs only
    hist = ""
    for ds, _ in loaded:
        hist = append_history(hist, str(ds.attrs.get("history", "")))
    parts = ", ".join(f"{name}: seeds {[int(s) for s in ds['seed'].values]}"
                      for ds, name in loaded)
    line = history_line(f"combined {len(loaded)} runs along seed ({parts})"
                        + (f"; {history}" if history else ""))
    attrs["history"] = append_history(hist, line)
    out.attrs = attrs
    return out

