"""Trust at the edges: every reproducer of the hardening issue, one test each.

Policies (docs/reliability.md): nothing is lost, nothing is misreported, no traceback
for anything a user can cause, no hang. Tests of the CLI's error boundary over a whole
battery of bad invocations live in tests/test_cli_errors.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import granlog
from granlog import Scene, SceneError, stability_bound
from granlog.cli import main as cli_main
from granlog.commands.run import overrides
from granlog.scene import log_times
from granlog.solvers.asymptotic import knight_parameters


# ----------------------------------------------------------------------- accepted = safe
@pytest.mark.parametrize("gamma, law", [(1.0, "exponential"), (3.0, "exponential"),
                                        (1.0, "fermi"), (0.3, "fermi")])
def test_the_accepted_D_is_the_guaranteed_D(gamma, law):
    bound = stability_bound(gamma, law)
    with pytest.raises(SceneError, match="above the stability bound"):
        Scene(L=16, gamma=gamma, D=math.nextafter(bound, math.inf), mobility=law)
    # at the bound itself: densities stay in [0, 1] (no negative -1e-25), checked at
    # every output time over random and worst-case starts
    rng = np.random.default_rng(1)
    starts = np.vstack([rng.uniform(0, 1, (3, 16)), np.tile([1.0, 0.0], 8),
                        np.tile([0.999, 0.001], 8)])
    s = Scene(L=16, gamma=gamma, D=bound, mobility=law, seeds=len(starts), initial=starts,
              times=list(range(0, 2001, 50)), profiles=True)
    rho = granlog.run(s, progress=False)["rho"].values
    assert rho.min() >= 0.0 and rho.max() <= 1.0


# ----------------------------------------------------------------------- time axes
@pytest.mark.parametrize("t_max", [3e5, 7e5, 123456.789, 1.0, 1.5, 0.25, 1e15])
@pytest.mark.parametrize("n_times", [1, 2, 7, 50])
def test_every_time_axis_increases_strictly_and_ends_at_t_max(t_max, n_times):
    t = log_times(t_max, n_times, integer=False)
    assert t[0] == 0.0 and t[-1] == t_max and np.all(np.diff(t) > 0)
    s = Scene(solver="ode", t_max=t_max, n_times=n_times)
    assert s.output_times()[-1] == t_max and np.all(np.diff(s.output_times()) > 0)


@pytest.mark.parametrize("t_max", [2.5, 0.5, 1e6 + 0.5])
def test_map_refuses_a_t_max_it_cannot_end_at(t_max):
    with pytest.raises(SceneError, match="t_max must be an integer"):
        Scene(t_max=t_max)


@pytest.mark.parametrize("t_max", [1.0, 2.0, 10.0, 1e6])
def test_map_axis_ends_at_an_integer_t_max(t_max):
    t = Scene(t_max=t_max, n_times=40).output_times()
    assert t[-1] == t_max and np.all(np.diff(t) > 0)


# ----------------------------------------------------------------------- asymptotic
def test_asymptotic_interface_never_exceeds_L():
    s = Scene(L=32, solver="asymptotic", seeds=3, t_max=1e6, n_times=30, origin="gap")
    ds = granlog.run(s, progress=False)
    assert ds["interface"].max() <= 32
    ok = np.isfinite(ds["density"].values)
    B = ds["mass"].values[:, None]
    assert np.all(ds["density"].values[ok] >= np.broadcast_to(B / 32, ok.shape)[ok])


@pytest.mark.parametrize("law", ["exponential", "fermi"])
def test_asymptotic_small_gamma_is_refused_not_an_overflow(law):
    with pytest.raises(SceneError, match="too small for solver = 'asymptotic'"):
        Scene(solver="asymptotic", gamma=1e-3, mobility=law)
    with pytest.raises(SceneError, match="overflows float64"):
        knight_parameters(0.5, 10.0, 1.0, 1e-3, law)


def test_asymptotic_small_gamma_in_a_sweep_is_an_input_error():
    with pytest.raises(SceneError, match="sweep member .*too small"):
        Scene(solver="asymptotic", sweep={"gamma": [1.0, 1e-3]})


# ----------------------------------------------------------------------- refused inputs
@pytest.mark.parametrize("kw, message", [
    (dict(L=4, initial=[0.5 + 1j, 0.5, 0.5, 0.5]), "initial holds complex numbers"),
    (dict(L=4, initial=np.array([0.5, 0.5, 0.5, 0.5], dtype=complex)), "complex"),
    (dict(L=4, initial=[True, False, True, False]), "initial holds booleans"),
    (dict(times=[[0, 10], [20, 30]]), r"times has shape \(2, 2\)"),
    (dict(times=100), "times = 100 is not a list of numbers"),
    (dict(times=[0, 1 + 2j]), "complex"),
])
def test_inputs_are_refused_not_coerced(kw, message):
    with pytest.raises(SceneError, match=message):
        Scene(**kw)


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n"])
def test_an_empty_scene_file_is_refused(tmp_path, text):
    p = tmp_path / "empty.toml"
    p.write_text(text)
    with pytest.raises(SceneError, match="holds no fields"):
        Scene.from_toml(p)


def test_fit_profile_refuses_a_fractional_site():
    ds = granlog.run(Scene(L=32, t_max=100, n_times=4, profiles=True), progress=False)
    with pytest.raises(SceneError, match="z_min = 2.7 is not an integer"):
        granlog.fit_profile(ds, z_min=2.7)


def test_cli_refuses_toml_text_for_a_scene_file(tmp_path, capsys):
    assert cli_main(["run", "L = 64", "-o", str(tmp_path / "r.nc")]) == 2
    err = capsys.readouterr().err
    assert "no such file, and no bundled scene" in err and len(err.splitlines()) == 1


# ----------------------------------------------------------------------- --set
def test_set_parses_toml_or_takes_the_bare_text():
    base = Scene(sweep={"gamma": [1.0, 1.5], "D": [0.5, 0.6]}).to_dict()
    got = overrides(["mobility=fermi", "seeds=4", "times=[0, 10]", "name=a b"], base)
    assert got["mobility"] == "fermi" and got["seeds"] == 4 and got["times"] == [0, 10]
    assert got["name"] == "a b"
    merged = overrides(["sweep.D=[0.5]"], base)["sweep"]
    assert merged == {"gamma": [1.0, 1.5], "D": [0.5]}  # the other axes are kept


@pytest.mark.parametrize("item, message", [
    ("foo=1", "'foo' is not a scene field"),
    ("L", "expected KEY=VALUE"),
    ("=3", "expected KEY=VALUE"),
    ("gamma.x=1", "only sweep.FIELD takes a dotted key"),
])
def test_set_errors_name_the_item(item, message):
    with pytest.raises(SceneError, match=message):
        overrides([item], Scene().to_dict())


@pytest.mark.parametrize("item, message", [
    ("L=abc", "L = 'abc' is not an integer"),
    ("L=[", "L = '\\[' is not an integer"),
    ("mobility=gauss", "mobility = 'gauss' is not one of"),
])
def test_set_values_are_checked_like_the_file(tmp_path, capsys, item, message):
    out = tmp_path / "r.nc"
    assert cli_main(["run", "quick", "-o", str(out), "--set", item]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert __import__("re").search(message, err), err
    assert not out.exists()


def test_set_bare_string_runs(tmp_path):
    out = tmp_path / "r.nc"
    assert cli_main(["run", "quick", "-o", str(out), "--set", "mobility=fermi", "--set",
                     "t_max=100", "--no-progress"]) == 0
    assert granlog.open_archive(out).attrs["mobility"] == "fermi"
