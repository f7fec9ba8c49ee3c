"""Scaling of sweeps on dask.distributed: speed-up, scheduler overhead, memory peak.

Three measurements, all on a ``LocalCluster`` of worker processes (one thread each):

1. **Speed-up**: a sweep of 64 members (8 gamma x 8 D, one task per member) on 1 and on
   2 workers; wall time from the first submit to the last result (cluster start-up and
   the workers' first import are excluded by a warm-up task on every worker).
2. **Per-task overhead** of the scheduler: a sweep of 64 members that do almost no
   work (t_max = 1, L = 16); overhead = (wall x workers - time inside the tasks) / tasks.
3. **Memory peak** of ``granlog run`` on a sweep with profiles, at two sizes (16 and 64
   members; 8 and 32 with ``quick``, on the threaded scheduler to skip the cluster's
   start-up): resident memory of the driver and of all its workers, sampled every 20 ms.
   Profiles stream to the task store and then, block by block, to the archive, so the
   peak must not grow with the size of the sweep.

``python -m granlog_benchmarks`` / ``granlog bench --only sweep [--quick]``; writes
``scaling.md``, ``scaling.json`` and ``scaling.png``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from granlog.outputs import save_figure, write_text

__all__ = ["main"]


def _warm():
    import granlog

    granlog.run(granlog.Scene(L=16, seeds=1, t_max=10.0, n_times=2), progress=False)
    return os.getpid()


def _timed_sweep(client, scene, seeds_per_task):
    """Wall time of the tasks of ``scene`` on ``client`` (submit to last result)."""
    from granlog.sweep import plan_sweep
    from granlog.sweep.execute import execute

    plan = plan_sweep(scene, seeds_per_task=seeds_per_task)
    n_workers = len(client.scheduler_info()["workers"])
    t0 = time.perf_counter()
    records = [rec for rec, _ in execute(plan.tasks, client, progress=False)]
    wall = time.perf_counter() - t0
    if not all(r.ok for r in records):
        raise RuntimeError("benchmark sweep: some task failed")
    inside = float(sum(r.seconds for r in records))
    return {"workers": n_workers, "tasks": len(records), "wall_s": wall,
            "task_s_sum": inside, "concurrency": inside / wall,
            "overhead_per_task_ms": 1e3 * (wall * n_workers - inside) / len(records)}


def _cluster_runs(work, tiny, seeds, n_workers):
    """The work sweep and the near-empty sweep on one fresh LocalCluster."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        client.run(_warm)  # imports and the kernel's compiled cache, on every worker
        return _timed_sweep(client, work, seeds), _timed_sweep(client, tiny, 1)


def _tree_rss(proc):
    try:
        main = proc.memory_info().rss
        kids = sum(c.memory_info().rss for c in proc.children(recursive=True))
    except Exception:  # noqa: BLE001 (processes come and go while sampling)
        return None
    return main, kids


def _memory_run(scene, workdir, scheduler=None):
    """Peak RSS of ``granlog run`` (driver, and driver + workers) on ``scene``."""
    import psutil

    scene_file = workdir / f"mem{len(scene.sweep['gamma'])}.toml"
    scene.to_toml(scene_file)
    out = workdir / f"mem{len(scene.sweep['gamma'])}.nc"
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "granlog.cli", "run", str(scene_file), "-o", str(out),
           "--no-progress"] + (["--scheduler", scheduler] if scheduler else [])
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    ps = psutil.Process(proc.pid)
    peak_main = peak_total = 0
    while proc.poll() is None:
        r = _tree_rss(ps)
        if r is not None:
            peak_main = max(peak_main, r[0])
            peak_total = max(peak_total, r[0] + r[1])
        time.sleep(0.02)
    err = proc.stderr.read()
    if proc.returncode != 0:
        raise RuntimeError(f"benchmark memory run failed ({proc.returncode}): {err}")
    wall = time.perf_counter() - t0
    n = scene.n_seeds * len(scene.times) * scene.L
    members = int(np.prod([len(v) for v in scene.sweep.values()]))
    data = 8 * n * members
    size = out.stat().st_size
    out.unlink()
    return {"members": members, "profile_bytes": data, "archive_bytes": size,
            "peak_driver_bytes": peak_main, "peak_total_bytes": peak_total, "wall_s": wall}


def _plot(res, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(12, 3.6))
    sp = res["speedup"]
    ax[0].bar([str(r["workers"]) for r in sp["runs"]], [r["wall_s"] for r in sp["runs"]],
              color=["tab:blue", "tab:orange"])
    ax[0].set_xlabel("workers")
    ax[0].set_ylabel("wall time of 64 tasks (s)")
    ax[0].set_title(f"speed-up {sp['speedup']:.2f}, concurrency "
                    f"{sp['runs'][1]['concurrency']:.2f} (ideal 2)")
    ov = res["overhead"]
    ax[1].bar([str(r["workers"]) for r in ov["runs"]],
              [r["overhead_per_task_ms"] for r in ov["runs"]], color="tab:gray")
    ax[1].set_xlabel("workers")
    ax[1].set_ylabel("scheduler overhead per task (ms)")
    ax[1].set_title("near-empty tasks")
    mem = res["memory"]["runs"]
    mb = 1 / 2**20
    x = [r["profile_bytes"] * mb for r in mem]
    ax[2].plot(x, [r["peak_driver_bytes"] * mb for r in mem], "o-", label="driver")
    ax[2].plot(x, [r["peak_total_bytes"] * mb for r in mem], "s-", label="driver + workers")
    held = [mem[0]["peak_driver_bytes"] * mb + (v - x[0]) for v in x]
    ax[2].plot(x, held, "k:", label="driver, if the profiles were held")
    ax[2].set_xlabel("profile data of the sweep (MiB)")
    ax[2].set_ylabel("peak resident memory (MiB)")
    ax[2].set_title("sweep with profiles")
    ax[2].legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def main(out_dir, quick=False):
    """Run the three measurements and write scaling.md/json/png into ``out_dir``."""
    from granlog import Scene

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    L, t_max, seeds = (128, 2e5, 1) if quick else (256, 2e5, 2)
    grid = {"gamma": np.round(np.linspace(0.6, 2.0, 8), 3).tolist(),
            "D": np.round(np.linspace(0.2, 0.9, 8), 3).tolist()}
    work = Scene(L=L, seeds=seeds, t_max=t_max, n_times=20, sweep=grid)
    tiny = Scene(L=16, seeds=1, t_max=1.0, n_times=1, sweep=grid)
    runs, over = zip(*[_cluster_runs(work, tiny, seeds, n) for n in (1, 2)], strict=True)
    runs, over = list(runs), list(over)
    speedup = runs[0]["wall_s"] / runs[1]["wall_s"]

    mem_L, mem_seeds, mem_times = (512, 4, list(range(0, 500, 5))) if quick else (
        512, 4, list(range(0, 2000, 10)))
    # quick: Dask's threaded scheduler (no cluster start-up, so that it stays short);
    # full: the default of `granlog run`, a LocalCluster
    mem_scheduler = "threads" if quick else None
    mem = []
    with tempfile.TemporaryDirectory(prefix="granlog-scaling-") as tmp:
        for n_gamma in (8, 32) if quick else (16, 64):
            s = Scene(L=mem_L, seeds=mem_seeds, times=mem_times, profiles=True,
                      sweep={"gamma": np.round(np.linspace(0.6, 2.0, n_gamma), 4).tolist()})
            mem.append(_memory_run(s, Path(tmp), mem_scheduler))
    d_data = mem[1]["profile_bytes"] - mem[0]["profile_bytes"]
    d_driver = mem[1]["peak_driver_bytes"] - mem[0]["peak_driver_bytes"]
    res = {
        "machine": {"cores": os.cpu_count(), "load_1min": os.getloadavg()[0]},
        "speedup": {"scene": {"L": L, "seeds": seeds, "t_max": t_max, "members": 64},
                    "runs": runs, "speedup": speedup},
        "overhead": {"scene": {"L": 16, "t_max": 1.0, "members": 64}, "runs": over},
        "memory": {"scene": {"L": mem_L, "seeds": mem_seeds, "n_times": len(mem_times)},
                   "scheduler": mem_scheduler or "LocalCluster",
                   "runs": mem, "driver_growth_per_data_growth": d_driver / d_data},
        "quick": quick,
    }
    mib = 2**20
    lines = [
        "# Sweep scaling (LocalCluster, worker processes with one thread each)",
        "",
        f"Machine: {os.cpu_count()} cores, load average {res['machine']['load_1min']:.1f} "
        "at the end (shared machines make wall times noisy).",
        "",
        f"## Speed-up: 64 members (8 gamma x 8 D), L = {L}, {seeds} seed(s), t_max = {t_max:g}",
        "",
        "| workers | wall (s) | time inside tasks (s) | concurrency | overhead per task (ms) |",
        "|---|---|---|---|---|",
        *[f"| {r['workers']} | {r['wall_s']:.2f} | {r['task_s_sum']:.2f} | "
          f"{r['concurrency']:.2f} | {r['overhead_per_task_ms']:.1f} |" for r in runs],
        "",
        f"Speed-up 1 -> 2 workers: **{speedup:.2f}**. Concurrency = time inside tasks / "
        "wall: how many tasks ran at once on average (the scheduler kept that many "
        "workers busy); when the speed-up falls short of it, the tasks themselves ran "
        "slower with two at once (cores shared with other processes).",
        "",
        "## Scheduler overhead: 64 near-empty tasks (L = 16, t_max = 1)",
        "",
        "| workers | wall (s) | overhead per task (ms) |",
        "|---|---|---|",
        *[f"| {r['workers']} | {r['wall_s']:.2f} | {r['overhead_per_task_ms']:.1f} |"
          for r in over],
        "",
        f"## Memory peak of `granlog run` with profiles (L = {mem_L}, {mem_seeds} seeds, "
        f"{len(mem_times)} output times; "
        f"{'threaded scheduler' if quick else 'default LocalCluster'})",
        "",
        "| members | profile data (MiB) | archive (MiB) | peak driver (MiB) | "
        "peak driver + workers (MiB) | wall (s) |",
        "|---|---|---|---|---|---|",
        *[f"| {r['members']} | {r['profile_bytes'] / mib:.1f} | {r['archive_bytes'] / mib:.1f} "
          f"| {r['peak_driver_bytes'] / mib:.0f} | {r['peak_total_bytes'] / mib:.0f} | "
          f"{r['wall_s']:.1f} |" for r in mem],
        "",
        f"Driver memory grows by {d_driver / mib:.1f} MiB for {d_data / mib:.1f} MiB more "
        f"profile data ({100 * d_driver / d_data:.0f}%). Profiles are streamed: the driver "
        "holds one record per task; while the archive is written, netCDF's chunk cache "
        "(set to 16 MiB) holds at most that much of them.",
        "",
    ]
    write_text(out / "scaling.md", "\n".join(lines))
    write_text(out / "scaling.json", json.dumps(res, indent=2))
    _plot(res, out / "scaling.png")
    res["summary"] = (f"64-member sweep: speed-up {speedup:.2f} on 2 workers; scheduler "
                      f"overhead {over[0]['overhead_per_task_ms']:.1f} ms/task; driver peak "
                      f"{mem[0]['peak_driver_bytes'] / mib:.0f} -> "
                      f"{mem[1]['peak_driver_bytes'] / mib:.0f} MiB for "
                      f"{mem[0]['profile_bytes'] / mib:.0f} -> "
                      f"{mem[1]['profile_bytes'] / mib:.0f} MiB of profiles")
    return res


if __name__ == "__main__":  # pragma: no cover
    print(main(sys.argv[1] if len(sys.argv) > 1 else "bench-out/sweep",
               quick="--quick" in sys.argv)["summary"])
