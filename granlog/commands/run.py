"""``granlog run SCENE.toml -o RUN.nc``."""

from __future__ import annotations

HELP = "run a scene (TOML) and write its NetCDF archive"


def add_arguments(p):
    p.add_argument("scene", help="scene file (TOML); see docs/scenes.md")
    p.add_argument("-o", "--output", required=True, help="archive to write (NetCDF)")
    p.add_argument("--start-from", metavar="RUN.nc", default=None,
                   help="start from the last state of this archive (continues its clock)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="dask.distributed scheduler address (default: local)")
    p.add_argument("--resume", action="store_true",
                   help="sweeps: keep what OUTPUT's task store already holds, run the rest")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                   help="override a scene field, e.g. --set seeds=4 (value parsed as TOML)")


def _overrides(items):
    import tomllib

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            from ..errors import SceneError

            raise SceneError(f"--set {item!r}: expected KEY=VALUE")
        out.update(tomllib.loads(f"{key.strip()} = {value.strip()}"))
    return out


def main(args):
    import time

    from ..api import run
    from ..archive import to_netcdf
    from ..scene import Scene

    scene = Scene.from_toml(args.scene)
    changes = _overrides(args.set)
    if args.start_from:
        changes["start_from"] = args.start_from
    if changes:
        scene = scene.replace(**changes)
    t0 = time.perf_counter()
    progress = False if args.no_progress else None
    if scene.sweep or args.scheduler:
        return _run_sweep_to_archive(scene, args.output, scheduler=args.scheduler,
                                     resume=args.resume, progress=progress)
    ds = run(scene, progress=progress)
    to_netcdf(ds, args.output)
    print(f"wrote {args.output}: {ds.sizes['seed']} seed(s), {ds.sizes['time']} output times, "
          f"solver {ds.attrs['solver']}, {time.perf_counter() - t0:.1f} s")
    return 0


def _run_sweep_to_archive(scene, output, *, scheduler=None, resume=False, progress=None):
    """Run a sweep (or a scene on a scheduler) into ``output``; print a summary.

    Returns 0 when every member succeeded; 1 when some member failed (listed on
    stderr) or the run failed (finished tasks are kept for ``--resume``).
    """
    import sys

    from ..errors import SolverError
    from ..sweep.api import sweep_to_archive

    try:
        rep = sweep_to_archive(scene, output, scheduler=scheduler, resume=resume,
                               progress=progress)
    except SolverError as exc:
        print(f"granlog run: failed: {exc}", file=sys.stderr)
        print(f"finished tasks are kept in {output}.parts; fix the scene or rerun with "
              "--resume", file=sys.stderr)
        return 1
    text = rep.summary()
    print(text.splitlines()[0])
    if not rep.ok:
        print(f"granlog run: {len(rep.failed_members)} sweep member(s) failed:",
              file=sys.stderr)
        for line in text.splitlines()[1:]:
            print(line, file=sys.stderr)
        return 1
    return 0
