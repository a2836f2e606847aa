"""What each optional part of graindrag needs beyond the engine and experiments
(``pip install graindrag``), and the one-line refusal when it is missing.

The extras are declared in pyproject.toml: ``studies`` (Dask, SciPy, matplotlib, Jinja2),
``lammps`` (LAMMPS, MPICH, psutil), ``cuda`` (numba-cuda), ``docs`` and ``test``.
"""

from __future__ import annotations

import importlib.util

from graindrag.errors import MissingExtra

#: the modules each extra provides, as ``import`` names
MODULES = {
    "studies": ("dask", "distributed", "scipy", "matplotlib", "jinja2"),
    "lammps": ("lammps", "psutil"),
    "cuda": ("numba.cuda",),
}


def missing(extra: str) -> list[str]:
    """The modules of ``extra`` that cannot be imported here."""
    out = []
    for name in MODULES[extra]:
        try:
            found = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):  # a parent package missing, or a None in sys.modules
            found = False
        if not found:
            out.append(name)
    return out


def require(extra: str, what: str) -> None:
    """Refuse ``what`` in one line (MissingExtra naming the extra and the missing modules)
    when the ``extra`` it needs is not installed."""
    gone = missing(extra)
    if gone:
        raise MissingExtra(
            f"{what} needs graindrag's [{extra}] extra "
            f"(pip install 'graindrag[{extra}]'): {', '.join(gone)} not installed"
        )
