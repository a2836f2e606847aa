"""Compile every CUDA kernel of graindrag.kernels.cuda to PTX for the H100 (sm_90) with
numba-cuda's real compiler: no GPU needed (NVVM comes from the nvidia-cuda-nvcc wheel), and
not the simulator.  Both precisions; for each, one JSON line: per kernel, the PTX's length
or the compiler's error, in the force kernel the count of f32/f64 arithmetic and loads, and
in the drift the width of the position stores.  The arguments are typed as
CudaEngine._upload makes them: positions (x, and x_ref) float64 in both precisions,
velocities, spins, forces, torques and histories in the precision's type.

    python bench/cuda/gpu_ptx_check.py        (run by tests/engine/test_gpu_backend.py)
"""

import json
import re
import sys
from collections import Counter

import numba.cuda.dispatcher as _disp
import numpy as np
from numba import cuda, typeof


class _FakeDevice:  # device functions ask the current device for its compute capability
    compute_capability = (9, 0)


_disp.get_current_device = lambda: _FakeDevice()
import graindrag.kernels.cuda as kernels


def a(*shape, dt=np.float64):
    return np.zeros(shape, dt)


def sig_of(*args):
    return tuple(typeof(x) for x in args)


n = 10
ok = True
for real in (np.float64, np.float32):
    X = a(n, 3, dt=real)  # v, omega, f, tau, histories, floor forces
    P = a(n, 3)  # positions: float64 in both precisions
    I32 = a(n, 3, dt=np.int32)
    f1 = a(n)
    i64 = a(n, dt=np.int64)
    i32 = a(n, dt=np.int32)
    i8 = a(n, dt=np.int8)
    params = a(3, 3, 8)  # the contact model's packed parameters, (S + 1, S + 1, P)
    grid = (P, f1, i8, i64, i64, i64, 0.0, 1.0, 1.0, 1.0, 3, 3, 3, 1.0, 1.0, 0.1, 0.5)
    cases = {
        "k_scan_chunks": (i64, 5, 4, i64, i64),
        "k_scan_add": (i64, 5, 4, i64),
        "k_fill": (i64, 0),
        "k_yrange_chunks": (P, 4, f1, f1),
        "k_wrap": (P, I32, 1.0, 1.0),
        "k_cell_count": (P, i8, 0.0, 1.0, 1.0, 1.0, 3, 3, 3, i64, i64),
        "k_cell_fill": (i64, i64, i64, i64),
        "k_count_rows": grid + (i64, i32),
        "k_fill_rows": grid + (i64, i32, X, i64, i32, X),
        "k_moved_too_far": (P, P, 0.1, i32),
        "k_forces": (
            P,
            X,
            X,
            f1,
            f1,
            i32,
            f1,
            i64,
            i32,
            X,
            1,
            params,
            1.0,
            1.0,
            1,
            True,
            False,
            1e-5,
            True,
            0.0,
            -9.81,
            0.0,
            X,
            X,
            X,
            X,
            i32,
            f1,
            i64,
            0.0,
            0.0,
            0.0,
            0.0,
        ),
        "k_kick_drift": (P, X, X, X, X, f1, f1, 1e-5),
        "k_kick": (X, X, X, X, f1, f1, 1e-5),
        "k_set_body": (P, X, I32, 3, 0.1, 0.1, 0.1, 0.0, 0.0, 0.0, 1.0, 1.0),
        "k_set_rows": (P, X, I32, i64, a(2, 6), 1.0, 1.0),
        "k_add_body_force": (X, 3, 0.1, 0.2, 0.3),
        "k_hold_body_axes": (X, 3, 0, 0, 1, 1, 1, P),
        "k_nonfinite": (P, X, i64),
        "k_count_faster": (X, 1.0, 0.0, 0.0, f1, -1, i64),
        "k_body_rows": (P, X, X, X, I32, 3, f1),
        # the gas flow: voidage (float64 cells) and the force on each grain
        "k_voidage_add": (P, f1, f1, 0.0, 1.0, 1.0, 1.0, 3, 3, 3, f1),
        "k_voidage_finish": (f1, 1.0, 0.2),
        "k_gas_forces": (
            P,
            X,
            f1,
            f1,
            X,
            f1,
            0.0,
            1.0,
            1.0,
            1.0,
            3,
            3,
            3,
            0,
            1.0,
            1.2,
            1.8e-5,
            0.0,
            -9.81,
            0.0,
            X,
        ),
    }
    names = [k for k in dir(kernels) if k.startswith("k_")]
    missing = set(names) - set(cases)
    if missing:
        ok = False
    out = {"precision": np.dtype(real).name, "kernels": {}, "missing": sorted(missing)}
    for name, args in cases.items():
        k = getattr(kernels, name)
        try:
            ptx, _ = cuda.compile_ptx(k.py_func, sig_of(*args), cc=(9, 0))
            out["kernels"][name] = len(ptx)
        except Exception as e:  # noqa: BLE001 - reported, and the test fails on it
            ok = False
            out["kernels"][name] = f"{type(e).__name__}: {str(e)[:2000]}"
        if name == "k_forces" and isinstance(out["kernels"][name], int):
            ops = re.findall(
                r"\b(?:add|sub|mul|fma|div|sqrt)\.(?:rn\.|approx\.|full\.)?(f32|f64)", ptx
            )
            out["forces_arith"] = dict(Counter(ops))
            out["forces_loads"] = {t: ptx.count(f"ld.global.{t}") for t in ("f32", "f64")}
        if name == "k_kick_drift" and isinstance(out["kernels"][name], int):
            # x += dt v: the stores are the three position components (the kicks store v
            # and omega in the precision's type)
            out["drift_stores"] = {t: ptx.count(f"st.global.{t}") for t in ("f32", "f64")}
    print(json.dumps(out))
sys.exit(0 if ok else 1)
