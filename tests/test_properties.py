"""Property tests over valid and invalid scenes (issue 8, item 4).

Valid scenes: the map keeps the mass, never raises H, keeps 0 <= rho <= 1, agrees with a
plain-loop twin written from the paper, and is deterministic (same scene, same bits; a
seed's run does not depend on the other seeds of the batch). Statistics over seeds do
not depend on which seeds are drawn (two-sample K-S and mean tests). Invalid scenes
raise SceneError naming the field before any work starts.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import numpy_map_vec
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import granlog
import granlog.engine
from granlog import Scene, SceneError, run, stability_bound

SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])
EPS = np.finfo(np.float64).eps


@st.composite
def valid_scenes(draw):
    law = draw(st.sampled_from(["exponential", "fermi"]))
    gamma = draw(st.floats(0.1, 10.0))
    D = draw(st.floats(0.05, 1.0)) * stability_bound(gamma, law)
    L = draw(st.integers(2, 40))
    low = draw(st.floats(0.0, 1.0))
    high = draw(st.floats(max(low, 1e-100), 1.0))
    seeds = draw(st.one_of(st.integers(1, 3),
                           st.lists(st.integers(0, 2**40), min_size=1, max_size=3, unique=True)))
    kind = draw(st.sampled_from(["uniform", "uniform", "array", "step"]))
    initial = "uniform"
    if kind == "array":
        initial = draw(st.lists(st.floats(0.0, 1.0), min_size=L, max_size=L)
                       .filter(lambda v: sum(v) >= 1e-100))
    elif kind == "step":
        top = draw(st.floats(0.01, L))
        initial = np.clip(top - np.arange(L), 0.0, 1.0).tolist()
    return Scene(L=L, gamma=gamma, D=D, mobility=law, low=low, high=high, seeds=seeds,
                 initial=initial, t_max=draw(st.integers(1, 300)),
                 n_times=draw(st.integers(1, 12)), profiles=True)


@SETTINGS
@given(valid_scenes())
def test_invariants_of_valid_scenes(scene):
    ds = run(scene, progress=False)
    rho = ds["rho"].values  # (seed, time, z)
    B = ds["mass"].values
    H = ds["H"].values
    z = np.arange(1, scene.L + 1)
    # the mass is the start's sum, regenerated without granlog, and it is kept
    if isinstance(scene.initial, str):
        start = np.stack([np.random.default_rng(s).uniform(scene.low, scene.high, scene.L)
                          for s in scene.seed_list])
    else:
        start = np.broadcast_to(np.asarray(scene.initial, float), rho[:, 0].shape)
    np.testing.assert_array_equal(rho[:, 0], start)
    np.testing.assert_array_equal(B, start.sum(axis=1))
    assert np.all(np.abs(rho.sum(axis=2) - B[:, None]) <= 64 * EPS * B[:, None] * scene.L)
    # H = sum z rho, and it never increases
    np.testing.assert_allclose(H, rho @ z, rtol=1e-13)
    assert np.all(np.diff(H, axis=1) <= 1e-14 * H[:, 1:])
    # 0 <= rho <= 1 (rho >= 0 holds exactly in float64 below the bound)
    assert rho.min() >= 0.0
    assert rho.max() <= 1.0 + 4 * EPS
    # the average density of the paper's normalisation stays in (0, 1)
    assert np.all((ds["density"].values > 0) & (ds["density"].values < 1))


@settings(max_examples=30, deadline=None)
@given(valid_scenes())
def test_map_equals_plain_loop_twin(scene):
    ds = run(scene, progress=False)
    rho = ds["rho"].values
    t = ds["time"].values.astype(int)
    for j in range(rho.shape[0]):
        twin = numpy_map_vec(rho[j, 0], t[-1], scene.gamma, scene.D, scene.mobility)
        np.testing.assert_allclose(rho[j, -1], twin, rtol=0, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(valid_scenes())
def test_determinism_and_batch_independence(scene):
    a = run(scene, progress=False)
    b = run(scene.replace(), progress=False)
    for name in ("density", "H", "interface", "gap", "rho", "rho_last"):
        np.testing.assert_array_equal(a[name].values, b[name].values)
    if isinstance(scene.initial, str):
        last = scene.seed_list[-1]
        alone = run(scene.replace(seeds=[last]), progress=False)
        np.testing.assert_array_equal(alone["rho"].values[0], a["rho"].values[-1])


def test_seed_independence_of_statistics():
    """Density at t = 2000 over seeds 0..23 and 1000..1023: same distribution."""
    from scipy.stats import ks_2samp

    base = Scene(L=64, t_max=2000, n_times=5)
    a = run(base.replace(seeds=list(range(24))), progress=False)["density"].values[:, -1]
    b = run(base.replace(seeds=list(range(1000, 1024))), progress=False)["density"].values[:, -1]
    assert ks_2samp(a, b).pvalue > 1e-3
    se = math.hypot(a.std(ddof=1), b.std(ddof=1)) / math.sqrt(24)
    assert abs(a.mean() - b.mean()) < 4 * se
    # the spread over seeds is a real spread (not one repeated run), ~ 1/sqrt(L)
    assert 1e-4 < a.std(ddof=1) < 0.1 and len(set(a)) == 24


def test_initial_mass_statistics_match_the_documented_start():
    B = run(Scene(L=256, seeds=64, low=0.2, high=0.6, t_max=1, n_times=1),
            progress=False)["mass"].values
    # uniform(0.2, 0.6): mean 0.4 per site, variance 0.4**2 / 12 per site
    assert abs(B.mean() / 256 - 0.4) < 4 * math.sqrt(0.4**2 / 12 / 256 / 64)


# ----------------------------------------------------------------------------- invalid scenes
#: field -> invalid values (each makes an otherwise valid scene invalid)
INVALID = {
    "L": [1, 0, -4, 2.5, "64", None, True, 10**9],
    "gamma": [0.0, -1.0, float("nan"), float("inf"), "1", 1e-120, 1e120, None],
    "D": [0.0, -0.1, float("inf"), "x", 3.0, None],
    "mobility": ["exp", "", 1, None, ["fermi"]],
    "low": [-0.1, 1.5, float("nan"), "0"],
    "high": [1.01, -1.0, "1", 0.0, 1e-200],
    "seeds": [0, -1, [], [1, 1], [-2], "3", 1.5, True, 10**8],
    "t_max": [0, -5, 1e16, float("inf"), "1e3", None],
    "n_times": [0, -1, 2.5, 10**7],
    "times": [[], [2, 1], [-1, 3], ["a"], [0, float("nan")], [0.5, 1.5]],
    "origin": ["end", 0, None],
    "gap_threshold": [0.0, 1.5, "0.8"],
    "interface_threshold": [0.0, 0.2, -1e-6],
    "solver": ["euler", None, 3],
    "rtol": [0.0, 0.5, -1e-3],
    "atol": [0.0, 1.0],
    "profiles": [1, "yes", None, 0.0],
    "check": [0, "false"],
    "meanfield_prefactor": [0.0, -2.0],
    "target_error": [0.0, 0.5],
    "origin_max": [0.5, 1e16],
    "name": [3, None, ["a"]],
    "initial": ["random", [0.5] * 3, [[0.5] * 8] * 3, [0.5] * 7 + [1.5], [0.0] * 8,
                [0.0] * 7 + [1e-300],
                [0.5] * 7 + [float("nan")], {"a": 1}],
}


@st.composite
def invalid_scenes(draw):
    field = draw(st.sampled_from(sorted(INVALID)))
    value = draw(st.sampled_from(INVALID[field]))
    base = {"L": 8, "gamma": draw(st.floats(0.2, 2.5)), "seeds": draw(st.integers(1, 2)),
            "t_max": 100.0}
    base[field] = value
    return field, base


@settings(max_examples=50, deadline=None)
@given(invalid_scenes())
def test_invalid_scenes_raise_before_any_work(monkeypatch_session, case):
    field, data = case
    with pytest.raises(SceneError) as info:
        scene = Scene.from_dict(data, label="case.toml")
        run(scene, progress=False)  # pragma: no cover - never reached
    msg = str(info.value)
    assert msg.startswith("scene case.toml: ")
    assert field in msg or (field in ("low", "high") and "low" in msg)
    assert monkeypatch_session == []  # no solver was asked for, no start state was made


@pytest.fixture(scope="module")
def monkeypatch_session():
    """Record any call to the solver registry or the start-state maker."""
    calls = []
    mp = pytest.MonkeyPatch()
    eng = granlog.engine
    real_solver, real_start = eng.get_solver, eng.start_state
    mp.setattr(eng, "get_solver", lambda *a, **k: calls.append("get_solver") or real_solver(*a))
    mp.setattr(eng, "start_state", lambda *a, **k: calls.append("start_state") or real_start(*a))
    yield calls
    mp.undo()


def test_scene_cannot_be_changed_in_place():
    s = Scene(L=16, t_max=100)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.D = 5.0
    assert s.D == 1.0
    with pytest.raises(SceneError, match="D = 5.0 is above the stability bound"):
        s.replace(D=5.0)
