"""``granlog paper -o DIR``: the paper reproduction (the main job of ``make demo``)."""

from __future__ import annotations

HELP = "reproduce the paper's Figs. 1-3: simulate, archive, fit, plot, report"


def add_arguments(p):
    p.add_argument("-o", "--output", default="demo-out", help="output folder")
    p.add_argument("--seeds", type=int, default=4, help="seeds per setting (default 4)")
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")


def main(args):
    from pathlib import Path

    from .. import Scene, run, to_netcdf

    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    from importlib.resources import files

    scene = Scene.from_toml(str(files("granlog") / "scenes" / "paper_fig2.toml"))
    scene = scene.replace(seeds=args.seeds)
    ds = run(scene, progress=not args.no_progress)
    to_netcdf(ds, out / "RUN.nc")
    d = ds["density"]
    print(f"wrote {out / 'RUN.nc'}: density {float(d[:, 0].mean()):.4f} at the gap origin, "
          f"{float(d[:, -1].mean()):.4f} at t = {float(ds.time[-1]):g}")
    return 0
