"""Throughput of the map kernel of Eq. (10): nanoseconds per site update, in one run.

Measured on the same machine, in the same process, one after the other:

1. **Peers at L = 1024, float64, one thread**: granlog's kernel
   (:func:`granlog.kernels.map.advance`: exponential and Fermi mobility, with and
   without the per-step range check), the plain-numpy reference of Eq. (10) for one
   seed, the batched-numpy variant over 64 seeds and a scalar numba loop with libm exp
   (all in :mod:`benchmarks.reference`). Ratio = plain-numpy time / implementation time.
2. **The L curve**: granlog's kernel (and plain numpy) from L = 64 to L = 1e5.
3. **Seeds and threads**: aggregate ns per site update for 1..64 seeds with
   ``numba.set_num_threads(1)`` and ``(2)``; speed-up = one thread / two threads.
4. **Compile time**: the first call in a fresh subprocess with an empty temporary
   ``NUMBA_CACHE_DIR`` (compiles) and again with the cache filled (loads), plus the
   first ``granlog.run`` of a small scene (full mode).
5. **Equality**: after ``n_steps`` steps (1e6 in full mode) at L = 1024, the largest
   relative difference per site (sites above 1e-3) between granlog's kernel and the
   plain formula evaluated two ways (scalar libm loop and NumPy), and between those
   two themselves (how well "the plain formula" defines the result).
6. **End to end**: ``granlog.run`` on 16 seeds (both threads) against the bare kernel,
   i.e. the cost of the driver's per-output-time work.
7. **Occupied part only** (issue 18): the occupied height of the paper scene at the gap
   origin and later; one step of its t = 1e5 state against a column that stays full
   (uniform [0.9, 0.99]), with the default kernel (only up to the top-most site not
   +0.0) and with the full column (``TRACK_TOP = False``, the loop of granlog 0.1);
   and ``granlog.run`` of the shipped paper scenes both ways (shortened in quick mode).
8. **Schedules** (issue 15): the kernel with a schedule that switches gamma every 50
   steps against the plain kernel, and ``granlog.run`` of 16 seeds with 20 breakpoints
   against the plain run, interleaved.

Sections 1-4 run the kernel on the full column (``TRACK_TOP = False``): they measure the
cost per site computed, as the peers compute every site; section 7 measures what
skipping the empty top saves. Sections 5 and 6 run the default kernel.

Timing: every figure is the minimum over many short repeats (a few ms each), so that
other processes on a shared machine (the load average is recorded) rarely hit a repeat;
medians are kept in the JSON. ``granlog bench --only map -o DIR`` writes
``map_throughput.md``, ``map_throughput.json`` and ``map_throughput.png`` into DIR/map.
"""

from __future__ import annotations

import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from granlog.outputs import save_figure, write_text

from . import reference as R

__all__ = ["main", "machine_info", "measure"]

L_REF = 1024
GOALS = {"ns_per_update": 1.0, "ratio_to_numpy": 10.0, "rel_diff": 1e-12,
         "two_thread_speedup": 1.7, "top_tracking_ratio": 1 / 1.7, "paper_scene_speedup": 1.5}


# ------------------------------------------------------------------ helpers


def _outcome(n):
    return np.zeros(n, np.int64), np.zeros(n, np.int64), np.full(n, -1, np.int64)


def _profiles(n, L, seed0=0):
    return np.stack([np.random.default_rng(seed0 + s).uniform(0.0, 1.0, L) for s in range(n)])


def _calibrate(call, target_s):
    """Steps per call so that ``call(nsteps)`` lasts about ``target_s`` seconds."""
    call(1)
    nsteps = 1
    while True:
        t0 = time.perf_counter()
        call(nsteps)
        dt = time.perf_counter() - t0
        if dt >= target_s / 4 or nsteps >= 1 << 30:
            break
        nsteps *= 4
    return max(1, int(nsteps * target_s / max(dt, 1e-9)))


def measure(cases, *, repeats):
    """Time several implementations, round-robin, so that all see the same machine load.

    ``cases`` maps a name to ``(call, updates_per_step, target_s)``; ``call(nsteps)``
    does ``nsteps`` steps, and is timed ``repeats`` times with ``nsteps`` calibrated to
    last about ``target_s``. Returns name -> minimum and median ns per site update.
    """
    plan = {k: (c, u, _calibrate(c, t)) for k, (c, u, t) in cases.items()}
    times = {k: [] for k in plan}
    for _ in range(repeats):
        for k, (call, updates, nsteps) in plan.items():
            t0 = time.perf_counter()
            call(nsteps)
            times[k].append((time.perf_counter() - t0) / (nsteps * updates) * 1e9)
    return {k: {"ns_min": float(np.min(v)), "ns_median": float(np.median(v)),
                "nsteps": int(plan[k][2]), "repeats": int(repeats)}
            for k, v in times.items()}


def _granlog_call(rho, D=1.0, gamma=1.0, law=0, check_range=False, variant="advance",
                  track=False, reset=None):
    """``call(nsteps)`` advancing ``rho`` by the kernel.

    ``track`` is :data:`granlog.kernels.map.TRACK_TOP` for the call: False (the full
    column, as the peers of :mod:`benchmarks.reference` compute it) unless said;
    ``reset``, a state copied into ``rho`` before every call, keeps the state fixed.
    """
    from granlog.kernels import map as K

    st, bs, bsite = _outcome(rho.shape[0])

    def call(nsteps):
        if reset is not None:
            rho[...] = reset
        old = K.TRACK_TOP
        K.TRACK_TOP = track
        try:
            if variant == "advance_prange":
                K.advance_prange(rho, nsteps, D, gamma, law, check_range, st, bs, bsite,
                                 K.FLUSH_DENORMALS, track)
            else:
                getattr(K, variant)(rho, nsteps, D, gamma, law, check_range, st, bs, bsite)
        finally:
            K.TRACK_TOP = old
        if np.any(st):
            raise RuntimeError("benchmark state went unstable")
    return call


def _host_features():
    import llvmlite.binding as ll

    return set(ll.get_host_cpu_features().flatten().replace("+", "").split(","))


def _vector_width():
    """Register class LLVM used in the hot loop ('zmm' 512, 'ymm' 256, 'xmm' 128 bit)."""
    import numba

    from granlog.kernels import map as K

    fn = numba.njit(nogil=True, error_model="numpy")(K._steps_exponential.py_func)
    buf = np.concatenate([[1.0], _profiles(1, 64)[0], [0.0]])
    fn(buf, 64, 1, 1.0, -1.0, False, True)      # (buf, top, nsteps, D, -1/gamma, check, track)
    asm = "\n".join(fn.inspect_asm().values())
    for reg in ("zmm", "ymm", "xmm"):
        if re.search(rf"vdivpd\s+[^\n]*%{reg}", asm):
            return reg
    return "scalar"


def machine_info():
    """CPU, vector features, library versions and load of the machine."""
    import llvmlite
    import numba

    model = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    feats = _host_features()
    return {
        "cpu": model,
        "cpus": os.cpu_count(),
        "avx2": "avx2" in feats,
        "avx512f": "avx512f" in feats,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "llvmlite": llvmlite.__version__,
        "numba_threads": numba.config.NUMBA_NUM_THREADS,
        "loadavg": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


# ------------------------------------------------------------------ measurements


def _peers(quick):
    import numba

    numba.set_num_threads(1)
    target = 0.003
    cases = {}
    warm = _profiles(1, L_REF)
    _granlog_call(warm)(2000)                    # a compacting state, as in real runs
    cases["granlog, exponential"] = (_granlog_call(warm), L_REF, target)
    cases["granlog, exponential, check_range"] = (
        _granlog_call(warm.copy(), check_range=True), L_REF, target)
    fermi = _profiles(1, L_REF)
    _granlog_call(fermi, law=1)(2000)
    cases["granlog, Fermi"] = (_granlog_call(fermi, law=1), L_REF, target)
    state = {"rho": warm[0].copy()}

    def numpy_one(nsteps):
        state["rho"] = R.numpy_run(state["rho"], nsteps, 1.0, 1.0)
    cases["numpy, one seed"] = (numpy_one, L_REF, 3 * target)
    batch = _profiles(64, L_REF)
    R.numpy_batched_run(batch, 200, 1.0, 1.0)
    cases["numpy, 64 seeds batched"] = (
        lambda k: R.numpy_batched_run(batch, k, 1.0, 1.0), 64 * L_REF, 3 * target)
    sc = warm[0].copy()
    cases["numba scalar loop, libm exp"] = (
        lambda k: R.scalar_libm_run(sc, k, 1.0, 1.0, 0), L_REF, target)
    for width in (512, 256):
        fn = _steps_with_width(width)
        buf = np.concatenate([[1.0], warm[0], [0.0]])
        cases[f"granlog loop alone, {width}-bit vectors"] = (
            lambda k, fn=fn, buf=buf: fn(buf, L_REF, k, 1.0, -1.0, False, False), L_REF,
            target)
    div_only, no_div = _limit_probes()
    q = np.empty(L_REF + 1)
    buf2 = buf.copy()
    cases["probe: the division alone (q = r / s per site)"] = (
        lambda k: div_only(buf, q, k), L_REF, target)
    cases["probe: the step without its division (exp, guard, update)"] = (
        lambda k: no_div(buf2, k, 1.0, -1.0), L_REF, target)
    rows = measure(cases, repeats=20 if quick else 60)
    ref = rows["numpy, one seed"]["ns_min"]
    for r in rows.values():
        r["ratio_to_numpy"] = ref / r["ns_min"]
    return rows


def _limit_probes():
    """Two loops that bound the step: its division alone, and the step without it."""
    import numba

    from granlog.kernels.fastmath import exp_nonpositive, prefer_wide_vectors

    @numba.njit(nogil=True, error_model="numpy")
    def div_only(buf, q, nsteps):
        prefer_wide_vectors()
        P = buf.shape[0] - 1
        for _ in range(nsteps):
            for i in range(P):
                q[i] = buf[i + 1] / (1.0 - buf[i])

    @numba.njit(nogil=True, error_model="numpy")
    def no_div(buf, nsteps, D, neg_inv_gamma):
        prefer_wide_vectors()
        P = buf.shape[0] - 1
        for _ in range(nsteps):
            fp = 0.0
            for i in range(P):
                c = buf[i]
                r = buf[i + 1]
                s = 1.0 - c
                f = r * exp_nonpositive((r * s) * neg_inv_gamma)   # '*' where Eq. (10) has '/'
                f = f if (r > 0.0) & (s > 0.0) else 0.0
                buf[i] = c + D * (f - fp)
                fp = f

    b = np.array([1.0, 0.5, 0.0])
    div_only(b, np.empty(3), 1)
    no_div(b, 1, 1.0, -1.0)
    return div_only, no_div


def _steps_with_width(width):
    """An uncached compile of the exponential step loop with ``width``-bit vectors
    (256: LLVM's own tuning for this CPU, what one gets without prefer_wide_vectors)."""
    import numba

    from granlog.kernels import fastmath as FM
    from granlog.kernels import map as K

    old = FM.PREFER_VECTOR_WIDTH
    FM.PREFER_VECTOR_WIDTH = 512 if width >= 512 else 0
    try:
        fn = numba.njit(nogil=True, error_model="numpy")(K._steps_exponential.py_func)
        fn(np.array([1.0, 0.5, 0.0]), 1, 1, 1.0, -1.0, False, True)
    finally:
        FM.PREFER_VECTOR_WIDTH = old
    return fn


def _denormal_states(quick):
    """D = 0.5: near-empty sites decay through the denormals (FTZ/DAZ on and off)."""
    import numba

    from granlog.kernels import map as K

    numba.set_num_threads(1)
    tiny = np.finfo(float).tiny
    states = {}

    def flushing(call, flush):
        def run(nsteps):
            K.FLUSH_DENORMALS = flush
            try:
                call(nsteps)
            finally:
                K.FLUSH_DENORMALS = True
        return run

    cases = {}
    for flush in (True, False):
        rho = _profiles(1, L_REF)
        call = flushing(_granlog_call(rho, D=0.5), flush)
        call(5000)
        label = ("granlog, flush denormals (default)" if flush else
                 "granlog, IEEE denormals (FLUSH_DENORMALS = False)")
        states[label] = rho
        cases[label] = (call, L_REF, 0.003)
    st = {"rho": R.numpy_run(_profiles(1, L_REF)[0], 5000, 0.5, 1.0)}

    def numpy_one(nsteps):
        st["rho"] = R.numpy_run(st["rho"], nsteps, 0.5, 1.0)
    cases["numpy, one seed"] = (numpy_one, L_REF, 0.01)
    sc = _profiles(1, L_REF)[0]
    R.scalar_libm_run(sc, 5000, 0.5, 1.0, 0)
    cases["numba scalar loop, libm exp"] = (
        lambda k: R.scalar_libm_run(sc, k, 0.5, 1.0, 0), L_REF, 0.005)
    rows = measure(cases, repeats=6 if quick else 15)
    states["numpy, one seed"] = st["rho"][None, :]
    states["numba scalar loop, libm exp"] = sc[None, :]
    for k, r in rows.items():
        r["denormal_sites"] = int(np.sum((states[k] > 0) & (states[k] < tiny)))
    return rows


def _l_curve(quick):
    import numba

    numba.set_num_threads(1)
    Ls = [64, 1024, 100_000] if quick else [64, 128, 256, 512, 1024, 2048, 4096, 16384,
                                              65536, 100_000]
    out = []
    for L in Ls:
        rho = _profiles(1, L)
        _granlog_call(rho)(max(10, 2_000_000 // L))
        cases = {"granlog": (_granlog_call(rho), L, 0.003)}
        if L in (64, 1024, 16384, 100_000):
            st = {"rho": rho[0].copy()}

            def numpy_one(nsteps, st=st):
                st["rho"] = R.numpy_run(st["rho"], nsteps, 1.0, 1.0)
            cases["numpy"] = (numpy_one, L, 0.01)
        m = measure(cases, repeats=10 if quick else 25)
        row = {"L": L, "granlog_ns": m["granlog"]["ns_min"],
               "granlog_ns_median": m["granlog"]["ns_median"]}
        if "numpy" in m:
            row["numpy_ns"] = m["numpy"]["ns_min"]
            row["ratio_to_numpy"] = row["numpy_ns"] / row["granlog_ns"]
        out.append(row)
    return out


def _paper_states(quick):
    """The paper scene's states (L = 1024, uniform [0, 1], gamma = D = 1, 4 seeds).

    Returns the occupied heights (top-most site not +0.0) and interfaces at the gap
    origin (gap rising to 0.8), at t = 1e5 after it (and 1e6 in full mode), and the
    states at t = 1e5.
    """
    from granlog.kernels import map as K

    n = 4
    rho = _profiles(n, L_REF)
    t0 = np.zeros(n, np.int64)
    out = _outcome(n)
    K.find_gap_origin(rho, 1.0, 1.0, K.EXPONENTIAL, 0.8, 1e-6, 10**6, False, t0, *out)
    h = np.empty(n, np.int64)

    def heights(label, t):
        K.occupied_height(rho, h)
        b = [int(np.flatnonzero(r > 1e-6)[-1]) + 1 for r in rho]
        return {"at": label, "t": t, "occupied_height": h.tolist(), "interface": b}

    rows = [heights("fig. 2 scene (gamma = 1), gap origin", t0.tolist())]
    done = 0
    states = None
    for t in ([100_000] if quick else [100_000, 1_000_000]):
        K.advance(rho, t - done, 1.0, 1.0, K.EXPONENTIAL, False, *out)
        done = t
        rows.append(heights(f"fig. 2 scene, t = {t:g} after the origin", t))
        if t == 100_000:
            states = rho.copy()
    rho = _profiles(n, L_REF)                    # the fig. 3 scene: gamma = 1.8, from t = 0
    done = 0
    for t in ([1136, 10240] if quick else [1136, 10240, 102400]):
        K.advance(rho, t - done, 1.0, 1.8, K.EXPONENTIAL, False, *out)
        done = t
        rows.append(heights(f"fig. 3 scene (gamma = 1.8), t = {t}", t))
    return rows, states


def _paper_scene_times(quick):
    """``granlog.run`` of the shipped paper scenes, occupied part only and full column.

    Both ways in this process, alternating, best of the repeats; the full column is
    ``TRACK_TOP = False``, the loop of granlog 0.1. Quick mode shortens the scenes.
    """
    import numba

    import granlog
    from granlog.kernels import map as K

    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    scenes_dir = Path(granlog.__file__).resolve().parent / "scenes"
    scenes = {}
    for name in ("paper_fig2", "paper_fig3"):
        s = granlog.Scene.from_toml(scenes_dir / f"{name}.toml")
        if quick:
            s = (s.replace(t_max=20_000.0, n_times=20) if s.times is None else
                 s.replace(times=[t for t in s.times if t <= 10_240]))
        scenes[name] = s
    granlog.run(granlog.Scene(L=64, seeds=2, t_max=10, n_times=2), progress=False)
    times = {(k, t): [] for k in scenes for t in (True, False)}
    cpu = {k: [] for k in times}
    old = K.TRACK_TOP
    try:
        for _ in range(2 if quick else 3):
            for (name, track), v in times.items():
                K.TRACK_TOP = track
                t0, c0 = time.perf_counter(), time.process_time()
                granlog.run(scenes[name], progress=False)
                v.append(time.perf_counter() - t0)
                cpu[(name, track)].append(time.process_time() - c0)
    finally:
        K.TRACK_TOP = old
    rows = []
    for name, s in scenes.items():
        new, full = min(times[(name, True)]), min(times[(name, False)])
        cnew, cfull = min(cpu[(name, True)]), min(cpu[(name, False)])
        t_end = s.t_max if s.times is None else max(s.times)
        rows.append({"scene": name, "seeds": s.n_seeds, "L": s.L, "gamma": s.gamma,
                     "origin": s.origin, "t_end": float(t_end),
                     "threads": numba.config.NUMBA_NUM_THREADS,
                     "tracked_s": new, "full_column_s": full, "speedup": full / new,
                     "tracked_cpu_s": cnew, "full_column_cpu_s": cfull,
                     "cpu_speedup": cfull / cnew,
                     "tracked_s_all": times[(name, True)],
                     "full_column_s_all": times[(name, False)]})
    return rows


def _top_tracking(quick):
    """Cost of a step when only the occupied part is updated: the t = 1e5 paper state
    against a column that stays full (uniform [0.9, 0.99]), one thread, interleaved.
    """
    import numba

    from granlog.kernels import map as K

    numba.set_num_threads(1)
    heights, states = _paper_states(quick)
    paper = states[:1].copy()
    full = np.random.default_rng(0).uniform(0.9, 0.99, (1, L_REF))
    K.advance(full, 2000, 1.0, 1.0, K.EXPONENTIAL, False, *_outcome(1))
    tops = {}
    h = np.empty(1, np.int64)
    for label, st in (("paper", paper), ("full", full)):
        K.occupied_height(st, h)
        tops[label] = int(h[0])
    labels = {
        ("paper", True): "paper state at t = 1e5, occupied part only (default)",
        ("paper", False): "paper state at t = 1e5, full column (granlog 0.1)",
        ("full", True): "column that stays full, occupied part only (default)",
        ("full", False): "column that stays full, full column (granlog 0.1)",
    }
    cases = {}
    for (which, track), label in labels.items():
        st0 = paper if which == "paper" else full
        cases[label] = (_granlog_call(st0.copy(), track=track, reset=st0), L_REF, 0.003)
    rows = measure(cases, repeats=15 if quick else 60)
    for (which, track), label in labels.items():
        rows[label]["occupied_height"] = tops[which]
        rows[label]["sites_updated"] = tops[which] if track else L_REF
        rows[label]["ns_per_site_updated"] = (rows[label]["ns_min"] * L_REF
                                              / rows[label]["sites_updated"])
    p_new = rows[labels[("paper", True)]]["ns_min"]
    return {
        "heights": heights,
        "steps": rows,
        "ratio_paper_to_full": p_new / rows[labels[("full", True)]]["ns_min"],
        "speedup_paper_state": rows[labels[("paper", False)]]["ns_min"] / p_new,
        "scenes": _paper_scene_times(quick),
        "loadavg": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


def _thread_table(variants, seeds, reps, target_s):
    """Aggregate ns per site update for each variant, seed count and thread count.

    One and two threads alternate repeat by repeat, so that both see the same load.
    Repeats last ``target_s`` (tens of ms): waking a second thread on a loaded machine
    takes up to several ms of scheduler latency, which real runs (seconds per output
    interval) amortise and a 3 ms repeat would not.
    """
    import numba

    max_t = min(2, numba.config.NUMBA_NUM_THREADS)
    out = []
    for n in seeds:
        row = {"seeds": n}
        cases = []
        for variant, suffix in variants:
            nsteps = None
            for t in range(1, max_t + 1):
                numba.set_num_threads(t)
                rho = _profiles(n, L_REF)
                call = _granlog_call(rho, variant=variant)
                call(max(10, 200_000 // n))
                if nsteps is None:      # calibrated on one thread: pure compute
                    nsteps = _calibrate(call, target_s)
                cases.append((f"ns_{t}t{suffix}", t, call, nsteps, []))
        for _ in range(reps):
            for _key, t, call, nsteps, times in cases:
                numba.set_num_threads(t)
                t0 = time.perf_counter()
                call(nsteps)
                times.append((time.perf_counter() - t0) / (nsteps * n * L_REF) * 1e9)
        for key, _t, _call, _nsteps, times in cases:
            row[key] = float(np.min(times))
            row[key + "_median"] = float(np.median(times))
        for _variant, suffix in variants:
            if max_t == 2:
                row["speedup" + suffix] = row[f"ns_1t{suffix}"] / row[f"ns_2t{suffix}"]
        out.append(row)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return out


_PRANGE_SCRIPT = r"""
import json, sys
import numba
from granlog_benchmarks.map_throughput import _thread_table
seeds, reps, target = json.loads(sys.argv[1])
print(json.dumps({"rows": _thread_table([("advance_prange", "_prange")], seeds, reps, target),
                  "layer": numba.threading_layer()}))
"""


def _threads(quick):
    """Thread scaling of :func:`advance` here, of ``advance_prange`` in a subprocess.

    The prange run is kept out of this process: once numba's OpenMP threads exist they
    spin-wait between parallel regions and would slow down every later measurement.
    """
    seeds = [1, 16] if quick else [1, 2, 4, 16, 64]
    reps, target = (10, 0.02) if quick else (40, 0.03)
    rows = _thread_table([("advance", "")], seeds, reps, target)
    p = subprocess.run([sys.executable, "-c", _PRANGE_SCRIPT,
                        json.dumps([seeds, reps, target])],
                       capture_output=True, text=True, check=True,
                       cwd=str(Path(__file__).resolve().parent.parent))
    other = json.loads(p.stdout.strip().splitlines()[-1])
    for row, extra in zip(rows, other["rows"], strict=True):
        row.update({k: v for k, v in extra.items() if k != "seeds"})
    return rows, other["layer"]


_COMPILE_SCRIPT = r"""
import json, sys, time
t0 = time.perf_counter()
import numpy as np
from granlog.kernels import map as K
t1 = time.perf_counter()
n, L = 2, 64
rho = np.random.default_rng(0).uniform(0, 1, (n, L))
z = (np.zeros(n, np.int64), np.zeros(n, np.int64), np.full(n, -1, np.int64))
K.advance(rho, 10, 1.0, 1.0, 0, False, *z)
t2 = time.perf_counter()
K.reduce_observables(rho, 1e-6, np.empty(n), np.empty(n, np.int64), np.empty(n),
                     np.empty(n, np.int64))
t3 = time.perf_counter()
out = {"import_s": t1 - t0, "advance_first_call_s": t2 - t1, "reduce_first_call_s": t3 - t2}
if sys.argv[1] == "run":
    import granlog
    t4 = time.perf_counter()
    granlog.run(granlog.Scene(L=64, seeds=2, t_max=100, n_times=3, origin="gap",
                              gap_threshold=0.5), progress=False)
    out["granlog_run_first_s"] = time.perf_counter() - t4
print(json.dumps(out))
"""


def _compile_times(quick):
    mode = "kernel" if quick else "run"
    out = {}
    with tempfile.TemporaryDirectory(prefix="granlog-numba-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("cold", "cached"):
            t0 = time.perf_counter()
            p = subprocess.run([sys.executable, "-c", _COMPILE_SCRIPT, mode], env=env,
                               capture_output=True, text=True, check=True)
            res = json.loads(p.stdout.strip().splitlines()[-1])
            res["process_s"] = time.perf_counter() - t0
            out[label] = res
    return out


def _equality(quick):
    """Largest relative per-site difference after n_steps between kernel and references."""
    n_steps = 20_000 if quick else 1_000_000
    seeds = [0, 1]
    rho0 = _profiles(len(seeds), L_REF)
    g = rho0.copy()
    from granlog.kernels import map as K

    t0 = time.perf_counter()
    K.advance(g, n_steps, 1.0, 1.0, K.EXPONENTIAL, False, *_outcome(len(seeds)))
    t_kernel = time.perf_counter() - t0
    libm = rho0.copy()
    for j in range(len(seeds)):
        R.scalar_libm_run(libm[j], n_steps, 1.0, 1.0, 0)
    npy = R.numpy_batched_run(rho0.copy(), n_steps, 1.0, 1.0)

    def rel(a, b):
        big = np.abs(b) > 1e-3
        return float(np.max(np.abs(a - b)[big] / np.abs(b)[big]))

    z = np.arange(1, L_REF + 1)
    H = lambda r: r @ z  # noqa: E731
    return {
        "n_steps": n_steps, "L": L_REF, "seeds": seeds, "gamma": 1.0, "D": 1.0,
        "granlog_vs_libm": rel(g, libm),
        "granlog_vs_numpy": rel(g, npy),
        "numpy_vs_libm": rel(npy, libm),
        "max_abs_granlog_vs_libm": float(np.max(np.abs(g - libm))),
        "H_rel_granlog_vs_libm": float(np.max(np.abs(H(g) - H(libm)) / H(libm))),
        "kernel_seconds": t_kernel,
    }


def _end_to_end(quick):
    import numba

    import granlog
    from granlog.kernels import map as K

    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    n, t_max, n_times = 16, (10_000 if quick else 100_000), 50
    scene = granlog.Scene(L=L_REF, seeds=n, t_max=t_max, n_times=n_times)
    granlog.run(granlog.Scene(L=64, seeds=2, t_max=10, n_times=2), progress=False)
    best_run = best_kernel = np.inf
    for _ in range(2 if quick else 3):
        t0 = time.perf_counter()
        ds = granlog.run(scene, progress=False)
        best_run = min(best_run, time.perf_counter() - t0)
        rho = _profiles(n, L_REF)
        t0 = time.perf_counter()
        K.advance(rho, int(t_max), 1.0, 1.0, 0, False, *_outcome(n))
        best_kernel = min(best_kernel, time.perf_counter() - t0)
    updates = n * L_REF * int(ds.time.values[-1])
    return {"seeds": n, "L": L_REF, "t_max": t_max, "n_times": ds.sizes["time"],
            "threads": numba.config.NUMBA_NUM_THREADS,
            "run_ns_per_update": best_run / updates * 1e9,
            "kernel_ns_per_update": best_kernel / updates * 1e9}


def _schedule(quick):
    """A schedule of gamma and D against the plain run, interleaved in this process.

    Kernel: one seed, one thread, the same state before every call, the plain
    ``advance`` against ``advance`` with a schedule of a breakpoint every ``every``
    steps (each call starts further along the schedule) whose segments all hold
    gamma = D = 1, so that both do the same arithmetic and the difference is the cost of
    switching. Run: ``granlog.run`` of 16 seeds on both threads, plain and with a
    schedule of ``n_breaks`` entries alternating gamma between 1 and 0.95.
    """
    import numba

    import granlog
    from granlog.kernels import map as K

    numba.set_num_threads(1)
    every = 50
    n_bp = 200_000
    bt = np.arange(1, n_bp + 1, dtype=np.float64) * every
    gs = np.ones(n_bp + 1)
    ds = np.ones(n_bp + 1)
    prepared = K.prepare_schedule((bt, gs, ds))  # as the driver does, once per run
    state = _profiles(1, L_REF)
    rho = state.copy()
    clock = {"t": 0}

    def plain(nsteps):
        rho[...] = state
        K.advance(rho, nsteps, 1.0, 1.0, 0, False, *_outcome(1))

    def scheduled(nsteps):
        rho[...] = state
        t0 = clock["t"] % (every * (n_bp // 2))
        K.advance(rho, nsteps, 1.0, 1.0, 0, False, *_outcome(1), schedule=prepared, t0=t0)
        clock["t"] += nsteps

    label_s = f"advance, schedule (a breakpoint every {every} steps)"
    # the same number of steps per call for both, calls alternating, many short repeats:
    # the minimum of each and the median of the pairwise ratios (robust to load)
    nsteps, reps = 2000, (150 if quick else 500)
    plain(nsteps)
    scheduled(nsteps)
    tp, ts = [], []
    for _ in range(reps):
        for call, acc in ((plain, tp), (scheduled, ts)):
            t0 = time.perf_counter()
            call(nsteps)
            acc.append((time.perf_counter() - t0) / (nsteps * L_REF) * 1e9)
    tp_a, ts_a = np.array(tp), np.array(ts)
    rows = {"advance, plain": {"ns_min": float(tp_a.min()), "ns_median": float(np.median(tp_a)),
                               "nsteps": nsteps, "repeats": reps},
            label_s: {"ns_min": float(ts_a.min()), "ns_median": float(np.median(ts_a)),
                      "nsteps": nsteps, "repeats": reps}}
    kernel_ratio = float(ts_a.min() / tp_a.min())
    pair_ratio = float(np.median(ts_a / tp_a))

    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    n, t_max = 16, (10_000 if quick else 100_000)
    n_breaks = 20
    breaks = [{"t": float(round(t_max * (k + 1) / (n_breaks + 1))),
               "gamma": 0.95 if k % 2 == 0 else 1.0} for k in range(n_breaks)]
    plain_scene = granlog.Scene(L=L_REF, seeds=n, t_max=t_max, n_times=50)
    sched_scene = plain_scene.replace(schedule=breaks)
    granlog.run(granlog.Scene(L=64, seeds=2, t_max=10, n_times=2, schedule=[
        {"t": 5.0, "gamma": 0.9}]), progress=False)
    best = {"plain": np.inf, "schedule": np.inf}
    cpu = {"plain": np.inf, "schedule": np.inf}
    for _ in range(2 if quick else 4):
        for key, sc in (("plain", plain_scene), ("schedule", sched_scene)):
            t0, c0 = time.perf_counter(), time.process_time()
            granlog.run(sc, progress=False)
            best[key] = min(best[key], time.perf_counter() - t0)
            cpu[key] = min(cpu[key], time.process_time() - c0)
    return {"kernel": rows, "every": every, "kernel_ratio": kernel_ratio,
            "kernel_pair_ratio": pair_ratio,
            "run": {"seeds": n, "L": L_REF, "t_max": t_max, "breakpoints": n_breaks,
                    "threads": numba.config.NUMBA_NUM_THREADS,
                    "plain_s": best["plain"], "schedule_s": best["schedule"],
                    "plain_cpu_s": cpu["plain"], "schedule_cpu_s": cpu["schedule"],
                    "ratio": best["schedule"] / best["plain"],
                    "cpu_ratio": cpu["schedule"] / cpu["plain"]},
            "loadavg": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


# ------------------------------------------------------------------ outputs


def _plot(res, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.4))
    names = list(res["peers"])
    vals = [res["peers"][k]["ns_min"] for k in names]
    colors = ["C0" if k.startswith("granlog") else "C7" for k in names]
    ax[0].barh(range(len(names)), vals, color=colors)
    ax[0].set_yticks(range(len(names)), names, fontsize=8)
    ax[0].invert_yaxis()
    ax[0].set_xscale("log")
    ax[0].axvline(GOALS["ns_per_update"], color="k", ls=":", lw=1)
    ax[0].set_xlabel("ns per site update (L = 1024, one thread)")
    for i, v in enumerate(vals):
        ax[0].text(v, i, f" {v:.2f}", va="center", fontsize=8)
    Ls = [r["L"] for r in res["l_curve"]]
    ax[1].plot(Ls, [r["granlog_ns"] for r in res["l_curve"]], "o-", label="granlog")
    nl = [(r["L"], r["numpy_ns"]) for r in res["l_curve"] if "numpy_ns" in r]
    ax[1].plot(*zip(*nl, strict=True), "s--", color="C7", label="numpy, one seed")
    ax[1].set_xscale("log")
    ax[1].set_yscale("log")
    ax[1].axhline(GOALS["ns_per_update"], color="k", ls=":", lw=1)
    ax[1].set_xlabel("L")
    ax[1].set_ylabel("ns per site update (one thread)")
    ax[1].legend(fontsize=8)
    th = res["threads"]
    seeds = [r["seeds"] for r in th]
    for key, m, label in (("ns_1t", "o-", "advance, 1 thread"),
                          ("ns_2t", "s-", "advance, 2 threads"),
                          ("ns_2t_prange", "^--", "advance_prange, 2 threads")):
        if key in th[0]:
            ax[2].plot(seeds, [r[key] for r in th], m, label=label)
    ax[2].set_xscale("log", base=2)
    ax[2].set_xlabel("seeds in the batch (L = 1024)")
    ax[2].set_ylabel("aggregate ns per site update (wall)")
    ax[2].legend(fontsize=8)
    load = res["machine"]["loadavg"]
    fig.suptitle(f"granlog map kernel, Eq. (10): {res['machine']['cpu']}, "
                 f"{res['machine']['vector_registers']} vectors; load average "
                 f"{load[0]:.1f} at start" if load else "", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def _fmt_load(load):
    return "n/a" if not load else ", ".join(f"{x:.2f}" for x in load)


def _markdown(res, command):
    m = res["machine"]
    lines = [
        "# Map kernel throughput (Eq. (10))",
        "",
        f"Command: `{command}`{' (quick mode)' if res['quick'] else ''}",
        "",
        f"Machine: {m['cpu']}, {m['cpus']} CPUs, AVX2 {m['avx2']}, AVX-512 {m['avx512f']}; "
        f"hot loop vectorised with {m['vector_registers']} registers; numba {m['numba']}, "
        f"llvmlite {m['llvmlite']}, numpy {m['numpy']}, Python {m['python']}, threading "
        f"layer {m.get('threading_layer')}.",
        f"Load average (1, 5, 15 min) at start {_fmt_load(m['loadavg'])}, at end "
        f"{_fmt_load(m['loadavg_end'])} on {m['cpus']} CPUs: other processes shared the "
        "cores; each figure is the minimum of many short repeats (medians in the JSON).",
        "",
        "## Peers, L = 1024, float64, one thread",
        "",
        "| implementation of Eq. (10) | ns per site update (min) | median | x plain numpy |",
        "|---|---:|---:|---:|",
    ]
    for k, r in res["peers"].items():
        lines.append(f"| {k} | {r['ns_min']:.3f} | {r['ns_median']:.3f} | "
                     f"{r['ratio_to_numpy']:.1f} |")
    lines += ["", "## Throughput against L (one thread, one seed)", "",
              "| L | granlog ns/update | numpy ns/update | x numpy |", "|---:|---:|---:|---:|"]
    for r in res["l_curve"]:
        npy = f"{r['numpy_ns']:.2f}" if "numpy_ns" in r else ""
        rat = f"{r['ratio_to_numpy']:.1f}" if "ratio_to_numpy" in r else ""
        lines.append(f"| {r['L']} | {r['granlog_ns']:.3f} | {npy} | {rat} |")
    lines += ["", "## Seeds and threads (L = 1024, aggregate wall ns per site update)", "",
              "`advance` spreads blocks of seeds over a pool of Python threads (the default);"
              " `advance_prange` over numba's threading layer "
              f"({m.get('threading_layer')}).", "",
              "| seeds | advance, 1 thread | 2 threads | speed-up | advance_prange, 1 thread "
              "| 2 threads | speed-up |", "|---:|---:|---:|---:|---:|---:|---:|"]
    for r in res["threads"]:
        cells = [str(r["seeds"])]
        for suffix in ("", "_prange"):
            cells.append(f"{r['ns_1t' + suffix]:.3f}")
            cells.append(f"{r['ns_2t' + suffix]:.3f}" if "ns_2t" + suffix in r else "")
            sp = r.get("speedup" + suffix)
            cells.append(f"{sp:.2f}x" if sp is not None else "")
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "## Near-empty sites in the denormals (D = 0.5, gamma = 1, L = 1024, one "
              "thread)", "", "| implementation | ns per site update | denormal sites |",
              "|---|---:|---:|"]
    for k, r in res["denormals"].items():
        lines.append(f"| {k} | {r['ns_min']:.3f} | {r.get('denormal_sites', '')} |")
    c = res["compile"]
    lines += ["", "## Compile time (fresh subprocess, temporary NUMBA_CACHE_DIR)", "",
              "| | import granlog.kernels.map | first advance | first reduce_observables |"
              " first granlog.run | whole process |", "|---|---:|---:|---:|---:|---:|"]
    for label in ("cold", "cached"):
        x = c[label]
        run = f"{x['granlog_run_first_s']:.2f} s" if "granlog_run_first_s" in x else ""
        lines.append(f"| {label} | {x['import_s']:.2f} s | {x['advance_first_call_s']:.2f} s | "
                     f"{x['reduce_first_call_s']:.2f} s | {run} | {x['process_s']:.2f} s |")
    e = res["equality"]
    lines += ["", f"## Equality after {e['n_steps']:g} steps (L = {e['L']}, seeds {e['seeds']},"
              " gamma = D = 1)", "",
              "Largest relative difference per site (sites above 1e-3):", "",
              f"- granlog vs the plain formula with libm exp (scalar loop): "
              f"{e['granlog_vs_libm']:.2e}",
              f"- granlog vs the plain formula in NumPy: {e['granlog_vs_numpy']:.2e}",
              f"- NumPy vs libm, the plain formula against itself: {e['numpy_vs_libm']:.2e}",
              f"- largest absolute difference {e['max_abs_granlog_vs_libm']:.2e}; "
              f"H = sum z rho relative {e['H_rel_granlog_vs_libm']:.2e}"]
    ee = res["end_to_end"]
    lines += ["", f"## End to end: granlog.run, {ee['seeds']} seeds, L = {ee['L']}, "
              f"t_max = {ee['t_max']:g}, {ee['n_times']} output times, {ee['threads']} threads",
              "", f"- granlog.run: {ee['run_ns_per_update']:.3f} ns per site update (aggregate)",
              f"- the bare kernel on the same work: {ee['kernel_ns_per_update']:.3f} ns",
              ""]
    lines += _markdown_top_tracking(res["top_tracking"])
    if "schedule" in res:
        lines += _markdown_schedule(res["schedule"])
    lines += ["", "## Goals (issues 3 and 18)", ""]
    for k, v in res["goals"].items():
        lines.append(f"- {k}: {v['value']:.3g} (goal {v['goal']}) -> "
                     f"{'met' if v['met'] else 'NOT met'}")
    return "\n".join(lines) + "\n"


def _markdown_schedule(sc):
    r = sc["run"]
    lines = ["", "## A schedule of gamma and D (issue 15)", "",
             "The kernel switches the parameters at the breakpoints inside the compiled "
             "call (the steps of a segment run as one loop with that segment's constants). "
             "Interleaved in this process, one seed, one thread, L = 1024, the same state "
             f"before every call; the schedule has a breakpoint every {sc['every']} steps "
             "and gamma = D = 1 on every segment (the same arithmetic as the plain call: "
             "the difference is the cost of switching):", "",
             "| kernel | ns per site update (min) | median |", "|---|---:|---:|"]
    for k, row in sc["kernel"].items():
        lines.append(f"| {k} | {row['ns_min']:.3f} | {row['ns_median']:.3f} |")
    lines += ["", f"- with a schedule / plain, minimum over the repeats: "
              f"**{sc['kernel_ratio']:.3f}** (goal <= 1.05); median of the ratios of the "
              f"alternating pairs: {sc['kernel_pair_ratio']:.3f}",
              "", f"`granlog.run`, {r['seeds']} seeds, L = {r['L']}, t_max = {r['t_max']:g}, "
              f"{r['threads']} threads, plain and with {r['breakpoints']} breakpoints "
              "(gamma alternating between 1 and 0.95; runs alternating, best of the "
              "repeats):", "",
              "| | wall | CPU |", "|---|---:|---:|",
              f"| plain | {r['plain_s']:.3f} s | {r['plain_cpu_s']:.3f} s |",
              f"| schedule | {r['schedule_s']:.3f} s | {r['schedule_cpu_s']:.3f} s |",
              f"| ratio | {r['ratio']:.3f} | {r['cpu_ratio']:.3f} |",
              "", f"Load average after this section: {_fmt_load(sc['loadavg'])}."]
    return lines


def _markdown_top_tracking(tt):
    lines = ["## Updating only the occupied part of the column (issue 18)", "",
             "Occupied height (z of the top-most site not +0.0) and interface (top-most "
             "site above 1e-6) of the paper scenes (L = 1024, uniform [0, 1], D = 1, "
             "seeds 0-3), per seed:", "",
             "| state | t | occupied height | interface |", "|---|---|---|---|"]
    for r in tt["heights"]:
        t = r["t"] if isinstance(r["t"], int) else ", ".join(map(str, r["t"]))
        lines.append(f"| {r['at']} | {t} | {', '.join(map(str, r['occupied_height']))} | "
                     f"{', '.join(map(str, r['interface']))} |")
    lines += ["", "One step, one thread, one seed, interleaved (ns per site-step divides the "
              "time of a step by L = 1024; ns per site updated by the sites the kernel "
              "updates, the occupied height or L):", "",
              "| state, kernel | occupied height | ns per site-step (min) | median | "
              "sites updated | ns per site updated |", "|---|---:|---:|---:|---:|---:|"]
    for k, r in tt["steps"].items():
        lines.append(f"| {k} | {r['occupied_height']} | {r['ns_min']:.3f} | "
                     f"{r['ns_median']:.3f} | {r['sites_updated']} | "
                     f"{r['ns_per_site_updated']:.3f} |")
    lines += ["", f"- t = 1e5 paper state / column that stays full, per step: "
              f"**{tt['ratio_paper_to_full']:.3f}** (goal <= 1/1.7 = 0.588)",
              f"- t = 1e5 paper state, full column / occupied part: "
              f"x{tt['speedup_paper_state']:.2f}", "",
              "`granlog.run` of the shipped paper scenes, both ways in this process, "
              "alternating (best of the repeats, wall clock and the process's CPU time, "
              "which other processes on the machine disturb less; the full column is "
              "`TRACK_TOP = False`, the loop of granlog 0.1):", "",
              "| scene | seeds | t up to | threads | full column | occupied part only | "
              "speed-up | CPU full column | CPU occupied part | CPU speed-up |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in tt["scenes"]:
        lines.append(f"| {r['scene']} (gamma = {r['gamma']:g}, origin {r['origin']}) | "
                     f"{r['seeds']} | {r['t_end']:g} | {r['threads']} | "
                     f"{r['full_column_s']:.2f} s | {r['tracked_s']:.2f} s | "
                     f"x{r['speedup']:.2f} | {r['full_column_cpu_s']:.2f} s | "
                     f"{r['tracked_cpu_s']:.2f} s | x{r['cpu_speedup']:.2f} |")
    lines += ["", f"Load average after this section: {_fmt_load(tt['loadavg'])}."]
    return lines


def main(out_dir, quick=False):
    """Run the map throughput benchmark; write the .md, .json and .png into ``out_dir``.

    Returns the results as a dict with a one-line ``"summary"``.
    """

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    res = {"quick": bool(quick), "machine": machine_info()}
    res["machine"]["vector_registers"] = _vector_width()
    res["peers"] = _peers(quick)
    res["l_curve"] = _l_curve(quick)
    res["threads"], res["machine"]["threading_layer"] = _threads(quick)
    res["denormals"] = _denormal_states(quick)
    res["equality"] = _equality(quick)
    res["end_to_end"] = _end_to_end(quick)
    res["compile"] = _compile_times(quick)
    res["top_tracking"] = _top_tracking(quick)
    res["schedule"] = _schedule(quick)
    res["machine"]["loadavg_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None

    g = res["peers"]["granlog, exponential"]
    sp16 = next((r.get("speedup") for r in res["threads"] if r["seeds"] == 16), None)
    res["goals"] = {
        "ns per site update, one core, L = 1024": {
            "value": g["ns_min"], "goal": f"<= {GOALS['ns_per_update']}",
            "met": g["ns_min"] <= GOALS["ns_per_update"]},
        "x plain numpy at L = 1024": {
            "value": g["ratio_to_numpy"], "goal": f">= {GOALS['ratio_to_numpy']}",
            "met": g["ratio_to_numpy"] >= GOALS["ratio_to_numpy"]},
        f"relative difference after {res['equality']['n_steps']:g} steps": {
            "value": res["equality"]["granlog_vs_libm"], "goal": f"< {GOALS['rel_diff']}",
            "met": res["equality"]["granlog_vs_libm"] < GOALS["rel_diff"]},
    }
    if sp16 is not None:
        res["goals"]["two-thread speed-up, 16 seeds"] = {
            "value": sp16, "goal": f">= {GOALS['two_thread_speedup']}",
            "met": sp16 >= GOALS["two_thread_speedup"]}
    tt = res["top_tracking"]
    res["goals"]["step of the t = 1e5 paper state / step of a full column (issue 18)"] = {
        "value": tt["ratio_paper_to_full"], "goal": f"<= {GOALS['top_tracking_ratio']:.3f}",
        "met": tt["ratio_paper_to_full"] <= GOALS["top_tracking_ratio"]}
    if not quick:
        # CPU time: on a shared machine the wall clock of a 2-thread run mostly measures
        # when the scheduler gave it the cores (both columns of the table are kept)
        for r in tt["scenes"]:
            res["goals"][f"{r['scene']}: CPU time, full column / occupied part only "
                         "(issue 18)"] = {
                "value": r["cpu_speedup"], "goal": f">= {GOALS['paper_scene_speedup']}",
                "met": r["cpu_speedup"] >= GOALS["paper_scene_speedup"]}
    res["goals"]["kernel with a schedule / plain kernel (issue 15)"] = {
        "value": res["schedule"]["kernel_ratio"], "goal": "<= 1.05",
        "met": res["schedule"]["kernel_ratio"] <= 1.05}
    res["goals"]["granlog.run with a schedule / plain, CPU time (issue 15)"] = {
        "value": res["schedule"]["run"]["cpu_ratio"], "goal": "<= 1.05",
        "met": res["schedule"]["run"]["cpu_ratio"] <= 1.05}
    lc = [r["granlog_ns"] for r in res["l_curve"]]
    comp = res["compile"]
    threads = f"2 threads x{sp16:.2f} at 16 seeds" if sp16 is not None else "1 thread only"
    load = res["machine"]["loadavg"]
    res["summary"] = (
        f"{g['ns_min']:.2f} ns/site update on one core at L = 1024 "
        f"({g['ratio_to_numpy']:.0f}x plain numpy); L = {res['l_curve'][0]['L']}.."
        f"{res['l_curve'][-1]['L']}: {min(lc):.2f}-{max(lc):.2f} ns; {threads}; "
        f"rel. diff {res['equality']['granlog_vs_libm']:.1e} after "
        f"{res['equality']['n_steps']:g} steps; t = 1e5 paper state "
        f"{tt['ratio_paper_to_full']:.2f} of a full column per step, paper scenes "
        + ", ".join(f"x{r['cpu_speedup']:.2f}" for r in tt["scenes"]) + " (CPU time)"
        + f"; schedule x{res['schedule']['kernel_ratio']:.3f} of plain (kernel), "
        f"x{res['schedule']['run']['cpu_ratio']:.3f} (run, CPU)"
        + "; first call "
        f"{comp['cold']['advance_first_call_s']:.1f} s"
        f" cold, {comp['cached']['advance_first_call_s']:.2f} s cached"
        + (f"; load average {load[0]:.1f}" if load else "")
    )
    res["seconds"] = time.perf_counter() - t_start
    command = "granlog bench " + ("--quick " if quick else "") + f"--only map -o {out.parent}"
    write_text(out / "map_throughput.json", json.dumps(res, indent=2))
    write_text(out / "map_throughput.md", _markdown(res, command))
    _plot(res, out / "map_throughput.png")
    return res
