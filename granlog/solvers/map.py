"""Driver of the exact lattice map, Eq. (10) (the paper's own numerics).

The compiled kernels in :mod:`granlog.kernels.map` advance all seeds between two
output times; observables are reduced inside the kernel at the output times only.
Python runs once per output time (for the progress bar and Ctrl-C), never per step.
The kernels update each seed only up to its top-most site that is not +0.0, bitwise the
numbers of the full column (:data:`granlog.kernels.map.TRACK_TOP`); ``site_updates``
still counts L sites per step (the model's work, not the kernel's).
"""

from __future__ import annotations

import numpy as np

from ..kernels import map as K
from ..observables import mean_density
from .base import SolverResult, UnstableRunError

__all__ = ["solve_map"]


def _raise_unstable(scene, seeds, status, bad_step, bad_site, base_step, rho):
    j = int(np.flatnonzero(status == 1)[0])
    step = int(base_step[j] + bad_step[j]) if np.ndim(base_step) else int(base_step + bad_step[j])
    site = int(bad_site[j]) + 1
    value = float(rho[j, site - 1])
    raise UnstableRunError(
        f"the map went unstable for seed {seeds[j]} at step {step}, site z = {site} "
        f"(rho = {value!r}, outside [0, 1] or not finite) with gamma = {scene.gamma}, "
        f"D = {scene.D}: the stability bound is D <= min(1/m(0), 1/M(gamma)) (docs/model.md)",
        seed=seeds[j], step=step, site=site,
    )


def solve_map(scene, rho0, times, *, progress=None, seeds=None, t_start=None):
    """Run the map Eq. (10) for every seed and reduce observables at ``times``.

    Parameters
    ----------
    scene : Scene
        The run description (D, gamma, mobility, origin, thresholds, profiles, check).
    rho0 : ndarray, shape (n, L)
        Initial profiles (copied).
    times : ndarray of int-valued float
        Output step counts relative to the origin, non-decreasing.
    progress : callable, optional
        ``progress(dt)`` is called after each output time with the steps just made.
    seeds : list of int, optional
        Seed labels, for error messages.
    t_start : ndarray, shape (n,), optional
        Absolute step count of ``rho0`` (when continuing an archive); default 0.

    Returns
    -------
    SolverResult
    """
    rho = np.array(rho0, dtype=np.float64, order="C", copy=True)
    n, L = rho.shape
    seeds = list(range(n)) if seeds is None else list(seeds)
    steps = np.asarray(np.round(times), dtype=np.int64)
    law = K.LAW_CODES[scene.mobility]
    check_range = not scene.check
    B = np.sum(rho, axis=1)
    status = np.zeros(n, np.int64)
    bad_step = np.zeros(n, np.int64)
    bad_site = np.full(n, -1, np.int64)
    base = np.zeros(n, np.int64) if t_start is None else np.asarray(t_start, np.int64).copy()
    t0 = base.copy()

    t_origin = None
    if scene.origin == "gap":
        t_origin = np.zeros(n, np.int64)
        K.find_gap_origin(rho, scene.D, scene.gamma, law, scene.gap_threshold,
                          scene.interface_threshold, np.int64(scene.origin_max), check_range,
                          t_origin, status, bad_step, bad_site)
        if np.any(status == 1):
            _raise_unstable(scene, seeds, status, bad_step, bad_site, base, rho)
        if np.any(status == 2):
            j = int(np.flatnonzero(status == 2)[0])
            raise UnstableRunError(
                f"seed {seeds[j]}: the interface gap did not rise to gap_threshold = "
                f"{scene.gap_threshold} within origin_max = {scene.origin_max:g} steps; "
                "lower gap_threshold or raise origin_max",
                seed=seeds[j],
            )
        t_origin = t_origin + base
        base = t_origin.copy()

    T = steps.size
    H = np.empty((n, T))
    iface = np.empty((n, T), np.int64)
    gap = np.empty((n, T))
    prof = np.empty((n, T, L)) if scene.profiles else None
    h = np.empty(n)
    b = np.empty(n, np.int64)
    g = np.empty(n)
    bad = np.empty(n, np.int64)
    done = 0
    for k in range(T):
        nsteps = int(steps[k] - done)
        if nsteps > 0:
            K.advance(rho, nsteps, scene.D, scene.gamma, law, check_range,
                      status, bad_step, bad_site)
            if np.any(status == 1):
                _raise_unstable(scene, seeds, status, bad_step, bad_site, base + done, rho)
            done = int(steps[k])
        K.reduce_observables(rho, scene.interface_threshold, h, b, g, bad, bool(K.TRACK_TOP))
        if np.any(bad >= 0):
            status[:] = np.where(bad >= 0, 1, 0)
            bad_site[:] = bad
            bad_step[:] = 0
            _raise_unstable(scene, seeds, status, bad_step, bad_site, base + done, rho)
        H[:, k], iface[:, k], gap[:, k] = h, b, g
        if prof is not None:
            prof[:, k, :] = rho
        if progress is not None and nsteps > 0:
            progress(nsteps)
    return SolverResult(
        time=np.asarray(times, dtype=np.float64),
        density=mean_density(B[:, None], H),
        H=H,
        interface=iface,
        gap=gap,
        mass=B,
        rho_last=rho,
        t_last=(base + done).astype(np.float64),
        rho=prof,
        t_origin=None if t_origin is None else t_origin.astype(np.float64),
        attrs={"site_updates": int(L) * (n * int(done) + int(np.sum(base - t0)))},
    )
