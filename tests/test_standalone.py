"""The repository stands alone: no file names notes or papers kept outside it."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Spellings of outside files (split so that this file does not match itself).
OUTSIDE = ("DESIGN" + ".md", "STYLE" + ".md", "../" + "shared", "shared" + "/paper")


def _tracked_text_files():
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:  # not a git checkout (an sdist): scan the tree
        files = [p for p in ROOT.rglob("*") if p.is_file() and ".venv" not in p.parts]
    else:
        files = [ROOT / f for f in out.stdout.splitlines()]
    for path in files:
        if path.suffix in {".py", ".md", ".toml", ".txt", ".cfg", ".yml", ".yaml", ".cff"} \
                or path.name in {"Makefile", "run"}:
            yield path


def test_no_file_refers_to_files_outside_the_repository():
    hits = []
    for path in _tracked_text_files():
        if not path.exists():
            continue
        text = path.read_text(errors="replace")
        for word in OUTSIDE:
            if word in text:
                hits.append(f"{path.relative_to(ROOT)}: {word}")
    assert not hits, "\n".join(hits)
