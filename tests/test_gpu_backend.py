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
def comparison():
    return simulated(150, 120)


def test_cuda_engine_equals_cpu_engine_to_round_off_through_rebuilds(comparison):
    c = comparison
    assert c["builds_cuda"] >= 3 and c["builds_cpu"] >= 3  # several rebuilds on the way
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


def test_cuda_engine_checkpoint_restores_bit_for_bit(comparison):
    assert comparison["restore_dx"] == 0.0


def test_cuda_engine_stops_a_blow_up_naming_the_particle():
    out = simulated("blowup", timeout=300)
    assert out["blowup"] is not None and "overlap" in out["blowup"]
    assert "particle 0" in out["blowup"] or "particle 1" in out["blowup"]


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
