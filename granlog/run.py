"""``granlog.run``: scene in, labelled Dataset out."""

from __future__ import annotations

import sys

import numpy as np

from ._validate import SceneError
from .dataset import to_dataset
from .initial import initial_profiles
from .observables import mean_density
from .solvers import get_solver

__all__ = ["run", "start_state"]


def start_state(scene):
    """Seeds, initial profiles (n, L), absolute start times (n,) and mass of a scene.

    With ``scene.start_from`` the state is the archive's ``rho_last`` and ``t_last``
    (the archive's seeds are used) and the mass B is the archive's (the mass of the
    original start, so that ``density`` continues bit for bit); otherwise
    :func:`granlog.initial.initial_profiles` and mass None (computed by the solver).
    """
    if scene.start_from is None:
        return scene.seed_list, initial_profiles(scene), np.zeros(scene.n_seeds), None
    from .archive import open_archive

    prev = open_archive(scene.start_from, kind="run")
    if "rho_last" not in prev:
        raise SceneError(
            f"start_from = {scene.start_from!r}: the archive holds no 'rho_last' state "
            f"(solver {prev.attrs.get('solver')!r}) to start from"
        )
    rho = np.ascontiguousarray(prev["rho_last"].values, dtype=np.float64)
    if rho.shape[1] != scene.L:
        raise SceneError(
            f"start_from = {scene.start_from!r}: the archive has L = {rho.shape[1]}, the "
            f"scene L = {scene.L}"
        )
    seeds = [int(s) for s in prev["seed"].values]
    return seeds, rho, prev["t_last"].values.astype(float), prev["mass"].values


def _progress_bar(total, enabled, desc):
    """A tqdm bar over model time (solvers call ``progress(dt)`` as they advance)."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=float(total), desc=desc, unit="t", unit_scale=True, leave=False,
                bar_format="{l_bar}{bar}| t = {n:.3g} of {total:.3g} [{elapsed}<{remaining}]")


def run(scene, client=None, progress=None):
    """Run a scene and return its labelled Dataset.

    Parameters
    ----------
    scene : Scene
        What to run (validated when it was made).
    client : dask.distributed.Client, optional
        Run the seeds (and sweep members) as tasks on this cluster.
    progress : bool, optional
        Show a progress bar over output times (default: when stderr is a terminal).

    Returns
    -------
    xarray.Dataset
        dims (seed, time, z); see docs/archive.md for every variable and attribute.

    Notes
    -----
    With ``start_from`` the clock goes on from the archive's ``t_last``: the output
    ``time`` coordinate holds absolute model times greater than ``t_last`` (origin
    "start"), so that the run continues the archive exactly.
    """
    scene.validate()  # fields may have been changed after the scene was made
    if scene.sweep or client is not None:
        from .sweep import run_sweep

        return run_sweep(scene, client=client, progress=progress)
    seeds, rho0, t_start, mass = start_state(scene)
    solve = get_solver(scene.solver)
    times = scene.output_times()
    kwargs = {}
    if scene.start_from is not None:
        if scene.origin == "gap":
            raise SceneError("start_from with origin = 'gap': a continued run keeps the "
                             "archive's clock; use origin = 'start'")
        if np.any(t_start != t_start[0]):
            raise SceneError(f"start_from = {scene.start_from!r}: seeds end at different times")
        t0 = float(t_start[0])
        times = times[times > t0]
        if times.size == 0:
            raise SceneError(
                f"t_max = {scene.t_max:g} is not beyond the archive's last time {t0:g}"
            )
        kwargs["t_start"] = t_start
        rel = times - t0
    else:
        rel = times
    bar = _progress_bar(max(float(rel[-1]), 1.0), progress, f"granlog {scene.solver}")
    try:
        result = solve(scene, rho0, rel, progress=None if bar is None else bar.update,
                       seeds=seeds, **kwargs)
    finally:
        if bar is not None:
            bar.close()
    if scene.start_from is not None:
        result.time = times
        result.mass = mass
        result.density = mean_density(mass[:, None], result.H)
    return to_dataset(result, scene, seeds)
