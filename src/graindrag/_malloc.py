"""Keep freed large arrays in the process heap (glibc), so rebuilding buffers costs no page faults.

glibc serves every allocation above its mmap threshold (at most 32 MiB, usually
much less) with a fresh ``mmap`` and unmaps it on ``free``.  The engine allocates
its neighbour list and a few work arrays anew at every list rebuild (the old
list must stay readable while the new one is written), so without this each
rebuild touches fresh pages: on the development VM the first touch of a fresh
41 MB array cost 64 ms against 3 ms for a reused one, which was a third of a
505k-grain rebuild.  Raising the mmap and trim thresholds makes ``free`` keep the
memory for the next allocation of that size instead.

Process-wide and glibc only (a no-op elsewhere); memory freed by the process then
stays reserved by it (its peak RSS does not change).  Set the environment
variable ``GRAINDRAG_MALLOC_TUNING=0`` to leave the allocator alone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
_done = None


def keep_freed_memory() -> bool:
    """Apply the tuning once; True when glibc accepted it."""
    global _done
    if _done is not None:
        return _done
    _done = False
    if os.environ.get("GRAINDRAG_MALLOC_TUNING", "1") == "0" or not sys.platform.startswith(
        "linux"
    ):
        return _done
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return _done
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    _done = bool(mallopt(M_MMAP_THRESHOLD, 1 << 30) and mallopt(M_TRIM_THRESHOLD, 2**31 - 1))
    return _done
