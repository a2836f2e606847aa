#!/usr/bin/env bash
# The issue-6 device check, as one short prepared script for a machine with a CUDA GPU
# (e.g. `run` on the project's H100 with the repository's .venv carried, or any GPU box):
#   1. the CUDA engine against the CPU engine on the same 150,000-grain system, 200 steps
#      through neighbour-list rebuilds, with a driven intruder (tests/gpu_check.py);
#   2. `graindrag bench --device cuda` at 150k and 500k grains beside the CPU engine.
# Results go to ${OUT:-bench/results}/ (gpu_check.json, gpu_bench.json, nvidia-smi.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${OUT:-bench/results}"
mkdir -p "$OUT"
PY="${PY:-.venv/bin/python}"
nvidia-smi > "$OUT/nvidia-smi.txt" 2>&1 || true
"$PY" -c "from numba import cuda; print(cuda.is_available(), cuda.get_current_device().name)"
timeout 240 "$PY" tests/gpu_check.py 150000 200 | tee "$OUT/gpu_check.json"
timeout 300 "$PY" -m graindrag.cli bench --device cuda --sizes 150000 500000 --repeats 1 \
    --out "$OUT/gpu_bench.json"
