"""``granlog run SCENE -o RUN.nc``: run a scene file (or a bundled scene) into an archive."""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path
from typing import Any

from ..errors import SceneError

__all__ = ["HELP", "add_arguments", "main", "overrides", "load_scene"]

HELP = "run a scene (a TOML file or a bundled scene name) and write its NetCDF archive"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``granlog run``."""
    p.add_argument("scene", help="scene file (TOML; see the scene reference) or the name of "
                                 "a bundled scene (granlog scenes lists them)")
    p.add_argument("-o", "--output", required=True, help="archive to write (NetCDF)")
    p.add_argument("--start-from", metavar="RUN.nc", default=None,
                   help="start from the last state of this archive (continues its clock)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run the tasks on this dask.distributed scheduler (tcp://host:port "
                        "or a scheduler file .json), or 'local' for a LocalCluster")
    p.add_argument("--workers", metavar="N", type=int, default=None,
                   help="run the tasks on a new LocalCluster of N worker processes "
                        "(default: in this process, on threads; with --scheduler "
                        "threads|processes: their number)")
    p.add_argument("--resume", action="store_true",
                   help="sweeps: keep what OUTPUT's task store already holds, run the rest")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                   help="override a scene field, e.g. --set seeds=4, --set mobility=fermi, "
                        "--set sweep.D=[0.5,1] (the value is read as TOML, else as text)")


def _value(text: str) -> Any:
    """A --set value: TOML (numbers, booleans, lists, quoted strings), else the bare text."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def overrides(items: list[str], base: dict[str, Any]) -> dict[str, Any]:
    """The scene fields of ``base`` with the ``--set KEY=VALUE`` items applied.

    ``KEY`` is a scene field, or ``sweep.FIELD`` to set one axis of the sweep table
    (the other axes are kept).

    Raises
    ------
    SceneError
        An item without ``=``, or a key that is not a scene field.
    """
    out = dict(base)
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SceneError(f"--set {item!r}: expected KEY=VALUE, e.g. --set seeds=4")
        value = _value(text.strip())
        head, dot, rest = key.partition(".")
        if head not in base:
            raise SceneError(f"--set {key}: {head!r} is not a scene field; fields are "
                             f"{', '.join(sorted(base))}")
        if dot:
            if head != "sweep" or not rest or "." in rest:
                raise SceneError(f"--set {key}: only sweep.FIELD takes a dotted key "
                                 "(e.g. --set sweep.D=[0.5,1])")
            out["sweep"] = {**(out.get("sweep") or {}), rest: value}
        else:
            out[head] = value
    return out


def load_scene(source: str) -> Any:
    """The scene of a command-line argument: a TOML file, or a bundled scene's name."""
    from .. import scenes
    from ..scene import Scene

    path = Path(source)
    if path.is_file() or path.is_dir():
        return Scene.from_toml(path)
    if source in scenes.names():
        return Scene.from_toml(scenes.path(source))
    raise SceneError(f"scene {source!r}: no such file, and no bundled scene of that name "
                     f"(bundled: {', '.join(scenes.names())}); give a TOML file")


def main(args: argparse.Namespace) -> int:
    """Run the scene; write the archive; 0 on success, 1 if sweep members failed."""
    import time

    from ..api import run
    from ..archive import to_netcdf
    from ..outputs import check_output
    from ..scene import Scene

    scene = load_scene(args.scene)
    inputs = [args.scene if Path(args.scene).exists() else None, args.start_from]
    check_output(args.output, inputs=inputs, what="archive")  # before any work
    fields = overrides(args.set, scene.to_dict())
    if args.start_from:
        fields["start_from"] = args.start_from
    if fields != scene.to_dict():
        scene = Scene.from_dict(fields, label=f"{args.scene} with --set")
    t0 = time.perf_counter()
    progress = False if args.no_progress else None
    if scene.sweep or args.scheduler or args.resume or args.workers is not None:
        return _run_sweep_to_archive(scene, args.output, scheduler=args.scheduler,
                                     resume=args.resume, progress=progress,
                                     workers=args.workers)
    ds = run(scene, progress=progress)
    to_netcdf(ds, args.output, inputs=inputs)
    print(f"wrote {args.output}: {ds.sizes['seed']} seed(s), {ds.sizes['time']} output times, "
          f"solver {ds.attrs['solver']}, {time.perf_counter() - t0:.1f} s")
    return 0


def _run_sweep_to_archive(scene: Any, output: str, *, scheduler: str | None = None,
                          resume: bool = False, progress: bool | None = None,
                          workers: int | None = None) -> int:
    """Run a sweep (or a scene on a scheduler) into ``output``; print a summary.

    Returns 0 when every member succeeded, 1 when some member failed (listed on stderr).
    A failure of a plain scene raises (the CLI reports it); finished tasks stay in the
    task store for ``--resume``.
    """
    import sys

    from ..errors import SolverError
    from ..sweep.api import sweep_to_archive

    try:
        rep = sweep_to_archive(scene, output, scheduler=scheduler, resume=resume,
                               progress=progress, workers=workers)
    except SolverError as exc:  # same class and details, with where the work is kept
        raise type(exc)(f"{exc}; finished tasks are kept in {output}.parts: fix the scene "
                        "or rerun with --resume", **exc.detail_dict()) from None
    text = rep.summary()
    print(text.splitlines()[0])
    if not rep.ok:
        print(f"granlog run: {len(rep.failed_members)} sweep member(s) failed:",
              file=sys.stderr)
        for line in text.splitlines()[1:]:
            print(line, file=sys.stderr)
        return 1
    return 0
