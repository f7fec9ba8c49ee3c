"""``granlog study protocols``: switch (memory effect) and ramp, at small size (slow: full).

References: the numpy twin of the map Eq. (10) (the switching step, the state after the
switch, the whole ramp), the invariants of the model (the mean density never decreases)
and the archive's own densities for the summary numbers.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from conftest import numpy_map_vec

from granlog.cli import main


def _density(rho):
    B = rho.sum()
    return B**2 / (2 * (np.arange(1, rho.size + 1) * rho).sum())


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    from granlog.studies.tapping import run_protocols

    out = tmp_path_factory.mktemp("protocols")
    res = run_protocols(out, quick=True, progress=False)
    with xr.open_dataset(out / "protocols-switch.nc") as sw, \
            xr.open_dataset(out / "protocols-ramp.nc") as ramp:
        sw.load()
        ramp.load()
    return out, res, sw, ramp


def test_outputs(quick):
    out, res, sw, ramp = quick
    for name in ("protocols-switch.nc", "protocols-ramp.nc", "protocols-switch.png",
                 "protocols-profiles.png", "protocols-ramp.png", "protocols.md"):
        assert (out / name).stat().st_size > 0, name
    text = (out / "protocols.md").read_text()
    for phrase in ("(a) Switch", "(b) Ramp", "No reversible branch",
                   "What a user would need to add", "Caveats"):
        assert phrase in text
    assert sw["density"].dims == ("pair", "history", "seed", "lag")
    assert sw.sizes["pair"] >= 3


def test_switch_step_is_the_first_step_at_rho_star(quick):
    _, res, sw, _ = quick
    setup = res["setup"]
    L, D, rho_star = setup.L, setup.D, setup.rho_star
    for h in (0, 1):
        g1 = float(sw["gamma1"].values[0, h])
        rho = np.random.default_rng(0).uniform(0, 1, L)
        t = 0
        while _density(rho) < rho_star:
            rho = numpy_map_vec(rho, 1, g1, D)
            t += 1
        assert int(sw["t_switch"].values[0, h, 0]) == t
        assert float(sw["rho_switch"].values[0, h, 0]) == pytest.approx(_density(rho),
                                                                          abs=1e-12)
        np.testing.assert_allclose(sw["rho"].values[0, h, 0, 0], rho, rtol=0, atol=1e-12)


def test_after_the_switch_the_run_follows_gamma2(quick):
    _, res, sw, _ = quick
    D = res["setup"].D
    lags = sw["lag"].values
    k = int(np.flatnonzero(lags == sw["snapshot"].values[-1])[0])
    for p in range(sw.sizes["pair"]):
        g2 = float(sw["gamma2"][p])
        start = sw["rho"].values[p, 1, 0, 0]  # history b, seed 0, at the switch
        rho = numpy_map_vec(start, int(lags[k]), g2, D)
        np.testing.assert_allclose(sw["rho"].values[p, 1, 0, -1], rho, rtol=0, atol=1e-10)
        assert np.all(sw["gamma_in_force"].values[p] == g2)


def test_memory_numbers_from_the_curves(quick):
    _, res, sw, _ = quick
    d = sw["density"].values
    assert np.all(np.diff(d, axis=-1) >= -1e-15)  # never decompacts
    for p, m in enumerate(res["memory"]):
        diff = np.abs(d[p, 0] - d[p, 1]).mean(axis=0)
        assert m["max_abs_diff"] == pytest.approx(diff.max(), rel=1e-12)
        assert m["lag_of_max"] == sw["lag"].values[int(np.argmax(diff))]
        assert m["diff_at_switch"] == pytest.approx(np.abs(d[p, 0, :, 0] - d[p, 1, :, 0]).max())
    # the model remembers more than its mean density: the curves part by far more than
    # the mismatch at the switch
    assert max(m["max_abs_diff"] for m in res["memory"]) > 3 * max(
        m["diff_at_switch"] for m in res["memory"])


def test_ramp_is_the_scheduled_map_and_irreversible(quick):
    _, res, _, ramp = quick
    setup = res["setup"]
    seq = setup.ramp_sequence
    n = setup.steps_per_value
    rho = np.random.default_rng(1).uniform(0, 1, setup.L)
    ends = []
    for g in seq:
        rho = numpy_map_vec(rho, n, g, setup.D)
        ends.append(_density(rho))
    np.testing.assert_allclose(ramp["end_density"].values[1], ends, rtol=0, atol=1e-11)
    np.testing.assert_array_equal(ramp["hold_gamma"].values, seq)
    up = ramp["branch"].values == "up"
    g = ramp["hold_gamma"].values
    ed = ramp["end_density"].values
    for k in np.flatnonzero(~up):
        j = int(np.flatnonzero(up & (g == g[k]))[0])
        assert np.all(ed[:, k] >= ed[:, j])  # down branch at or above the up branch
    assert np.all(np.diff(ramp["density"].values, axis=1) >= -1e-15)


def test_cli_and_callable_module(tmp_path, capsys):
    import granlog.studies as studies

    assert callable(studies.protocols)
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["study", "protocols", "-o", str(f), "--quick"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert main(["study", "protocols", "-o", str(tmp_path / "out"), "--quick", "--seeds",
                 "1", "--no-progress"]) == 0
    assert (tmp_path / "out" / "protocols.md").exists()


@pytest.mark.slow
def test_default_size(tmp_path):
    from granlog.studies.tapping import run_protocols

    res = run_protocols(tmp_path, progress=False)
    assert res["switch"].sizes["seed"] == 4 and res["setup"].L == 1024
    assert max(m["max_abs_diff"] for m in res["memory"]) > 3 * max(
        m["diff_at_switch"] for m in res["memory"])
