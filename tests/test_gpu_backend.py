"""The CUDA engine (issue 6), run under Numba's CUDA simulator where there is no GPU:
the same forces and trajectories as the CPU engine to round-off, through neighbour-list
rebuilds, with a driven intruder (a "large" body) ploughing through grains."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from graindrag.errors import ConfigError

HERE = Path(__file__).parent


def simulated(*args, timeout=900):
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1")
    p = subprocess.run([sys.executable, str(HERE / "gpu_check.py"), *map(str, args)], env=env,
                       capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, p.stdout + p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def checks():
    """Every simulated check in one process (the simulator's start-up is paid once)."""
    return simulated("ci", 150, 300, 120)


@pytest.fixture(scope="module")
def comparison(checks):
    return checks["double"]


def test_cuda_engine_equals_cpu_engine_to_round_off_through_rebuilds(comparison):
    c = comparison
    assert c["steps"] == 300
    assert c["builds_cuda"] >= 10 and c["builds_cpu"] >= 10  # many rebuilds on the way
    assert c["moved_over_d"] > 0.1                           # grains really moved
    assert c["contacts_cpu"] > 0 and c["contacts_cpu"] == c["contacts_cuda"]
    assert c["max_dx_over_d"] < 1e-11
    assert c["max_df_over_fmax"] < 1e-10
    assert c["intruder_contacts"][0] == c["intruder_contacts"][1] > 0


def test_cuda_engine_force_on_the_intruder_and_per_contact_forces(comparison):
    c = comparison
    fa, fb = c["intruder_force_cpu"], c["intruder_force_cuda"]
    scale = max(abs(v) for v in fa)
    assert scale > 0
    assert max(abs(a - b) for a, b in zip(fa, fb)) < 1e-10 * scale
    assert c["pairs_equal"] and c["n_pairs"] > 0 and 0 <= c["max_pair_force_diff"] < 1e-10
    assert c["floor_load_diff"] < 1e-12


def test_cuda_engine_prescribed_motion_of_many_bodies_path(checks):
    """Above SCALAR_BODIES bodies a motion goes to the device as one array: same run."""
    c = checks["copied_motion"]
    assert c["max_dx_over_d"] < 1e-11 and c["max_df_over_fmax"] < 1e-10
    fa, fb = c["intruder_force_cpu"], c["intruder_force_cuda"]
    assert max(abs(a - b) for a, b in zip(fa, fb)) <= 1e-10 * max(abs(v) for v in fa)
    assert c["builds_cuda"] == c["builds_cpu"] >= 2


def test_cuda_engine_checkpoint_restores_bit_for_bit(comparison):
    assert comparison["restore_dx"] == 0.0


def test_cuda_engine_stops_a_blow_up_naming_the_particle(checks):
    out = checks["blowup"]
    assert out["blowup"] is not None and "overlap" in out["blowup"]
    assert "particle 0" in out["blowup"] or "particle 1" in out["blowup"]


def test_device_scans_and_reductions_equal_numpy(checks):
    u = checks["units"]
    assert u["scan_ok"] == [True] * len(u["sizes"]) and len(u["sizes"]) == 8
    assert u["yrange_ok"]


def test_cuda_engine_per_sample_readers_equal_the_cpu_engine(comparison):
    """The recorder's reads (one body's rows, co-moving counts) come from the device alone."""
    c = comparison
    assert c["particle_rows_diff"] < 1e-10
    assert c["comoving_cpu"] == c["comoving_cuda"] and c["comoving_cpu"][0] > 0


def test_cuda_engine_device_memory_per_particle(comparison):
    """What a bed costs on the device (both neighbour lists counted): the figure behind
    the 'how large a bed fits' line in bench/README.md."""
    assert 100 < comparison["device_bytes_per_particle"] < 2000


def test_single_precision_error_on_the_verification_cases(checks):
    """precision="single" (float32 state, forces and histories) against the CPU engine in
    double: the bounds are the measured errors (docs/verification.md) with a margin of
    about 3; a lost history or a wrong cast fails them by orders of magnitude."""
    s = checks["single"]
    assert s["builds_cuda"] >= 3 and s["contacts_cpu"] == s["contacts_cuda"] > 0
    assert 0 < s["max_df_over_fmax"] < 2e-3
    assert 0 < s["max_dx_over_d"] < 6e-5
    assert s["max_pair_force_diff"] < 2e-3
    fa, fb = s["intruder_force_cpu"], s["intruder_force_cuda"]
    assert max(abs(a - b) for a, b in zip(fa, fb)) < 2e-3 * max(abs(v) for v in fa)
    # head-on collisions at a thesis bed's coordinates (x = 0.18 m): float32 positions
    # resolve the overlap to ~1e-8 m of ~1e-5 m (measured: restitution 0.65 %, contact
    # time 0.15 % off; against the floor, at y ~ r, 3e-5 and 1e-5)
    for name, bound_e, bound_t in (("pair", 0.02, 5e-3), ("floor", 1e-4, 1e-4)):
        e64, e32 = s[f"{name}_restitution"]
        t64, t32 = s[f"{name}_contact_time"]
        assert 0.6 < e64 < 0.8
        assert abs(e32 / e64 - 1) < bound_e and abs(t32 / t64 - 1) < bound_t
    assert s["restore_dx"] == 0.0


def test_every_cuda_kernel_compiles_for_the_h100_in_both_precisions():
    """numba-cuda's own compiler (NVVM, no GPU and no simulator) builds PTX for sm_90 of
    every kernel, double and single; in single precision the force kernel loads float32
    and computes in double, as documented."""
    p = subprocess.run([sys.executable, str(HERE / "gpu_ptx_check.py")], capture_output=True,
                       text=True, timeout=600, env={k: v for k, v in os.environ.items()
                                                    if k != "NUMBA_ENABLE_CUDASIM"})
    lines = [json.loads(line) for line in p.stdout.strip().splitlines()]
    assert [r["precision"] for r in lines] == ["float64", "float32"], p.stdout + p.stderr
    for r in lines:
        assert r["missing"] == [], r["missing"]  # a kernel without a case here
        bad = {k: v for k, v in r["kernels"].items() if not isinstance(v, int)}
        assert not bad, bad
        assert len(r["kernels"]) >= 18
    double, single = lines
    assert double["forces_arith"].get("f32", 0) == 0 and double["forces_loads"]["f32"] == 0
    assert single["forces_loads"]["f32"] > 0
    assert single["forces_arith"]["f64"] > 10 * single["forces_arith"].get("f32", 0)
    assert p.returncode == 0


def test_asking_for_cuda_without_a_gpu_is_a_clear_error():
    from graindrag import bed as B
    from graindrag.gpu.simulation import cuda_available
    from graindrag.scenario import preset

    if cuda_available():
        pytest.skip("this machine has a CUDA device")
    import numpy as np

    import graindrag as gd

    sc = preset("tiny").with_changes(numerics={"device": "cuda"})
    st = gd.State.spheres(np.array([[0.01, 0.01, 0.01]]), 6e-4, [sc.grains.material()])
    with pytest.raises(ConfigError, match="numerics.device"):
        B.make_simulation(sc, st, [sc.grains.material()])
    with pytest.raises(Exception, match="Verlet"):
        sc.with_changes(numerics={"integrator": "ab4", "dt_s": 2e-6})


def test_single_precision_is_a_cuda_option_and_named_when_wrong():
    import numpy as np

    import graindrag as gd
    from graindrag.gpu.simulation import CudaSimulation
    from graindrag.scenario import preset

    with pytest.raises(Exception, match="numerics.precision = 'single'"):  # pydantic wraps it
        preset("tiny").with_changes(numerics={"precision": "single"})
    assert preset("tiny").with_changes(
        numerics={"device": "cuda", "precision": "single"}).numerics.precision == "single"
    g = gd.thesis_grain()
    st = gd.State.spheres(np.array([[0.01, 0.01, 0.01]]), 6e-4, [g])
    with pytest.raises(ConfigError, match="precision.*'half'"):
        CudaSimulation(st, gd.Box(length_x_m=0.02, length_z_m=0.02), [g], 1e-5,
                       precision="half")
