"""Start-up cost: ``import granlog`` against ``import xarray``, and ``granlog --help``.

Each measurement runs in a fresh interpreter (a subprocess), interleaved, best of
``repeats``; the import times come from ``python -X importtime`` (the cumulative time of
the top-level module, without the interpreter's own start-up), the command times are
wall times of the whole process.

- ``import granlog`` / ``import xarray``: the ratio of the two, measured in one run
  (goal: at most 1.5);
- ``granlog --help``: wall time (goal: under 0.6 s);
- for information: the first use of the engine (``import granlog; granlog.run``) and
  of the fits (``granlog.fit_knight``, which loads lmfit).

``granlog bench --only startup [--quick]``; writes ``startup.md`` and ``startup.json``.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from granlog.outputs import write_text

__all__ = ["main", "import_seconds", "command_seconds"]

#: Goals of issue "one layered house".
IMPORT_RATIO_GOAL = 1.5
HELP_SECONDS_GOAL = 0.6

_CASES = {
    "xarray": "import xarray",
    "granlog": "import granlog",
    "granlog.run (engine)": "import granlog; granlog.run",
    "granlog.fit_knight (lmfit)": "import granlog; granlog.fit_knight",
}


def import_seconds(code: str, top: str) -> float:
    """Import time of package ``top`` (and names it loads on first use) while running ``code``.

    Sums the cumulative times of the top-level entries of ``python -X importtime`` whose
    module is ``top`` or inside it (a name loaded on first use, ``granlog.run``, imports
    ``granlog.api`` at top level, after ``granlog`` itself).
    """
    proc = subprocess.run([sys.executable, "-X", "importtime", "-c", code],
                          capture_output=True, text=True, check=True)
    total = 0.0
    for line in proc.stderr.splitlines():
        m = re.match(r"import time:\s*\d+\s*\|\s*(\d+)\s*\|( +)(\S+)$", line)
        if m is None or len(m.group(2)) != 1:
            continue
        name = m.group(3)
        if name == top or name.startswith(top + "."):
            total += int(m.group(1)) * 1e-6
    return total


def command_seconds(argv: list[str]) -> float:
    """Wall time of a whole command."""
    t0 = time.perf_counter()
    subprocess.run(argv, capture_output=True, check=True)
    return time.perf_counter() - t0


def main(out_dir: str | Path, quick: bool = False) -> dict[str, Any]:
    """Measure (best of 3, or 2 with ``quick``) and write startup.md/json into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    repeats = 2 if quick else 3
    best: dict[str, float] = {}
    granlog_exe = str(Path(sys.executable).with_name("granlog"))
    help_cmd = ([granlog_exe, "--help"] if Path(granlog_exe).exists()
                else [sys.executable, "-m", "granlog.cli", "--help"])
    for _ in range(repeats):  # interleaved: every case sees the same load
        for label, code in _CASES.items():
            top = "xarray" if label == "xarray" else "granlog"
            t = import_seconds(code, top)
            best[label] = min(best.get(label, float("inf")), t)
        t = command_seconds(help_cmd)
        best["granlog --help"] = min(best.get("granlog --help", float("inf")), t)
    ratio = best["granlog"] / best["xarray"]
    res: dict[str, Any] = {
        "machine": {"cores": os.cpu_count(), "load_1min": os.getloadavg()[0]},
        "repeats": repeats,
        "seconds": best,
        "import_ratio": ratio,
        "import_ratio_goal": IMPORT_RATIO_GOAL,
        "help_seconds_goal": HELP_SECONDS_GOAL,
        "quick": quick,
    }
    lines = [
        "# Start-up",
        "",
        f"Best of {repeats}, fresh interpreters, interleaved; load "
        f"{res['machine']['load_1min']:.2f} on {res['machine']['cores']} cores. Import times "
        "from `python -X importtime`.",
        "",
        "| what | seconds |",
        "|---|---|",
        *[f"| `{k}` | {v:.3f} |" for k, v in best.items()],
        "",
        f"`import granlog` / `import xarray` = **{ratio:.2f}** (goal <= {IMPORT_RATIO_GOAL}); "
        f"`granlog --help` **{best['granlog --help']:.2f} s** (goal < {HELP_SECONDS_GOAL} s).",
        "",
        "Command: `granlog bench --only startup -o bench-out`",
    ]
    write_text(out / "startup.md", "\n".join(lines) + "\n")
    write_text(out / "startup.json", json.dumps(res, indent=2))
    res["summary"] = (f"import granlog / import xarray = {ratio:.2f} (goal <= "
                      f"{IMPORT_RATIO_GOAL}), granlog --help {best['granlog --help']:.2f} s")
    return res
