"""Sweeps: grid expansion and validation, Dask execution, task store, resume, failures."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr
from conftest import requires_distributed

import granlog
from granlog import ExecutionError, Scene, SceneError
from granlog.sweep import plan_sweep, run_sweep, sweep_to_archive
from granlog.sweep.store import TaskStore, store_path


def _same(a, b):
    """assert_identical, except ``history`` (a time stamp, and it says when a run resumed)."""
    a, b = a.copy(), b.copy()
    a.attrs.pop("history", None)
    b.attrs.pop("history", None)
    xr.testing.assert_identical(a, b)


def _member(scene, **values):
    return granlog.run(scene.replace(sweep={}, **values), progress=False)


def _assert_member_equals_single_run(ds, scene, **values):
    """The member's slice is bitwise the plain run of that member (NaN beyond its L)."""
    ref = _member(scene, **values)
    sub = ds.sel(**values)
    for name in ref.data_vars:
        got = sub[name]
        if "z" in got.dims:
            got = got.isel(z=slice(0, ref.sizes["z"]))
            assert np.all(np.isnan(sub[name].isel(z=slice(ref.sizes["z"], None)).values))
        assert got.dtype == ref[name].dtype, name
        np.testing.assert_array_equal(got.values, ref[name].values, err_msg=name)
    assert str(sub["status"].values) == "ok"


SMALL = dict(L=48, seeds=3, t_max=2000.0, n_times=12)


# ---------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("sweep", "message"),
    [
        ({"seeds": [1, 2]}, "'seeds' cannot be swept"),
        ({"t_max": [10.0, 20.0]}, "'t_max' cannot be swept"),
        ({"gamma": 1.0}, "sweep.gamma = 1.0 is not a list"),
        ({"gamma": []}, "sweep.gamma = [] is empty"),
        ({"gamma": [1.0, 1]}, "repeated values"),
        ({"gamma": [1.0, [2.0]]}, "every value must be a scalar"),
        ({"gamma": [1.0, -1.0]}, "sweep member (gamma = -1.0): gamma = -1.0 is out of range"),
        ({"mobility": ["exponential", "fermy"]}, "'fermy' is not one of"),
        ({"low": [0.2, 0.6], "high": [0.5]}, "low = 0.6 > high = 0.5"),
        ({"L": [1, 8]}, "L = 1 is out of range"),
    ],
)
def test_bad_sweeps_raise_naming_field_and_value(sweep, message):
    with pytest.raises(SceneError) as e:
        Scene(L=32, sweep=sweep)
    assert message in str(e.value)


def test_sweep_of_L_needs_uniform_start():
    with pytest.raises(SceneError, match="sweeping L needs initial = 'uniform'"):
        Scene(L=4, initial=[0.5] * 4, sweep={"L": [4, 8]})


def test_sweep_values_normalised_and_toml_round_trip(tmp_path):
    s = Scene(L=32, sweep={"gamma": [1, 2.5], "L": [16.0, 32], "mobility": ["fermi"]})
    assert s.sweep == {"gamma": [1.0, 2.5], "L": [16, 32], "mobility": ["fermi"]}
    assert isinstance(s.sweep["gamma"][0], float) and isinstance(s.sweep["L"][0], int)
    s.to_toml(tmp_path / "s.toml")
    back = Scene.from_toml(tmp_path / "s.toml")
    assert back == s and list(back.sweep) == ["gamma", "L", "mobility"]


def test_example_scene_is_a_sweep():
    from pathlib import Path

    s = Scene.from_toml(Path(granlog.__file__).parent / "scenes" / "sweep_gamma.toml")
    assert set(s.sweep) == {"gamma", "D"}


def test_member_above_the_bound_is_planned_failed_not_an_error():
    # base D = 1 is fine for gamma = 1 but above the bound e/3 for gamma = 3
    s = Scene(L=32, seeds=2, sweep={"gamma": [1.0, 3.0]})
    plan = plan_sweep(s)
    ok, bad = plan.members
    assert ok.scene is not None and not ok.reason
    assert bad.scene is None and "not run" in bad.reason and "stability bound" in bad.reason
    assert {t.member for t in plan.tasks} == {0}
    # the base value of a swept field does not have to satisfy the bound itself
    Scene(L=32, gamma=3.0, sweep={"gamma": [0.5, 1.0]})
    with pytest.raises(SceneError, match="stability bound"):  # every member would fail
        Scene(L=32, gamma=3.0, sweep={"low": [0.0, 0.2]})


# ---------------------------------------------------------------------- results
def test_sweep_members_are_the_single_runs():
    s = Scene(**SMALL, profiles=True, sweep={"gamma": [0.8, 1.5], "L": [32, 48]})
    ds = run_sweep(s, scheduler="synchronous", progress=False)
    assert ds["density"].dims == ("gamma", "L", "seed", "time")
    assert ds["rho"].dims == ("gamma", "L", "seed", "time", "z")
    assert ds["status"].dims == ("gamma", "L") and not isinstance(ds.indexes["gamma"],
                                                                  type(None))
    assert ds.sizes["z"] == 48 and list(ds["L"].values) == [32, 48]
    assert ds.attrs["sweep_dims"] == "gamma L"
    for g in (0.8, 1.5):
        for L in (32, 48):
            _assert_member_equals_single_run(ds, s, gamma=g, L=L)
    # the chunking of seeds into tasks does not change a bit
    _same(ds, run_sweep(s, scheduler="threads", seeds_per_task=2, progress=False))


def test_progress_bar_over_tasks_and_summary(capsys):
    s = Scene(L=16, seeds=2, t_max=50.0, n_times=3, sweep={"D": [0.5, 1.0]})
    run_sweep(s, scheduler="synchronous", progress=True, seeds_per_task=1)
    err = capsys.readouterr().err
    assert "granlog sweep" in err and "4/4" in err and "task" in err
    assert "2 member(s), 4 task(s)" in err and "0 member(s) failed" in err


def test_unstable_member_failed_others_complete():
    s = Scene(**SMALL, check=False, sweep={"D": [0.5, 1.0, 1.6]})
    ds = run_sweep(s, scheduler="synchronous", progress=False)
    assert list(ds["status"].values) == ["ok", "ok", "failed"]
    reason = str(ds["reason"].sel(D=1.6).values)
    assert "UnstableRunError" in reason and "went unstable" in reason
    bad = ds.sel(D=1.6)
    assert np.all(np.isnan(bad["density"].values)) and np.all(bad["interface"].values == -1)
    for D in (0.5, 1.0):
        _assert_member_equals_single_run(ds, s, D=D)


def test_cli_exits_nonzero_and_says_which_member_failed(tmp_path, capsys):
    from granlog.cli import main

    scene = tmp_path / "s.toml"
    Scene(L=32, seeds=2, t_max=200.0, n_times=5, sweep={"gamma": [1.0, 3.0]}).to_toml(scene)
    out = tmp_path / "o.nc"
    rc = main(["run", str(scene), "-o", str(out), "--no-progress", "--scheduler", "synchronous"])
    cap = capsys.readouterr()
    assert rc == 1
    assert "1 sweep member(s) failed" in cap.err and "gamma = 3.0" in cap.err
    assert "stability bound" in cap.err and "wrote" in cap.out
    ds = granlog.open_archive(out)
    assert list(ds["status"].values) == ["ok", "failed"]
    assert not store_path(out).exists()  # combined, then removed


def test_fit_knight_over_sweep_dims():
    if not hasattr(granlog, "fit_knight"):
        pytest.skip("granlog.fit_knight not there yet")
    s = Scene(L=32, seeds=2, t_max=3e3, n_times=25, sweep={"gamma": [1.0, 3.0]})
    ds = run_sweep(s, scheduler="synchronous", progress=False)
    fit = granlog.fit_knight(ds)
    assert {"gamma", "seed", "param"} <= set(fit["value"].dims)
    assert not fit["success"].sel(gamma=3.0).any()  # the failed member: NaN data


# ---------------------------------------------------------------------- task store
def test_archive_equals_in_memory_and_store_rules(tmp_path):
    s = Scene(**SMALL, profiles=True, sweep={"L": [32, 48], "D": [0.5, 1.0]})
    mem = run_sweep(s, scheduler="synchronous", progress=False)
    out = tmp_path / "a.nc"
    rep = sweep_to_archive(s, out, scheduler="threads", progress=False, keep_parts=True,
                           seeds_per_task=2)
    assert rep.ok and rep.n_computed == rep.n_tasks == 8 and rep.n_from_store == 0
    _same(granlog.open_archive(out), mem)
    # a store left behind is never silently overwritten
    with pytest.raises(ExecutionError, match="pass --resume"):
        sweep_to_archive(s, out, scheduler="synchronous", progress=False)
    with pytest.raises(ExecutionError, match="different scene"):
        sweep_to_archive(s.replace(t_max=1000.0), out, scheduler="synchronous",
                         progress=False, resume=True)
    # nor filled by two drivers at once
    with TaskStore(store_path(out)).locked():
        with pytest.raises(ExecutionError, match="in use by another granlog run"):
            sweep_to_archive(s, out, scheduler="synchronous", progress=False, resume=True)
    rep = sweep_to_archive(s, out, scheduler="synchronous", progress=False, resume=True)
    assert rep.n_from_store == 8 and rep.n_computed == 0 and not store_path(out).exists()
    _same(granlog.open_archive(out), mem)
    rep = sweep_to_archive(s, out, scheduler="synchronous", progress=False, resume=True)
    assert rep.complete_before and rep.n_computed == 0
    # a store that holds no finished task (the run stopped before any) does not block
    store = TaskStore(store_path(out))
    store.path.mkdir()
    store.write_manifest({"scene_toml": "L = 2\n", "seeds_per_task": 1, "tasks": []})
    rep = sweep_to_archive(s, out, scheduler="synchronous", progress=False)
    assert rep.n_computed == rep.n_tasks and not store.path.exists()


def _kill_group(proc):
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


@pytest.mark.distributed
@requires_distributed
def test_sigkill_midway_then_resume_is_identical(tmp_path):
    s = Scene(L=128, seeds=1, t_max=1e5, n_times=20, profiles=True,
              sweep={"gamma": [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4]})
    n_tasks = len(plan_sweep(s).tasks)
    scene_file = tmp_path / "s.toml"
    s.to_toml(scene_file)
    out = tmp_path / "run.nc"
    parts = store_path(out)
    # the default execution: a LocalCluster of worker processes, in its own process group
    proc = subprocess.Popen(
        [sys.executable, "-m", "granlog.cli", "run", str(scene_file), "-o", str(out),
         "--no-progress"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list(parts.glob("m*.nc"))) >= 2:
                break
            time.sleep(0.01)
    finally:
        _kill_group(proc)  # the driver and its workers, like a node lost mid-run
    before = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in parts.glob("m*.nc")}
    assert 0 < len(before) < n_tasks, "the sweep was not caught midway"
    assert not out.exists()

    rep = sweep_to_archive(s, out, resume=True, scheduler="threads", workers=2,
                           progress=False, keep_parts=True)
    # nothing lost, nothing computed twice
    assert rep.n_from_store == len(before)
    assert rep.n_computed == n_tasks - len(before) and rep.ok
    after = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in parts.glob("m*.nc")}
    assert len(after) == n_tasks and all(after[k] == v for k, v in before.items())
    assert not list(parts.glob(".*.tmp"))

    ref = tmp_path / "ref.nc"
    sweep_to_archive(s, ref, scheduler="threads", workers=2, progress=False)
    resumed, uninterrupted = granlog.open_archive(out), granlog.open_archive(ref)
    assert "resumed" in resumed.attrs["history"]
    _same(resumed, uninterrupted)


@pytest.mark.distributed
@requires_distributed
def test_local_cluster_two_workers_matches_serial(tmp_path):
    from distributed import Client, LocalCluster

    s = Scene(**SMALL, profiles=True, sweep={"gamma": [0.8, 1.5], "L": [32, 48]})
    serial = run_sweep(s, scheduler="synchronous", seeds_per_task=3, progress=False)
    plain = Scene(L=64, seeds=4, t_max=1000.0, n_times=10)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        par = granlog.run(s, client=client, progress=False)  # one seed per task
        rep = sweep_to_archive(s, tmp_path / "a.nc", client=client, seeds_per_task=2,
                               progress=False)
        single = granlog.run(plain, client=client, progress=False)
        assert len(client.scheduler_info()["workers"]) == 2
    assert rep.ok and rep.n_tasks == 8
    _same(par, serial)
    _same(granlog.open_archive(tmp_path / "a.nc"), serial)
    # a scene without a sweep run on a cluster is the plain run
    _same(single, granlog.run(plain, progress=False))


# ----------------------------------------------------------------------------- errors
UNSTABLE = dict(L=32, seeds=3, t_max=2000.0, n_times=8, gamma=3.0, D=1.6, check=False)


def _serial_failure():
    with pytest.raises(granlog.UnstableRunError) as info:
        granlog.run(Scene(**UNSTABLE), progress=False)
    return info.value


def _same_failure(got, ref):
    assert type(got) is type(ref)
    assert (got.seed, got.step, got.site) == (ref.seed, ref.step, ref.site)
    assert got.seed is not None and got.step is not None and got.site is not None
    assert str(got) == str(ref)


@pytest.mark.parametrize("scheduler", ["threads", "synchronous"])
def test_task_failure_reaches_the_caller_as_the_same_error(scheduler):
    ref = _serial_failure()
    with pytest.raises(granlog.UnstableRunError) as info:
        run_sweep(Scene(**UNSTABLE), scheduler=scheduler, seeds_per_task=1, progress=False)
    _same_failure(info.value, ref)


def test_stored_task_failure_keeps_class_and_attributes(tmp_path):
    ref = _serial_failure()
    with pytest.raises(granlog.UnstableRunError) as info:
        sweep_to_archive(Scene(**UNSTABLE), tmp_path / "x.nc", scheduler="threads",
                         seeds_per_task=1, progress=False)
    _same_failure(info.value, ref)
    # and again from the stored part files, on --resume
    with pytest.raises(granlog.UnstableRunError) as info:
        sweep_to_archive(Scene(**UNSTABLE), tmp_path / "x.nc", scheduler="threads",
                         resume=True, progress=False)
    _same_failure(info.value, ref)


def test_model_errors_survive_pickling():
    import pickle

    for exc in (granlog.UnstableRunError("m", seed=3, step=7, site=2),
                granlog.SolverFailure("f", seed=1, time=2.5)):
        back = pickle.loads(pickle.dumps(exc))
        assert type(back) is type(exc) and str(back) == str(exc)
        assert back.detail_dict() == exc.detail_dict()
    assert issubclass(granlog.UnstableRunError, granlog.SolverError)
    assert issubclass(granlog.SceneError, (granlog.GranlogError, ValueError))


@pytest.mark.distributed
@requires_distributed
def test_task_failure_on_worker_processes_keeps_class_and_attributes():
    from distributed import Client, LocalCluster

    ref = _serial_failure()
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        with pytest.raises(granlog.UnstableRunError) as info:
            granlog.run(Scene(**UNSTABLE), client=client, progress=False)
    _same_failure(info.value, ref)


@pytest.mark.distributed
@requires_distributed
def test_stored_tasks_open_no_client_on_the_workers(tmp_path):
    # a worker writing its part to the task store must not connect a client of its own
    # to the scheduler (xarray's write asks Dask for a scheduler): such clients were left
    # open when an interrupted run stopped the cluster, and printed tracebacks at exit
    from distributed import Client, LocalCluster

    s = Scene(**SMALL, sweep={"gamma": [0.8, 1.5]})
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        rep = sweep_to_archive(s, tmp_path / "a.nc", client=client, progress=False)
        opened = client.run(lambda dask_worker: dask_worker._client is not None)
    assert rep.ok
    assert list(opened.values()) == [False]
    _same(granlog.open_archive(tmp_path / "a.nc"),
          run_sweep(s, scheduler="synchronous", progress=False))


# ----------------------------------------------------------------------------- workers
def test_workers_refused_before_any_work(tmp_path, capsys):
    from granlog.cli import main

    s = Scene(**SMALL)
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ExecutionError, match=r"workers = .* allowed an integer >= 1"):
            granlog.run(s, workers=bad, progress=False)
    with pytest.raises(ExecutionError, match="give only workers"):
        run_sweep(s, scheduler="threads", workers=2, n_workers=2, progress=False)
    s.to_toml(tmp_path / "s.toml")
    out = tmp_path / "s.nc"
    assert main(["run", str(tmp_path / "s.toml"), "-o", str(out), "--workers", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "workers = 0" in err
    assert not out.exists() and not store_path(out).exists()


def test_n_workers_is_a_deprecated_alias_of_workers():
    s = Scene(**SMALL, sweep={"gamma": [0.8, 1.5]})
    ref = run_sweep(s, scheduler="threads", workers=2, progress=False)
    with pytest.warns(DeprecationWarning, match="n_workers= is deprecated: use workers="):
        old = run_sweep(s, scheduler="threads", n_workers=2, progress=False)
    _same(old, ref)


@pytest.mark.distributed
@requires_distributed
def test_explicit_workers_start_a_local_cluster_with_the_same_bits(monkeypatch, tmp_path):
    import distributed

    from granlog.cli import main

    started = []

    class Spy(distributed.LocalCluster):
        def __init__(self, *args, **kwargs):
            started.append(kwargs.get("n_workers"))
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(distributed, "LocalCluster", Spy)
    plain = Scene(L=64, seeds=4, t_max=1000.0, n_times=10, profiles=True)
    default = granlog.run(plain, progress=False)  # in-process: no cluster
    assert started == []
    par = granlog.run(plain, workers=2, progress=False)
    assert started == [2]
    _same(par, default)
    # the command line: --workers N runs the tasks on a LocalCluster, same archive
    plain.to_toml(tmp_path / "p.toml")
    assert main(["run", str(tmp_path / "p.toml"), "-o", str(tmp_path / "w.nc"),
                 "--workers", "1", "--no-progress"]) == 0
    assert started == [2, 1]
    got = granlog.open_archive(tmp_path / "w.nc")
    for name in default.data_vars:
        np.testing.assert_array_equal(got[name].values, default[name].values, err_msg=name)
