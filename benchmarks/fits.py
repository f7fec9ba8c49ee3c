"""Fits: the cost of the law comparison, and Knight fits of thousands of seeds on processes.

Measured in one run (issue 18), every figure the best of several repeats:

1. **fit_knight per seed**: ``granlog.fit_knight`` on a run of 8 seeds, L = 256, to
   t = 1e6 (quick: 2 seeds, L = 64, t = 1e5), eager, wall time / seeds.
2. **compare_laws per fit**: ``granlog.compare_laws`` on the same run (6 laws x 4
   windows x seeds fits), wall time / fits, and its ratio to (1) (goal <= 6). Also with
   ``projection=False`` (lmfit from the guess alone, the algorithm of granlog 0.1 less
   its second pass over the flagged fits), timed once.
3. **Processes**: ``fit_knight`` over an archive of synthetic seeds (Eq. (1) plus noise,
   100 output times; 4096 seeds, quick 256) opened with ``open_archive(path,
   chunks={"seed": N})``, computed on a ``dask.distributed`` ``LocalCluster`` of 1 and
   of 2 worker processes (one thread each; both clusters started before the timing,
   runs alternated so that both see the same load): the wall-time ratio (goal >= 1.8),
   the time inside the tasks, and the peak resident memory of the workers for the full
   archive and for a quarter of it at the same chunk size (bounded by the chunk, not
   by the archive).

The machine is shared: the load average is recorded at the start and the end.
``granlog bench --only fits [--quick] -o bench-out``; writes ``fits.md``, ``fits.json``
and ``fits.png`` into ``bench-out/fits``.
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from granlog.cf import global_attrs
from granlog.outputs import save_figure

from ._report import conditions, describe, load, record, write_results

__all__ = ["main", "synthetic_archive"]

#: (L, seeds, t_max, n_times) of the run fitted in (1) and (2)
RUN = {"full": (256, 8, 1e6, 120), "quick": (64, 2, 1e5, 60)}
#: (seeds of the archive, seeds per chunk, repeats) of (3)
PROCESSES = {"full": (4096, 256, 3), "quick": (256, 32, 2)}


def _run(quick):
    import granlog

    L, seeds, t_max, n_times = RUN["quick" if quick else "full"]
    scene = granlog.Scene(L=L, gamma=1.0, D=1.0, seeds=seeds, origin="gap", t_max=t_max,
                          n_times=n_times)
    return granlog.run(scene, progress=False)


def synthetic_archive(path, n_seeds, *, n_times=100, noise=1e-4, seed=0):
    """Write a run-like archive whose density(seed, time) is Eq. (1) plus noise.

    The parameters scatter around the paper's Fig. 2 values (rho_inf 0.9897, delta_rho_inf
    0.150, G 0.23, tau 806); times 0 and log-spaced integers to 1e6. The other variables
    of a run archive (H, interface, gap, mass) are filled with plausible constants.
    """
    import xarray as xr

    import granlog
    from granlog.fit.models import knight

    rng = np.random.default_rng(seed)
    t = np.unique(np.concatenate([[0.0], np.round(np.geomspace(1.0, 1e6, 2 * n_times))]))
    t = t[np.linspace(0, t.size - 1, n_times).round().astype(int)]
    p = {"rho_inf": 0.9897 + 1e-4 * rng.normal(size=n_seeds),
         "delta_rho_inf": 0.150 + 1e-3 * rng.normal(size=n_seeds),
         "G": 0.23 + 2e-3 * rng.normal(size=n_seeds),
         "tau": 806.0 * np.exp(0.05 * rng.normal(size=n_seeds))}
    dens = knight(t[None, :], **{k: v[:, None] for k, v in p.items()})
    dens = dens + noise * rng.normal(size=dens.shape)
    ds = xr.Dataset(
        {"density": (("seed", "time"), dens),
         "H": (("seed", "time"), 256.0 * dens),
         "interface": (("seed", "time"), np.full(dens.shape, 240, dtype=np.int64)),
         "gap": (("seed", "time"), np.full(dens.shape, 0.5)),
         "mass": (("seed",), np.full(n_seeds, 240.0))},
        coords={"seed": np.arange(n_seeds), "time": t},
        attrs={**global_attrs("run", "synthetic Eq. (1) curves (benchmarks/fits.py)"),
               "L": 256, "gamma": 1.0, "D": 1.0, "origin": "gap",
               "history": "synthetic: Eq. (1) plus Gaussian noise (benchmarks/fits.py)"})
    granlog.to_netcdf(ds, path)
    return path


# ------------------------------------------------------------------- (1) and (2)
def _fit_costs(ds, repeats):
    import granlog

    n_seeds = ds.sizes["seed"]
    granlog.fit_knight(ds)  # warm: imports, first calls
    granlog.compare_laws(ds, window=[6])
    knight, compare = [], []
    for _ in range(repeats):  # alternated, so that both see the same load
        t0 = time.perf_counter()
        granlog.fit_knight(ds)
        knight.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        res = granlog.compare_laws(ds)
        compare.append(time.perf_counter() - t0)
    n_fits = int(res["success"].size)
    t0 = time.perf_counter()
    plain = granlog.compare_laws(ds, projection=False)
    t_plain = time.perf_counter() - t0
    per_seed = min(knight) / n_seeds
    per_fit = min(compare) / n_fits
    same = bool((plain["best_aic"] == res["best_aic"]).all()
                and (plain["best_bic"] == res["best_bic"]).all())
    return {
        "seeds": n_seeds, "times": ds.sizes["time"], "L": ds.sizes["z"], "fits": n_fits,
        "repeats": repeats,
        "fit_knight_s": knight, "compare_s": compare, "compare_plain_s": t_plain,
        "fit_knight_ms_per_seed": 1e3 * per_seed,
        "compare_ms_per_fit": 1e3 * per_fit,
        "compare_plain_ms_per_fit": 1e3 * t_plain / n_fits,
        "ratio_compare_to_knight": per_fit / per_seed,
        "speedup_projection": t_plain / min(compare),
        "nfev_projection": int(res["nfev"].sum()), "nfev_plain": int(plain["nfev"].sum()),
        "flagged_projection": int((~res["success"]).sum()),
        "flagged_plain": int((~plain["success"]).sum()),
        "same_winners_plain": same,
        "verdict_aic": res.attrs["verdict_aic"],
    }


# ------------------------------------------------------------------------- (3)
def _warm():
    import granlog.fit.models  # noqa: F401 (imports lmfit)

    return os.getpid()


class _PeakRSS:
    """Samples the summed resident memory of some processes every 20 ms in a thread."""

    def __init__(self, pids):
        import psutil

        self.procs = [psutil.Process(p) for p in pids]
        self.peak = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _loop(self):
        while not self._stop.is_set():
            try:
                self.peak = max(self.peak, sum(p.memory_info().rss for p in self.procs))
            except Exception:  # noqa: BLE001 (a process may be gone)
                pass
            time.sleep(0.02)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def _timed_fit(client, pids, path, chunk, n_seeds):
    from distributed import get_task_stream

    import granlog

    ds = granlog.open_archive(path, chunks={"seed": chunk}).isel(seed=slice(0, n_seeds))
    lazy = granlog.fit_knight(ds)
    with _PeakRSS(pids) as mem, get_task_stream(client) as ts:
        t0 = time.perf_counter()
        fits = client.compute(lazy).result()
        wall = time.perf_counter() - t0
    ds.close()
    busy = sum(s["stop"] - s["start"] for t in ts.data for s in t["startstops"]
               if s["action"] == "compute")
    return {"wall_s": wall, "task_s_sum": busy, "concurrency": busy / wall,
            "workers_peak_rss": mem.peak, "success": int(fits["success"].sum()),
            "seeds": n_seeds, "fits": fits}


def _processes(quick, workdir):
    from distributed import Client, LocalCluster

    n_seeds, chunk, repeats = PROCESSES["quick" if quick else "full"]
    path = synthetic_archive(Path(workdir) / f"synthetic{n_seeds}.nc", n_seeds)
    kw = {"threads_per_worker": 1, "processes": True, "dashboard_address": None}
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Port .* is already in use")  # 2 clusters
        c1, c2 = LocalCluster(n_workers=1, **kw), LocalCluster(n_workers=2, **kw)
    with c1, c2, Client(c1) as one, Client(c2) as two:
        pids = {1: list(one.run(_warm).values()), 2: list(two.run(_warm).values())}
        clients = {1: one, 2: two}
        runs = {1: [], 2: []}
        threads = []
        reference = None
        for _ in range(repeats):
            for n in (1, 2):
                r = _timed_fit(clients[n], pids[n], path, chunk, n_seeds)
                fits = r.pop("fits")
                if reference is None:
                    reference = fits
                elif not fits.equals(reference):
                    raise RuntimeError("fits on 1 and 2 workers differ")
                runs[n].append(r)
            threads.append(_threaded_fit(path, chunk, n_seeds, reference))
        small = _timed_fit(two, pids[2], path, chunk, n_seeds // 4)
        small.pop("fits")
    best = {n: min(runs[n], key=lambda r: r["wall_s"]) for n in runs}
    return {"seeds": n_seeds, "times": 100, "chunk": chunk, "repeats": repeats,
            "runs": runs, "best": best, "quarter": small, "threads_wall_s": threads,
            "speedup": best[1]["wall_s"] / best[2]["wall_s"],
            "speedup_threads": best[1]["wall_s"] / min(threads),
            "ms_per_seed": {n: 1e3 * best[n]["wall_s"] / n_seeds for n in best},
            "identical_on_1_and_2_workers_and_threads": True}


def _threaded_fit(path, chunk, n_seeds, reference):
    """Wall time of the same fits on Dask's threaded scheduler, 2 threads, in this process."""
    import granlog

    ds = granlog.open_archive(path, chunks={"seed": chunk}).isel(seed=slice(0, n_seeds))
    lazy = granlog.fit_knight(ds)
    t0 = time.perf_counter()
    fits = lazy.compute(scheduler="threads", num_workers=2)
    wall = time.perf_counter() - t0
    ds.close()
    if not fits.equals(reference):
        raise RuntimeError("fits on threads and on workers differ")
    return wall


# ----------------------------------------------------------------------- output
def _plot(res, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fc, pr = res["costs"], res["processes"]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    labels = ["fit_knight\nper seed", "compare_laws\nper fit", "compare_laws\nper fit,\n"
              "projection=False"]
    vals = [fc["fit_knight_ms_per_seed"], fc["compare_ms_per_fit"],
            fc["compare_plain_ms_per_fit"]]
    ax[0].bar(labels, vals, color=["tab:blue", "tab:orange", "tab:gray"])
    ax[0].set_yscale("log")
    ax[0].set_ylabel("wall time (ms)")
    ax[0].set_title(f"compare / knight = {fc['ratio_compare_to_knight']:.2f} (goal <= 6)")
    ws = [pr["best"][n]["wall_s"] for n in (1, 2)]
    ax[1].bar(["1 worker", "2 workers"], ws, color=["tab:blue", "tab:orange"])
    ax[1].set_ylabel(f"wall time, fit_knight of {pr['seeds']} seeds (s)")
    ax[1].set_title(f"speed-up {pr['speedup']:.2f} (goal >= 1.8)")
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def _markdown(res):
    fc, pr = res["costs"], res["processes"]
    m = res["machine"]
    t_max = RUN["quick" if res["quick"] else "full"][2]
    mib = 2**20
    b1, b2, q = pr["best"][1], pr["best"][2], pr["quarter"]
    return "\n".join([
        "# Fits: compare_laws against fit_knight, fit_knight on worker processes",
        "",
        "Command: `granlog bench --only fits" + (" --quick" if res["quick"] else "")
        + " -o bench-out`",
        "",
        describe(m, "shared: wall times are noisy; every figure is the best of its repeats"),
        "",
        f"## Cost per fit: a run of {fc['seeds']} seeds, L = {fc['L']}, t_max = {t_max:g}, "
        f"{fc['times']} distinct log-spaced output times (origin at gap 0.8)",
        "",
        "| what | wall (ms) | per | x fit_knight per seed |",
        "|---|---:|---|---:|",
        f"| `fit_knight` | {fc['fit_knight_ms_per_seed']:.2f} | seed | 1 |",
        f"| `compare_laws` | {fc['compare_ms_per_fit']:.2f} | fit ({fc['fits']} fits) | "
        f"**{fc['ratio_compare_to_knight']:.2f}** |",
        f"| `compare_laws(projection=False)` | {fc['compare_plain_ms_per_fit']:.1f} | fit | "
        f"{fc['compare_plain_ms_per_fit'] / fc['fit_knight_ms_per_seed']:.1f} |",
        "",
        f"Goal: compare_laws per fit <= 6 x fit_knight per seed: "
        f"{'met' if fc['ratio_compare_to_knight'] <= 6 else 'NOT met'}. Variable "
        f"projection is {fc['speedup_projection']:.1f}x faster than lmfit from the guess "
        f"alone ({fc['nfev_projection']} against {fc['nfev_plain']} lmfit function "
        f"evaluations in the final fits; flagged fits {fc['flagged_projection']} against "
        f"{fc['flagged_plain']}; same winners: {fc['same_winners_plain']}). Best of "
        f"{fc['repeats']} alternated repeats (projection=False: one).",
        "",
        "```",
        fc["verdict_aic"],
        "```",
        "",
        f"## fit_knight of {pr['seeds']} seeds x {pr['times']} times on worker processes "
        f"(`open_archive(path, chunks={{'seed': {pr['chunk']}}})`, LocalCluster, one thread "
        "per worker)",
        "",
        "| workers | wall (s) | ms per seed | time inside tasks (s) | concurrency | "
        "peak RSS of the workers (MiB) |",
        "|---:|---:|---:|---:|---:|---:|",
        *[f"| {n} | {b['wall_s']:.2f} | {pr['ms_per_seed'][n]:.2f} | {b['task_s_sum']:.2f} | "
          f"{b['concurrency']:.2f} | {b['workers_peak_rss'] / mib:.0f} |"
          for n, b in ((1, b1), (2, b2))],
        f"| 2, {q['seeds']} seeds | {q['wall_s']:.2f} | {1e3 * q['wall_s'] / q['seeds']:.2f} "
        f"| {q['task_s_sum']:.2f} | {q['concurrency']:.2f} | {q['workers_peak_rss'] / mib:.0f} |",
        "",
        f"Speed-up 1 -> 2 workers: **{pr['speedup']:.2f}** (goal >= 1.8: "
        f"{'met' if pr['speedup'] >= 1.8 else 'NOT met'}); best of {pr['repeats']} "
        "alternated runs. Concurrency = time inside the tasks / wall: when the speed-up "
        "falls short of it, the tasks themselves ran slower two at a time (cores shared "
        "with other processes). The workers' memory does not grow with the archive (last "
        "row: a quarter of the seeds, same chunks): each task holds one chunk and its "
        f"fits. Dask's threaded scheduler, 2 threads in one process: "
        f"{min(pr['threads_wall_s']):.2f} s, speed-up {pr['speedup_threads']:.2f} over 1 "
        "worker (lmfit holds the GIL). The fits are the same on 1 and 2 workers and on "
        "threads.",
        "",
    ])


def main(out_dir, quick=False):
    """Run the measurements and write fits.md/json/png into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    load_start = load()
    ds = _run(quick)
    costs = _fit_costs(ds, 3 if quick else 5)
    with tempfile.TemporaryDirectory(prefix="granlog-fits-") as tmp:
        procs = _processes(quick, tmp)
    res = {"machine": record(load_start),
           "costs": costs, "processes": procs, "quick": quick}
    write_results(out, "fits", res, _markdown(res), lambda png: _plot(res, png))
    res["summary"] = (f"compare_laws {costs['compare_ms_per_fit']:.1f} ms per fit = "
                      f"{costs['ratio_compare_to_knight']:.2f} x fit_knight per seed "
                      f"(goal <= 6; projection=False: {costs['compare_plain_ms_per_fit']:.0f} ms); "
                      f"fit_knight of {procs['seeds']} seeds: speed-up "
                      f"{procs['speedup']:.2f} on 2 worker processes (goal >= 1.8); "
                      + conditions(res["machine"]))
    return res


if __name__ == "__main__":  # pragma: no cover
    print(main(sys.argv[1] if len(sys.argv) > 1 else "bench-out/fits",
               quick="--quick" in sys.argv)["summary"])
