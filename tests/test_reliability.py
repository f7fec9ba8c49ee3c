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


# ----------------------------------------------------------------------- start_from
@pytest.fixture
def first_run(tmp_path):
    s = Scene(L=32, seeds=[3, 5], low=0.1, high=0.9, t_max=100, n_times=5)
    path = tmp_path / "first.nc"
    granlog.to_netcdf(granlog.run(s, progress=False), path)
    return s, path


@pytest.mark.parametrize("change, field", [
    (dict(seeds=4), "seeds"), (dict(seeds=[3, 6]), "seeds"), (dict(low=0.2), "low"),
    (dict(high=0.5), "high"), (dict(initial=np.full(32, 0.5)), "initial"),
])
def test_start_from_refuses_fields_that_conflict_with_the_archive(first_run, change, field):
    s, path = first_run
    cont = Scene(L=32, t_max=1000, n_times=8, start_from=str(path), **change)
    with pytest.raises(SceneError, match=f"{field} = .* conflicts with the archive"):
        granlog.run(cont, progress=False)


def test_start_from_records_what_was_really_used(first_run):
    s, path = first_run
    ds = granlog.run(Scene(L=32, t_max=1000, n_times=8, start_from=str(path)), progress=False)
    used = Scene.from_toml(ds.attrs["scene_toml"])
    assert used.seed_list == [3, 5] and (used.low, used.high) == (0.1, 0.9)
    assert list(ds["seed"].values) == [3, 5]
    # the same fields given explicitly, equal to the archive's, are accepted
    same = Scene(L=32, t_max=1000, n_times=8, start_from=str(path), seeds=[3, 5], low=0.1,
                 high=0.9)
    granlog.run(same, progress=False)


def test_map_refuses_to_continue_a_fractional_clock(tmp_path):
    path = tmp_path / "ode.nc"
    granlog.to_netcdf(granlog.run(Scene(L=16, solver="ode", times=[0, 12.5]),
                                  progress=False), path)
    with pytest.raises(SceneError, match="not a whole step"):
        granlog.run(Scene(L=16, t_max=100, start_from=str(path)), progress=False)
    # the ode continues it on the same clock
    ds = granlog.run(Scene(L=16, solver="ode", t_max=100, n_times=4, start_from=str(path)),
                     progress=False)
    assert ds["time"].values[0] > 12.5


def test_start_from_an_archive_without_t_last(tmp_path, first_run):
    _, path = first_run
    ds = granlog.open_archive(path).drop_vars("t_last")
    bad = tmp_path / "no_t_last.nc"
    granlog.to_netcdf(ds, bad)
    with pytest.raises(SceneError, match="holds no 't_last'"):
        granlog.run(Scene(L=32, t_max=1000, start_from=str(bad)), progress=False)


def test_start_from_a_sweep_archive_is_refused_clearly(tmp_path):
    s = Scene(L=16, t_max=50, n_times=3, seeds=1, sweep={"gamma": [1.0, 1.5]})
    path = tmp_path / "sweep.nc"
    granlog.to_netcdf(granlog.run(s, progress=False), path)
    with pytest.raises(SceneError, match="a sweep archive"):
        granlog.run(Scene(L=16, t_max=100, start_from=str(path)), progress=False)


# ----------------------------------------------------------------------- bounded calls
def _digest_run(scene):
    import sys
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
    from _digest import digest_dataset

    return digest_dataset(granlog.run(scene, progress=False))


@pytest.mark.parametrize("kw", [
    dict(L=64, seeds=3, t_max=20000, n_times=6),
    dict(L=64, seeds=3, t_max=5000, n_times=6, origin="gap", mobility="fermi"),
    dict(L=32, seeds=2, t_max=3000, n_times=5, gamma=3.0, D=0.9, check=False),
])
def test_map_in_small_calls_is_bitwise_one_call(monkeypatch, kw):
    import granlog.solvers.map as M

    whole = _digest_run(Scene(**kw))
    monkeypatch.setattr(M, "SITE_UPDATES_PER_CALL", 777)  # a dozen steps per call
    assert M.steps_per_call(3, 64) < 20
    assert _digest_run(Scene(**kw)) == whole


def test_map_in_small_calls_reports_the_same_unstable_step_and_site(monkeypatch):
    import granlog.solvers.map as M

    s = Scene(L=32, seeds=3, t_max=2000, n_times=8, gamma=3.0, D=1.6, check=False)
    with pytest.raises(granlog.UnstableRunError) as whole:
        granlog.run(s, progress=False)
    monkeypatch.setattr(M, "SITE_UPDATES_PER_CALL", 500)
    with pytest.raises(granlog.UnstableRunError) as parts:
        granlog.run(s, progress=False)
    a, b = whole.value, parts.value
    assert (a.seed, a.step, a.site) == (b.seed, b.step, b.site) and str(a) == str(b)


@pytest.mark.parametrize("origin", ["start", "gap"])
def test_ode_in_small_calls_is_bitwise_one_call(monkeypatch, origin):
    import granlog.solvers.ode as O

    kw = dict(L=48, seeds=2, solver="ode", t_max=1e7, n_times=8, origin=origin,
              rtol=1e-9, atol=1e-13)
    whole = granlog.run(Scene(**kw), progress=False)
    monkeypatch.setattr(O, "STEP_SITES_PER_CALL", 48 * 5)  # 16 steps per call (minimum)
    parts = granlog.run(Scene(**kw), progress=False)
    for name in whole.variables:
        np.testing.assert_array_equal(parts[name].values, whole[name].values, err_msg=name)
    for k in ("solver_steps", "solver_rejected", "solver_jac_evals", "solver_lu"):
        assert parts.attrs[k] == whole.attrs[k], k


def test_a_stationary_column_stops_the_gap_search_early():
    import time

    s = Scene(L=64, initial=np.ones(64), origin="gap", t_max=100, origin_max=1e12)
    t0 = time.perf_counter()
    with pytest.raises(granlog.SolverFailure, match="the column is stationary"):
        granlog.run(s, progress=False)
    assert time.perf_counter() - t0 < 30  # not 1e12 steps


def _interrupt(cmd, tmp_path, after, until=None):
    """Ctrl-C the command's process group ``after`` seconds after it started (after
    ``until()`` came true, when given: polled for up to a minute)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    p = subprocess.Popen([sys.executable, "-m", "granlog.cli", *cmd], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    t_end = time.perf_counter() + 60
    while until is not None and not until() and time.perf_counter() < t_end:
        time.sleep(0.05)
    time.sleep(after)
    t0 = time.perf_counter()
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=120)
    return p.returncode, err, time.perf_counter() - t0


@pytest.mark.parametrize("fields", [
    # the map over one long output interval (1e7 steps of 2 x 1024 sites: ~20 s)
    ["L = 1024", "seeds = 2", "times = [0, 10000000]"],
    # an unreachable gap-origin search
    ["L = 1024", "origin = 'gap'", "gap_threshold = 1.0", "t_max = 10"],
    # the ode at a tight tolerance for a long time
    ["L = 1024", "solver = 'ode'", "rtol = 1e-14", "atol = 1e-30", "t_max = 1e12"],
])
def test_ctrl_c_stops_long_calls_within_a_second(tmp_path, fields):
    scene = tmp_path / "long.toml"
    scene.write_text("\n".join(fields) + "\n")
    rc, err, waited = _interrupt(["run", str(scene), "-o", "out.nc", "--no-progress"],
                                 tmp_path, after=4.0)
    assert rc == 130, err
    assert err.strip() == "granlog run: interrupted"
    assert waited < 3.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml"]  # nothing left


@pytest.mark.distributed
def test_ctrl_c_on_a_local_cluster_is_one_line(tmp_path):
    pytest.importorskip("distributed")
    scene = tmp_path / "sweep.toml"
    scene.write_text("L = 256\nseeds = 8\nt_max = 1000000.0\nn_times = 10\n"
                     "[sweep]\ngamma = [0.8, 1.0, 1.2, 1.4]\n")
    # once the cluster is up and its first task is stored (a Ctrl-C while the cluster
    # starts is dropped, see docs/reliability.md)
    rc, err, waited = _interrupt(["run", str(scene), "-o", "out.nc", "--scheduler", "local",
                                  "--no-progress"], tmp_path, after=0.5,
                                 until=lambda: any((tmp_path / "out.nc.parts").glob("*.nc")))
    assert rc == 130, err
    assert err.strip() == "granlog run: interrupted", err
    assert not (tmp_path / "out.nc").exists()


PAPER_OUTPUTS = {"fig1-profiles.png", "fig2-compare.nc", "fig2-density.png",
                 "fig2-knight-log.nc", "fig2-knight.nc", "fig2-run.nc", "fig3-profile.nc",
                 "fig3-profiles.png", "fig3-run.nc", "fits.txt", "laws-fig2.png",
                 "report.md"}


def test_ctrl_c_in_the_paper_jobs_graph_is_one_line(tmp_path):
    """Ctrl-C while the paper job's fits and figures run on 2 worker processes: the
    workers (in the terminal's process group too) print nothing, the job one line, and
    what is in the folder is whole (files finished by their tasks, no temporary)."""
    out = tmp_path / "job"

    def graph_started():  # its first tasks archive the runs (a temporary file first)
        return out.exists() and any(p.name in PAPER_OUTPUTS for p in out.iterdir())

    rc, err, waited = _interrupt(["paper", "--seeds", "4", "--workers", "2", "-o", "job",
                                  "--no-progress"], tmp_path, after=0.05,
                                 until=graph_started)
    assert rc == 130, err
    assert err.strip() == "granlog paper: interrupted"
    assert waited < 3.0
    left = {p.name for p in out.iterdir()}
    assert left and left < PAPER_OUTPUTS  # some of the outputs, whole; not the report
