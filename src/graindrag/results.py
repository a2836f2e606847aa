"""Results of a drag experiment: an xarray Dataset with units and provenance.

Written to netCDF (HDF5, via h5netcdf, gzip-compressed) atomically: to a unique
temporary name first, then renamed, so a crash never leaves a half-written file that
looks complete.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr

from graindrag import __version__
from graindrag._files import atomic_write

COLUMNS = [
    ("time_s", "s", "time since the intruder started moving"),
    ("x_m", "m", "intruder centre x (unwrapped)"),
    ("y_m", "m", "intruder centre y"),
    ("z_m", "m", "intruder centre z (unwrapped)"),
    ("vx_m_per_s", "m/s", ""),
    ("vy_m_per_s", "m/s", ""),
    ("vz_m_per_s", "m/s", ""),
    ("acceleration_m_per_s2", "m/s^2", "prescribed acceleration"),
    ("fx_N", "N", "contact force on the intruder"),
    ("fy_N", "N", ""),
    ("fz_N", "N", ""),
    ("tx_N_m", "N m", "contact torque on the intruder"),
    ("ty_N_m", "N m", ""),
    ("tz_N_m", "N m", ""),
    ("drag_N", "N", "-F . e, positive when opposing the motion along e"),
    ("drag_star", "1", "F* = drag / (m_p g)"),
    ("froude", "1", "Fr = 2 v / sqrt(g R)"),
    ("depth_m", "m", "depth of the intruder centre below the free surface"),
    ("displacement_m", "m", "distance travelled along the motion"),
    ("contacts", "1", "grains touching the intruder"),
    ("grains_comoving_10", "1", "grains whose velocity along e exceeds 10 % of the intruder's"),
    ("grains_comoving_25", "1", "... 25 % of the intruder's"),
    ("grains_comoving_50", "1", "... 50 % of the intruder's"),
]
COMOVING_FRACTIONS = (0.1, 0.25, 0.5)


def build_info() -> dict:
    """What rounds this run's arithmetic besides its inputs: the versions of Numba, LLVM
    (llvmlite) and NumPy, the CPU the kernels were compiled for (fastmath lets LLVM fuse
    and reorder per CPU) and the Numba thread count. Runs of one scenario digest agree bit
    for bit only where these agree."""
    import llvmlite
    import numba

    try:
        import llvmlite.binding as ll

        cpu = ll.get_host_cpu_name()
    except Exception:  # pragma: no cover - llvmlite without a native target
        cpu = "unknown"
    return dict(
        numba=numba.__version__,
        llvmlite=llvmlite.__version__,
        numpy=np.__version__,
        cpu=cpu,
        numba_threads=int(numba.get_num_threads()),
    )


def code_version() -> str:
    """The source this graindrag runs from: ``commit <hash> tree <hash>`` of its git
    checkout (the tree hash names the content: a branch rebuilt elsewhere from the same
    files has the same tree), with ``+dirty`` when tracked files differ from it; else the
    package version."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD", "HEAD^{tree}"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=10,
        )
        if head.returncode != 0:
            return __version__
        commit, tree = head.stdout.split()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "."],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=10,
        )
        return f"commit {commit} tree {tree}" + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return __version__


class Results:
    """Time series of one run plus its provenance; ``dataset`` is an xarray.Dataset."""

    def __init__(self, dataset: xr.Dataset):
        self.dataset = dataset
        self.bed_report = None

    def add_frame(self, frame: dict):
        """Attach a snapshot of fields (``graindrag.experiment.field_frame``) to the dataset."""
        for name, (dims, values, attrs) in frame.items():
            self.dataset[name] = (dims, values, attrs)

    @classmethod
    def from_rows(cls, rows: np.ndarray, sc) -> "Results":
        rows = rows.reshape(-1, len(COLUMNS))
        t = rows[:, 0]
        data = {
            name: ("time", rows[:, c], {"units": u, "long_name": doc or name})
            for c, (name, u, doc) in enumerate(COLUMNS)
            if c > 0
        }
        ds = xr.Dataset(data, coords={"time": ("time", t, {"units": "s"})})
        ds.attrs.update(
            scenario_toml=sc.to_toml(),
            scenario_digest=sc.digest(),
            bed_digest=sc.bed_digest(),
            seed=sc.bed.seed,
            graindrag_version=__version__,
            motion=sc.motion.kind,
            title=f"graindrag drag run {sc.name}",
            build=json.dumps(build_info()),
            code_version=code_version(),
        )
        return cls(ds)

    def write(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        ds = self.dataset
        # gzip-compressed (a study's run files are committed with it): numbers only
        enc = {
            k: {"zlib": True, "complevel": 6}
            for k, v in ds.variables.items()
            if v.dtype.kind in "fiu" and v.ndim > 0
        }
        atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf", encoding=enc))
        return path

    @classmethod
    def read(cls, path) -> "Results":
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            return cls(ds.load())

    def steady_mean(self, skip_fraction: float = 0.5):
        """Mean F* and its standard error from block averages over the last part of the run."""
        fs = self.dataset["drag_star"].values
        tail = fs[int(len(fs) * skip_fraction) :]
        nb = max(2, min(10, len(tail) // 4))
        blocks = np.array_split(tail, nb)
        means = np.array([b.mean() for b in blocks if len(b)])
        return float(tail.mean()), float(means.std(ddof=1) / np.sqrt(len(means)))
