"""The scenes shipped with granlog: the TOML files of this folder, by name.

``granlog scenes`` lists them, ``granlog run NAME -o RUN.nc`` runs one, and
``granlog.Scene.bundled(NAME)`` reads one in Python. A name is the file name without
``.toml`` (``paper_fig2``, ``quick``, ...).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import SceneError

__all__ = ["names", "path", "describe", "FOLDER"]

#: Where the bundled scene files live.
FOLDER = Path(__file__).resolve().parent


def names() -> list[str]:
    """Names of the bundled scenes, sorted."""
    return sorted(p.stem for p in FOLDER.glob("*.toml"))


def path(name: str) -> Path:
    """The file of bundled scene ``name``; SceneError listing the names if there is none."""
    candidate = FOLDER / f"{name}.toml"
    if not isinstance(name, str) or "/" in name or not candidate.is_file():
        raise SceneError(f"no bundled scene {name!r}: bundled scenes are "
                         f"{', '.join(names())} (granlog scenes lists them)")
    return candidate


def describe(name: str) -> str:
    """The first comment line of a bundled scene file (its one-line description)."""
    for line in path(name).read_text().splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""
