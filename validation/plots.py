"""PNG figures of the report (matplotlib, Agg backend, imported inside the functions)."""

from __future__ import annotations

import numpy as np

from granlog.outputs import save_figure

__all__ = ["draw_all"]

_STYLE = {
    "Eq. (9) (suite)": dict(color="k", lw=2.2),
    "granlog ode": dict(color="tab:orange", ls="--"),
    "granlog map": dict(color="tab:blue", ls=":"),
    "map twin (suite)": dict(color="tab:cyan", ls="-.", lw=0.8),
    "FiPy dz=1": dict(color="tab:red", lw=1.5),
    "mean field k=1 (suite)": dict(color="tab:green"),
    "mean field k=2 (suite)": dict(color="tab:olive"),
    "Eq. (30) (suite)": dict(color="tab:purple"),
    "Eq. (30), k=2 (suite)": dict(color="tab:pink"),
    "Eq. (28) (suite)": dict(color="tab:brown"),
}


def _plt():
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def _save(fig, outdir, name):
    fig.tight_layout()
    save_figure(fig, outdir / name, dpi=110)  # atomically (granlog's output policy)
    _plt().close(fig)
    return name


def _lattice_curves(sec):
    names = list(_STYLE)
    out = [(n, sec.curves[n]) for n in names if n in sec.curves]
    fipy = sec.extra.get("fipy_curve")
    if fipy is not None:
        out.insert(4, ("FiPy dz=1", fipy))
    return out


def fig_fipy(sec, outdir):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    times_o = sec.extra["times_o"]
    for j, law in enumerate(sec.extra["laws"]):
        ref = sec.extra["refs"][law].density[: times_o.size]
        for f, ls in ((1, "-"), (2, "--"), (4, ":")):
            if f not in sec.extra["runs"]:
                continue
            d = np.abs(sec.extra["runs"][f][j] - ref)
            axes[0].loglog(times_o[1:], np.maximum(d[1:], 1e-16), ls=ls,
                           label=f"{law}, {f} dt" if f > 1 else f"{law}, default dt")
    axes[0].set(xlabel="t", ylabel="|rho_bar FiPy - rho_bar Eq. (9)|",
                title=f"order in dt (L = {sec.extra['order_L']})")
    axes[0].legend(fontsize=7)
    for name, c in sec.curves.items():
        if not name.startswith("fipy dz=1") or name.endswith("dt"):
            continue
        ref = sec.curves[name.replace("fipy dz=1", "reference")]
        m = c.time > 0
        d = np.abs(c.density - ref.density)[m]
        axes[1].loglog(c.time[m], np.maximum(d, 1e-16), label=name)
    axes[1].axhline(1e-4, color="grey", lw=0.5)
    axes[1].set(xlabel="t", ylabel="|rho_bar FiPy - rho_bar Eq. (9)|",
                title="default step control, every scene (grey: 1e-4)")
    axes[1].legend(fontsize=7)
    return _save(fig, outdir, "fipy_dz1.png")


def fig_density(sec, outdir):
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(9, 8), sharex=True)
    ref = sec.curves["Eq. (9) (suite)"]
    for name, c in _lattice_curves(sec):
        m = c.time > 0
        axes[0].semilogx(c.time[m], c.density[m], label=name, **_STYLE.get(name, {}))
        if c is ref:
            continue
        _, ia, ib = np.intersect1d(c.time, ref.time, return_indices=True)
        m2 = ref.time[ib] > 0
        d = np.abs(c.density[ia] - ref.density[ib])[m2]
        axes[1].loglog(ref.time[ib][m2], np.maximum(d, 1e-17), label=name,
                       **_STYLE.get(name, {}))
    t0 = sec.extra["t0"]
    for ax in axes:
        ax.axvline(t0, color="grey", lw=0.5)
    axes[0].set(ylabel="density B^2/(2H)", title=f"lattice scene (grey: gap origin t0 = {t0:g})")
    axes[0].legend(fontsize=7, ncol=2)
    axes[1].set(xlabel="t", ylabel="|density - Eq. (9)|")
    return _save(fig, outdir, "density.png")


def fig_interface(sec, outdir):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4))
    for name, c in _lattice_curves(sec):
        if c.interface is None:
            continue
        m = c.time > 0
        ax.step(c.time[m], c.interface[m], where="post", label=name, **_STYLE.get(name, {}))
    ax.set(xscale="log", xlabel="t", ylabel="interface b(t)")
    ax.legend(fontsize=7)
    return _save(fig, outdir, "interface.png")


def fig_profiles(sec, outdir):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 5))
    ref = sec.curves["Eq. (9) (suite)"]
    z = np.arange(1, ref.rho.shape[1] + 1)
    for t in sec.extra["prof_times"]:
        k = int(np.nonzero(ref.time == t)[0][0])
        line, = ax.plot(z, ref.rho[k], lw=2, label=f"Eq. (9), t = {t:g}")
        for name, mk in (("granlog ode", "o"), ("granlog map", "x")):
            c = sec.curves.get(name)
            if c is None or c.rho is None:
                continue
            kc = np.nonzero(c.time == t)[0]
            if kc.size:
                ax.plot(z[::4], c.rho[kc[0]][::4], mk, ms=3, color=line.get_color(),
                        label=f"{name}, t = {t:g}")
    fp = sec.extra.get("fipy_curve")
    if fp is not None and fp.rho is not None:
        ax.plot(z, fp.rho[-1], "r--", label=f"FiPy dz=1, t = {fp.time[-1]:g}")
        ax.plot(z, sec.extra["fipy_ref_last"], "k:", label=f"Eq. (9), t = {fp.time[-1]:g}")
    ax.set(xscale="log", xlabel="z", ylabel="rho(z)", title="profiles")
    ax.legend(fontsize=6, ncol=2)
    return _save(fig, outdir, "profiles.png")


def fig_meanfield(sec, outdir):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ref = sec.curves["Eq. (9) (suite)"]
    keff = sec.extra.get("keff")
    m = (ref.time > sec.extra["t0"]) & np.isfinite(keff)
    axes[0].semilogx(ref.time[m], keff[m], "k-", label="lattice k_eff(t)")
    for k in (1, 2):
        axes[0].axhline(k, ls="--", color="tab:green" if k == 1 else "tab:olive",
                        label=f"k = {k}")
    axes[0].set(xlabel="t", ylabel="k_eff", title="prefactor the lattice needs in Eq. (23)")
    axes[0].legend(fontsize=7)
    al = sec.extra.get("asym_long")
    if al is not None:
        axes[1].loglog(al["t"], np.abs(al["eq30"] - al["meanfield"]), label="|Eq. (30) - mf|")
        axes[1].loglog(al["t"], np.abs(al["eq28"] - al["meanfield"]), label="|Eq. (28) - mf|")
        axes[1].axhline(1e-3, color="grey", lw=0.5)
        axes[1].set(xlabel="t - t0", ylabel="|difference| in a",
                    title="asymptotics against the k = 1 mean field")
        axes[1].legend(fontsize=7)
    return _save(fig, outdir, "meanfield.png")


def fig_continuum(sec, outdir):
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    times = sec.extra["times"]
    m = times > 0
    for dz in sec.extra["dzs"]:
        c = sec.curves[f"reference dz={dz:g}"]
        axes[0].semilogx(times[m], c.density[m], label=f"dz = {dz:g}")
    rd = sec.extra["richardson"]
    axes[0].semilogx(times[m], rd["estimate_p1"][m], "k--", label="Richardson (p = 1)")
    axes[0].set(xlabel="t", ylabel="density (cell centres)", title="grid sequence")
    axes[0].legend(fontsize=7)
    d = np.abs(rd["diffs"])
    h = np.array(sec.extra["dzs"][1:])
    for t in [x for x in times if x > 0 and np.isclose(np.log10(x) % 1, 0)]:
        k = int(np.nonzero(times == t)[0][0])
        axes[1].loglog(h, np.maximum(d[:, k], 1e-17), "o-", label=f"t = {t:g}")
    axes[1].loglog(h, h * d[0, -1] / h[0], "k:", label="slope 1")
    axes[1].set(xlabel="dz (finer grid of the pair)", ylabel="|q(dz) - q(2 dz)|",
                title="successive differences of density")
    axes[1].legend(fontsize=7)
    for dz in sec.extra["dzs"]:
        c = sec.curves[f"reference dz={dz:g}"]
        r = c.rho[-1]
        zc = (np.arange(1, r.size) + 0.0) * dz
        occ = (r[1:] > 1e-6) & (r[:-1] > 1e-6)
        ratio = np.where(occ, r[1:] / (1.0 - r[:-1]), np.nan)
        axes[2].semilogy(zc, ratio, lw=0.8, label=f"dz = {dz:g}")
    axes[2].axhline(1.0, color="k", lw=0.5)
    axes[2].set(xlabel="z", ylabel="rho_up / (gamma (1 - rho_down))",
                title=f"non-monotone where > 1 (t = {times[-1]:g})")
    axes[2].legend(fontsize=7)
    return _save(fig, outdir, "continuum.png")


def draw_all(sections, outdir):
    """Draw every figure; attach (filename, caption) to the sections."""
    by_key = {s.key: s for s in sections}
    if "fipy" in by_key and "runs" in by_key["fipy"].extra:
        s = by_key["fipy"]
        s.figures.append((fig_fipy(s, outdir), "FiPy dz = 1: error against Eq. (9) with the "
                          "default steps and the steps merged by 2 and 4; densities."))
    if "lattice" in by_key:
        s = by_key["lattice"]
        s.figures.append((fig_density(s, outdir), "density(t) of every level and its "
                          "distance to Eq. (9)."))
        s.figures.append((fig_interface(s, outdir), "interface b(t)."))
        s.figures.append((fig_profiles(s, outdir), "profile shape rho(z)."))
        s.figures.append((fig_meanfield(s, outdir), "left: prefactor k_eff(t) that Eq. (23) "
                          "would need to follow the lattice; right: Eqs. (28) and (30) "
                          "against the k = 1 mean field they approximate."))
    if "continuum" in by_key:
        s = by_key["continuum"]
        s.figures.append((fig_continuum(s, outdir), "continuum limit: density on each "
                          "grid, successive differences against dz, and where the flux is "
                          "not monotone."))
