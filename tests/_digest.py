"""Digests of the numbers in an archive: what "bitwise unchanged" is checked against.

Every numeric variable and coordinate is hashed byte for byte (sha256 of its C-ordered
values, with dtype and shape); text variables are hashed as their joined values. Text
whose wording may improve between versions (``reason``, ``message``, ``report``) is left
out, and so are attributes (time stamps, versions).
"""

from __future__ import annotations

import hashlib

import numpy as np

__all__ = ["digest_dataset", "TEXT_SKIPPED"]

#: Free-text variables whose wording is not part of "the numbers".
TEXT_SKIPPED = ("reason", "message", "report")


def digest_dataset(ds):
    """``{name: "dtype shape sha256"}`` for every variable of ``ds`` (see module notes)."""
    out = {}
    for name in sorted(map(str, ds.variables)):
        if name in TEXT_SKIPPED:
            continue
        arr = np.asarray(ds[name].values)
        if arr.dtype.kind in "OUS":
            data = "\x1f".join(map(str, arr.ravel().tolist())).encode()
            kind = "text"
        else:
            data = np.ascontiguousarray(arr).tobytes()
            kind = str(arr.dtype)
        out[name] = f"{kind} {list(arr.shape)} {hashlib.sha256(data).hexdigest()}"
    return out
