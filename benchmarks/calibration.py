"""Calibration: the cost of fitting gamma and D of the lattice model to a measured curve.

The "measured" curve is granlog's own: the mean density over the seeds of a run of the
ode solver (Eq. (9)) at gamma = 1.3, D = 0.7 (L = 256, 2 seeds, from the random start), at 40
log-spaced times from 1 to 1e6, plus Gaussian noise of sigma = 1e-4. It is calibrated
with ``granlog.calibrate(..., vary=("gamma", "D"), solver="ode")`` from the scene's
gamma = 1, D = 1 (goal: under 30 s on 2 cores). Recorded: wall time, model evaluations,
time per evaluation (solver time / evaluations), the recovered values +- stderr, and the
time of one evaluation before the timing (the compiled kernels load there, from numba's
cache or by compiling). Quick: L = 64, t to 1e5. (With origin = "gap" the model is
discontinuous where the gap origin jumps to another transient: see docs/calibration.md.)

The machine is shared: the load average is recorded at the start and the end.
``granlog bench --only calibration [--quick] -o bench-out``; writes ``calibration.md``,
``calibration.json`` and ``calibration.png`` into ``bench-out/calibration``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from granlog.outputs import save_figure

from ._report import conditions, load, record, write_results

__all__ = ["main", "setting", "GOAL_SECONDS"]

#: Wall-time goal of the full benchmark's calibration (2 cores).
GOAL_SECONDS = 30.0
#: The truth and the noise of the synthetic curve.
TRUTH = {"gamma": 1.3, "D": 0.7}
NOISE = 1e-4
#: (L, seeds, t_max, points) full and quick
SIZES = {"full": (256, 2, 1e6, 40), "quick": (64, 2, 1e5, 30)}


def setting(quick: bool = False) -> tuple[Any, Any]:
    """``(scene, data)``: the template scene (gamma = 1, D = 1) and the noisy curve."""
    import xarray as xr

    import granlog

    L, seeds, t_max, n = SIZES["quick" if quick else "full"]
    scene = granlog.Scene(L=L, gamma=1.0, D=1.0, seeds=seeds, t_max=t_max, solver="ode")
    times = np.geomspace(1.0, t_max, n)
    run = granlog.run(scene.replace(times=list(times), **TRUTH), progress=False)
    y = run["density"].mean("seed").values
    y = y + NOISE * np.random.default_rng(2024).normal(size=y.shape)
    return scene, xr.DataArray(y, dims="time", coords={"time": times}, name="density")


def _plot(cal: Any, path: Path) -> None:
    from granlog.plotting import figure

    fig = figure(figsize=(6.0, 4.6))
    ax, rax = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    t = cal["time"].values
    ax.errorbar(t, cal["data"].values, yerr=cal["sigma"].values, fmt="o", ms=3, mfc="none",
                color="k", lw=0.6, label=f"ode run, gamma = {TRUTH['gamma']}, D = {TRUTH['D']}"
                                        f", + noise {NOISE:g}")
    ax.plot(t, cal["best_fit"].values, "-", color="C3", label="calibrated: " + ", ".join(
        f"{p} = {v:.4f}" for p, v in zip(cal["param"].values, cal["value"].values,
                                         strict=True)))
    rax.plot(t, cal["residual"].values / cal["sigma"].values, "o", ms=2.5, color="C3")
    rax.axhline(0, color="0.5", lw=0.5)
    ax.set_xscale("log")
    ax.set_ylabel("density")
    rax.set_xlabel("t")
    rax.set_ylabel("residual / sigma")
    ax.legend(fontsize=7)
    ax.set_title(f"calibration: {cal.attrs['evaluations']} evaluations, "
                 f"{cal.attrs['wall_seconds']:.1f} s", fontsize=10)
    save_figure(fig, path, dpi=110)


def main(out_dir: str | Path, quick: bool = False) -> dict[str, Any]:
    """Run the calibration and write calibration.md/json/png into ``out_dir``."""
    import granlog
    from granlog.calibration.curve import ModelCurve

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    load_start = load()
    scene, data = setting(quick)
    # one evaluation first: the compiled kernels load (cache or compile) outside the timing
    t0 = time.perf_counter()
    fixed = {"gamma": 1.0, "D": 1.0, "low": 0.0, "high": 1.0, "meanfield_prefactor": 1.0,
             "density_scale": 1.0, "time_scale": 1.0}
    ModelCurve(scene, data["time"].values, fixed).evaluate()
    warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    cal = granlog.calibrate(data, scene, vary=("gamma", "D"), sigma=NOISE, solver="ode",
                            progress=False)
    wall = time.perf_counter() - t0
    L, seeds, t_max, n = SIZES["quick" if quick else "full"]
    values = {str(p): (float(v), float(e)) for p, v, e in zip(
        cal["param"].values, cal["value"].values, cal["stderr"].values, strict=True)}
    res: dict[str, Any] = {
        "machine": record(load_start),
        "setting": {"L": L, "seeds": seeds, "t_max": t_max, "points": n, "truth": TRUTH,
                    "noise": NOISE, "solver": cal.attrs["solver"],
                    "rtol": cal.attrs["solver_rtol"], "atol": cal.attrs["solver_atol"]},
        "wall_seconds": wall,
        "first_evaluation_seconds": warm,
        "evaluations": int(cal.attrs["evaluations"]),
        "nfev": int(cal["nfev"]),
        "seconds_per_evaluation": float(cal.attrs["seconds_per_evaluation"]),
        "solver_fraction": float(cal.attrs["solver_seconds"]) / wall,
        "success": bool(cal["success"]),
        "message": str(cal["message"].item()),
        "values": values,
        "goal_seconds": GOAL_SECONDS,
        "quick": quick,
    }
    rows = [f"| {p} | {TRUTH[p]} | {v:.5f} | {e:.2g} | {(v - TRUTH[p]) / e:+.2f} |"
            for p, (v, e) in values.items()]
    lines = [
        "# Calibration",
        "",
        f"`granlog.calibrate` of gamma and D to a {n}-point curve (ode run at gamma = "
        f"{TRUTH['gamma']}, D = {TRUTH['D']}, L = {L}, {seeds} seeds, origin = \"start\", t = "
        f"1 .. {t_max:g}, noise sigma = {NOISE:g}), solver `{res['setting']['solver']}` "
        f"(rtol {res['setting']['rtol']}), from gamma = 1, D = 1. Load "
        f"{load_start[0]:.2f} -> {res['machine']['load_end'][0]:.2f} on "
        f"{res['machine']['cores']} cores.",
        "",
        "| what | value |",
        "|---|---|",
        f"| wall time of the calibration | **{wall:.1f} s** (goal < {GOAL_SECONDS:g} s) |",
        f"| model evaluations | {res['evaluations']} (lmfit nfev {res['nfev']}) |",
        f"| time per evaluation | {res['seconds_per_evaluation']:.3f} s |",
        f"| share of the wall time in the solver | {res['solver_fraction']:.0%} |",
        f"| first evaluation (kernels loaded) | {warm:.1f} s |",
        f"| success | {res['success']} ({res['message']}) |",
        "",
        "| param | truth | value | stderr | (value - truth) / stderr |",
        "|---|---|---|---|---|",
        *rows,
        "",
        "Command: `granlog bench --only calibration -o bench-out`",
    ]
    write_results(out, "calibration", res, "\n".join(lines) + "\n",
                  lambda png: _plot(cal, png), default=str)
    res["summary"] = (f"calibrate gamma, D ({n} points, L = {L}, ode): {wall:.1f} s (goal < "
                      f"{GOAL_SECONDS:g} s), {res['evaluations']} evaluations, "
                      f"{res['seconds_per_evaluation']:.3f} s each; "
                      + conditions(res["machine"]))
    return res


if __name__ == "__main__":  # pragma: no cover
    print(main(sys.argv[1] if len(sys.argv) > 1 else "bench-out/calibration",
               quick="--quick" in sys.argv)["summary"])
