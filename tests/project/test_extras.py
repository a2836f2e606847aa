"""`pip install graindrag` is the engine and experiments: a scenario is poured, run and
recorded (netCDF) and snapshotted (VTK) with none of the extras' packages importable; the
commands that need an extra refuse in one line naming it."""

import subprocess
import sys
import textwrap

import pytest

from graindrag import extras
from helpers import ROOT, small

# every package an extra brings (pyproject.toml), made unimportable in the child
BLOCKED = sorted(
    {m.split(".")[0] for ms in extras.MODULES.values() for m in ms if m != "numba.cuda"}
    | {"mpi4py", "numba_cuda"}
)

CHILD = textwrap.dedent("""
    import sys
    # a None in sys.modules is how Python marks a module absent: import raises
    # ModuleNotFoundError and importlib.util.find_spec answers None, as when not installed
    for name in sys.argv[1].split(","):
        sys.modules[name] = None
    sys.argv = ["graindrag", *sys.argv[2:]]
    from graindrag.cli import app
    app()
""")


def _graindrag(*args, cwd, env=None):
    return subprocess.run(
        [sys.executable, "-c", CHILD, ",".join(BLOCKED), *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=900,
    )


@pytest.fixture
def core_env(tmp_path, monkeypatch):
    import os

    return dict(os.environ, GRAINDRAG_CACHE=str(tmp_path / "cache"))


@pytest.mark.slow
def test_a_scenario_runs_and_records_without_any_extra(tmp_path, core_env):
    sc = small(output={"record_every_steps": 20, "snapshot_every_steps": 200})
    p = tmp_path / "small.toml"
    p.write_text(sc.to_toml())
    r = _graindrag("run", p, "--out", tmp_path / "runs", cwd=tmp_path, env=core_env)
    assert r.returncode == 0, r.stdout + r.stderr
    ncs = list((tmp_path / "runs").glob("test-*.nc"))
    assert len(ncs) == 1
    import xarray as xr

    with xr.open_dataset(ncs[0]) as ds:
        assert ds.sizes["time"] > 5 and bool((ds["drag_N"] != 0).any())
    assert list((tmp_path / "runs").rglob("*.vtu")), "no VTK snapshot written"


@pytest.mark.parametrize(
    "command,extra",
    [
        (["study", "steady", "--dry-run"], "studies"),
        (["demo"], "studies"),
        (["report", "."], "studies"),
        (["repose", "report", "."], "studies"),
    ],
)
@pytest.mark.slow
def test_a_command_that_needs_an_extra_refuses_in_one_line(tmp_path, core_env, command, extra):
    r = _graindrag(*command, cwd=tmp_path, env=core_env)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and f"[{extra}]" in lines[0] and "pip install" in lines[0], r.stderr
    assert "Traceback" not in r.stderr


def test_the_extras_modules_are_those_pyproject_declares():
    """extras.MODULES names an import of every distribution each extra installs (a package
    added to an extra and not here would be refused by nothing)."""
    import tomllib

    spec = tomllib.loads((ROOT / "pyproject.toml").read_text())
    opt = spec["project"]["optional-dependencies"]
    import_name = {
        "dask[distributed]": "dask",
        "lammps": "lammps",
        "mpich": None,
        "psutil": "psutil",
        "scipy": "scipy",
        "matplotlib": "matplotlib",
        "jinja2": "jinja2",
        "numba-cuda[cu12]": "numba.cuda",
    }
    for extra, mods in extras.MODULES.items():
        declared = {import_name[d.split(">")[0].split("=")[0]] for d in opt[extra]} - {None}
        assert declared <= set(mods), (extra, declared, mods)
    core = {d.split(">")[0] for d in spec["project"]["dependencies"]}
    assert not core & {"dask[distributed]", "scipy", "matplotlib", "jinja2", "psutil"}
