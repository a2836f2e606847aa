#!/usr/bin/env bash
# Run HERE (a machine with PyPI) before bench/gpu_check.sh is sent to the project's GPU
# machine: that machine has no package index, and its Python (3.12, with numba, numba-cuda,
# numpy, typer, rich and psutil) lacks pydantic.  Downloads the missing wheels into .whl/
# (ignored by git; carry it: `carry: [".whl", "bench/results"]`).
set -euo pipefail
cd "$(dirname "$0")/.."
ex="$(git rev-parse --git-common-dir)/info/exclude"
grep -qx '/.whl/' "$ex" 2>/dev/null || echo /.whl/ >> "$ex"
PY="${PY:-.venv/bin/python}"
pins=$("$PY" -m pip list --format=freeze 2>/dev/null |
       grep -i -E '^(pydantic|pydantic[-_]core|annotated[-_]types|typing[-_]inspection)==')
mkdir -p .whl
for p in $pins; do
  "$PY" -m pip download --quiet --no-deps --only-binary=:all: --python-version 3.12 \
      --implementation cp --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 \
      --platform manylinux2014_x86_64 -d .whl "$p"
done
ls -l .whl
