"""Every kind of archive passes the IOOS compliance-checker, ``--test=cf:1.11``.

The checker (installed by the ``test`` extra) runs in-process on small archives of each
kind: a run with profiles and a gap origin, a run under a schedule, a sweep, Knight and
profile fits, both comparisons, a calibration, and archives of granlog 0.1 rewritten by
``granlog upgrade``. An archive passes when the checker raises nothing and
reports no error except the one CF has no correct answer for: a coordinate named
``time`` "should have standard_name = 'time'", but granlog's time is dimensionless model
time (map steps), which the CF standard name ``time`` (a physical time in seconds) does
not describe (docs/archive.md, "CF conventions"). One run of the ``compliance-checker``
command checks that the command sees the same.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

# not skipped when missing: the test extra (and so `all`) installs compliance-checker
from compliance_checker.base import BaseCheck
from compliance_checker.runner import CheckSuite

import granlog
from granlog import Scene, to_netcdf
from granlog.cli import main

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

#: granlog 0.1 archives checked after `granlog upgrade`.
V0_1 = Path(__file__).parent / "data" / "v0_1"
UPGRADED = ("run_profiles", "run_gap", "sweep", "fit_knight", "fit_profile", "compare")

#: The only error allowed: CF has no standard name for a dimensionless model time.
TIME_ERROR = "Coordinate variable 'time' should have standard_name='time', found: 'None'"


@pytest.fixture(scope="module")
def archives(tmp_path_factory):
    """One small archive of every kind: {kind: path}."""
    out = tmp_path_factory.mktemp("cf")
    run = granlog.run(Scene(L=32, gamma=0.5, seeds=[7], t_max=1e4, n_times=16,
                            profiles=True), progress=False)
    gap = granlog.run(Scene(L=32, seeds=[1, 2], origin="gap", t_max=1e3, n_times=8),
                      progress=False)
    sched = granlog.run(Scene(L=16, seeds=2, t_max=200, n_times=6,
                              schedule=[{"t": 50.0, "gamma": 0.5, "D": 0.8}]), progress=False)
    sweep = granlog.run(Scene(L=16, seeds=2, t_max=100, n_times=5,
                              sweep={"gamma": [1.0, 3.0], "D": [0.5, 1.0]}), progress=False)
    times = [float(run["time"].values[-4]), float(run["time"].values[-1])]
    small = Scene(L=16, seeds=1, t_max=1e3, solver="map")
    measured = run["density"].isel(seed=0).sel(time=slice(1, 1e3)) * 0.999
    made = {
        "run": run, "run_gap": gap, "run_schedule": sched, "sweep": sweep,
        "fit_knight": granlog.fit_knight(run),
        "fit_profile": granlog.fit_profile(run, times=times),
        "compare": granlog.compare_laws(run, laws=["knight", "power"]),
        "compare_profiles": granlog.compare_laws(run, laws=["profile", "step"], times=times),
        "calibration": granlog.calibrate(measured, small, vary="gamma", progress=False),
    }
    paths = {k: to_netcdf(ds, out / f"{k}.nc") for k, ds in made.items()}
    # archives of granlog 0.1 (format 1), rewritten by `granlog upgrade`
    for name in UPGRADED:
        assert main(["upgrade", str(V0_1 / f"{name}.nc"), "-o", str(out / f"v0_1_{name}.nc")]) == 0
        paths[f"v0_1_{name}"] = out / f"v0_1_{name}.nc"
    return paths


@pytest.fixture(scope="module")
def suite():
    cs = CheckSuite()
    cs.load_all_available_checkers()
    return cs


def _failed(result):
    v = result.value
    return v[0] < v[1] if isinstance(v, tuple) else not v


def check(suite, path):
    """(exceptions inside the checker, error messages, warning messages) of ``path``."""
    ds = suite.load_dataset(str(path))
    try:
        groups, exceptions = suite.run_all(ds, ["cf:1.11"], [], [])["cf:1.11"]
    finally:
        ds.close()
    errors = {m for g in groups if g.weight == BaseCheck.HIGH and _failed(g) for m in g.msgs}
    warnings = {m for g in groups if g.weight == BaseCheck.MEDIUM and _failed(g)
                for m in g.msgs}
    return exceptions, errors, warnings


KINDS = ["run", "run_gap", "run_schedule", "sweep", "fit_knight", "fit_profile", "compare",
         "compare_profiles", "calibration", *(f"v0_1_{n}" for n in UPGRADED)]


@pytest.mark.parametrize("kind", KINDS)
def test_archive_passes_cf_1_11(archives, suite, kind):
    exceptions, errors, warnings = check(suite, archives[kind])
    assert not exceptions, f"the checker failed on {kind}: {exceptions}"
    assert errors <= {TIME_ERROR}, errors
    # the one warning: granlog cannot know the institution (empty, set it before writing)
    assert warnings <= {"§2.6.2 institution global attribute should be a non-empty string"}
    if kind in ("fit_knight", "compare", "v0_1_fit_knight", "v0_1_compare"):
        assert not errors  # no time coordinate


def test_command_line_checker(archives):
    """The ``compliance-checker`` command: no exception, no error but the time one."""
    script = Path(sys.executable).with_name("compliance-checker")
    assert script.exists(), "compliance-checker (test extra) is not installed beside python"
    path = archives["fit_profile"]
    proc = subprocess.run([str(script), "--test=cf:1.11", str(path)], capture_output=True,
                          text=True, timeout=300)
    text = proc.stdout + proc.stderr
    assert "exceptions occurred" not in text and "Traceback" not in text
    errors = text.partition("Errors")[2].partition("Warnings")[0]
    lines = [ln[2:] for ln in errors.splitlines() if ln.startswith("* ")]
    assert lines and set(lines) == {TIME_ERROR}


def test_no_false_standard_name_on_time(archives):
    ds = granlog.open_archive(archives["run"])
    assert "standard_name" not in ds["time"].attrs
    assert ds["time"].attrs["units"] == "1"
