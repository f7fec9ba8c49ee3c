"""``granlog study knight-map``: Eq. (1) across gamma, Eq. (30) beside it (quick; slow: full).

The theory in the archive is checked against the paper's formulas written out here, the
initial bulk densities against the initial profiles made with numpy, the lattice
densities against the numpy twin of the map, and ``identified`` against its rule.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import numpy_map_vec

import granlog
from granlog.cli import main

P = ("rho_inf", "delta_rho_inf", "G", "tau")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("knight-map")
    assert main(["study", "knight-map", "-o", str(out), "--quick", "--no-progress"]) == 0
    # open_archive decodes the CF flags (success, identified) back to booleans
    return out, granlog.open_archive(out / "knight-map.nc")


def test_outputs_and_dims(quick):
    out, ds = quick
    for name in ("knight-map.nc", "knight-map.png", "knight-map.md"):
        assert (out / name).stat().st_size > 0
    assert (out / "knight-map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert ds["value"].dims == ("gamma", "seed", "window", "param")
    assert list(ds["param"].values) == list(P)
    assert ds.sizes["gamma"] >= 10 and ds.sizes["window"] == 3
    g = ds["gamma"].values
    np.testing.assert_allclose(g[[0, -1]], [0.5, 3.0])
    np.testing.assert_allclose(np.diff(np.log(g)), np.log(6.0) / (g.size - 1), rtol=1e-12)
    assert ds["identified"].dims == ("gamma", "seed", "window")
    assert ds["theory"].dims == ("gamma", "seed", "param")
    # one D inside every bound: min(1, e / gamma) at the largest gamma
    np.testing.assert_allclose(ds["D"].values, math.e / 3.0, rtol=1e-12)


def test_theory_is_eq30_of_each_seeds_initial_bulk_density(quick):
    _, ds = quick
    L = int(ds.attrs["L"])
    for i, gamma in enumerate(ds["gamma"].values):
        D = float(ds["D"][i])
        for s in range(ds.sizes["seed"]):
            rho0 = np.random.default_rng(s).uniform(0.0, 1.0, L)
            B = rho0.sum()
            b0 = np.flatnonzero(rho0 > 1e-6)[-1] + 1
            a0 = min(B / b0, 1.0)
            assert float(ds["a0"][i, s]) == pytest.approx(a0, rel=1e-14)
            eps0 = 1.0 - a0
            c = D * math.exp(1.0 / gamma) / B  # Eq. (24)
            d = gamma * eps0**2 * math.exp(1.0 / (gamma * eps0))  # Eq. (28)
            want = [1.0, 1.0 / (gamma * math.log(d)), 1.0 / math.log(d), d / c]  # Eq. (30)
            np.testing.assert_allclose(ds["theory"].values[i, s], want, rtol=1e-12)


def test_lattice_density_is_the_map(quick):
    _, ds = quick
    L = int(ds.attrs["L"])
    t = ds["time"].values
    k = int(np.searchsorted(t, 300.0))
    for i in (0, ds.sizes["gamma"] - 1):
        gamma, D = float(ds["gamma"][i]), float(ds["D"][i])
        rho = numpy_map_vec(np.random.default_rng(1).uniform(0, 1, L), int(t[k]), gamma, D)
        B = rho.sum()
        dens = B**2 / (2 * (np.arange(1, L + 1) * rho).sum())
        assert float(ds["density"][i, 1, k]) == pytest.approx(dens, abs=1e-12)


def test_identified_follows_the_rule(quick):
    _, ds = quick
    ok = ds["identified"].values
    v = np.abs(ds["value"].values)
    e = ds["stderr"].values
    assert not np.any(ok & ~ds["success"].values)
    # an identified fit has finite standard errors below its values
    assert np.all((e[ok] <= v[ok]) & np.isfinite(e[ok]))
    c = np.abs(ds["correl"].values)
    off = ~np.eye(4, dtype=bool)
    assert np.all(np.nan_to_num(c[ok][:, off]) <= 0.9999)


def test_report_answers_in_numbers(quick):
    out, ds = quick
    text = (out / "knight-map.md").read_text()
    for phrase in ("## Answers", "log-log slope d ln G / d ln gamma", "Eq. (30)",
                   "Theory against the lattice", "Densities at the last time", "Caveats"):
        assert phrase in text
    g0 = float(ds["theory"].sel(param="G").mean("seed")[0])
    assert f"{g0:.4g}" in text  # the theory's numbers are in the report


def test_python_api_and_bad_input(tmp_path):
    import granlog.studies as studies
    from granlog import SceneError
    from granlog.studies.intensity import knight_map_setup

    setup = knight_map_setup(quick=True, D="bound")
    assert setup.D is None and setup.D_of(3.0) == pytest.approx(math.e / 3.0)
    with pytest.raises(SceneError, match=r"D = 1.0 is above the stability bound .* gamma = 3"):
        knight_map_setup(gammas=[0.5, 3.0], D=1.0)
    with pytest.raises(SceneError, match="need at least 2 distinct values"):
        knight_map_setup(gammas=[1.0])

    res = studies.knight_map(tmp_path / "two", quick=True, gammas=[0.7, 1.4], seeds=1,
                             progress=False)
    assert res["dataset"].sizes["gamma"] == 2 and res["paths"]["report"].exists()


def test_cli_refuses_bad_invocations_before_work(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["study", "knight-map", "-o", str(f), "--quick"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    assert main(["study", "nope", "-o", str(tmp_path / "x")]) == 2
    assert main(["study", "knight-map"]) == 2
    assert main(["study", "knight-map", "-o", str(tmp_path / "y"), "--seeds", "0"]) == 2
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


@pytest.mark.slow
def test_default_size(tmp_path):
    from granlog.studies.intensity import knight_map

    res = knight_map(tmp_path, progress=False)
    ds = res["dataset"]
    assert ds.sizes["gamma"] == 12 and ds.sizes["seed"] == 4
    assert int(ds["identified"].sel(window="all").sum()) > 0
