"""The paper job: ``granlog paper`` against its own simulations run alone (issue 18).

Goal: the whole job (simulate, archive, fit Eq. (1) and Eq. (13), compare the laws,
plot, report) takes at most 1.5x the time of its simulations alone, i.e. ``granlog
run`` of the same two scenes into their archives. Both are timed in this process,
alternated so that both see the same load, best of the repeats:

- ``job``: :func:`granlog.studies.paper.reproduce_paper` (what ``granlog paper`` runs),
  4 seeds, the paper's sizes (quick: ``--quick`` sizes);
- ``simulations``: ``granlog.run`` + ``granlog.to_netcdf`` of the two scenes of
  :func:`granlog.studies.paper.paper_setup` (what ``granlog run`` does with them).

The job's stages come from its status lines; the seconds of each task of its graph of
fits and figures (run on 2 processes after the simulations) from dask's Profiler.

What the goal asks of that graph is read on one more job, run with ``workers=1`` (the
same graph, one task after the other in this process): the CPU seconds of each task and
of the whole graph. Half of that is the least the graph can take on 2 processes, so
``floor`` = (fastest job - its graph stage + graph CPU / 2) / simulations is the least
ratio two processes could give for the job's present work.

The same comparison as commands, as a user types them (``granlog paper -o DIR`` against
``granlog run fig2.toml -o ...`` and ``granlog run fig3.toml -o ...`` of the same two
scenes, written to TOML), is timed too: each command pays its own start-up (imports,
the compiled kernels' cache), two of them on the side of the simulations, so that
ratio is the lower; the in-process ratio above, start-up excluded, is the goal's.

The machine is shared: the load average is recorded at the start and the end.
``granlog bench --only paper [--quick] -o bench-out``; writes ``paper_job.md``,
``paper_job.json`` and ``paper_job.png`` into ``bench-out/paper``.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ._report import conditions, describe, load, ratio_bars, record, write_results

__all__ = ["main", "GOAL"]

#: goal: job / simulations
GOAL = 1.5


def _simulations(setup, out):
    import granlog

    t0 = time.perf_counter()
    for name, scene in (("fig2", setup.fig2), ("fig3", setup.fig3)):
        granlog.to_netcdf(granlog.run(scene, progress=False), Path(out) / f"{name}-run.nc")
    return time.perf_counter() - t0


_STAGE = re.compile(r"^\[granlog paper\s+([\d.]+) s\] (.*)$")


def _tasks(results):
    """Seconds per task of the job's dask graph (submission to result), grouped."""
    secs = {}
    for r in results:
        secs[str(r.key)] = secs.get(str(r.key), 0.0) + (r.end_time - r.start_time)
    fits = {k: v for k, v in secs.items() if k.startswith("compare fit: ")}
    rows = []
    if fits:
        top = sorted(fits.items(), key=lambda kv: -kv[1])[:2]
        rows.append({"task": f"compare_laws fits ({len(fits)} (law, window) groups; largest: "
                             + ", ".join(f"{k[len('compare fit: '):]} {v:.2f} s"
                                         for k, v in top) + ")",
                     "seconds": sum(fits.values())})
    rows += [{"task": k, "seconds": v} for k, v in secs.items() if k not in fits]
    rows.append({"task": "all tasks", "seconds": sum(secs.values())})
    return rows


def _cpu_per_task():
    """A dask callback summing the CPU seconds of each task (the synchronous scheduler:
    the tasks run in this process), the comparison's fits as one group."""
    from dask.callbacks import Callback

    class CPU(Callback):
        def __init__(self):
            super().__init__()
            self.start, self.seconds = {}, {}

        def _pretask(self, key, dsk, state):
            self.start[key] = time.process_time()

        def _posttask(self, key, result, dsk, state, id):
            k = str(key)
            k = "compare_laws fits ((law, window) groups)" if k.startswith(
                "compare fit: ") else k
            self.seconds[k] = (self.seconds.get(k, 0.0) + time.process_time()
                               - self.start.pop(key))

    return CPU()


def _job(quick, out, workers=None):
    """Wall time of the job, its stages (from its status lines) and the seconds of each
    task of its graph of fits and figures (dask's Profiler; with ``workers=1``: the CPU
    seconds of each task)."""
    from dask.diagnostics import Profiler

    from granlog.studies.paper import reproduce_paper

    err = io.StringIO()
    cpu = _cpu_per_task() if workers == 1 else contextlib.nullcontext()
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(err), Profiler() as prof, cpu:  # status lines: stages
        reproduce_paper(out, quick=quick, seeds=4, progress=True, workers=workers)
    wall = time.perf_counter() - t0
    marks = [(float(m.group(1)), m.group(2)) for m in map(_STAGE.match, err.getvalue()
                                                          .splitlines()) if m]
    stages = [{"stage": what.split(":")[0], "seconds": nxt - t}
              for (t, what), (nxt, _) in zip(marks, marks[1:], strict=False)]
    if workers == 1:
        rows = [{"task": k, "seconds": v} for k, v in cpu.seconds.items()]
        rows.append({"task": "all tasks", "seconds": sum(cpu.seconds.values())})
        return wall, stages, rows
    return wall, stages, _tasks(prof.results)


def _graph_stage(stages):
    """Wall seconds of the job's stage of fits and figures."""
    return sum(st["seconds"] for st in stages if st["stage"].startswith("fitting"))


def _granlog(*args):
    """Wall time of one ``granlog`` command (this interpreter's), output discarded."""
    script = Path(sys.executable).with_name("granlog")  # the console script beside python
    cmd = [str(script), *args, "--no-progress"]
    env = {**os.environ, "GRANLOG_DEBUG": "1"}
    t0 = time.perf_counter()
    done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
                          text=True)
    wall = time.perf_counter() - t0
    if done.returncode:
        raise RuntimeError(f"{' '.join(cmd)} exited {done.returncode}:\n"
                           + done.stderr[-2000:])
    return wall


def _commands(setup, quick, tmp, repeats):
    """``granlog paper`` against ``granlog run`` of its two scenes, as commands."""
    scenes = {}
    for name, scene in (("fig2", setup.fig2), ("fig3", setup.fig3)):
        scenes[name] = Path(tmp) / f"{name}.toml"
        scene.to_toml(scenes[name])
    q = ["--quick"] if quick else []
    runs, jobs = [], []
    for k in range(repeats):
        runs.append(sum(_granlog("run", str(scenes[n]), "-o", str(Path(tmp) / f"cli-{n}-{k}.nc"))
                        for n in scenes))
        jobs.append(_granlog("paper", *q, "--seeds", "4", "-o", str(Path(tmp) / f"cli-job{k}")))
    return {"runs_all_s": runs, "job_all_s": jobs, "runs_s": min(runs), "job_s": min(jobs),
            "ratio": min(jobs) / min(runs)}


def _plot(res, path):
    ratio_bars(path, ["simulations alone\n(granlog run x 2)", "granlog paper"],
               [res["simulations_s"], res["job_s"]],
               f"job / simulations = {res['ratio']:.2f} (goal <= {GOAL:g})")


def _markdown(res):
    m = res["machine"]
    q = " --quick" if res["quick"] else ""
    return "\n".join([
        "# The paper job against its own simulations",
        "",
        f"Command: `granlog bench --only paper{q} -o bench-out`",
        "",
        describe(m),
        "",
        f"Scenes: {res['scenes']}, 4 seeds. Best of {res['repeats']} alternated repeats.",
        "",
        "| what | wall (s) |",
        "|---|---:|",
        f"| simulations alone (`granlog run` of both scenes, archives written) | "
        f"{res['simulations_s']:.2f} |",
        f"| `granlog paper` (simulate, archive, fit, compare laws, plot, report) | "
        f"{res['job_s']:.2f} |",
        f"| ratio | **{res['ratio']:.2f}** (goal <= {GOAL:g}: "
        f"{'met' if res['ratio'] <= GOAL else 'NOT met'}) |",
        "",
        "Stages of the fastest job (from its status lines):",
        "",
        "| stage | wall (s) |",
        "|---|---:|",
        *[f"| {st['stage']} | {st['seconds']:.2f} |" for st in res["stages"]],
        "",
        "Tasks of its graph of fits and figures (after the simulations; seconds from "
        "submission to result, dask's Profiler; on 2 processes they overlap):",
        "",
        "| task | s |",
        "|---|---:|",
        *[f"| {t['task']} | {t['seconds']:.2f} |" for t in res["tasks"]],
        "",
        "The same graph run serially (`reproduce_paper(workers=1)`, CPU seconds per "
        f"task; least of {len(res['serial']['graph_cpu_all_s'])} jobs: "
        + ", ".join(f"{x:.2f}" for x in res["serial"]["graph_cpu_all_s"]) + " s):",
        "",
        "| task | CPU (s) |",
        "|---|---:|",
        *[f"| {t['task']} | {t['seconds']:.3f} |" for t in res["serial"]["tasks"]],
        "",
        f"On 2 processes that graph takes at least {res['serial']['graph_cpu_s'] / 2:.2f} s "
        f"(half its CPU; it took {res['serial']['graph_stage_s']:.2f} s in the fastest "
        f"job), where the goal leaves {res['serial']['allowed_graph_s']:.2f} s: the least "
        f"ratio two processes could give for this work is **{res['serial']['floor']:.2f}** "
        f"(floor; goal <= {GOAL:g}).",
        "",
        "As commands (each pays its start-up: imports, the kernels' cache; best of "
        f"{len(res['commands']['job_all_s'])}):",
        "",
        "| what | wall (s) |",
        "|---|---:|",
        f"| `granlog run fig2.toml` + `granlog run fig3.toml` (the same scenes) | "
        f"{res['commands']['runs_s']:.2f} |",
        f"| `granlog paper{q} --seeds 4` | {res['commands']['job_s']:.2f} |",
        f"| ratio | {res['commands']['ratio']:.2f} (two start-ups on the side of the runs, "
        "one on the job's: the goal is read on the in-process ratio above) |",
        "",
    ])


def main(out_dir, quick=False):
    """Time the job and its simulations; write paper_job.md/json/png into ``out_dir``."""
    from granlog.studies.paper import paper_setup

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    load_start = load()
    setup = paper_setup(quick=quick, seeds=4)
    repeats = 3
    sims, jobs, stages, tasks = [], [], [], []
    with tempfile.TemporaryDirectory(prefix="granlog-paper-") as tmp:
        _simulations(setup, tmp)  # warm: compiled kernels, imports
        for k in range(repeats):
            sims.append(_simulations(setup, tmp))
            wall, st, tk = _job(quick, Path(tmp) / f"job{k}")
            jobs.append(wall)
            stages.append(st)
            tasks.append(tk)
        serial = [_job(quick, Path(tmp) / f"serial{k}", workers=1) for k in range(2)]
        commands = _commands(setup, quick, tmp, 2)
    scenes = (f"fig2 L = {setup.fig2.L}, t to {setup.fig2.t_max:g}; fig3 L = {setup.fig3.L}, "
              f"t to {max(setup.fig3_times):g}")
    res = {"machine": record(load_start),
           "quick": quick, "repeats": repeats, "scenes": scenes,
           "simulations_all_s": sims, "job_all_s": jobs,
           "simulations_s": min(sims), "job_s": min(jobs), "ratio": min(jobs) / min(sims),
           "stages": stages[int(np.argmin(jobs))], "tasks": tasks[int(np.argmin(jobs))],
           "commands": commands}
    best = min(serial, key=lambda r: r[2][-1]["seconds"])  # least graph CPU of the two
    graph_cpu = best[2][-1]["seconds"]
    fastest = int(np.argmin(jobs))
    res["serial"] = {
        "tasks": best[2], "graph_cpu_s": graph_cpu,
        "graph_cpu_all_s": [r[2][-1]["seconds"] for r in serial],
        "graph_stage_s": _graph_stage(stages[fastest]),
        "floor": (min(jobs) - _graph_stage(stages[fastest]) + graph_cpu / 2) / min(sims),
        "allowed_graph_s": GOAL * min(sims) - (min(jobs) - _graph_stage(stages[fastest])),
    }
    write_results(out, "paper_job", res, _markdown(res), lambda png: _plot(res, png))
    res["summary"] = (f"granlog paper {res['job_s']:.1f} s = {res['ratio']:.2f} x its "
                      f"simulations alone ({res['simulations_s']:.1f} s; goal <= {GOAL:g}; "
                      f"as commands {commands['ratio']:.2f}; floor on 2 processes "
                      f"{res['serial']['floor']:.2f}); "
                      + conditions(res["machine"]))
    return res


if __name__ == "__main__":  # pragma: no cover
    print(main(sys.argv[1] if len(sys.argv) > 1 else "bench-out/paper",
               quick="--quick" in sys.argv)["summary"])
