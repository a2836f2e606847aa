"""Record (or check) the reference of ``tests/experiments/test_experiment_loop.py``: small drag runs
through ``graindrag run`` and ``experiment.run``, each dataset's every variable as a
SHA-256 of its bytes, and two checkpoints a run wrote part-way.

Written for issue 36 item 2 (the experiment as operations on triggers). The reference
in ``experiment_loop_reference.json`` was recorded by the code before that change
(commit 1d7ce8d, the hand-scheduled loop of ``experiment.run``) with::

    git archive 1d7ce8d src | tar -x -C /tmp/ref
    PYTHONPATH=/tmp/ref/src python tests/data/record_experiment_loop_reference.py record

and the refactored code gives the same bits (``... check``, or the test). Another build's
series (``other_builds``: the tests' one Numba thread per pytest-xdist worker on 2 cores) is
added by the same code with ``... add`` (``NUMBA_NUM_THREADS=1``), the checkpoints kept.
The run of a case depends on the build (a pour is reproduced bit for bit only by the same build:
docs/guide/experiments.md), so the JSON keeps the build it was recorded with; the test
compares bits only on that build. The checkpoints (``experiment_loop_*.ckpt.npz``) are
the old code's, re-saved compressed (the same arrays and checksum): any build must
resume them.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REFERENCE = HERE / "experiment_loop_reference.json"
D = 1.2e-3
BED = {
    "length_x_m": 12 * D,
    "length_z_m": 12 * D,
    "height_m": 5 * D,
    "settle_kinetic_fraction": 1e-5,
    "settle_speed_m_per_s": 5e-3,
    "max_settle_time_s": 1.0,
}
INTRUDER = {"diameter_m": 2 * D, "depth_m": 2 * D, "grow_time_s": 0.005}
OMEGA = 200.0


def profile(t):
    """The Python callable of the ``profile`` case: v = 0.05 (1 - cos w t)."""
    return 0.05 * (t - np.sin(OMEGA * t) / OMEGA), 0.05 * (1 - np.cos(OMEGA * t))


def scenarios() -> dict:
    """The cases: name -> (scenario as a dict of changes to BED/INTRUDER, how it runs)."""
    steady = {
        "kind": "steady",
        "velocity_m_per_s": 0.05,
        "travel_m": 0.5 * D,
        "settle_time_s": 0.005,
    }
    return {
        # a steady run through `graindrag run`, settled to a speed limit (checks, quench),
        # checkpointed at every stop, snapshots at 50 steps (not a multiple of the samples)
        "steady-cli": (
            dict(
                motion=steady,
                output={
                    "record_every_steps": 20,
                    "checkpoint_every_s": 1e-9,
                    "snapshot_every_steps": 50,
                },
            ),
            "cli",
        ),
        # the ramp sampled every 5 steps after a lead-in at the initial speed
        "decelerating-lead-in": (
            dict(
                motion={
                    "kind": "accelerating",
                    "initial_velocity_m_per_s": 0.15,
                    "acceleration_m_per_s2": -20.0,
                    "final_velocity_m_per_s": 0.05,
                    "lead_in_m": 0.1 * D,
                    "travel_m": 0.6 * D,
                    "settle_time_s": 0.005,
                    "settle_speed_fraction": 0.0,
                },
                output={"record_every_steps": 20, "ramp_record_every_steps": 5},
            ),
            "python",
        ),
        # grown in place, an adaptive steady stop; twice with one settle reference: the
        # second run moves from the cached immersion
        "grow-adaptive": (
            dict(
                motion=dict(
                    steady,
                    travel_m=1.5 * D,
                    steady_error_fraction=0.5,
                    min_travel_m=0.2 * D,
                    settle_reference_speed_m_per_s=0.05,
                ),
                intruder={"insertion": "grow"},
                output={"record_every_steps": 10},
            ),
            "python",
        ),
        "grow-adaptive-from-cache": (
            dict(
                motion=dict(
                    steady,
                    travel_m=1.5 * D,
                    velocity_m_per_s=0.1,
                    steady_error_fraction=0.5,
                    min_travel_m=0.2 * D,
                    settle_reference_speed_m_per_s=0.05,
                ),
                intruder={"insertion": "grow"},
                output={"record_every_steps": 10},
            ),
            "python",
        ),
        # a vibrated floor: the layer profile over the last period before the motion
        "vibrated": (
            dict(
                floor={
                    "vibration_amplitude_m": 0.000199,
                    "vibration_frequency_hz": 50.0,
                    "vibration_time_s": 0.03,
                },
                motion=dict(steady, travel_m=0.25 * D),
            ),
            "python",
        ),
        # two intruders side by side
        "companions": (
            dict(
                bed={"length_z_m": 20 * D},
                companions=[{"across_m": 8 * D}],
                motion=dict(steady, travel_m=0.3 * D),
            ),
            "python",
        ),
        # a spring pulling a released intruder; a sphere dropped in, to rest or the time
        "spring": (
            dict(
                intruder={"insertion": "delete"},
                motion={
                    "kind": "spring",
                    "spring_stiffness_N_per_m": 10.0,
                    "puller_velocity_m_per_s": 0.2,
                    "travel_m": 0.3 * D,
                    "settle_time_s": 0.002,
                    "settle_speed_fraction": 0.0,
                },
            ),
            "python",
        ),
        "free-drop": (
            dict(
                intruder={"insertion": "delete"},
                motion={
                    "kind": "free",
                    "drop_height_m": 0.01,
                    "max_time_s": 0.003,
                    "travel_m": 4 * D,
                    "settle_time_s": 0.002,
                    "settle_speed_fraction": 0.0,
                },
            ),
            "python",
        ),
        # a Python callable for the motion
        "profile": (dict(motion=dict(steady, travel_m=0.4 * D)), "profile"),
    }


def scenario(name: str):
    from graindrag.scenario import Scenario

    changes, _ = scenarios()[name]
    base = dict(name=name, bed=BED, intruder=INTRUDER)
    for k, v in changes.items():
        base[k] = {**base.get(k, {}), **v} if isinstance(v, dict) else v
    return Scenario.model_validate(base)


def digest(a) -> str:
    a = np.ascontiguousarray(np.asarray(a))
    if a.dtype.kind in "OUS":
        a = np.array([str(x) for x in a.ravel()])
    return hashlib.sha256(f"{a.dtype.str}|{a.shape}|".encode() + a.tobytes()).hexdigest()


def fingerprint(ds) -> dict:
    """Every variable and coordinate of a run's dataset as a SHA-256, and its run report
    (the wall-time and build attributes left out)."""
    out = {name: digest(ds[name].values) for name in sorted(ds.variables)}
    out["run_report"] = ds.attrs["run_report"]
    return out


def run_case(name: str, work: Path):
    """The case's dataset (and for `cli` its snapshots' names and SHA-256)."""
    from graindrag import experiment
    from graindrag.results import Results

    how = scenarios()[name][1]
    sc = scenario(name)
    extra = {}
    if name.endswith("-from-cache"):  # the run that settles the immersion first
        run_case(name.removesuffix("-from-cache"), work)
    if how == "cli":
        toml = work / f"{name}.toml"
        toml.write_text(sc.to_toml())
        out = work / "runs"
        p = subprocess.run(
            [sys.executable, "-m", "graindrag.cli", "run", str(toml), "--out", str(out)],
            capture_output=True,
            text=True,
            env=dict(os.environ),
        )
        assert p.returncode == 0, p.stdout + p.stderr
        ds = Results.read(out / f"{sc.name}-{sc.digest()}.nc").dataset
        snaps = sorted((out / f"{sc.name}-{sc.digest()}-snapshots").glob("*.dump"))
        extra["snapshots"] = {f.name: hashlib.sha256(f.read_bytes()).hexdigest() for f in snaps}
    elif how == "profile":
        ds = experiment.run(sc, profile=profile).dataset
    else:
        ds = experiment.run(sc).dataset
    return ds, extra


class Stop(Exception):
    pass


def old_checkpoints(work: Path) -> dict:
    """Two checkpoints the code wrote part-way: the steady run's after its 4th sample
    (stopped at the 5th), the grown run's during the growth (stopped at its 3rd save)."""
    from graindrag import experiment

    out = {}
    sc = scenario("steady-cli")
    path = work / "motion.ckpt.npz"

    def stop_at_fifth(sim, rec, moved, n):
        if len(rec.rows) == 5:
            raise Stop

    try:
        experiment.run(sc, checkpoint_path=path, progress=stop_at_fifth)
    except Stop:
        pass
    out["steady-cli"] = path
    sc = scenario("grow-adaptive").with_changes(output={"checkpoint_every_s": 1e-9})
    path = work / "grow.ckpt.npz"
    real, calls = experiment.save_checkpoint, []

    def save(*a, **k):
        real(*a, **k)
        calls.append(1)
        if len(calls) == 3:
            raise Stop

    experiment.save_checkpoint = save
    try:
        experiment.run(sc, checkpoint_path=path, use_cache=False)
    except Stop:
        pass
    finally:
        experiment.save_checkpoint = real
    out["grow-adaptive"] = path
    return out


def main(mode: str) -> int:
    from graindrag.results import build_info

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        os.environ["GRAINDRAG_CACHE"] = str(work / "cache")
        cases = {}
        for name in scenarios():
            ds, extra = run_case(name, work)
            cases[name] = dict(fingerprint(ds), **extra)
            print(f"{name}: {ds.sizes['time']} samples", flush=True)
        if mode == "record":
            for name, path in old_checkpoints(work).items():
                saved = dict(np.load(path))
                np.savez_compressed(HERE / f"experiment_loop_{name}.ckpt.npz", **saved)
                print(f"checkpoint of {name}: done = {int(saved['done'])}", flush=True)
    got = dict(
        build=build_info(), cases=cases, scenarios={n: scenario(n).to_toml() for n in scenarios()}
    )
    if mode == "add":  # this build's series beside the recorded one's (its checkpoints kept)
        ref = json.loads(REFERENCE.read_text())
        others = [b for b in ref.get("other_builds", []) if b["build"] != got["build"]]
        ref["other_builds"] = others + [dict(build=got["build"], cases=cases)]
        REFERENCE.write_text(json.dumps(ref, indent=1, sort_keys=True))
        return 0
    if mode == "record":
        REFERENCE.write_text(
            json.dumps(
                dict(got, recorded_by="commit 1d7ce8d (before issue 36 item 2)"),
                indent=1,
                sort_keys=True,
            )
        )
        return 0
    want = json.loads(REFERENCE.read_text())
    bad = [
        (n, k)
        for n, case in want["cases"].items()
        for k, v in case.items()
        if cases.get(n, {}).get(k) != v
    ]
    for n, k in bad:
        print(f"DIFFERS: {n}: {k}")
    print(f"{len(bad)} differences (build now {got['build']}, recorded {want['build']})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "check"))
