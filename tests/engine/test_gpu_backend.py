"""The CUDA engine (issue 6), run under Numba's CUDA simulator where there is no GPU:
the same forces and trajectories as the CPU engine to round-off, through neighbour-list
rebuilds, with a driven intruder (a "large" body) ploughing through grains; single
precision's error; a slow grain far from the origin and a driven body across x = L
(issue 12)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from graindrag.errors import ConfigError
from helpers import ROOT

# Two kinds of bound below.  Derived ones are written as expressions of the run's scales:
EPS32 = 2.0**-24  # float32: a stored value is off by at most this fraction of it
EPS64 = 2.0**-53  # float64: the same for double
# Regression bounds are not derived: the CPU engine (a half list with spills) and the
# CUDA engine (a full row per thread) sum each particle's forces in a different order,
# and 119 colliding grains amplify that round-off over 300 steps by a factor no simple
# estimate gives.  They are the values measured under the simulator on 2026-12-16 (in
# brackets, 300 steps; the check runs 100 since 2026-12-25, 11 rebuilds: 6.1e-15 d,
# 9.7e-13), with a margin of about 100: a physics error (a lost history, a wrong cast,
# a missed pair) is 1e-6 or more.
REGRESSION_DX_OVER_D = 1e-11  # positions / d_p              [1.1e-13]
REGRESSION_DF_OVER_FMAX = 1e-10  # forces / the largest force   [1.4e-12; pairs 1.4e-12;
#                                    the intruder's 3.6e-14; the per-sample rows 1.3e-13]
REGRESSION_FLOOR_N = 1e-12  # floor force, N               [5.7e-15]


@pytest.fixture(scope="module")
def checks(simulated_cuda_checks):
    """Every simulated check in one process (the simulator's start-up is paid once),
    started in the background when the suite was collected (conftest)."""
    return simulated_cuda_checks


@pytest.fixture(scope="module")
def comparison(checks):
    return checks["double"]


def fewest_builds(c, steps):
    """Builds the driven intruder alone forces: one at the start, then one whenever it has
    moved more than skin / 2 (at most skin / 2 + v dt between two builds)."""
    v, dt = c["intruder_speed"], c["dt"]
    return 1 + int(v * steps * dt / (0.5 * c["skin"] + v * dt))


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_cuda_engine_equals_cpu_engine_to_round_off_through_rebuilds(comparison):
    c = comparison
    assert c["steps"] == 100
    # many rebuilds on the way (measured 11; 28 in 300 steps)
    assert c["builds_cuda"] == c["builds_cpu"] >= fewest_builds(c, 100) == 5
    # grains really moved (measured 0.30 d; precondition, not a bound)
    assert c["moved_over_d"] > 0.1
    assert c["contacts_cpu"] > 0 and c["contacts_cpu"] == c["contacts_cuda"]
    assert c["max_dx_over_d"] < REGRESSION_DX_OVER_D
    assert c["max_df_over_fmax"] < REGRESSION_DF_OVER_FMAX
    assert c["intruder_contacts"][0] == c["intruder_contacts"][1] > 0


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_cuda_engine_force_on_the_intruder_and_per_contact_forces(comparison):
    c = comparison
    fa, fb = c["intruder_force_cpu"], c["intruder_force_cuda"]
    scale = max(abs(v) for v in fa)
    assert scale > 0
    assert max(abs(a - b) for a, b in zip(fa, fb)) < REGRESSION_DF_OVER_FMAX * scale
    assert c["pairs_equal"] and c["n_pairs"] > 0
    assert 0 <= c["max_pair_force_diff"] < REGRESSION_DF_OVER_FMAX
    assert c["floor_load_diff"] < REGRESSION_FLOOR_N


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_cuda_engine_prescribed_motion_of_many_bodies_path(checks):
    """Above SCALAR_BODIES bodies a motion goes to the device as one array: same run."""
    c = checks["copied_motion"]  # measured 3.6e-16 d, 9.7e-14, 0 (30 steps)
    assert c["max_dx_over_d"] < REGRESSION_DX_OVER_D
    assert c["max_df_over_fmax"] < REGRESSION_DF_OVER_FMAX
    fa, fb = c["intruder_force_cpu"], c["intruder_force_cuda"]
    assert max(abs(a - b) for a, b in zip(fa, fb)) <= (
        REGRESSION_DF_OVER_FMAX * max(abs(v) for v in fa)
    )
    assert c["builds_cuda"] == c["builds_cpu"] >= fewest_builds(c, 30) == 2


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_cuda_engine_checkpoint_restores_bit_for_bit(comparison):
    assert comparison["restore_dx"] == 0.0


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_one_checkpoint_format_and_one_diagnostics_dict_across_devices(comparison):
    """Issue 14: both engines write the same portable checkpoint (state by id, springs,
    last forces) beside their own arrays, and either continues from the other's: the
    trajectories after 20 (10) steps agree to the round-off bound of the engines'
    comparison; the diagnostics have the same keys."""
    c = comparison
    assert c["diagnostics_keys_equal"]
    assert c["checkpoint_keys"] == c["checkpoint_keys_cpu"]
    assert "portable_position_m" in c["checkpoint_keys"]
    assert c["cuda_to_cpu_dx_over_d"] < REGRESSION_DX_OVER_D
    assert c["cpu_to_cuda_dx_over_d"] < REGRESSION_DX_OVER_D
    assert c["cpu_to_cuda_clock"][0] == c["cpu_to_cuda_clock"][1]


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_cuda_engine_stops_a_blow_up_naming_the_particle(checks):
    out = checks["blowup"]
    assert out["blowup"] is not None and "overlap" in out["blowup"]
    assert "particle 0" in out["blowup"] or "particle 1" in out["blowup"]


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_cuda_engine_stops_an_overlap_that_passed_between_two_checks(checks):
    """Issue 12: the device keeps the largest overlap since the last check (the last
    step's alone is zero at the check here: the collision is over 85 steps before, the
    check at step 150)."""
    out = checks["blowup_between"]
    assert out["contact_over_at"] + 50 < out["check_every"]
    assert out["message"] is not None and "since the last check" in out["message"]
    assert out["step"] == out["check_every"]


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_device_scans_and_reductions_equal_numpy(checks):
    u = checks["units"]
    assert u["scan_ok"] == [True] * len(u["sizes"]) and len(u["sizes"]) == 8
    assert u["yrange_ok"]


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_cuda_engine_per_sample_readers_equal_the_cpu_engine(comparison):
    """The recorder's reads (one body's rows, co-moving counts) come from the device alone."""
    c = comparison
    assert c["particle_rows_diff"] < REGRESSION_DF_OVER_FMAX
    assert c["comoving_cpu"] == c["comoving_cuda"] and c["comoving_cpu"][0] > 0


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
@pytest.mark.parametrize("precision", ["double", "single"])
def test_cuda_engine_device_memory_per_particle(checks, precision):
    """What a bed costs on the device: the figures behind the 'how large a bed fits' lines
    in README.md and bench/README.md.  Per grain, with s the bytes of a float in the
    precision (8, 4): positions and the list's reference positions in float64 (2 x 24),
    v, omega, f, tau, the floor's history and force (6 x 3 s), the image (12), radius,
    mass, 1/m, 1/I, worst overlap, its partner (6 x 8), species and contact count (2 x 4),
    the large flag (1), five int64 index arrays (row offsets twice, row lengths, cells,
    cell members: 40), and the y-range reduction's two doubles per SCAN_CHUNK grains:
    157 + 18 s + 16 / SCAN_CHUNK bytes, 301 (double) and 229 (single) on a GPU.  Each
    entry of a neighbour list costs 4 + 3 s bytes (index, history), 28 and 16."""
    c = checks[precision]
    m = c["memory"]
    s = m["itemsize"]
    assert s == {"double": 8, "single": 4}[precision]
    layout = 157 + 18 * s + 16 / m["scan_chunk"]
    # row offsets have n + 1 rows, the cells' members exclude the intruder, the reduction
    # rounds up to whole chunks: a few bytes in all apart
    assert abs(m["per_grain"] - layout) <= 24 / m["n"]
    assert m["lists"] >= m["list_entries"] * (4 + 3 * s)  # the current list at least


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_single_precision_error_on_the_verification_cases(checks):
    """precision="single" (float64 positions; float32 velocities, spins, forces and
    histories) against the CPU engine in double.  Bounds derived from float32's rounding:
    each step stores v twice (the two kicks) and f once, each off by at most EPS32 of
    its value; the errors are taken to add up linearly, times 2 for their propagation
    through the contacts (an oscillator over its contact: no growth beyond O(1)).  A lost
    history or a wrong cast fails them by orders of magnitude; float32 positions (the
    code before issue 12) failed the collision's by 300."""
    s = checks["single"]
    steps, dt = s["steps"], s["dt"]
    assert steps == 100  # measured 11 builds
    assert s["builds_cuda"] == s["builds_cpu"] >= fewest_builds(s, steps) == 5
    assert s["contacts_cpu"] == s["contacts_cuda"] > 0
    # no grain is faster than its start or than a rebound off the 0.3 m/s intruder
    vmax = max(s["v0_max"], 2 * s["intruder_speed"])
    dv = 2 * (2 * steps + 2) * EPS32 * vmax  # 1.4e-5 m/s  [measured 1.1e-6]
    dx = steps * dt * dv  # 1.4e-8 m    [3.8e-7 d_p]
    # a pair's force: springs on twice the position error (normal overlap, tangential
    # displacement), dashpot on twice the velocity error, and the float32 store
    df = (s["kn"] + s["kt"]) * 2 * dx + s["eta_max"] * 2 * dv + EPS32 * s["fscale"]
    assert 0 < s["max_dv"] < dv
    assert 0 < s["max_dx_over_d"] < dx / 1.2e-3
    assert 0 < s["max_df_over_fmax"] < df / s["fscale"]  # 9.5e-3     [3.2e-5]
    assert s["max_pair_force_diff"] < df / s["fscale"]  #            [1.2e-5]
    fa, fb = s["intruder_force_cpu"], s["intruder_force_cuda"]
    assert max(abs(v) for v in fa) > 0  # grains push on it at the end (from step ~80)
    assert max(abs(a - b) for a, b in zip(fa, fb)) < df  # 4.4e-5 N   [3.7e-8 N]
    # head-on collisions at a thesis bed's coordinates (x = 0.18 m, v = 0.1 m/s, dt = 4e-6
    # s); the approach from a gap of 0.01 d_p and the departure take less than the contact
    # time t_c itself, so the run has at most 2 t_c / dt steps; e = v_out / v_in reads two
    # velocities made of (1 + e) v_in of impulse.  Measured: restitution -2.3e-7, contact
    # time +7.6e-9 (float32 positions: +0.65 %, -0.15 %); against the floor, at y ~ r,
    # +5.6e-8 and +8.8e-9.
    for name in ("pair", "floor"):
        e64, e32 = s[f"{name}_restitution"]
        t64, t32 = s[f"{name}_contact_time"]
        assert 0.6 < e64 < 0.8
        n = 2 * t64 / 4e-6
        bound = 2 * (2 * n + 2) * EPS32 * (1 + e64) / e64  # 3.5e-5 (pair), 4.9e-5 (floor)
        assert abs(e32 / e64 - 1) < bound and abs(t32 / t64 - 1) < bound
    assert s["restore_dx"] == 0.0


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_single_precision_keeps_a_slow_grain_moving_far_from_the_origin(checks):
    """Issue 12: a grain at x = 0.19 m (a thesis bed's far end) moving at 1e-4 m/s, slower
    than the settle speed and the intruder at Fr = 0.01.  Its drift per step, dt v = 1e-9
    m, is below float32's half spacing there (7.5e-9 m), so a float32 position never
    moves (the code before: 0 instead of 2e-7 m); positions are float64 in both
    precisions, and single moves as double does."""
    c = checks["slow_grain"]
    assert c["speed"] * c["dt"] < 0.5 * float(np.spacing(np.float32(c["x"])))  # the case
    steps, x, vt = c["steps"], c["x"], c["vt"]
    rounding = steps * EPS64 * x  # each step's x + dt v rounded to double: 4.2e-15 m
    assert abs(c["moved_double"] - vt) <= rounding  # [1.1e-16 m]
    # single's v is float32(1e-4): off by EPS32 of v t at most
    assert abs(c["moved_single"] - c["moved_double"]) <= vt * EPS32 + 2 * rounding  # [5.6e-15]
    assert abs(c["moved_single"] - vt) <= vt * EPS32 + rounding


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
@pytest.mark.parametrize("run", ["crossing", "crossing_single"])
def test_driven_body_across_the_periodic_boundary_rebuilds_as_its_skin_implies(checks, run):
    """Issue 12: a driven intruder moving at 1 m/s across x = L, nothing else moving.  The
    list is built once at the start and again whenever the body has moved skin / 2 since
    the last build; 2 more allowed (round-off at the trigger, a wrap at the crossing).
    Writing its position unwrapped (image 0) against the wrapped reference rebuilt every
    step after the crossing (93 builds in 120 steps instead of 19; the check runs 60
    steps, the crossing at the 30th: 10 builds, that bug ~35).  Its unwrapped position is
    the prescribed one, to the wrap's two roundings."""
    c = checks[run]
    travelled = c["speed"] * c["steps"] * c["dt"]
    assert c["prescribed_x_cuda"] > c["length_x_m"] > c["prescribed_x_cuda"] - travelled
    for engine in ("cuda", "cpu"):
        half_skin = 0.5 * c[f"skin_{engine}"]
        most = 1 + travelled / half_skin + 2  # 13
        fewest = 1 + int(travelled / (half_skin + c["speed"] * c["dt"]))  # 9
        assert fewest <= c[f"builds_{engine}"] <= most, (engine, c)  # [cuda 10, cpu 11]
        assert c[f"grains_moved_{engine}"] == 0.0  # only the intruder calls for builds
        exact = 4 * EPS64 * c[f"prescribed_x_{engine}"]  # x = p - i L, then x + i L
        assert c[f"unwrapped_diff_{engine}"] <= exact
        assert c[f"particle_diff_{engine}"] <= exact


@pytest.mark.slow
def test_every_cuda_kernel_compiles_for_the_h100_in_both_precisions():
    """numba-cuda's own compiler (NVVM, no GPU and no simulator) builds PTX for sm_90 of
    every kernel, double and single; in single precision the force kernel loads float32
    and computes in double, and positions stay float64, as documented."""
    p = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "cuda" / "gpu_ptx_check.py")],
        capture_output=True,
        text=True,
        timeout=600,
        env={k: v for k, v in os.environ.items() if k != "NUMBA_ENABLE_CUDASIM"},
    )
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
    # the drift stores x (3 components) in float64 in both precisions, and the kick's
    # v and omega (6) in the precision's type (issue 12: float32 x lost dt v < 7.5e-9 m)
    assert double["drift_stores"] == {"f32": 0, "f64": 9}
    assert single["drift_stores"] == {"f32": 6, "f64": 3}
    assert p.returncode == 0


def test_asking_for_cuda_without_a_gpu_is_a_clear_error():
    from graindrag import bed
    from graindrag.cuda.engine import cuda_available
    from graindrag.scenario import preset

    if cuda_available():
        pytest.skip("this machine has a CUDA device")
    import numpy as np

    import graindrag as gd

    sc = preset("tiny").with_changes(numerics={"device": "cuda"})
    st = gd.State.spheres(np.array([[0.01, 0.01, 0.01]]), 6e-4, [sc.grains.material()])
    with pytest.raises(ConfigError, match="numerics.device"):
        bed.make_simulation(sc, st, [sc.grains.material()])
    with pytest.raises(Exception, match="Verlet"):
        sc.with_changes(numerics={"integrator": "ab4", "dt_s": 2e-6})


def test_single_precision_is_a_cuda_option_and_named_when_wrong():
    import numpy as np

    import graindrag as gd
    from graindrag.scenario import preset

    with pytest.raises(Exception, match=r"numerics\.precision.*'single'"):  # pydantic wraps it
        preset("tiny").with_changes(numerics={"precision": "single"})
    assert (
        preset("tiny")
        .with_changes(numerics={"device": "cuda", "precision": "single"})
        .numerics.precision
        == "single"
    )
    g = gd.thesis_grain()
    st = gd.State.spheres(np.array([[0.01, 0.01, 0.01]]), 6e-4, [g])
    with pytest.raises(ConfigError, match="precision.*'half'"):
        gd.Simulation(
            st, gd.Box(length_x_m=0.02, length_z_m=0.02), [g], 1e-5, device="cuda", precision="half"
        )
    with pytest.raises(ConfigError, match="precision.*'single'.*CPU engine"):
        gd.Simulation(st, gd.Box(length_x_m=0.02, length_z_m=0.02), [g], 1e-5, precision="single")


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_cuda_engine_takes_a_bed_with_its_contact_springs(checks):
    """Issue 12: a bed's ``state`` carries its tangential springs; the CUDA engine seeds
    its full list (both directions) and floor history from them, reads back the CPU
    engine's springs (to the round-off of the set-up evaluation's Coulomb rescale of
    sliding contacts) and continues as the CPU engine does; without the springs it
    departs by the remobilised friction (5e-5 d in 100 steps; the check runs 30: 3.4e-5
    d)."""
    c = checks["history"]
    assert c["pairs"] > 100 and c["pairs_back"] == c["pairs_common"] == c["pairs"]
    assert c["floors"] > 10 and c["floor_ids_err"] == 0.0
    assert c["pair_err_over_max"] < 1e3 * EPS64 * 100  # [4.8e-13]
    assert c["dx_with"] < REGRESSION_DX_OVER_D  # [8e-15]
    assert c["dx_without"] > 1e4 * REGRESSION_DX_OVER_D  # [5e-5]


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_cuda_engine_grows_an_intruder_in_place_as_the_cpu_engine_does(checks):
    """The default insertion (``set_radius`` in stages) on both engines: same contacts and
    trajectories to round-off."""
    c = checks["growing"]
    assert c["radius_cuda"] == c["radius"]
    assert c["contacts_cuda"] == c["contacts_cpu"] > 3
    assert c["dx_over_d"] < REGRESSION_DX_OVER_D
    assert c["df_over_fmax"] < REGRESSION_DF_OVER_FMAX


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_cuda_engine_runs_hertz_mindlin_as_the_cpu_engine_does(checks):
    """Polydisperse Hertz-Mindlin grains in contact with each other and the floor: the law
    compiled for CUDA gives the CPU engine's trajectories to round-off."""
    c = checks["hertz"]
    assert c["contacts"] > 50 and c["floor_contacts"] > 2
    assert c["dx_over_d"] < REGRESSION_DX_OVER_D
    assert c["dw_over_wmax"] < REGRESSION_DF_OVER_FMAX


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
def test_cuda_engine_blows_the_gas_flow_through_the_bed_as_the_cpu_engine_does(checks):
    """The prescribed gas flow on the CUDA engine: kernels.gas's cell and force functions
    compiled for the device, the cells' volumes summed with atomics (no fixed order, so
    round-off, not bits): the same per-grain gas force and the same trajectories as the
    CPU engine, none on the driven intruder."""
    c = checks["gas"]["ergun_wen_yu"]
    assert c["gas_force_max"] > 0 and c["intruder_gas_force"] == 0.0
    assert c["dgas_over_max"] < REGRESSION_DF_OVER_FMAX
    assert c["dx_over_d"] < REGRESSION_DX_OVER_D
    assert c["dv_over_vmax"] < REGRESSION_DF_OVER_FMAX


@pytest.mark.slow  # waits for the simulated CUDA checks' child process
@pytest.mark.parametrize("axis", ["y", "x"])
def test_cuda_engine_takes_the_vibrated_floors_velocity_as_the_cpu_engine_does(checks, axis):
    """A floor vibrated at Gamma = 3 (up and down, then shaken in its plane) under two
    layers of grains, caught at its fastest: the floor's position and velocity reach the
    device's contact law, so the same floor forces and trajectories as the CPU engine; the
    floor has set the bottom layer moving along its axis (the check can see the floor)."""
    c = checks["vibrated"][axis]
    assert c["floor_contacts_cuda"] == c["floor_contacts_cpu"] > 20
    assert c["bottom_speed_along_axis"] > 0.1 * c["floor_speed"]
    assert c["dfloor_over_max"] < REGRESSION_DF_OVER_FMAX
    assert c["dx_over_d"] < REGRESSION_DX_OVER_D
    assert c["dv_over_vmax"] < REGRESSION_DF_OVER_FMAX
