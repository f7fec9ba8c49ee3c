"""The public entry point :func:`run`: a scene in, its labelled Dataset out."""

from __future__ import annotations

from typing import Any

import xarray as xr

from .engine import run_scene
from .errors import SceneError
from .scene import Scene
from .sweep.api import run_sweep
from .sweep.execute import check_workers

__all__ = ["run"]


def run(scene: Scene, client: Any = None, progress: bool | None = None, *,
        workers: int | None = None) -> xr.Dataset:
    """Run a scene and return its labelled Dataset.

    Parameters
    ----------
    scene : Scene
        What to run (validated when it was made).
    client : dask.distributed.Client, optional
        Run the seeds (and sweep members) as tasks on this cluster.
    progress : bool, optional
        Show progress (default: when standard error is a terminal or in a notebook).
    workers : int, optional
        Run the seeds (and sweep members) as tasks on a new ``LocalCluster`` of this many
        worker processes, closed at the end (a script doing so needs the
        ``if __name__ == "__main__":`` guard). Default: in this process (a sweep on
        threads). The results are bitwise the same either way.

    Returns
    -------
    xarray.Dataset
        dims (seed, time, z) (with the swept fields as leading dims for a sweep); see
        docs/archive.md for every variable and attribute.

    Notes
    -----
    With ``start_from`` the clock goes on from the archive's ``t_last``: the output
    ``time`` coordinate holds absolute model times greater than ``t_last`` (origin
    "start"), so that the run continues the archive exactly.
    """
    if not isinstance(scene, Scene):
        raise SceneError(f"run() needs a granlog.Scene, got {type(scene).__name__}; make "
                         "one with granlog.Scene(...) or granlog.Scene.from_toml(path)")
    check_workers(workers)
    if scene.sweep or client is not None or workers is not None:
        return run_sweep(scene, client=client, progress=progress, workers=workers)
    return run_scene(scene, progress=progress)
