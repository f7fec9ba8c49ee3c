"""Write ``shipped_digests.json``: the numbers of the shipped scenes' archives.

Run from the repository root with the version whose numbers are the reference (the
file in the repository was written by granlog 0.1.0, tag ``v0.1.0``)::

    python tests/data/make_shipped_digests.py

Each shipped scene is run with ``granlog run SCENE -o ARCHIVE`` (in a temporary
folder) and every numeric variable of the archive is hashed (``tests/_digest.py``).
``tests/test_shipped_scenes.py`` runs the same commands with the current code and
compares the digests.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from _digest import digest_dataset  # noqa: E402

SCENES = ("quick", "sweep_gamma", "paper_fig2", "paper_fig3")


def main():
    import xarray as xr

    import granlog

    scenes = Path(granlog.__file__).resolve().parent / "scenes"
    out = {"granlog_version": granlog.__version__, "scenes": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for name in SCENES:
            path = Path(tmp) / f"{name}.nc"
            proc = subprocess.run(
                [sys.executable, "-m", "granlog.cli", "run", str(scenes / f"{name}.toml"),
                 "-o", str(path), "--no-progress"], capture_output=True, text=True)
            if not path.exists():
                raise SystemExit(f"{name}: {proc.stderr}")
            with xr.open_dataset(path, engine="netcdf4") as ds:
                out["scenes"][name] = digest_dataset(ds.load())
            print(f"{name}: {len(out['scenes'][name])} variables (rc {proc.returncode})")
    (HERE / "shipped_digests.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
