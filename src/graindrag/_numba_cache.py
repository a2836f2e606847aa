"""One Numba cache for every command, keyed by the kernels' sources (and the OpenMP wait
policy its threads run with).

Numba checks a cached kernel against the time stamp of its own source file only
(numba's known limitation for functions that call or inline functions of other
modules): ``kernels/forces.py``'s pair loop inlines ``kernels/contact.py``'s law, so
after an edit of the law alone the old machine code would be loaded from the cache.
Here the cache directory is named after a SHA-256 of every kernel source
(``kernels/*.py``, the CUDA kernels' ``kernels/cuda.py`` among them), so any change
compiles afresh, and every command, test and Dask worker of one version shares one cache.
``NUMBA_CACHE_DIR`` set by the user wins.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path


def cache_dir(package: Path | None = None) -> Path:
    """The cache directory of the kernels under ``package`` (default: this one)."""
    here = Path(__file__).parent if package is None else Path(package)
    h = hashlib.sha256()
    for p in sorted(here.glob("kernels/*.py")):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return root / "graindrag-numba" / h.hexdigest()[:16]


def configure() -> None:
    # Numba's OpenMP threads sleep when idle instead of spinning (libgomp reads this when
    # the threading layer starts, at the first parallel kernel).  Uncontended the step
    # rate is the same within this VM's noise (7,900 grains: 0.57-0.89 ms a step either
    # way); with more threads than cores (a Dask sweep's workers, the test suite's child
    # process beside it) spinning threads starve each other: a one-grain test measured
    # 2.4 s passive and over 300 s spinning while a study ran on the same 2 cores.  A
    # value the user sets wins.
    if "OMP_WAIT_POLICY" not in os.environ:
        os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
        # marked, so that a LAMMPS started from here (lammps.bridge.run_mpi) runs with
        # its own default rather than graindrag's choice
        os.environ["GRAINDRAG_SET_OMP_WAIT_POLICY"] = "1"
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    path = str(cache_dir())
    os.environ["NUMBA_CACHE_DIR"] = path  # for processes started from this one
    if "numba" in sys.modules:  # imported before graindrag: set its config as well
        from numba.core import config

        config.CACHE_DIR = path
