"""Write ``tests/data/v0_1/``: small archives written by granlog 0.1.0 itself.

These files are frozen test fixtures (issue 17, "Archives written by granlog 0.1 stay
readable"): later versions of granlog must read them. They are made once, with the
0.1.0 code, and must never be regenerated with a newer granlog (``MANIFEST.json``
holds their sha256 and ``tests/test_v0_1_fixtures_raw.py`` checks it).

How to regenerate them (only if they are lost, and only with granlog 0.1.0)::

    # a checkout of the tag v0.1.0 beside this one, with its own venv
    git worktree add --detach ../granlog-v010 v0.1.0
    cd ../granlog-v010
    make venv                      # python3 -m venv .venv; pip install -e '.[all]'
    # run this script with that venv's python, from the v0.1.0 checkout, so that
    # the 0.1.0 package is the one imported
    .venv/bin/python /PATH/TO/THIS/CHECKOUT/tests/data/make_v0_1_fixtures.py \\
        --out /PATH/TO/THIS/CHECKOUT/tests/data/v0_1 --overwrite

A fixture added to ``SCENES``/``STEPS`` later is written, still with granlog 0.1.0 and
without touching the others, by ``--add`` (instead of ``--overwrite``): it runs only
the steps whose files are not in ``MANIFEST.json`` and adds them to it.

The script refuses to run unless ``granlog.__version__ == "0.1.0"``, and refuses to
overwrite existing archives without ``--overwrite``. It uses only the public 0.1 API and
CLI: the archives are written by ``python -m granlog.cli run | fit | compare`` (run in
the output folder, so that every command is recorded with relative paths), then
checked with ``granlog.open_archive``. It writes into the output folder:

- the scene files ``run.toml``, ``run_profiles.toml``, ``run_gap.toml``,
  ``run_ode.toml``, ``sweep.toml`` (text below, written as is);
- ``run.nc``, ``run_profiles.nc``, ``run_gap.nc``, ``run_ode.nc``, ``sweep.nc``
  (``granlog_kind = "run"``), and ``run_cont.nc``: ``run.nc`` continued by 0.1
  (``--start-from``), added later with ``--add`` (below);
- ``fit_knight.nc`` (``"fit_knight"``) and ``fit_profile.nc`` (``"fit_profile"``),
  from ``granlog fit run_profiles.nc``;
- ``compare.nc`` and ``compare_profiles.nc`` (``"compare"``), from
  ``granlog compare run_profiles.nc`` (0.1 names the second ``compare-profiles.nc``;
  it is renamed here);
- ``MANIFEST.json``: every file with its kind, the command that made it, the granlog
  version and the sha256 of the file.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
VERSION = "0.1.0"

#: The scenes, written verbatim to ``NAME.toml``. Small L, few seeds, few output times:
#: every archive stays a few tens of kB. The seed lists vary on purpose (a count, a list
#: of two, a list of one), because 0.1 stores them differently in the attributes.
SCENES = {
    "run": """\
# granlog 0.1.0 fixture: a plain run (map, no profiles, origin "start").
name = "v0_1-run"
L = 48
gamma = 1.0
D = 1.0
seeds = 3
t_max = 10000.0
n_times = 24
origin = "start"
solver = "map"
""",
    "run_profiles": """\
# granlog 0.1.0 fixture: a run with profiles rho(seed, time, z) (map); also the input
# of the fit and compare fixtures (Eq. (1) fits it over t = 0 .. 1e5; with gamma = 0.5
# its G and tau are determined to about 40 %, with gamma = 1 only to a factor 10).
# n_times = 31 puts the decades 1, 10, ..., 1e5 among the output times.
name = "v0_1-run-profiles"
L = 64
gamma = 0.5
D = 1.0
seeds = 2
t_max = 100000.0
n_times = 31
origin = "start"
solver = "map"
profiles = true
""",
    "run_gap": """\
# granlog 0.1.0 fixture: origin = "gap" (time counts from the step at which the
# interface gap first rises to gap_threshold; the archive has t_origin).
name = "v0_1-run-gap"
L = 64
gamma = 1.0
D = 1.0
seeds = [3, 5]
t_max = 10000.0
n_times = 20
origin = "gap"
gap_threshold = 0.8
origin_max = 1000000.0
solver = "map"
""",
    "run_ode": """\
# granlog 0.1.0 fixture: the lattice equation Eq. (9) in continuous time (solver = "ode"),
# one seed given as a list of length 1.
name = "v0_1-run-ode"
L = 32
gamma = 1.0
D = 1.0
seeds = [1]
t_max = 1000.0
n_times = 20
origin = "start"
solver = "ode"
""",
    "run_cont": """\
# granlog 0.1.0 fixture: run.nc continued (granlog run run_cont.toml --start-from run.nc):
# the same scene up to t = 30000; the outputs are the times of this scene beyond the
# archive's t_last = 10000. The reference for "continuing a 0.1 run with a later granlog
# gives the numbers 0.1 gives".
name = "v0_1-run-cont"
L = 48
gamma = 1.0
D = 1.0
t_max = 30000.0
n_times = 30
origin = "start"
solver = "map"
""",
    "sweep": """\
# granlog 0.1.0 fixture: a 2 x 2 sweep over gamma and D (map), dims (gamma, D, seed, time).
# The member gamma = 3.0, D = 1.0 is above the stability bound of the map
# (D <= min(1, e / gamma) = 0.906): it is recorded failed (status, reason) without
# running, and `granlog run` exits with status 1 after writing the archive.
name = "v0_1-sweep"
L = 32
mobility = "exponential"
initial = "uniform"
seeds = 2
t_max = 1000.0
n_times = 20
origin = "start"
solver = "map"

[sweep]
gamma = [1.0, 3.0]
D = [0.5, 1.0]
""",
}

#: The granlog commands, run in the output folder in this order: the CLI arguments, the
#: exit status expected and the archives each writes, {kept name: (kind, name written)}.
STEPS = [
    (["run", "run.toml", "-o", "run.nc", "--no-progress"], 0,
     {"run.nc": ("run", "run.nc")}),
    (["run", "run_profiles.toml", "-o", "run_profiles.nc", "--no-progress"], 0,
     {"run_profiles.nc": ("run", "run_profiles.nc")}),
    (["run", "run_gap.toml", "-o", "run_gap.nc", "--no-progress"], 0,
     {"run_gap.nc": ("run", "run_gap.nc")}),
    (["run", "run_ode.toml", "-o", "run_ode.nc", "--no-progress"], 0,
     {"run_ode.nc": ("run", "run_ode.nc")}),
    (["run", "run_cont.toml", "-o", "run_cont.nc", "--start-from", "run.nc",
      "--no-progress"], 0, {"run_cont.nc": ("run", "run_cont.nc")}),
    # exit status 1: one sweep member fails (on purpose)
    (["run", "sweep.toml", "-o", "sweep.nc", "--scheduler", "threads", "--no-progress"], 1,
     {"sweep.nc": ("run", "sweep.nc")}),
    # three profile times (of the 31) keep the profile fits small
    (["fit", "run_profiles.nc", "-o", "fit_knight.nc", "--profile-output", "fit_profile.nc",
      "--times", "100", "10000", "100000"], 0,
     {"fit_knight.nc": ("fit_knight", "fit_knight.nc"),
      "fit_profile.nc": ("fit_profile", "fit_profile.nc")}),
    # two fit windows (the default is 1 2 4 6 decades) keep the comparison small
    (["compare", "run_profiles.nc", "-o", "compare-out", "--windows", "2", "4", "--no-plot"], 0,
     {"compare.nc": ("compare", "compare-out/compare.nc"),
      "compare_profiles.nc": ("compare", "compare-out/compare-profiles.nc")}),
]


def sha256(path):
    """Hex sha256 of a file.

    Parameters
    ----------
    path : Path
        The file.

    Returns
    -------
    str
        64 hex digits.
    """
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def check_granlog():
    """Import granlog and make sure it is 0.1.0; return the module.

    Returns
    -------
    module
        The imported ``granlog`` package.

    Raises
    ------
    SystemExit
        When the imported granlog is not version 0.1.0.
    """
    import granlog

    where = Path(granlog.__file__).resolve()
    print(f"granlog {granlog.__version__} from {where}")
    if granlog.__version__ != VERSION:
        raise SystemExit(
            f"granlog {granlog.__version__} ({where}) imported: these fixtures must be "
            f"written by granlog {VERSION} (check out v0.1.0, see the module docstring)"
        )
    return granlog


def run_cli(args, cwd, expect, granlog):
    """Run ``python -m granlog.cli ARGS`` in ``cwd``; fail unless it exits with ``expect``.

    Parameters
    ----------
    args : list of str
        Arguments after ``granlog``.
    cwd : Path
        Working folder (the output folder).
    expect : int
        Expected exit status.
    granlog : module
        The granlog checked by :func:`check_granlog`: its folder is put first on the
        ``PYTHONPATH`` of the command, so that the command imports the same package.

    Returns
    -------
    str
        The command as recorded in the manifest.
    """
    argv = [sys.executable, "-m", "granlog.cli", *args]
    command = " ".join(["python", "-m", "granlog.cli", *args])
    print(f"$ {command}")
    root = str(Path(granlog.__file__).resolve().parent.parent)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [root, *filter(None, [os.environ.get("PYTHONPATH")])])}
    proc = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, env=env)
    sys.stdout.write(proc.stdout)
    sys.stderr.write(proc.stderr)
    if proc.returncode != expect:
        raise SystemExit(f"{command}: exit status {proc.returncode}, expected {expect}")
    return command


def check_archives(granlog, out, kinds):
    """Reopen every archive with ``granlog.open_archive`` and check what the fixtures need.

    Parameters
    ----------
    granlog : module
    out : Path
        The output folder.
    kinds : dict
        Archive name -> expected ``granlog_kind``.

    Raises
    ------
    SystemExit
        When an archive lacks what it is there to show.
    """
    import numpy as np

    for name, kind in kinds.items():
        ds = granlog.open_archive(out / name, kind=kind)
        if ds.attrs["granlog_version"] != VERSION:
            raise SystemExit(f"{name}: granlog_version {ds.attrs['granlog_version']!r}")
        ds.close()
    problems = []
    with granlog.open_archive(out / "run_profiles.nc", kind="run") as ds:
        if "rho" not in ds:
            problems.append("run_profiles.nc has no rho")
    with granlog.open_archive(out / "run_gap.nc", kind="run") as ds:
        if "t_origin" not in ds or not np.all(np.isfinite(ds["t_origin"].values)):
            problems.append("run_gap.nc: no finite t_origin")
    with granlog.open_archive(out / "sweep.nc", kind="run") as ds:
        status = ds["status"].values.ravel().tolist()
        if "failed" not in status or "ok" not in status:
            problems.append(f"sweep.nc: status {status}, want ok and failed members")
    with granlog.open_archive(out / "fit_knight.nc", kind="fit_knight") as ds:
        if not bool(ds["success"].values.any()):
            problems.append(f"fit_knight.nc: no Knight fit succeeded: {ds['message'].values}")
    with granlog.open_archive(out / "fit_profile.nc", kind="fit_profile") as ds:
        if not bool(ds["success"].values.any()):
            problems.append("fit_profile.nc: no profile fit succeeded")
    if problems:
        raise SystemExit("fixtures not as intended:\n  " + "\n  ".join(problems))


def library_versions():
    """Versions of the libraries that wrote the files (recorded in the manifest).

    Returns
    -------
    dict
        Library name -> version string.
    """
    import lmfit
    import netCDF4
    import numpy
    import xarray

    return {
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "xarray": xarray.__version__,
        "netCDF4": netCDF4.__version__,
        "netcdf_c": netCDF4.__netcdf4libversion__,
        "hdf5": netCDF4.__hdf5libversion__,
        "lmfit": lmfit.__version__,
    }


def git_describe(granlog, *args):
    """Output of ``git ARGS`` in the folder of the imported granlog, or "unknown".

    Parameters
    ----------
    granlog : module
    *args : str
        The git command, e.g. ``"rev-parse", "HEAD"``.

    Returns
    -------
    str
    """
    try:
        proc = subprocess.run(["git", *args], capture_output=True, text=True,
                              cwd=Path(granlog.__file__).resolve().parent, check=True)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return proc.stdout.strip()


def add_missing(granlog, out):
    """Write the scenes and run the steps whose files are not in the manifest yet.

    Parameters
    ----------
    granlog : module
        The checked granlog 0.1.0.
    out : Path
        The fixtures folder (with its ``MANIFEST.json``).
    """
    manifest = json.loads((out / "MANIFEST.json").read_text())
    files = manifest["files"]
    new = {}
    for name, text in SCENES.items():
        if f"{name}.toml" not in files:
            (out / f"{name}.toml").write_text(text)
            new[f"{name}.toml"] = {
                "kind": "scene", "command": f"written by make_v0_1_fixtures.py (SCENES[{name!r}])"}
    kinds = {}
    for cli_args, expect, outputs in STEPS:
        if all(kept in files for kept in outputs):
            continue
        command = run_cli(cli_args, out, expect, granlog)
        for kept, (kind, written) in outputs.items():
            if written != kept:
                (out / written).replace(out / kept)
            new[kept] = {"kind": kind, "command": command}
            kinds[kept] = kind
    for name, kind in kinds.items():
        granlog.open_archive(out / name, kind=kind).close()
    for name, entry in new.items():
        entry["granlog_version"] = granlog.__version__
        entry["bytes"] = (out / name).stat().st_size
        entry["sha256"] = sha256(out / name)
    manifest["files"] = dict(sorted({**files, **new}.items()))
    (out / "MANIFEST.json").write_text(json.dumps(manifest, indent=1) + "\n")
    print(f"added {', '.join(sorted(new)) or 'nothing'} to {out}")


def main(argv=None):
    """Write the fixtures and their manifest.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default: ``sys.argv[1:]``).
    """
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=HERE / "v0_1", help="output folder")
    p.add_argument("--overwrite", action="store_true",
                   help="replace existing fixtures (never with a granlog other than 0.1.0)")
    p.add_argument("--add", action="store_true",
                   help="keep the existing fixtures and manifest entries; write only the "
                        "files of the steps that are not in MANIFEST.json yet (a fixture "
                        "added later, still by granlog 0.1.0)")
    args = p.parse_args(argv)
    granlog = check_granlog()
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    if args.add:
        return add_missing(granlog, out)
    existing = sorted(f.name for f in out.glob("*.nc"))
    if existing and not args.overwrite:
        raise SystemExit(f"{out} already holds {', '.join(existing)}: the fixtures are "
                         "frozen; pass --overwrite only to replace lost or damaged ones")
    for f in [*out.glob("*.nc"), out / "MANIFEST.json"]:
        f.unlink(missing_ok=True)
    shutil.rmtree(out / "compare-out", ignore_errors=True)

    files = {}
    for name, text in SCENES.items():
        (out / f"{name}.toml").write_text(text)
        files[f"{name}.toml"] = {"kind": "scene",
                                 "command": f"written by make_v0_1_fixtures.py (SCENES[{name!r}])"}
    kinds = {}
    for cli_args, expect, outputs in STEPS:
        command = run_cli(cli_args, out, expect, granlog)
        for kept, (kind, written) in outputs.items():
            if written != kept:
                (out / written).replace(out / kept)
            files[kept] = {"kind": kind, "command": command}
            if written != kept:
                files[kept]["written_as"] = written
            kinds[kept] = kind
    shutil.rmtree(out / "compare-out", ignore_errors=True)  # compare.md only (--no-plot)
    check_archives(granlog, out, kinds)

    for name, entry in files.items():
        entry["granlog_version"] = granlog.__version__
        entry["bytes"] = (out / name).stat().st_size
        entry["sha256"] = sha256(out / name)
    manifest = {
        "description": "granlog 0.1.0 archives, frozen test fixtures (issue 17); written by "
                       "tests/data/make_v0_1_fixtures.py, commands run in this folder",
        "granlog_version": granlog.__version__,
        "granlog_commit": git_describe(granlog, "rev-parse", "HEAD"),
        "granlog_describe": git_describe(granlog, "describe", "--tags", "--always", "--dirty"),
        "libraries": library_versions(),
        "files": dict(sorted(files.items())),
    }
    (out / "MANIFEST.json").write_text(json.dumps(manifest, indent=1) + "\n")
    total = sum(e["bytes"] for e in files.values())
    print(f"wrote {len(files)} files ({total / 1024:.0f} kB) and MANIFEST.json to {out}")


if __name__ == "__main__":
    main()
