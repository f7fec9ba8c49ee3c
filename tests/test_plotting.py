"""granlog.plotting: the fixed-layout helpers and the tick labels of the log axes."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from granlog.plotting import _power_label, _symlog_y, figure, margins  # noqa: E402


@pytest.mark.parametrize("v, text", [(1e-4, "10⁻⁴"), (-1e-3, "−10⁻³"), (0.0, "0"),
                                     (2e5, "2×10⁵"), (1e6, "10⁶"), (5e-7, "5×10⁻⁷"),
                                     (1.0, "10⁰")])
def test_power_labels_are_plain_text(v, text):
    assert _power_label(v) == text


def test_margins_are_inches_whatever_the_figure_size():
    for w, h in ((4.0, 3.0), (15.0, 6.4)):
        fig = figure(figsize=(w, h), layout=None)
        fig.subplots(2, 3)
        margins(fig, left=0.7, right=0.2, bottom=0.5, top=0.4, wspace=0.5, hspace=0.3)
        sp = fig.subplotpars
        assert sp.left * w == pytest.approx(0.7) and (1 - sp.right) * w == pytest.approx(0.2)
        assert sp.bottom * h == pytest.approx(0.5) and (1 - sp.top) * h == pytest.approx(0.4)
        # matplotlib's wspace is a fraction of the mean panel width
        panel = (w - 0.9 - 2 * 0.5) / 3
        assert sp.wspace * panel == pytest.approx(0.5)


def test_symlog_ticks_cover_the_data_outside_the_linear_part():
    fig = figure(figsize=(3.0, 3.0), layout=None)
    ax = fig.subplots()
    _symlog_y(ax, 2e-7, np.array([3e-7, -4e-4, 2e-3]))
    ticks = np.array(ax.yaxis.get_major_locator()())
    assert 0.0 in ticks and ticks.max() == pytest.approx(1e-3)
    pos = ticks[ticks > 0]
    assert pos.min() >= 2e-7 and len(pos) <= 3  # at most three decades a side, none inside
    np.testing.assert_allclose(np.sort(-ticks[ticks < 0]), pos)


# --------------------------------------------------------------------------- plot_compare
# the laws written here from their formulas, independently of granlog.fit.laws
def _law_numpy(law, t, p):
    if law == "knight":  # Eq. (1)
        return p["rho_inf"] - p["delta_rho_inf"] / (1.0 + p["G"] * np.log(1.0 + t / p["tau"]))
    if law == "two_exp":
        return p["rho_inf"] - p["A1"] * np.exp(-t / p["tau1"]) - p["A2"] * np.exp(-t / p["tau2"])
    if law == "power":
        return p["rho_inf"] - p["A"] * (1.0 + t / p["tau"]) ** (-p["p"])
    if law == "stretched":
        return p["rho_inf"] - p["A"] * np.exp(-((t / p["tau"]) ** p["beta"]))
    if law == "asymptotic":  # Eq. (30)
        ln_d = np.log(p["d"])
        return 1.0 - (1.0 / (p["gamma"] * ln_d)) / (1.0 + np.log(1.0 + p["c"] * t / p["d"]) / ln_d)
    raise AssertionError(law)


_PARAMS = {
    "knight": {"rho_inf": 0.99, "delta_rho_inf": 0.15, "G": 0.23, "tau": 790.0},
    "two_exp": {"rho_inf": 0.93, "A1": 0.05, "tau1": 300.0, "A2": 0.04, "tau2": 2e4},
    "power": {"rho_inf": 0.95, "A": 0.11, "tau": 400.0, "p": 0.3},
    "stretched": {"rho_inf": 0.94, "A": 0.1, "tau": 2e3, "beta": 0.4},
    "asymptotic": {"c": 0.05, "d": 120.0, "gamma": 1.0},
    "implicit": {"c": 0.05, "d": 120.0, "gamma": 1.0},
}


def _compare_result(t, flagged, broken):
    """A compare_laws-shaped result: 2 windows x 6 laws x 3 seeds, parameters varied per
    (window, seed); ``flagged``: (law, window, seed) with success False; ``broken``:
    (law, window, seed) whose parameters give no finite curve."""
    import xarray as xr

    laws, seeds, windows = list(_PARAMS), [0, 1, 2], [(1e2, 1e6), (1e4, 1e6)]
    params = sorted({p for v in _PARAMS.values() for p in v})
    end = np.full((len(windows), len(laws), len(seeds), len(params)), np.nan)
    for w in range(len(windows)):
        for j, law in enumerate(laws):
            for s in seeds:
                for p, v in _PARAMS[law].items():
                    end[w, j, s, params.index(p)] = v * (1.0 + 0.01 * s - 0.02 * w) \
                        if p != "gamma" else v
    ok = np.ones(end.shape[:3], bool)
    for law, w, s in flagged:
        ok[w, laws.index(law), s] = False
    for law, w, s in broken:
        end[w, laws.index(law), s, params.index("c" if law in ("asymptotic", "implicit")
                                               else "rho_inf")] = np.nan
    rng = np.random.default_rng(1)
    res = xr.Dataset(
        {"endpoint": (("window", "law", "seed", "param"), end),
         "success": (("window", "law", "seed"), ok),
         "rms": (("window", "law", "seed"), rng.uniform(1e-6, 1e-4, ok.shape)),
         "has_param": (("law", "param"),
                       np.array([[p in _PARAMS[law] for p in params] for law in laws]))},
        coords={"window": [0, 1], "law": laws, "seed": seeds, "param": params,
                "window_label": ("window", ["last 4 decades", "last 2 decades"]),
                "window_t_min": ("window", [w[0] for w in windows]),
                "window_t_max": ("window", [w[1] for w in windows])},
        attrs={"source_L": 64, "source_gamma": 1.0, "source_D": 1.0})
    y = np.stack([_law_numpy("knight", t, _PARAMS["knight"]) + 1e-4 * np.sin(t + s)
                  for s in seeds])
    ds = xr.Dataset({"density": (("seed", "time"), y)}, coords={"seed": seeds, "time": t})
    return res, ds, laws, params


def _style(collection):
    """'-' or '--' from a collection's (offset, dashes) line style."""
    (_, dashes), = collection.get_linestyle()
    return "-" if dashes is None else "--"


def test_plot_compare_draws_every_finite_fit_once_and_dashes_the_flagged():
    pytest.importorskip("lmfit")
    from matplotlib.collections import LineCollection
    from matplotlib.colors import to_rgba

    import granlog.fit.laws  # noqa: F401  registers the rival laws
    from granlog.plotting import LAW_STYLE, plot_compare

    t = np.concatenate(([0.0], np.geomspace(1.0, 1e6, 37)))
    flagged = {("knight", 0, 1), ("power", 1, 0), ("power", 1, 1), ("power", 1, 2),
               ("implicit", 0, 0)}
    broken = {("stretched", 1, 2), ("asymptotic", 0, 0)}
    res, ds, laws, params = _compare_result(t, flagged, broken)
    fig = plot_compare(res, ds)
    tops, bots = fig.axes[:2], fig.axes[2:]
    y = ds["density"].values
    for w, (top, bot) in enumerate(zip(tops, bots, strict=True)):
        keep = (t >= res["window_t_min"].values[w]) & (t <= res["window_t_max"].values[w]) \
            & (t > 0)
        tw = t[keep]
        drawn = [(c, seg) for c in bot.collections if isinstance(c, LineCollection)
                 for seg in c.get_segments()]
        expected, all_res = 0, []
        for j, law in enumerate(laws):
            color = to_rgba(LAW_STYLE[law][0])
            mine = [(c, seg) for c, seg in drawn if np.allclose(c.get_edgecolor()[0], color)]
            n = 0
            for s in range(3):
                p = {q: res["endpoint"].values[w, j, s, params.index(q)] for q in _PARAMS[law]}
                if (law, w, s) in broken:
                    continue
                n += 1
                ok = (law, w, s) not in flagged
                if law == "implicit":  # Eq. (28) itself: rho = data - residual solves it
                    match = [(c, seg) for c, seg in mine
                             if np.allclose(seg[:, 0], tw)
                             and np.allclose(p["gamma"] * (1 - (y[s, keep] - seg[:, 1])) ** 2
                                             * np.exp(1 / (p["gamma"] * (1 - (y[s, keep]
                                                                            - seg[:, 1])))),
                                             p["c"] * tw + p["d"], rtol=1e-8)]
                else:
                    r = y[s, keep] - _law_numpy(law, tw, p)
                    match = [(c, seg) for c, seg in mine if np.allclose(seg[:, 0], tw)
                             and np.allclose(seg[:, 1], r, rtol=1e-9, atol=1e-15)]
                assert len(match) == 1, (law, w, s)
                assert _style(match[0][0]) == ("-" if ok else "--"), (law, w, s)
                all_res.append(match[0][1][:, 1])
                if s == 0:  # the top panel: seed 0's fit over the data, dashed if flagged
                    curves = [ln for ln in top.get_lines()
                              if ln.get_label().startswith(LAW_STYLE[law][1])]
                    assert len(curves) == 1 and curves[0].get_linestyle() == ("-" if ok
                                                                              else "--")
                    assert curves[0].get_label().endswith("(flagged)") != ok
                    np.testing.assert_allclose(curves[0].get_ydata(),
                                               y[s, keep] - match[0][1][:, 1], rtol=1e-12)
            assert len(mine) == n, (law, w)  # nothing else in the law's colour
            expected += n
        assert len(drawn) == expected
        # symmetric-log residual axis, linear within twice the best law's median RMS,
        # limits the residuals' range and 5 % each side
        best = np.min(np.median(res["rms"].values[w], axis=1))
        assert bot.get_yscale() == "symlog"
        assert bot.yaxis.get_transform().linthresh == pytest.approx(2 * best)
        lo, hi = np.min(np.concatenate(all_res)), np.max(np.concatenate(all_res))
        np.testing.assert_allclose(bot.get_ylim(), (lo - 0.05 * (hi - lo),
                                                    hi + 0.05 * (hi - lo)))
        assert bot.get_xlim() == top.get_xlim() and top.get_xscale() == "log"
        assert top.get_title() == res["window_label"].values[w]


def test_in_view_ticks_are_the_default_ticks_in_view_and_no_others():
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from granlog.plotting import _in_view, _log_x

    for scale, lims in (("linear", (-0.02, 1.05)), ("linear", (0.8296, 0.9381)),
                        ("linear", (0.0, 1.0)), ("log", (1.0, 1e6)),  # ticks at both ends
                        ("log", (0.5, 2e6)), ("log", (1.1e5, 1.1e6))):
        axes = []
        for wrap in (False, True):
            fig = figure(figsize=(4.0, 3.0), layout=None)
            ax = fig.subplots()
            if scale == "log":
                _log_x(ax, *lims) if wrap else ax.set_xscale("log")
            elif wrap:
                _in_view(ax.xaxis)
            ax.set_xlim(*lims)
            FigureCanvasAgg(fig).draw()
            axes.append(ax)
        plain, wrapped = axes
        if scale == "log":  # _log_x's own choice, without the restriction to the view
            from matplotlib.ticker import LogLocator
            span = np.log10(lims[1] / lims[0])
            base = LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)) if span < 1.5 else \
                LogLocator(base=10.0 ** max(1, int(np.ceil(span / 7))), subs=(1.0,))
            plain.xaxis.set_major_locator(base)
        locs = plain.get_xticks()
        lo, hi = plain.get_xlim()
        inside = locs[(locs >= lo * (1 - 1e-9)) & (locs <= hi * (1 + 1e-9))] if scale == "log" \
            else locs[(locs >= lo - 1e-9) & (locs <= hi + 1e-9)]
        if lims not in ((0.0, 1.0), (1.0, 1e6)):  # the default locators make ticks outside
            assert len(inside) < len(locs)
        else:  # and those at the ends are kept
            assert inside[0] == pytest.approx(lims[0]) and inside[-1] == pytest.approx(lims[1])
        np.testing.assert_allclose(wrapped.get_xticks(), inside)
        assert len(wrapped.xaxis.get_major_ticks()) == len(inside)  # no Tick made outside
        if scale == "linear":  # and the same labels
            FigureCanvasAgg(plain.figure).draw()
            text = {round(t.get_loc(), 9): t.label1.get_text()
                    for t in plain.xaxis.get_major_ticks()}
            assert [t.label1.get_text() for t in wrapped.xaxis.get_major_ticks()] == \
                [text[round(v, 9)] for v in inside]
        assert wrapped.xaxis.isDefault_majloc == (scale == "linear")


def test_save_writes_the_same_pixels_as_matplotlibs_default_png(tmp_path):
    from PIL import Image

    from granlog.plotting import save

    fig = figure(figsize=(3.0, 2.0), layout=None)
    ax = fig.subplots()
    x = np.linspace(0.0, 10.0, 200)
    ax.plot(x, np.sin(x), "-", x, np.cos(x), "o", ms=2)
    ax.set_title("ρ(t) and 10⁻⁴")
    save(fig, tmp_path / "ours.png", dpi=110)
    fig.savefig(tmp_path / "default.png", dpi=110)
    with Image.open(tmp_path / "ours.png") as a, Image.open(tmp_path / "default.png") as b:
        a.verify()
    with Image.open(tmp_path / "ours.png") as a, Image.open(tmp_path / "default.png") as b:
        assert a.format == "PNG" and a.size == b.size == (330, 220)
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    save(fig, tmp_path / "ours.svg")  # other formats: no PNG options
    assert (tmp_path / "ours.svg").read_text().lstrip().startswith("<?xml")
