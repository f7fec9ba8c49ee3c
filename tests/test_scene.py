"""Scene: defaults, TOML round trip, output times, and every bad input of issue 2."""

from __future__ import annotations

import math

import numpy as np
import pytest

from granlog import Scene, SceneError
from granlog.scene import log_times


def test_toml_round_trip_exact(tmp_path):
    s = Scene(L=16, gamma=1.0 / 3.0, D=0.1 + 0.2, seeds=[4, 1, 9], times=[0, 3, 1e5],
              origin="gap", gap_threshold=0.75, mobility="fermi", profiles=True,
              initial=np.random.default_rng(0).uniform(0, 1, (3, 16)), name="x")
    path = tmp_path / "s.toml"
    s.to_toml(path)
    back = Scene.from_toml(path)
    assert back == s
    assert back.gamma == 1.0 / 3.0 and back.D == 0.1 + 0.2  # floats survive bit for bit
    np.testing.assert_array_equal(back.initial, s.initial)
    assert Scene.from_toml(s.to_toml()) == s


def test_defaults_round_trip():
    assert Scene.from_toml(Scene().to_toml()) == Scene()


def test_log_times_integers_and_zero():
    t = log_times(1e6, 50)
    assert t[0] == 0 and t[-1] == 1e6
    assert np.all(np.diff(t) > 0) and np.all(t == np.round(t))
    r = np.diff(np.log10(t[10:]))
    assert np.allclose(r, r.mean(), rtol=0.2)  # log-spaced


def test_explicit_times_override():
    s = Scene(times=[0, 5, 50])
    np.testing.assert_array_equal(s.output_times(), [0, 5, 50])


def test_seed_list():
    assert Scene(seeds=3).seed_list == [0, 1, 2]
    assert Scene(seeds=[7, 2]).seed_list == [7, 2]


BAD = [
    (dict(L=1), r"L = 1 is out of range: allowed \[2, "),
    (dict(L=2.5), r"L = 2.5 is not an integer"),
    (dict(gamma=0.0), r"gamma = 0.0 is out of range: allowed > 0"),
    (dict(gamma=-1), r"gamma = -1.0 is out of range"),
    (dict(D=0), r"D = 0.0 is out of range: allowed > 0"),
    (dict(D=-0.5), r"D = -0.5 is out of range"),
    (dict(low=0.8, high=0.2), r"low = 0.8 > high = 0.2"),
    (dict(low=-0.1), r"low = -0.1 is out of range: allowed \[0.0, 1.0\]"),
    (dict(high=1.5), r"high = 1.5 is out of range"),
    (dict(high=math.nan), r"high = nan is not finite"),
    (dict(initial=[0.5, 0.5]), r"initial has shape \(2,\): allowed \(1024,\) or \(1, 1024\)"),
    (dict(L=3, initial=[0.5, 2.0, 0.1]), r"initial holds densities from .* allowed \[0, 1\]"),
    (dict(L=3, initial=[0.5, math.inf, 0.1]), r"initial holds non-finite densities"),
    (dict(initial="random"), r"initial = 'random' is not 'uniform'"),
    (dict(mobility="gauss"), r"mobility = 'gauss' is not one of 'exponential', 'fermi'"),
    (dict(solver="rk4"), r"solver = 'rk4' is not one of"),
    (dict(times=[0, 10, 5]), r"times = .* is not strictly increasing"),
    (dict(times=[-1, 10]), r"every time must be finite and in \[0, "),
    (dict(times=[0, 1.5]), r"the map counts whole steps"),
    (dict(t_max=-5), r"t_max = -5.0 is out of range"),
    (dict(t_max=1e30), r"t_max = 1e\+30 is out of range"),
    (dict(seeds=0), r"seeds = 0 is out of range"),
    (dict(seeds=[1, 1]), r"seeds = \[1, 1\] has repeated values"),
    (dict(seeds=[-3]), r"seeds\[\] = -3 is out of range"),
    (dict(origin="end"), r"origin = 'end' is not one of 'start', 'gap'"),
    (dict(gap_threshold=1.2), r"gap_threshold = 1.2 is out of range: allowed \(0.0, 1.0\]"),
    (dict(rtol=0.5), r"rtol = 0.5 is out of range: allowed \[1e-14, 0.1\)"),
    (dict(atol=0.0), r"atol = 0.0 is out of range"),
    (dict(profiles="yes"), r"profiles = 'yes' is not a boolean"),
    (dict(gamma=3.0, D=1.0), r"D = 1.0 is above the stability bound .* gamma = 3.0 .* 0.906094"),
    (dict(D=1.5), r"D = 1.5 is above the stability bound .* allowed 0 < D <= 1"),
    (dict(solver="meanfield", profiles=True), r"profiles = true with solver = 'meanfield'"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD, ids=[str(b[0]) for b in BAD])
def test_bad_input_names_field_value_range(kwargs, match):
    with pytest.raises(SceneError, match=match):
        Scene(**kwargs)


def test_check_false_lets_user_past_bound():
    s = Scene(gamma=3.0, D=1.0, check=False)
    assert s.D == 1.0


def test_toml_unknown_key_and_wrong_type(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("L = 64\ngama = 1.0\n")
    with pytest.raises(SceneError, match=r"bad.toml: unknown key\(s\) gama"):
        Scene.from_toml(p)
    p.write_text('L = "sixty"\n')
    with pytest.raises(SceneError, match=r"bad.toml: L = 'sixty' is not an integer"):
        Scene.from_toml(p)
    p.write_text("L = [1,\n")
    with pytest.raises(SceneError, match=r"bad.toml: malformed TOML"):
        Scene.from_toml(p)
    with pytest.raises(SceneError, match=r"cannot read it"):
        Scene.from_toml(tmp_path / "missing.toml")


def test_repr_shows_the_fields_that_differ_from_the_defaults():
    assert repr(Scene()) == "Scene()"
    r = repr(Scene(L=64, gamma=1.5, seeds=[3, 5], initial=np.full((2, 64), 0.5)))
    assert r.startswith("Scene(L=64, gamma=1.5, initial=array[2, 64], seeds=[3, 5]")
    assert "t_max" not in r and "mobility" not in r
    html = Scene(L=64, mobility="fermi")._repr_html_()
    assert "<table" in html and "fermi" in html and "tapping" not in html


def test_bundled_scenes_by_name():
    import granlog.scenes as bundled

    names = bundled.names()
    assert {"paper_fig2", "paper_fig3", "quick", "sweep_gamma"} <= set(names)
    for name in names:
        assert Scene.bundled(name) == Scene.from_toml(bundled.path(name))
    with pytest.raises(SceneError, match="no bundled scene 'nope': bundled scenes are"):
        Scene.bundled("nope")


def test_granlog_scenes_lists_them(capsys):
    from granlog.cli import main

    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    assert "paper_fig2" in out and "quick" in out
