"""Engine benchmark: graindrag on all cores against LAMMPS with 1 and 2 MPI ranks.

Usage:  graindrag bench [--sizes 20000 150000 500000] [--out bench/results/engine.json]
        graindrag bench --device cuda --sizes 150000 500000   (CUDA engine beside the CPU's)
   or:  python bench/engine.py ...

For each size, on the identical state, interleaved in one run:
  * rest: a settled dense bed (thesis grain, dt = 1e-5 s), no list rebuilds;
  * flow: a bed in mid-pour (grains raining onto the bed), with list rebuilds.
Beds larger than the tile (about 20,000 grains, poured and settled once and
cached under bench/results/) are made by tiling it across the periodic x and z.

graindrag runs in a child process so that its peak memory can be measured:
bytes per particle = (peak RSS - RSS after imports, kernel compilation and the
input State) / N, i.e. what the engine itself adds for a bed the user holds.
LAMMPS runs the same deck as graindrag.lammps.bridge writes for the side-by-side
test (gran/hooke/history, granular floor, nve/sphere) with ``mpirun -np 1|2``;
its time is the "Loop time" of the timed ``run`` after a warm-up ``run``.
Figures: particle-steps per second, and the ratio graindrag / LAMMPS(2 ranks).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import graindrag as gd
from graindrag import bed
from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.experiment import insert_intruder
from graindrag.lammps import bridge as lammps_bridge
from graindrag.lammps.backend import as_lammps_runs_it
from graindrag.scenario import Scenario, preset
from graindrag.state import ContactHistory

D = 1.2e-3
R = 0.5 * D
TILE_D = 32  # tile footprint, grain diameters
DT = 1e-5


def tile_states(cache: Path):
    """(settled tile, mid-pour tile) as npz files, made once and cached."""
    rest, flow = cache / "tile_rest.npz", cache / "tile_flow.npz"
    if rest.exists() and flow.exists():
        return rest, flow
    cache.mkdir(parents=True, exist_ok=True)
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=TILE_D * D, length_z_m=TILE_D * D)
    rng = np.random.default_rng(2026)
    pos = gd.cubic_lattice(box, R, 1.1 * D, 24)
    st = gd.State.spheres(pos, R, [m], velocity_m_per_s=rng.normal(0, 0.05, pos.shape))
    sim = gd.Simulation(st, box, [m], DT)
    print(f"pouring the {sim.n}-grain tile ...", flush=True)
    sim.run(4000)
    save(flow, sim)
    for _ in range(100):
        sim.run(1000)
        d = sim.diagnostics()
        if (
            d["kinetic_translational_J"] / sim.n
            < 1e-9 * st.mass_kg[0] * STANDARD_GRAVITY_M_PER_S2 * D
        ):
            break
    print(f"tile settled after {sim.step_count} steps", flush=True)
    save(rest, sim)
    return rest, flow


def save(path, sim):
    s = sim.state
    np.savez(
        path,
        x=s.position_m,
        v=s.velocity_m_per_s,
        w=s.omega_rad_per_s,
        lx=sim.box.length_x_m,
        lz=sim.box.length_z_m,
    )


def tiled(path, n_target):
    """State arrays of the tile repeated a x c times (a * c * N_tile ~ n_target)."""
    t = np.load(path)
    n = len(t["x"])
    k = max(1, round(n_target / n))
    a = int(np.ceil(np.sqrt(k)))
    while k % a:
        a -= 1
    c = k // a
    lx, lz = float(t["lx"]), float(t["lz"])
    shifts = [(i * lx, 0.0, j * lz) for i in range(a) for j in range(c)]
    x = np.vstack([t["x"] + s for s in shifts])
    return x, np.tile(t["v"], (k, 1)), np.tile(t["w"], (k, 1)), a * lx, c * lz


CHILD = r"""
import json, sys, time, numba, numpy as np, psutil
import graindrag as gd
args = json.loads(sys.argv[1])
m = gd.thesis_grain()
# compile / load cached kernels on a tiny bed first: the baseline includes them
tb = gd.Box(length_x_m=8e-3, length_z_m=8e-3)
p = gd.cubic_lattice(tb, 6e-4, 1.3e-3, 2)
warm = gd.Simulation(gd.State.spheres(p, 6e-4, [m]), tb, [m], 1e-5)
warm.run(20)
warm.engine.rebuild()  # the one-pass build, and a re-sort, so that every kernel is loaded
warm.engine.neighbours.last_sort_step = -10**9
warm.engine.rebuild()
warm.run(20)
del warm
d = np.load(args["state"])
box = gd.Box(length_x_m=float(d["lx"]), length_z_m=float(d["lz"]))
st = gd.State.spheres(d["x"], 6e-4, [m], velocity_m_per_s=d["v"], omega_rad_per_s=d["w"])
del d
base = psutil.Process().memory_info().rss  # the user's State is not the engine's memory
if args.get("device") == "cuda":
    from numba import cuda
    free0 = cuda.current_context().get_memory_info()[0]
    sim = gd.Simulation(st, box, [m], 1e-5, device="cuda",
                        precision=args.get("precision", "double"))
else:
    sim = gd.Simulation(st, box, [m], 1e-5)
del st
sim.run(args["warmup"])
b0 = sim.n_builds
if args.get("device") == "cuda":
    cuda.synchronize()
t0 = time.perf_counter()
sim.run(args["steps"])
if args.get("device") == "cuda":
    cuda.synchronize()
el = time.perf_counter() - t0
if args.get("device") == "cuda":  # device memory the engine holds
    used = free0 - cuda.current_context().get_memory_info()[0]
else:
    # VmHWM: this process's own peak (ru_maxrss would include the parent's RSS at fork)
    peak = int([l for l in open("/proc/self/status")
                if l.startswith("VmHWM")][0].split()[1]) * 1024
    used = peak - base
print(json.dumps(dict(seconds=el, n=sim.n, builds=sim.n_builds - b0,
                      bytes_per_particle=used / sim.n, threads=numba.get_num_threads())))
"""


# ------------------------------------------------------------- the drag run (issue 38)
def drag_state(cache: Path, seed: int = 0, scenario: Path | None = None) -> Path:
    """The standard bed (scenario preset ``standard``, or the scenario file ``scenario``,
    as the LAMMPS backend runs it: one gamma_n, the intruder inserted by deleting the
    grains it overlaps; ``bed.seed`` = ``seed``) with the intruder held in it and
    resettled for ``motion.settle_time_s``, then quenched and resettled as long again:
    an npz of the state by id (the intruder last, driven) and the scenario, made once and
    cached.  The bed is the bed cache's (``$GRAINDRAG_CACHE``: the studies' beds),
    poured there if not cached."""
    base = preset("standard") if scenario is None else Scenario.load(scenario)
    sc = as_lammps_runs_it(base.with_changes(bed={"seed": seed}))
    path = cache / f"drag_{sc.digest()}-v2.npz"
    if path.exists():
        return path
    cache.mkdir(parents=True, exist_ok=True)
    state, centre, surface, _ = insert_intruder(sc)
    sim = bed.make_simulation(sc, state)
    settle = int(round(sc.motion.settle_time_s / sc.numerics.dt_s))
    print(f"settling the standard bed ({sim.n} particles) around the intruder ...", flush=True)
    sim.run(settle)
    sim.stop_grains()
    sim.run(settle)
    s = sim.state
    h = s.history
    np.savez(
        path,
        x=s.position_m,
        v=s.velocity_m_per_s,
        w=s.omega_rad_per_s,
        hist_pairs=h.pair_ids,
        hist_pair_xi=h.pair_xi_m,
        hist_floor=h.floor_ids,
        hist_floor_xi=h.floor_xi_m,
        r=s.radius_m,
        m=s.mass_kg,
        species=s.species,
        driven=s.driven,
        lx=sim.box.length_x_m,
        lz=sim.box.length_z_m,
        D=sc.intruder.diameter_m,
        seed=seed,
        scenario=sc.to_toml(),
    )
    return path


def drag_velocity(froude: float, diameter_m: float) -> float:
    """The intruder's speed at Fr = 2 v / sqrt(g R)."""
    return froude * (STANDARD_GRAVITY_M_PER_S2 * 0.5 * diameter_m) ** 0.5 / 2


def drag_simulation(state_npz, froude: float, sleep: bool):
    """The drag run's Simulation: the standard bed's state, the intruder moving along +x at
    Fr (its velocity set: LAMMPS's ``fix move linear`` reads it), ``lammps_gran``
    damping (as the deck), sleeping grains at the scenario's default thresholds when
    ``sleep``."""
    d = np.load(state_npz)
    sc = Scenario.from_toml(str(d["scenario"]))
    v = np.array(d["v"])
    k = np.flatnonzero(d["driven"])
    u = drag_velocity(froude, float(d["D"]))
    v[k] = [u, 0.0, 0.0]
    mats = [sc.grains.material(), sc.intruder.material()]
    st = gd.State(
        d["x"],
        v,
        d["w"],
        d["r"],
        d["m"],
        d["species"],
        d["driven"],
        ContactHistory(d["hist_pairs"], d["hist_pair_xi"], d["hist_floor"], d["hist_floor_xi"]),
    )  # (a LAMMPS data file has none)
    box = gd.Box(length_x_m=float(d["lx"]), length_z_m=float(d["lz"]))
    sim = gd.Simulation(
        st,
        box,
        mats,
        sc.numerics.dt_s,
        damping="lammps_gran",
        skin_m=sc.numerics.skin_fraction * sc.grains.diameter_m,
    )
    x0 = st.position_m[k].copy()
    sim.prescribe(
        k,
        lambda t: (
            x0 + np.outer(np.ones(len(k)), [u * t, 0.0, 0.0]),
            np.tile([u, 0.0, 0.0], (len(k), 1)),
        ),
    )
    if sleep:
        th = sc.with_changes(numerics={"sleep": True}).sleep_thresholds()
        sim.set_sleep(th)
    return sim


CHILD_DRAG = r"""
import hashlib, json, sys, time, numba, numpy as np
from graindrag.benchmark import drag_simulation
args = json.loads(sys.argv[1])
sim = drag_simulation(args["state"], args["froude"], args["sleep"])
sim.run(20)   # kernels compiled or loaded
sim.run(args["warmup"] - 20)
b0 = sim.n_builds
asleep = []
t0 = time.perf_counter()
chunk = max(1, args["steps"] // 20)
done = 0
busy = cpu = 0.0
while done < args["steps"]:
    c = min(chunk, args["steps"] - done)
    t1, c1 = time.perf_counter(), time.process_time()
    sim.run(c)
    busy += time.perf_counter() - t1
    cpu += time.process_time() - c1  # (on a loaded machine: the time it ran, not waited)
    done += c
    asleep.append(sim.asleep_count / sim.n)
# the run's end state by id: two codes that ran the same run bit for bit give one digest
end = hashlib.sha256()
for a in (sim.position_m, sim.velocity_m_per_s, sim.omega_rad_per_s):
    end.update(np.ascontiguousarray(a).tobytes())
print(json.dumps(dict(seconds=busy, cpu_seconds=cpu, n=sim.n, builds=sim.n_builds - b0,
                      asleep_share=float(np.mean(asleep)), asleep_last=asleep[-1],
                      asleep_shares=asleep, threads=numba.get_num_threads(),
                      end_state_sha256=end.hexdigest())))
"""


def run_graindrag_drag(state_npz, froude, steps, warmup, sleep, src=None):
    """One drag run timed in a child process (``CHILD_DRAG``); ``src``: with the package
    found there (another checkout's ``src``: its code on the same run) instead of this
    one."""
    env = None
    if src is not None:
        env = dict(os.environ, PYTHONPATH=str(Path(src).resolve()))
        env.pop("NUMBA_CACHE_DIR", None)  # (that code's own kernels' cache)
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            CHILD_DRAG,
            json.dumps(
                dict(state=str(state_npz), froude=froude, steps=steps, warmup=warmup, sleep=sleep)
            ),
        ],
        check=True,
        capture_output=True,
        text=True,
        env=env,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def run_lammps_drag(state_npz, froude, steps, warmup, ranks, workdir):
    """The same drag run in LAMMPS (``lammps.bridge.input_deck``: the intruder moving on at
    its velocity, ``fix move linear``), timed as ``run_lammps`` times the others."""
    sim = drag_simulation(state_npz, froude, sleep=False)
    data = Path(workdir) / f"drag{froude}.data"
    if not data.exists():
        lammps_bridge.write_data_file(data, sim)
    deck = lammps_bridge.input_deck(sim, str(data), warmup)
    deck.append(f"run {steps}")
    deck_path = Path(workdir) / f"in.drag{froude}"
    deck_path.write_text("\n".join(deck) + "\n")
    loops = lammps_bridge.run_mpi(deck_path, ranks, Path(workdir) / f"log.drag{froude}.{ranks}")
    return dict(seconds=loops[-1]["seconds"], n=loops[-1]["atoms"], ranks=ranks)


def drag_rows(args):
    """The drag-run case: for each Froude number, interleaved ``--repeats`` times, the
    engine without sleep, with sleep, with sleep in the code of ``--drag-baseline-src``
    (if given: another checkout on the same run, e.g. the last release's), and LAMMPS
    with each of ``--ranks``."""
    if args.drag_state is not None:
        state = args.drag_state
    else:
        state = drag_state(args.out.parent, args.drag_seed, args.drag_scenario)
    base = args.drag_baseline_src
    rows = []
    for fr in args.froude:
        with tempfile.TemporaryDirectory() as tmp:
            times = {
                "graindrag": [],
                "graindrag_sleep": [],
                **({"graindrag_sleep_baseline": []} if base else {}),
                **{f"lammps_{r}": [] for r in args.ranks},
            }
            cpu = {k: [] for k in times if k.startswith("graindrag")}
            share, share_base, same_run = [], [], []
            for _ in range(args.repeats):
                g = run_graindrag_drag(state, fr, args.drag_steps, args.drag_warmup, False)
                times["graindrag"].append(g["seconds"])
                cpu["graindrag"].append(g["cpu_seconds"])
                gs = run_graindrag_drag(state, fr, args.drag_steps, args.drag_warmup, True)
                times["graindrag_sleep"].append(gs["seconds"])
                cpu["graindrag_sleep"].append(gs["cpu_seconds"])
                share.append(gs["asleep_share"])
                if base:
                    gb = run_graindrag_drag(
                        state, fr, args.drag_steps, args.drag_warmup, True, src=base
                    )
                    times["graindrag_sleep_baseline"].append(gb["seconds"])
                    cpu["graindrag_sleep_baseline"].append(gb["cpu_seconds"])
                    share_base.append(gb["asleep_share"])
                    same_run.append(gb["end_state_sha256"] == gs["end_state_sha256"])
                for r in args.ranks:
                    times[f"lammps_{r}"].append(
                        run_lammps_drag(state, fr, args.drag_steps, args.drag_warmup, r, tmp)[
                            "seconds"
                        ]
                    )
            n = g["n"]
            row = dict(
                size=n,
                case=f"drag Fr {fr:g}",
                froude=fr,
                steps=args.drag_steps,
                warmup_steps=args.drag_warmup,
                repeats=args.repeats,
                asleep_share=share,
                graindrag_threads=g["threads"],
                graindrag_builds=g["builds"],
                graindrag_sleep_builds=gs["builds"],
            )
            for name, ts in times.items():
                row[f"{name}_pstep_per_s"] = n * args.drag_steps / float(np.min(ts))
                row[f"{name}_seconds"] = ts
            row["sleep_gain"] = row["graindrag_sleep_pstep_per_s"] / row["graindrag_pstep_per_s"]
            # per CPU second of the process (the time it ran, not waited; under heavy
            # load still 20 % apart between repeats: scripts/sleep_gain.py compares within
            # one process, bench/README.md)
            for name, ts in cpu.items():
                row[f"{name}_cpu_seconds"] = ts
                row[f"{name}_pstep_per_cpu_s"] = n * args.drag_steps / float(np.min(ts))
            row["sleep_gain_cpu"] = (
                row["graindrag_sleep_pstep_per_cpu_s"] / row["graindrag_pstep_per_cpu_s"]
            )
            row["asleep_shares_last_run"] = gs["asleep_shares"]
            if base:
                row["baseline_src"] = str(base)
                row["baseline_asleep_share"] = share_base
                row["baseline_sleep_gain"] = (
                    row["graindrag_sleep_baseline_pstep_per_s"] / row["graindrag_pstep_per_s"]
                )
                row["sleep_vs_baseline_sleep"] = (
                    row["graindrag_sleep_pstep_per_s"] / row["graindrag_sleep_baseline_pstep_per_s"]
                )
                row["sleep_vs_baseline_sleep_cpu"] = (
                    row["graindrag_sleep_pstep_per_cpu_s"]
                    / row["graindrag_sleep_baseline_pstep_per_cpu_s"]
                )
                # the end states' digests equal: both codes ran the same run bit for bit
                row["baseline_same_run_bit_for_bit"] = same_run
            if 2 in args.ranks:
                row["ratio_vs_lammps_2"] = (
                    row["graindrag_pstep_per_s"] / row["lammps_2_pstep_per_s"]
                )
                row["sleep_ratio_vs_lammps_2"] = (
                    row["graindrag_sleep_pstep_per_s"] / row["lammps_2_pstep_per_s"]
                )
            rows.append(row)
            print(json.dumps(row), flush=True)
    return rows


def run_graindrag(state_npz, steps, warmup, device="cpu", precision="double"):
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            CHILD,
            json.dumps(
                dict(
                    state=str(state_npz),
                    steps=steps,
                    warmup=warmup,
                    device=device,
                    precision=precision,
                )
            ),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def run_lammps(state_npz, steps, warmup, ranks, workdir, threads=0):
    d = np.load(state_npz)
    m = gd.thesis_grain()
    box = gd.Box(length_x_m=float(d["lx"]), length_z_m=float(d["lz"]))
    st = gd.State.spheres(d["x"], R, [m], velocity_m_per_s=d["v"], omega_rad_per_s=d["w"])
    sim = gd.Simulation(st, box, [m], DT)
    data = Path(workdir) / "bed.data"
    if not data.exists():
        lammps_bridge.write_data_file(data, sim)
    deck = lammps_bridge.input_deck(sim, str(data), warmup)
    deck.append(f"run {steps}")
    deck_path = Path(workdir) / "in.bench"
    deck_path.write_text("\n".join(deck) + "\n")
    loops = lammps_bridge.run_mpi(
        deck_path, ranks, Path(workdir) / f"log.{ranks}.{threads}", threads=threads
    )
    return dict(seconds=loops[-1]["seconds"], n=loops[-1]["atoms"], ranks=ranks, threads=threads)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20000, 150000, 500000])
    ap.add_argument(
        "--cases",
        nargs="+",
        choices=["rest", "flow", "drag"],
        default=["rest", "flow", "drag"],
        help="drag: the standard bed (about 42k grains) with the intruder moving "
        "at each --froude, without and with sleeping grains (issue 38)",
    )
    ap.add_argument(
        "--froude",
        type=float,
        nargs="+",
        default=[0.3, 3.0],
        help="the drag case's intruder speeds, Fr = 2 v / sqrt(g R)",
    )
    ap.add_argument("--drag-steps", type=int, default=2000, help="the drag case's timed steps")
    ap.add_argument(
        "--drag-warmup",
        type=int,
        default=2000,
        help="the drag case's steps before the timing (the intruder moving, the "
        "grains falling asleep)",
    )
    ap.add_argument("--drag-seed", type=int, default=0, help="the standard bed's seed")
    ap.add_argument(
        "--drag-state",
        type=Path,
        default=None,
        help="the drag case's state (an npz of drag_state; default: made from the "
        "scenario and cached beside --out)",
    )
    ap.add_argument(
        "--drag-baseline-src",
        type=Path,
        default=None,
        help="also time the drag case with sleep in the code of this other checkout's "
        "src folder (e.g. main's), interleaved, and say whether its run was the same "
        "bit for bit",
    )
    ap.add_argument(
        "--drag-scenario",
        type=Path,
        default=None,
        help="the drag case's scenario (TOML; default the preset 'standard')",
    )
    ap.add_argument(
        "--particle-steps",
        type=float,
        default=5e7,
        help="timed particle-steps per run (steps = this / N, 50..2000)",
    )
    ap.add_argument(
        "--ranks",
        type=int,
        nargs="*",
        default=None,
        help="LAMMPS ranks (default 1 2; none with --device cuda)",
    )
    ap.add_argument(
        "--omp",
        type=int,
        default=None,
        help="also LAMMPS's OPENMP package on 1 rank with this many threads "
        "(default: all cores; 0: not run)",
    )
    ap.add_argument(
        "--device",
        choices=["cpu", "cuda"],
        default="cpu",
        help="cuda: time the CUDA engine beside the CPU engine on this machine",
    )
    ap.add_argument(
        "--repeats",
        type=int,
        default=2,
        help="interleaved repetitions; each engine's fastest is reported",
    )
    ap.add_argument("--out", type=Path, default=Path("bench/results/engine.json"))
    args = ap.parse_args(argv)
    if args.ranks is None:
        args.ranks = [] if args.device == "cuda" else [1, 2]
    if args.omp is None:
        args.omp = 0 if args.device == "cuda" else (os.cpu_count() or 1)
    rows = []
    tiles = [c for c in args.cases if c in ("rest", "flow")]
    rest_tile, flow_tile = tile_states(args.out.parent) if tiles else (None, None)
    for n_target in args.sizes if tiles else ():
        steps = int(min(2000, max(50, args.particle_steps / n_target)))
        for case, tile in (("rest", rest_tile), ("flow", flow_tile)):
            if case not in args.cases:
                continue
            with tempfile.TemporaryDirectory() as tmp:
                x, v, w, lx, lz = tiled(tile, n_target)
                state = Path(tmp) / "state.npz"
                np.savez(state, x=x, v=v, w=w, lx=lx, lz=lz)
                n = len(x)
                row = dict(size=n, case=case, steps=steps, repeats=args.repeats)
                times = {"graindrag": [], **{f"lammps_{r}": [] for r in args.ranks}}
                omp_key = f"lammps_omp{args.omp}" if args.omp else None
                if omp_key:
                    times[omp_key] = []
                if args.device == "cuda":
                    times["graindrag_cuda"] = []
                    times["graindrag_cuda_single"] = []
                for _ in range(args.repeats):  # interleaved: graindrag, LAMMPS 1, LAMMPS 2, ...
                    g = run_graindrag(state, steps, warmup=20)
                    times["graindrag"].append(g["seconds"])
                    if args.device == "cuda":
                        gc = run_graindrag(state, 10 * steps, warmup=20, device="cuda")
                        times["graindrag_cuda"].append(gc["seconds"] / 10)
                        row["cuda_bytes_per_particle"] = gc["bytes_per_particle"]
                        gs = run_graindrag(
                            state, 10 * steps, warmup=20, device="cuda", precision="single"
                        )
                        times["graindrag_cuda_single"].append(gs["seconds"] / 10)
                        row["cuda_single_bytes_per_particle"] = gs["bytes_per_particle"]
                    for r in args.ranks:
                        times[f"lammps_{r}"].append(run_lammps(state, steps, 20, r, tmp)["seconds"])
                    if omp_key:  # 1 rank, OpenMP threads (pair gran/hooke/history/omp ...)
                        times[omp_key].append(
                            run_lammps(state, steps, 20, 1, tmp, threads=args.omp)["seconds"]
                        )
                for name, ts in times.items():  # fastest repetition: least disturbed
                    row[f"{name}_pstep_per_s"] = n * steps / float(np.min(ts))
                    row[f"{name}_seconds"] = ts
                row["graindrag_threads"] = g["threads"]
                row["graindrag_builds"] = g["builds"]
                row["graindrag_bytes_per_particle"] = g["bytes_per_particle"]
                if 2 in args.ranks:
                    row["ratio_vs_lammps_2"] = (
                        row["graindrag_pstep_per_s"] / row["lammps_2_pstep_per_s"]
                    )
                if omp_key:
                    row["lammps_omp_threads"] = args.omp
                    row["ratio_vs_lammps_omp"] = (
                        row["graindrag_pstep_per_s"] / row[f"{omp_key}_pstep_per_s"]
                    )
                rows.append(row)
                print(json.dumps(row), flush=True)
    if "drag" in args.cases and args.device == "cpu":
        rows += drag_rows(args)
    meta = dict(
        machine=platform.node(),
        processor=platform.processor() or platform.machine(),
        cpu_model=cpu_model(),
        cpus=os.cpu_count(),
        python=platform.python_version(),
        graindrag=gd.__version__,
        date=time.strftime("%Y-%m-%d %H:%M"),
        dt_s=DT,
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(json.dumps(dict(meta=meta, rows=rows), indent=2))
    os.replace(tmp, args.out)
    print_table(rows)


def cpu_model() -> str:
    """The CPU's model name with its family and model numbers (/proc/cpuinfo; a VM may
    hide the name: "AMD EPYC", "Intel(R) Xeon(R) Processor"), or "" where unreadable."""
    try:
        info = {}
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            k, _, v = line.partition(":")
            info.setdefault(k.strip(), v.strip())
        return (
            f"{info.get('model name', '?')} (family {info.get('cpu family', '?')}, "
            f"model {info.get('model', '?')})"
        )
    except OSError:
        return ""


def print_table(rows):
    if rows and "graindrag_cuda_pstep_per_s" in rows[0]:
        print(
            f"{'N':>8} {'case':>5} {'CPU engine':>11} {'CUDA double':>12} "
            f"{'CUDA single':>12} {'GPU B/part':>10}"
        )
        for r in rows:
            print(
                f"{r['size']:>8} {r['case']:>5} {r['graindrag_pstep_per_s']:>11.3e} "
                f"{r['graindrag_cuda_pstep_per_s']:>12.3e} "
                f"{r['graindrag_cuda_single_pstep_per_s']:>12.3e} "
                f"{r.get('cuda_bytes_per_particle', float('nan')):>10.0f}"
            )
        return
    drag = [r for r in rows if r["case"].startswith("drag")]
    rows = [r for r in rows if not r["case"].startswith("drag")]
    if drag:
        print(
            f"{'N':>8} {'case':>11} {'steps':>5} {'graindrag':>11} {'+ sleep':>11} "
            f"{'asleep':>6} {'gain':>5} {'LAMMPS-2':>11} {'ratio':>6} {'r-sleep':>7}"
        )
        for r in drag:
            print(
                f"{r['size']:>8} {r['case']:>11} {r['steps']:>5} "
                f"{r['graindrag_pstep_per_s']:>11.3e} "
                f"{r['graindrag_sleep_pstep_per_s']:>11.3e} "
                f"{np.mean(r['asleep_share']):>6.2f} {r['sleep_gain']:>5.2f} "
                f"{r.get('lammps_2_pstep_per_s', float('nan')):>11.3e} "
                f"{r.get('ratio_vs_lammps_2', float('nan')):>6.2f} "
                f"{r.get('sleep_ratio_vs_lammps_2', float('nan')):>7.2f}"
            )
            if "baseline_src" in r:
                print(
                    f"{'':>8} {'baseline':>11} {'':>5} {'':>11} "
                    f"{r['graindrag_sleep_baseline_pstep_per_s']:>11.3e} "
                    f"{np.mean(r['baseline_asleep_share']):>6.2f} "
                    f"{r['baseline_sleep_gain']:>5.2f}  (this code / the baseline's, both "
                    f"with sleep: {r['sleep_vs_baseline_sleep']:.2f}, per CPU second "
                    f"{r['sleep_vs_baseline_sleep_cpu']:.2f}; the same run bit for "
                    f"bit: {all(r['baseline_same_run_bit_for_bit'])})"
                )
    if not rows:
        return
    print(
        f"{'N':>8} {'case':>5} {'steps':>5} {'graindrag':>11} {'LAMMPS-1':>11} "
        f"{'LAMMPS-2':>11} {'LAMMPS-omp':>11} {'ratio':>6} {'r-omp':>6} {'B/part':>7}"
    )
    for r in rows:
        omp = r.get(f"lammps_omp{r.get('lammps_omp_threads')}_pstep_per_s", float("nan"))
        print(
            f"{r['size']:>8} {r['case']:>5} {r['steps']:>5} {r['graindrag_pstep_per_s']:>11.3e} "
            f"{r.get('lammps_1_pstep_per_s', float('nan')):>11.3e} "
            f"{r.get('lammps_2_pstep_per_s', float('nan')):>11.3e} {omp:>11.3e} "
            f"{r.get('ratio_vs_lammps_2', float('nan')):>6.2f} "
            f"{r.get('ratio_vs_lammps_omp', float('nan')):>6.2f} "
            f"{r['graindrag_bytes_per_particle']:>7.0f}"
        )


if __name__ == "__main__":
    main()
