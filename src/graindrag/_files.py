"""Files written whole or not at all, and their checksums."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from graindrag.errors import CorruptFile


def atomic_write(path: Path, write) -> None:
    """``write(tmp)`` to a temporary file of its own in ``path``'s folder, then renamed
    onto ``path``: a reader sees the old file or the new one, and two processes writing
    the same path (two workers pouring one bed) never write into one file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    os.close(fd)
    tmp = Path(tmp)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # as open() would have made it (mkstemp: 0600)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def arrays_sha256(arrays: dict) -> str:
    """SHA-256 of named arrays: names, dtypes, shapes and bytes, in name order."""
    import numpy as np

    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_arrays(path: Path, arrays: dict) -> None:
    """Named arrays as one .npz, written atomically with their SHA-256 inside."""
    import numpy as np

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays, checksum=np.array(arrays_sha256(arrays)))

    atomic_write(path, write)


def load_arrays(path: Path, what: str = "checkpoint", advice: str | None = None) -> dict:
    """The arrays of :func:`save_arrays`, checked against the checksum inside; a truncated
    or damaged file raises ``CorruptFile`` naming it and, with ``advice``, what to do
    (never a traceback of the zip reader)."""
    import numpy as np

    then = "" if advice is None else f"; {advice}"
    try:
        with np.load(path) as f:
            saved = {k: f[k] for k in f.files}
    except Exception as e:
        raise CorruptFile(path, f"unreadable {what} ({type(e).__name__}){then}") from None
    if "checksum" not in saved:
        raise CorruptFile(path, f"{what} without a checksum (written by an older graindrag){then}")
    want = str(saved.pop("checksum"))
    if arrays_sha256(saved) != want:
        raise CorruptFile(path, f"{what} fails its checksum{then}")
    return saved
