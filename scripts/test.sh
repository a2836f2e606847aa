#!/usr/bin/env bash
# Install graindrag with its test and LAMMPS extras into .venv and run the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[test,lammps]'
exec .venv/bin/python -m pytest -q "$@"
