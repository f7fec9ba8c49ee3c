"""Write the suite's results: ``report.md``, PNG figures and ``curves.nc`` (netCDF4)."""

from __future__ import annotations

import platform
import time as _time
from pathlib import Path

import numpy as np

from granlog.outputs import atomic_write, check_folder, write_text

__all__ = ["write_report", "write_netcdf", "markdown"]


def _md_table(t):
    lines = [f"**{t.title}**", ""]
    lines.append("| " + " | ".join(str(h) for h in t.headers) + " |")
    lines.append("|" + "---|" * len(t.headers))
    for r in t.rows:
        cells = [str(x).replace("|", "/") for x in r]
        cells += [""] * (len(t.headers) - len(cells))
        lines.append("| " + " | ".join(cells) + " |")
    if t.note:
        lines += ["", t.note]
    return "\n".join(lines) + "\n"


def markdown(cfg, sections, *, elapsed, passed):
    """The report as Markdown text."""
    import scipy  # noqa: PLC0415

    try:
        import fipy  # noqa: PLC0415

        fipy_version = fipy.__version__
    except ImportError:  # pragma: no cover
        fipy_version = "not installed"
    try:
        import granlog  # noqa: PLC0415

        granlog_version = getattr(granlog, "__version__", "?")
    except ImportError:  # pragma: no cover
        granlog_version = "not importable"
    out = [f"# granlog validation report ({cfg.name})", ""]
    out.append(f"**Result: {'PASSED' if passed else 'FAILED'}** — run time {elapsed:.0f} s "
               f"on {platform.node()} ({_time.strftime('%Y-%m-%d %H:%M:%S')}); "
               f"granlog {granlog_version}, FiPy {fipy_version} (SciPy solver suite), "
               f"SciPy {scipy.__version__}, Python {platform.python_version()}.")
    out.append("")
    out.append(f"Scene: gamma = {cfg.gamma:g}, D = {cfg.D:g}, {cfg.law} mobility, initial "
               f"densities `numpy.random.default_rng({cfg.seed}).uniform({cfg.low:g}, "
               f"{cfg.high:g}, L)`. Settings: `{cfg.as_dict()}`.")
    out.append("")
    out.append("## Asserted agreements")
    out.append("")
    out.append("| check | measured | tolerance | passed | where |")
    out.append("|---|---|---|---|---|")
    for s in sections:
        for c in s.checks:
            v = "n/a" if not np.isfinite(c.value) else f"{c.value:.3g}"
            out.append(f"| {c.name} | {v} | {c.tolerance} | "
                       f"{'yes' if c.passed else '**NO**'} | {c.note} |")
    out.append("")
    answers = [p for s in sections for p in s.text]
    if answers:
        out.append("## Answers")
        out.append("")
        for p in answers:
            out += [p, ""]
    for s in sections:
        out.append(f"## {s.title}")
        out.append("")
        if s.seconds:
            out += [f"(study run time {s.seconds:.1f} s)", ""]
        for t in s.tables:
            out.append(_md_table(t))
        for fname, caption in s.figures:
            out += [f"![{caption}]({fname})", "", f"*{caption}*", ""]
    out.append("## Files")
    out.append("")
    out.append("`curves.nc` (netCDF4) holds every compared curve: one group per study "
               "(`fipy`, `lattice`, `continuum`) with variables "
               "`density(curve, time)`, `interface(curve, time)`, `gap(curve, time)`, "
               "`mass(curve, time)` (NaN where a curve has no value), profiles where kept, "
               "and the groups `asymptotic_long` (mean field against Eqs. (28)/(30) to t = 1e15) "
               "and `keff` (the prefactor k_eff(t) of the lattice).")
    return "\n".join(out) + "\n"


def _group_dataset(sec):
    import xarray as xr  # noqa: PLC0415

    curves = {k: c for k, c in sec.curves.items() if c is not None}
    if not curves:
        return None
    times = np.unique(np.concatenate([c.time for c in curves.values()]))
    names = list(curves)
    data = {}
    for var in ("density", "interface", "gap", "mass"):
        arr = np.full((len(names), times.size), np.nan)
        for i, n in enumerate(names):
            v = getattr(curves[n], var)
            if v is None:
                continue
            idx = np.searchsorted(times, curves[n].time)
            arr[i, idx] = np.asarray(v, dtype=np.float64)
        data[var] = (("curve", "time"), arr)
    ds = xr.Dataset(data, coords={"curve": np.array(names, dtype=object), "time": times})
    ds["density"].attrs.update(long_name="average density B^2/(2H)", units="1")
    ds["interface"].attrs.update(long_name="interface height (top of the top-most "
                                 "occupied cell)", units="site")
    ds["mass"].attrs.update(long_name="mass B", units="site")
    ds["gap"].attrs.update(long_name="density jump at the interface", units="1")
    ds["convention"] = ("curve", np.array([curves[n].convention for n in names], dtype=object))
    ds["dz"] = ("curve", np.array([curves[n].dz for n in names]))
    # profiles: one variable per curve that kept them (grids differ in size)
    for i, n in enumerate(names):
        c = curves[n]
        if c.rho is None:
            continue
        key = f"rho_{i}"
        zname = f"z_{i}"
        ds[key] = ((f"time_{i}", zname), c.rho)
        ds = ds.assign_coords({f"time_{i}": c.time,
                               zname: (np.arange(1, c.rho.shape[1] + 1) - 0.5) * c.dz})
        ds[key].attrs.update(long_name=f"rho(z) of {n}", units="1", curve=n)
    ds.attrs.update(study=sec.title)
    return ds


def write_netcdf(sections, path):
    """Write every section's curves to ``path`` (one netCDF4 group per section).

    The file is written atomically (granlog's output policy): all groups go to a
    temporary file in the same folder, which is then renamed.
    """
    atomic_write(path, lambda tmp: _write_groups(sections, tmp), what="curves")
    return Path(path)


def _write_groups(sections, path):
    import xarray as xr  # noqa: PLC0415

    path = Path(path)
    mode = "w"
    for s in sections:
        ds = _group_dataset(s)
        if ds is None:
            continue
        ds.to_netcdf(path, mode=mode, group=s.key, engine="netcdf4")
        mode = "a"
        al = s.extra.get("asym_long") if s.key == "lattice" else None
        if al is not None:
            xr.Dataset({k: ("t", v) for k, v in al.items() if k != "t"},
                       coords={"t": al["t"]},
                       attrs={"note": "bulk density a(t - t0): mean field k = 1 and Eqs. "
                                      "(28)/(30) from the same a0"}).to_netcdf(
                path, mode="a", group="asymptotic_long", engine="netcdf4")
            if "keff" in s.extra:
                ref = s.curves["Eq. (9) (suite)"]
                xr.Dataset({"k_eff": ("time", s.extra["keff"])},
                           coords={"time": ref.time}).to_netcdf(
                    path, mode="a", group="keff", engine="netcdf4")


def write_report(cfg, sections, outdir, *, elapsed, passed, plots=True):
    """Figures (optional), ``curves.nc`` and ``report.md`` in ``outdir``."""
    outdir = check_folder(outdir)
    lat = next((s for s in sections if s.key == "lattice"), None)
    fip = next((s for s in sections if s.key == "fipy"), None)
    if lat is not None and fip is not None:
        from .study_fipy import fipy_name, ref_name  # noqa: PLC0415

        name = fipy_name(cfg.L, cfg.law)
        if name in fip.curves:
            lat.extra["fipy_curve"] = fip.curves[name]
            lat.extra["fipy_ref_last"] = fip.curves[ref_name(cfg.L, cfg.law)].rho[-1]
    if plots:
        from .plots import draw_all  # noqa: PLC0415

        draw_all(sections, outdir)
    write_netcdf(sections, outdir / "curves.nc")
    text = markdown(cfg, sections, elapsed=elapsed, passed=passed)
    write_text(outdir / "report.md", text, what="report")
    return outdir / "report.md"
