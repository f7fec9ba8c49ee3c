"""Tapping protocols on the lattice: a sudden switch of gamma and a ramp up and down.

The paper keeps the tapping intensity gamma constant; experiments vary it. With the
scene field ``schedule`` (gamma and D piecewise constant in model time) the map
Eq. (10) runs such protocols directly. :func:`run_protocols` (``granlog study
protocols``) runs two of them:

(a) **Switch, the memory-effect test** (after Josserand et al. 2000). Two histories
    from the same random initial state reach the same mean density rho* at different
    intensities (a low gamma_A for long, a high gamma_B for short); at the step each
    first reaches rho*, both are switched to the same gamma2. Since the mass B and the
    mean density B^2 / (2 H) are the same, so is H: if the model remembered only its
    mean density, the two curves after the switch would coincide. The difference
    between them (largest over time, when, and how long it lasts) measures how much
    more the model remembers; the profiles at the switch show what.
(b) **Ramp** (after Nowak et al. 1998): gamma stepped up through a log-spaced list and
    back down, each value held for a stated number of steps; the density at the end of
    each hold against gamma, for the up and the down branch.

Outputs (through :mod:`granlog.outputs`): ``protocols-switch.nc``,
``protocols-ramp.nc``, ``protocols-switch.png``, ``protocols-profiles.png``,
``protocols-ramp.png`` and ``protocols.md``.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .._version import __version__
from ..api import run
from ..archive import to_netcdf
from ..cf import global_attrs
from ..errors import SceneError
from ..mobility import stability_bound
from ..outputs import check_folder, write_text
from ..plotting import figure, save
from ..progress import status
from ..scene import Scene

__all__ = ["ProtocolSetup", "protocol_setup", "run_protocols", "switch_time", "SwitchPair"]


@dataclass(frozen=True)
class SwitchPair:
    """Two histories (gamma_a for long, gamma_b for short) switched to ``gamma2``."""

    gamma_a: float
    gamma_b: float
    gamma2: float

    @property
    def label(self) -> str:
        return f"{self.gamma_a:g}/{self.gamma_b:g} -> {self.gamma2:g}"


@dataclass
class ProtocolSetup:
    """What :func:`run_protocols` runs.

    Attributes
    ----------
    L, seeds, D : int, int, float
        Lattice, seeds (each seed is one initial state, shared by both histories) and
        one D inside the stability bound of every gamma used.
    rho_star : float
        The mean density both histories reach before the switch.
    pairs : tuple of SwitchPair
    t_search : int
        Longest history searched for rho*.
    after : int
        Steps followed after the switch; ``n_lags`` log-spaced lags (0 added).
    ramp_gammas : tuple of float
        The ramp goes up through these and back down (the top value once).
    steps_per_value : int
        Steps each ramp value is held.
    tolerance : float
        A difference of mean density below this counts as gone (for "how long").
    quick : bool
    """

    L: int
    seeds: int
    D: float
    rho_star: float
    pairs: tuple[SwitchPair, ...]
    t_search: int
    after: int
    n_lags: int
    ramp_gammas: tuple[float, ...]
    steps_per_value: int
    tolerance: float = 1e-4
    quick: bool = False
    mobility: str = "exponential"
    snapshots: tuple[int, ...] = field(default=(0,))

    @property
    def ramp_sequence(self) -> list[float]:
        """gamma of each hold: up, then down (the top value held once)."""
        up = list(self.ramp_gammas)
        return up + up[-2::-1]


def protocol_setup(*, quick: bool = False, seeds: int | None = None) -> ProtocolSetup:
    """The default protocols (``quick``: L = 128, short runs, for tests).

    Default: L = 1024, 4 seeds, rho* = 0.85, pairs 0.6/2 -> 0.6, 1, 3 and 0.8/1.5 -> 1.2,
    1e5 steps after the switch; ramp over 8 log-spaced gammas from 0.5 to 3 and back,
    2e4 steps per value. D = the stability bound of gamma = 3 (inside every bound).
    """
    n = (2 if quick else 4) if seeds is None else int(seeds)
    if n < 1:
        raise SceneError(f"seeds = {n}: need at least 1")
    pairs = (SwitchPair(0.6, 2.0, 0.6), SwitchPair(0.6, 2.0, 1.0), SwitchPair(0.6, 2.0, 3.0),
             SwitchPair(0.8, 1.5, 1.2))
    ramp = tuple(float(x) for x in np.geomspace(0.5, 3.0, 6 if quick else 8))
    gammas = {g for p in pairs for g in (p.gamma_a, p.gamma_b, p.gamma2)} | set(ramp)
    D = min(stability_bound(g) for g in gammas)
    after = 2_000 if quick else 100_000
    return ProtocolSetup(
        L=128 if quick else 1024, seeds=n, D=D, rho_star=0.83 if quick else 0.85,
        pairs=pairs, t_search=200_000 if quick else 2_000_000, after=after,
        n_lags=30 if quick else 60, ramp_gammas=ramp,
        steps_per_value=1_000 if quick else 20_000, quick=quick,
        snapshots=(0, 10, after // 10, after))


def switch_time(L: int, gamma: float, D: float, seed: int, rho_star: float, t_search: int,
                mobility: str = "exponential") -> tuple[int, float]:
    """The first step at which the mean density of the map reaches ``rho_star``.

    The density B^2 / (2 H) never decreases (H never increases), so the step is found
    by bracketing on log-spaced outputs and then scanning the bracket step by step.

    Returns
    -------
    t, rho : int, float
        The step and the density there.

    Raises
    ------
    SceneError
        When the density does not reach ``rho_star`` within ``t_search`` steps.
    """
    base = Scene(L=L, gamma=gamma, D=D, mobility=mobility, seeds=[seed])
    coarse = np.unique(np.round(np.geomspace(1.0, float(t_search), 300)))
    times = np.concatenate([[0.0], coarse])
    d = run(base.replace(times=times.tolist()), progress=False)["density"].values[0]
    above = np.flatnonzero(d >= rho_star)
    if above.size == 0:
        raise SceneError(
            f"rho_star = {rho_star}: the map at gamma = {gamma:g} (seed {seed}, L = {L}) "
            f"reaches only {d.max():.6g} within {t_search:g} steps; lower rho_star or raise "
            "t_search")
    k = int(above[0])
    if k == 0:
        return 0, float(d[0])
    lo, hi = int(times[k - 1]), int(times[k])
    fine = np.arange(lo, hi + 1, dtype=np.float64)
    d2 = run(base.replace(times=fine.tolist()), progress=False)["density"].values[0]
    j = int(np.flatnonzero(d2 >= rho_star)[0])
    return int(fine[j]), float(d2[j])


def _lags(after: int, n: int) -> np.ndarray:
    return np.concatenate([[0.0], np.unique(np.round(np.geomspace(1.0, after, n)))])


def run_protocols(out_dir: str | Path, *, quick: bool = False, seeds: int | None = None,
                  progress: bool | None = True) -> dict[str, Any]:
    """Run the switch and the ramp protocols; write archives, figures and ``protocols.md``.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created; checked before any work).
    quick : bool
        Small lattice and short runs (seconds): the pipeline, not the numbers.
    seeds : int, optional
        Seeds (initial states) per protocol (default 4; 2 quick).
    progress : bool, optional
        One status line per stage on stderr.

    Returns
    -------
    dict
        ``paths``, ``setup``, ``switch`` and ``ramp`` (the datasets), ``memory`` (per pair:
        the largest difference of mean density after the switch, when, how long it lasts)
        and ``seconds``.
    """
    t0 = _time.perf_counter()
    out = check_folder(Path(out_dir))
    setup = protocol_setup(quick=quick, seeds=seeds)

    def say(msg: str) -> None:
        status(f"[granlog study protocols {_time.perf_counter() - t0:6.1f} s] {msg}", progress)

    say(f"switch: {len(setup.pairs)} pairs, rho* = {setup.rho_star}, L = {setup.L}, "
        f"{setup.seeds} seeds, D = {setup.D:.4g}")
    switch = _switch_study(setup, say)
    say(f"ramp: gamma {' '.join(f'{g:.3g}' for g in setup.ramp_sequence)}, "
        f"{setup.steps_per_value} steps per value")
    ramp = _ramp_study(setup)
    memory = _memory(switch, setup.tolerance)

    say("archives, figures, report")
    paths: dict[str, Path] = {}
    paths["switch"] = to_netcdf(switch, out / "protocols-switch.nc")
    paths["ramp"] = to_netcdf(ramp, out / "protocols-ramp.nc")
    paths["switch_figure"] = out / "protocols-switch.png"
    _plot_switch(switch, setup, paths["switch_figure"])
    paths["profiles_figure"] = out / "protocols-profiles.png"
    _plot_profiles(switch, setup, paths["profiles_figure"])
    paths["ramp_figure"] = out / "protocols-ramp.png"
    _plot_ramp(ramp, paths["ramp_figure"])
    seconds = _time.perf_counter() - t0
    paths["report"] = out / "protocols.md"
    write_text(paths["report"], _report(setup, switch, ramp, memory, seconds), what="report")
    say(f"done: {paths['report']}")
    return {"paths": paths, "setup": setup, "switch": switch, "ramp": ramp, "memory": memory,
            "seconds": seconds}


# ---------------------------------------------------------------------- (a) switch
def _switch_study(setup: ProtocolSetup, say: Any) -> xr.Dataset:
    snaps = sorted({int(x) for x in setup.snapshots if 0 <= x <= setup.after})
    lags = np.union1d(_lags(setup.after, setup.n_lags), np.asarray(snaps, dtype=np.float64))
    P, S, Tn, L = len(setup.pairs), setup.seeds, lags.size, setup.L
    density = np.full((P, 2, S, Tn), np.nan)
    H = np.full((P, 2, S, Tn), np.nan)
    iface = np.full((P, 2, S, Tn), -1, dtype=np.int64)
    gamma_f = np.full((P, 2, S, Tn), np.nan)
    prof = np.full((P, 2, S, len(snaps), L), np.nan)
    t_sw = np.zeros((P, 2, S))
    rho_sw = np.zeros((P, 2, S))
    found: dict[tuple[float, int], tuple[int, float]] = {}
    for p, pair in enumerate(setup.pairs):
        say(f"switch {pair.label}")
        for h, g1 in enumerate((pair.gamma_a, pair.gamma_b)):
            for s in range(S):
                key = (g1, s)
                if key not in found:
                    found[key] = switch_time(L, g1, setup.D, s, setup.rho_star,
                                             setup.t_search, setup.mobility)
                ts, rs = found[key]
                t_sw[p, h, s], rho_sw[p, h, s] = ts, rs
                sc = Scene(L=L, gamma=g1, D=setup.D, mobility=setup.mobility, seeds=[s],
                           times=(ts + lags).tolist(), profiles=True,
                           schedule=[{"t": float(ts), "gamma": pair.gamma2}],
                           name=f"switch {pair.label}, history {'ab'[h]}")
                ds = run(sc, progress=False)
                density[p, h, s] = ds["density"].values[0]
                H[p, h, s] = ds["H"].values[0]
                iface[p, h, s] = ds["interface"].values[0]
                gamma_f[p, h, s] = ds["gamma_in_force"].values
                rho = ds["rho"].values[0]
                for k, lag in enumerate(snaps):
                    prof[p, h, s, k] = rho[int(np.flatnonzero(lags == lag)[0])]
    pair_c = [pr.label for pr in setup.pairs]
    coords = {"pair": pair_c, "history": ["a", "b"], "seed": np.arange(S),
              "lag": lags, "snapshot": np.asarray(snaps, dtype=np.float64),
              "z": np.arange(1, L + 1)}
    ds = xr.Dataset(
        {
            "density": (("pair", "history", "seed", "lag"), density,
                        {"long_name": "mean density B^2 / (2 H) at the lag after the switch",
                         "units": "1"}),
            "H": (("pair", "history", "seed", "lag"), H,
                  {"long_name": "H = sum_z z rho(z)", "units": "1"}),
            "interface": (("pair", "history", "seed", "lag"), iface,
                          {"long_name": "interface b (top-most site with rho > 1e-6)",
                           "units": "1"}),
            "gamma_in_force": (("pair", "history", "seed", "lag"), gamma_f,
                               {"long_name": "gamma in force (the run's record)",
                                "units": "1"}),
            "rho": (("pair", "history", "seed", "snapshot", "z"), prof,
                    {"long_name": "profile rho(z) at the snapshot lags", "units": "1"}),
            "t_switch": (("pair", "history", "seed"), t_sw,
                         {"long_name": "step of the switch: the first step with mean "
                                       "density >= rho_star", "units": "1"}),
            "rho_switch": (("pair", "history", "seed"), rho_sw,
                           {"long_name": "mean density at the switch", "units": "1"}),
            "gamma1": (("pair", "history"),
                       np.array([[pr.gamma_a, pr.gamma_b] for pr in setup.pairs]),
                       {"long_name": "gamma before the switch", "units": "1"}),
            "gamma2": (("pair",), np.array([pr.gamma2 for pr in setup.pairs]),
                       {"long_name": "gamma after the switch", "units": "1"}),
        },
        coords=coords,
        attrs={"granlog_kind": "study", "study": "protocols: switch (memory effect)",
               "granlog_version": __version__, "L": L, "D": setup.D,
               "mobility": setup.mobility, "rho_star": setup.rho_star,
               "origin": "start (uniform [0, 1] initial state of each seed)",
               **global_attrs("study", "solver map", title="granlog protocol study: switch "
                              "of gamma (memory effect)")},
    )
    ds["lag"].attrs.update(long_name="steps since the switch", units="1")
    return ds


def _memory(ds: xr.Dataset, tol: float) -> list[dict[str, Any]]:
    """Per pair: the difference of mean density a - b after the switch, summarised."""
    out = []
    lags = ds["lag"].values
    for p, label in enumerate(ds["pair"].values):
        diff = ds["density"].isel(pair=p, history=0) - ds["density"].isel(pair=p, history=1)
        d = diff.values  # (seed, lag)
        at0 = d[:, 0]
        after = np.abs(d)
        mean_abs = after.mean(axis=0)
        k = int(np.argmax(mean_abs))
        big = np.flatnonzero(mean_abs > tol)
        last = float(lags[big[-1]]) if big.size else 0.0
        still = bool(mean_abs[-1] > tol)
        half = np.flatnonzero(mean_abs >= 0.5 * mean_abs[k])
        prof = ds["rho"].isel(pair=p, snapshot=0)
        prof_diff = abs(prof.isel(history=0) - prof.isel(history=1)).max(dim="z").values
        Hd = (ds["H"].isel(pair=p, history=0, lag=0) - ds["H"].isel(pair=p, history=1, lag=0))
        inc_a = (ds["density"].isel(pair=p, history=0, lag=-1)
                 - ds["density"].isel(pair=p, history=0, lag=0)).values
        step = ds["density"].isel(pair=p, lag=1) - ds["density"].isel(pair=p, lag=0)
        out.append({
            "pair": str(label),
            "diff_at_switch": float(np.max(np.abs(at0))),
            "one_step_change": float(step.max()) / max(float(lags[1] - lags[0]), 1.0),
            "max_abs_diff": float(mean_abs[k]),
            "max_abs_diff_seeds": [float(x) for x in after.max(axis=1)],
            "lag_of_max": float(lags[k]),
            "sign_at_max": float(np.sign(np.mean(d[:, k]))),
            "half_width": (float(lags[half[0]]), float(lags[half[-1]])),
            "lasts_until": last,
            "still_at_end": still,
            "diff_at_end": float(mean_abs[-1]),
            "profile_diff_at_switch": float(prof_diff.max()),
            "H_diff_at_switch": float(np.max(np.abs(Hd.values))),
            "interface_at_switch": ds["interface"].isel(pair=p, lag=0).values.tolist(),
            "compaction_after_a": float(np.mean(inc_a)),
        })
    return out


# ---------------------------------------------------------------------- (b) ramp
def _ramp_study(setup: ProtocolSetup) -> xr.Dataset:
    seq = setup.ramp_sequence
    n = setup.steps_per_value
    ends = np.arange(1, len(seq) + 1, dtype=np.float64) * n
    sched = [{"t": float(k * n), "gamma": g} for k, g in enumerate(seq) if k > 0]
    # the density at the end of each hold, and a few times inside it
    inside = np.unique(np.round(np.geomspace(1.0, n, 12)))
    times = np.unique(np.concatenate([[0.0], *[k * n + inside for k in range(len(seq))]]))
    sc = Scene(L=setup.L, gamma=seq[0], D=setup.D, mobility=setup.mobility,
               seeds=setup.seeds, times=times.tolist(), schedule=sched, name="ramp")
    ds = run(sc, progress=False)
    dens = ds["density"].values
    H = ds["H"].values
    idx = np.searchsorted(times, ends)
    end_density = dens[:, idx]
    branch = ["up" if k < len(setup.ramp_gammas) else "down" for k in range(len(seq))]
    out = xr.Dataset(
        {
            "density": (("seed", "time"), dens, {"long_name": "mean density", "units": "1"}),
            "H": (("seed", "time"), H, {"long_name": "H = sum_z z rho(z)", "units": "1"}),
            "gamma_in_force": (("time",), ds["gamma_in_force"].values,
                               {"long_name": "gamma in force at the output time",
                                "units": "1"}),
            "end_density": (("seed", "hold"), end_density,
                            {"long_name": "mean density at the end of each hold",
                             "units": "1"}),
            "hold_gamma": (("hold",), np.asarray(seq),
                           {"long_name": "gamma held", "units": "1"}),
            "hold_end": (("hold",), ends, {"long_name": "step at the end of the hold",
                                          "units": "1"}),
            "branch": (("hold",), np.asarray(branch, dtype=object),
                       {"long_name": "up or down branch of the ramp"}),
        },
        coords={"seed": np.arange(setup.seeds), "time": times, "hold": np.arange(len(seq))},
        attrs={"granlog_kind": "study", "study": "protocols: ramp", "L": setup.L,
               "D": setup.D, "mobility": setup.mobility,
               "steps_per_value": setup.steps_per_value, "granlog_version": __version__,
               "scene_toml": ds.attrs["scene_toml"],
               **global_attrs("study", "solver map", title="granlog protocol study: ramp of "
                              "gamma up and down")},
    )
    return out


# ---------------------------------------------------------------------- figures
def _plot_switch(ds: xr.Dataset, setup: ProtocolSetup, path: Path) -> None:
    P = ds.sizes["pair"]
    fig = figure(figsize=(4.0 * P, 6.5))
    axes = fig.subplots(2, P, squeeze=False)
    lags = ds["lag"].values
    x = np.where(lags > 0, lags, 0.5)
    for p in range(P):
        ax, bx = axes[0, p], axes[1, p]
        g1 = ds["gamma1"].values[p]
        for h, color in ((0, "C0"), (1, "C3")):
            for s in range(ds.sizes["seed"]):
                ax.plot(x, ds["density"].values[p, h, s], "-", color=color, lw=1, alpha=0.7,
                        label=(f"history {'ab'[h]}: gamma1 = {g1[h]:g}" if s == 0 else None))
        diff = ds["density"].isel(pair=p, history=0) - ds["density"].isel(pair=p, history=1)
        for s in range(ds.sizes["seed"]):
            bx.plot(x, diff.values[s], "-", color="C2", lw=1, alpha=0.7)
        bx.plot(x, diff.mean("seed").values, "k-", lw=1.5, label="mean over seeds")
        bx.axhline(0.0, color="k", lw=0.5)
        for a in (ax, bx):
            a.set_xscale("log")
            a.set_xlabel("steps since the switch (0 at 0.5)")
        ax.set_title(f"{ds['pair'].values[p]} (rho* = {setup.rho_star})", fontsize=9)
        ax.set_ylabel("mean density")
        bx.set_ylabel("density a - density b")
        ax.legend(fontsize=7)
        bx.legend(fontsize=7)
    save(fig, path)


def _plot_profiles(ds: xr.Dataset, setup: ProtocolSetup, path: Path) -> None:
    snaps = ds["snapshot"].values
    fig = figure(figsize=(4.0 * len(snaps), 3.6))
    axes = fig.subplots(1, len(snaps), squeeze=False)[0]
    p = 1 if ds.sizes["pair"] > 1 else 0
    z = ds["z"].values
    b = int(np.nanmax(ds["interface"].isel(pair=p).values)) + 5
    for ax, lag in zip(axes, snaps, strict=True):
        for h, color in ((0, "C0"), (1, "C3")):
            r = ds["rho"].sel(snapshot=lag).isel(pair=p, history=h, seed=0).values
            ax.plot(z[:b], r[:b], "-", color=color, lw=1,
                    label=f"history {'ab'[h]}: gamma1 = {ds['gamma1'].values[p, h]:g}")
        ax.set_title(f"{ds['pair'].values[p]}, seed 0, {lag:g} steps after the switch",
                     fontsize=8)
        ax.set_xlabel("z")
        ax.set_ylabel("rho(z)")
    axes[0].legend(fontsize=7)
    save(fig, path)


def _plot_ramp(ds: xr.Dataset, path: Path) -> None:
    fig = figure(figsize=(11.0, 4.0))
    ax, bx = fig.subplots(1, 2)
    g = ds["hold_gamma"].values
    br = ds["branch"].values
    for name, marker, color in (("up", "o-", "C0"), ("down", "s--", "C3")):
        sel = br == name
        if name == "down":  # the down branch starts at the top value
            sel = sel | (np.arange(g.size) == int(np.flatnonzero(br == "up")[-1]))
        m = ds["end_density"].mean("seed").values
        ax.plot(g[sel], m[sel], marker, color=color, label=f"{name} branch (mean over seeds)")
    ax.set_xscale("log")
    ax.set_xlabel("gamma held")
    ax.set_ylabel("mean density at the end of the hold")
    ax.legend(fontsize=8)
    t = ds["time"].values
    for s in range(ds.sizes["seed"]):
        bx.plot(np.maximum(t, 1.0), ds["density"].values[s], "-", lw=1, alpha=0.7)
    bx.set_xscale("log")
    bx.set_xlabel("step")
    bx.set_ylabel("mean density")
    cx = bx.twinx()
    cx.step(np.maximum(t, 1.0), ds["gamma_in_force"].values, "k:", where="post", lw=1)
    cx.set_ylabel("gamma in force (dotted)")
    save(fig, path)


# ---------------------------------------------------------------------- report
def _fmt(x: float) -> str:
    return "–" if not (isinstance(x, float) and math.isfinite(x)) else f"{x:.3g}"


def _report(setup: ProtocolSetup, sw: xr.Dataset, ramp: xr.Dataset,
            memory: list[dict[str, Any]], seconds: float) -> str:
    quick = ("\n\n**Quick mode** (small lattice, short runs): the pipeline, not the "
             "numbers.") if setup.quick else ""
    lines = [
        "# Tapping protocols: switch (memory effect) and ramp",
        "",
        f"Made by `granlog study protocols` (granlog {__version__}) in {seconds:.0f} s."
        f"{quick}",
        "",
        "## Setting",
        "",
        f"* Map Eq. (10), L = {setup.L}, {setup.mobility} mobility, D = {setup.D:.6g} "
        "(inside the stability bound of every gamma used), uniform [0, 1] initial state "
        f"per seed (seeds 0..{setup.seeds - 1}), clock from the initial state; gamma "
        "changes through the scene's `schedule` (absolute steps).",
        "",
        "## (a) Switch: does the model remember more than its mean density?",
        "",
        f"For each pair, history a runs at gamma_a and history b at gamma_b from the same "
        f"initial state until the first step at which the mean density reaches rho* = "
        f"{setup.rho_star}; there both are switched to gamma2 and followed for "
        f"{setup.after:g} steps. Same mass, same mean density, hence the same H at the "
        "switch: a model that remembered only its mean density would give the same curve "
        "after it.",
        "",
        "| pair gamma_a/gamma_b -> gamma2 | switch step a | switch step b | density a - b at "
        "the switch | max |density a - b| after (mean over seeds) | at lag | sign (a - b) "
        "| above half of the max for lags | above "
        f"{setup.tolerance:g} until lag | at the end | max |rho_a(z) - rho_b(z)| at the "
        "switch |",
        "|---|---|---|---:|---:|---:|---:|---|---:|---:|---:|",
    ]
    for p, m in enumerate(memory):
        ta = ", ".join(f"{int(x)}" for x in sw["t_switch"].isel(pair=p, history=0).values)
        tb = ", ".join(f"{int(x)}" for x in sw["t_switch"].isel(pair=p, history=1).values)
        end = f"{m['diff_at_end']:.3g}" + (" (still above)" if m["still_at_end"] else "")
        lines.append(
            f"| {m['pair']} | {ta} | {tb} | {m['diff_at_switch']:.2g} | "
            f"{m['max_abs_diff']:.3g} | {m['lag_of_max']:g} | "
            f"{'+' if m['sign_at_max'] > 0 else '-'} | {m['half_width'][0]:g} .. "
            f"{m['half_width'][1]:g} | {m['lasts_until']:g} | {end} | "
            f"{m['profile_diff_at_switch']:.3g} |")
    biggest = max(memory, key=lambda m: m["max_abs_diff"])
    lines += [
        "",
        "![switch](protocols-switch.png)",
        "",
        "![profiles](protocols-profiles.png)",
        "",
        "**Findings.**",
        "",
        "* Yes. At the switch the two histories have the same mean density to within "
        f"{max(m['diff_at_switch'] for m in memory):.2g} (the switch is matched to a whole "
        "step; one step changes the density by up to "
        f"{max(m['one_step_change'] for m in memory):.2g} there), hence nearly the same "
        "H, but different profiles: the largest difference of a site density between "
        f"them is {min(m['profile_diff_at_switch'] for m in memory):.2g} .. "
        f"{max(m['profile_diff_at_switch'] for m in memory):.2g}, and the interface "
        "(a; b, per seed) is at "
        + "; ".join(f"{m['pair']}: {m['interface_at_switch'][0]} ; "
                    f"{m['interface_at_switch'][1]}" for m in memory)
        + ". The column remembers its profile, and the density after the switch depends "
        f"on it: by up to {biggest['max_abs_diff']:.3g} in mean density "
        f"({biggest['pair']}, {biggest['lag_of_max']:g} steps after the switch), far "
        "above the mismatch at the switch.",
        "* How long: the difference is largest "
        + ", ".join(f"{m['lag_of_max']:g}" for m in memory)
        + " steps after the switch (per pair, table order) and stays above "
        f"{setup.tolerance:g} until "
        + ", ".join(f"{m['lasts_until']:g}" for m in memory)
        + f" steps; the table says where it was still above at the end ({setup.after:g} "
        "steps). A difference that persists to the end is a lasting memory of the "
        "history, not a transient.",
        "* What the model cannot show: the mean density never decreases (H never "
        "increases in Eq. (10)), so the transient *decompaction* seen in experiments "
        "after a switch to a higher intensity is impossible here; the memory appears "
        "only as a different rate of further compaction.",
        "",
        "## (b) Ramp: is there a reversible branch?",
        "",
        f"gamma stepped through {', '.join(f'{g:.3g}' for g in setup.ramp_gammas)} and "
        f"back down, {setup.steps_per_value:g} steps per value (one scene with a "
        "schedule).",
        "",
        "| hold | branch | gamma | density at the end (mean over seeds) | change over "
        "the hold |",
        "|---:|---|---:|---:|---:|",
    ]
    ed = ramp["end_density"].mean("seed").values
    start = float(ramp["density"].isel(time=0).mean("seed"))
    prev = start
    for k in range(ramp.sizes["hold"]):
        lines.append(f"| {k} | {ramp['branch'].values[k]} | "
                     f"{float(ramp['hold_gamma'][k]):.3g} | {ed[k]:.5f} | "
                     f"{ed[k] - prev:+.2e} |")
        prev = ed[k]
    dens = ramp["density"].values
    steps_min = float(np.min(np.diff(dens, axis=1)))
    Hs = ramp["H"].values
    H_max = float(np.max(np.diff(Hs, axis=1) / Hs[:, 1:]))
    up = ramp["branch"].values == "up"
    g = ramp["hold_gamma"].values
    down_above = []
    for kk in np.flatnonzero(~up):
        j = int(np.flatnonzero(up & (g == g[kk]))[0])
        down_above.append(ed[kk] - ed[j])
    lines += [
        "",
        "![ramp](protocols-ramp.png)",
        "",
        "**Findings.**",
        "",
        f"* No reversible branch. Over the whole ramp the mean density never decreased "
        f"(smallest change between output times {steps_min:.2g}; largest relative "
        f"increase of H {H_max:.2g}, i.e. none beyond round-off): on the way down each "
        "gamma finds the column denser than on the way up (down minus up at the same "
        f"gamma: {', '.join(f'{x:+.3g}' for x in down_above)}). Both branches are "
        "irreversible compaction; the model has no steady state below the packed "
        "column, so no density that a given gamma returns to.",
        "* Why: in Eq. (10) matter only moves down (the flux F(z) = rho(z) m(...) carries "
        "particles from site z to z - 1), so H = sum z rho(z) can only decrease; the "
        "fixed points are packed columns (every occupied site under a full one).",
        "* What a user would need to add for a reversible branch: an upward flux that "
        "grows with the intensity, e.g. F_up(z) = rho(z) (1 - rho(z + 1)) m_up(gamma) "
        "with m_up increasing in gamma (taps that lift grains), so that the steady state "
        "balances the down and up fluxes at a density that decreases as gamma grows. "
        "Then a slow ramp would retrace that steady-state curve (Nowak's reversible "
        "branch) once the irreversible branch has been left behind.",
        "",
        "## Caveats",
        "",
        "* One lattice size, one D and a few seeds; the switch is matched to one step "
        "(the mean density changes by less than its step increment), which sets the "
        "floor of 'density a - b at the switch'.",
        "* The clock counts map steps; the experiments count taps. The pairs are chosen "
        "so that gamma_a reaches rho* in many more steps than gamma_b.",
        "",
        "## Archives",
        "",
        "* `protocols-switch.nc`: density, H, interface, gamma_in_force (pair, history, "
        "seed, lag), profiles rho (pair, history, seed, snapshot, z), t_switch, "
        "rho_switch (pair, history, seed), gamma1, gamma2.",
        "* `protocols-ramp.nc`: density, H (seed, time), gamma_in_force (time), "
        "end_density (seed, hold), hold_gamma, hold_end, branch (hold); the ramp's scene "
        "in `scene_toml`.",
        "",
    ]
    return "\n".join(lines)
