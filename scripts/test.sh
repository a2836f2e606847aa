#!/usr/bin/env bash
# Install graindrag with its test and LAMMPS extras into .venv and run the tests, on as many
# pytest-xdist workers as the machine has cores (at most 4; GRAINDRAG_TEST_WORKERS to choose),
# each test file on one worker (its module fixtures computed once), the files in the order
# tests/conftest.py gives them (the longest first; xdist would order them by test count).
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -c constraints.txt -e '.[test,lammps]'
workers=${GRAINDRAG_TEST_WORKERS:-$(nproc)}
[ "$workers" -gt 4 ] && workers=4
exec .venv/bin/python -m pytest -q -n "$workers" --dist loadfile --no-loadscope-reorder "$@"
