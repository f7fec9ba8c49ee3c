"""A small sweep in-process against the same members as plain runs (issue 18).

Goal: ``granlog.run`` of a 3-member sweep (gamma in 0.9, 1.0, 1.1; L = 256, 4 seeds,
t to 1e5; quick: L = 64, t to 1e4) with no client (the default: Dask's threaded
scheduler in this process, no cluster) takes at most 1.3x the three members run one
after the other as plain scenes. Alternated, best of the repeats; the results are
checked bitwise equal member by member. For scale, the same sweep on a new LocalCluster
of 2 worker processes (``workers=2``, start-up included: what a user waits for) is timed
once.

The machine is shared: the load average is recorded at the start and the end.
``granlog bench --only small-sweep [--quick] -o bench-out``; writes ``small_sweep.md``,
``small_sweep.json`` and ``small_sweep.png``.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

from ._report import conditions, describe, load, ratio_bars, record, write_results

__all__ = ["main", "GOAL"]

#: goal: sweep / plain runs
GOAL = 1.3
GAMMAS = (0.9, 1.0, 1.1)


def _scene(quick):
    import granlog

    L, t_max = (64, 1e4) if quick else (256, 1e5)
    return granlog.Scene(L=L, seeds=4, t_max=t_max, n_times=40, origin="gap",
                         sweep={"gamma": list(GAMMAS)})


def _plain(scene):
    import granlog

    t0, c0 = time.perf_counter(), time.process_time()
    out = [granlog.run(scene.replace(sweep={}, gamma=g), progress=False) for g in GAMMAS]
    return time.perf_counter() - t0, time.process_time() - c0, out


def _sweep(scene, **kw):
    import granlog

    t0, c0 = time.perf_counter(), time.process_time()
    ds = granlog.run(scene, progress=False, **kw)
    return time.perf_counter() - t0, time.process_time() - c0, ds


def _same(ds, plain):
    for g, ref in zip(GAMMAS, plain, strict=True):
        sub = ds.sel(gamma=g)
        for name in ("density", "H", "interface", "gap", "t_origin", "rho_last"):
            if not np.array_equal(sub[name].values, ref[name].values):
                return False
    return True


def _plot(res, path):
    labels = ["3 plain runs", "sweep, in-process"]
    vals = [res["plain_s"], res["sweep_s"]]
    if res.get("cluster_s") is not None:
        labels.append("sweep, workers=2\n(cluster start-up incl.)")
        vals.append(res["cluster_s"])
    ratio_bars(path, labels, vals,
               f"sweep / plain runs = {res['ratio']:.2f} (goal <= {GOAL:g})", width=6.0)


def _markdown(res):
    m = res["machine"]
    q = " --quick" if res["quick"] else ""
    rows = [
        "# A 3-member sweep in-process against its plain runs",
        "",
        f"Command: `granlog bench --only small-sweep{q} -o bench-out`",
        "",
        describe(m),
        "",
        f"Sweep: {res['scene']}. Best of {res['repeats']} alternated repeats; the sweep's "
        f"members are bitwise the plain runs: {res['bitwise']}.",
        "",
        "| what | wall (s) | CPU of the process (s) |",
        "|---|---:|---:|",
        f"| the 3 members as plain runs, one after the other | {res['plain_s']:.3f} | "
        f"{res['plain_cpu_s']:.3f} |",
        f"| `granlog.run` of the sweep (default: in-process threads) | {res['sweep_s']:.3f} | "
        f"{res['sweep_cpu_s']:.3f} |",
    ]
    if res.get("cluster_s") is not None:
        rows.append(f"| `granlog.run(sweep, workers=2)` (a new LocalCluster, start-up "
                    f"included; once) | {res['cluster_s']:.3f} | (in the workers) |")
    rows += ["", f"Ratio sweep / plain runs: **{res['ratio']:.2f}** wall (goal <= {GOAL:g}: "
             f"{'met' if res['ratio'] <= GOAL else 'NOT met'}), {res['ratio_cpu']:.2f} CPU. "
             "Both sides use both cores (the plain runs through the kernel's threads over "
             "seeds, the sweep through Dask's threads over tasks), so on a loaded machine "
             "the wall ratio is mostly the scheduler's; the CPU ratio is the overhead of "
             "the sweep's tasks and of combining them.", ""]
    return "\n".join(rows)


def main(out_dir, quick=False):
    """Time the sweep and its plain runs; write small_sweep.md/json/png into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    load_start = load()
    scene = _scene(quick)
    _plain(scene)  # warm
    repeats = 3 if quick else 5
    plain_t, sweep_t, plain_c, sweep_c = [], [], [], []
    same = True
    for _ in range(repeats):
        tp, cp, plain = _plain(scene)
        ts, cs, ds = _sweep(scene)
        plain_t.append(tp)
        sweep_t.append(ts)
        plain_c.append(cp)
        sweep_c.append(cs)
        same = same and _same(ds, plain)
    cluster = None
    if not quick and importlib.util.find_spec("distributed") is not None:
        cluster, _, ds = _sweep(scene, workers=2)
        same = same and _same(ds, plain)
    res = {"machine": record(load_start),
           "quick": quick, "repeats": repeats, "bitwise": bool(same),
           "scene": f"gamma = {list(GAMMAS)}, L = {scene.L}, 4 seeds, t to {scene.t_max:g}, "
                    "origin = gap",
           "plain_all_s": plain_t, "sweep_all_s": sweep_t, "plain_s": min(plain_t),
           "sweep_s": min(sweep_t), "cluster_s": cluster,
           "ratio": min(sweep_t) / min(plain_t),
           "plain_cpu_all_s": plain_c, "sweep_cpu_all_s": sweep_c,
           "plain_cpu_s": min(plain_c), "sweep_cpu_s": min(sweep_c),
           "ratio_cpu": min(sweep_c) / min(plain_c)}
    write_results(out, "small_sweep", res, _markdown(res), lambda png: _plot(res, png))
    res["summary"] = (f"3-member sweep in-process {res['sweep_s']:.2f} s = {res['ratio']:.2f} "
                      f"x its plain runs (goal <= {GOAL:g}; CPU {res['ratio_cpu']:.2f} x); "
                      f"bitwise {same}; " + conditions(res["machine"]))
    return res


if __name__ == "__main__":  # pragma: no cover
    print(main(sys.argv[1] if len(sys.argv) > 1 else "bench-out/small-sweep",
               quick="--quick" in sys.argv)["summary"])
