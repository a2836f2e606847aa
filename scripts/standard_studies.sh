#!/usr/bin/env bash
# The committed standard studies, one after another, each resumed where it stopped (a
# sweep skips the runs whose results are in its folder, by digest, and resumes a run
# from its checkpoint): the answer study, then the future-work studies (depth,
# fluidised, intruders). Each writes its report when its last run is done.
#   nohup setsid scripts/standard_studies.sh > standard-studies.log 2>&1 &
# Lanes: `scripts/standard_studies.sh STUDY...` takes the studies in the order given,
# one sweep of one worker per lane (`--workers 1 --threads 1` whenever more than one
# lane may run). Each study is locked while a lane runs it (flock on
# docs/studies/NAME-standard.lock): a second lane started beside the first, e.g.
#   nohup setsid scripts/standard_studies.sh answer depth fluidised intruders > a.log 2>&1 &
#   nohup setsid scripts/standard_studies.sh intruders fluidised depth > b.log 2>&1 &
# skips a study the other lane holds and goes on to the next, so two cores run two
# single-thread sweeps and no two sweeps write one folder.
# Commit docs/studies/*-standard/runs/*.nc and study.json as they appear: only
# committed results survive a fresh machine (scripts/commit_study_runs.sh does it every
# 10 min). Stops at the first study that fails.
set -euo pipefail
cd "$(dirname "$0")/.."
# yield the cores to interactive work (the autogroup setsid made; Linux only)
echo 19 > /proc/self/autogroup 2>/dev/null || true
gd=${GRAINDRAG:-.venv/bin/graindrag}
# the beds are poured again on a fresh machine: the same packings need the same build
"$(dirname "$gd")/python" - <<'PY' || true
import importlib.metadata as md, pathlib, re
want = dict(re.findall(r"^(\S+)==(\S+)", pathlib.Path("docs/studies/constraints.txt").read_text(), re.M))
have = {k: md.version(k) for k in want}
if have != want:
    print(f"warning: installed {have}, the studies' runs used {want}: beds poured again here "
          "may be other packings (pip install -c docs/studies/constraints.txt)", flush=True)
PY
if [ "$#" -eq 0 ]; then
    set -- answer depth fluidised intruders
    lane=()
else
    lane=(--workers 1 --threads 1)
fi
echo "start $(date -u +%FT%TZ): $*"
for s in "$@"; do
    out="docs/studies/$s-standard"
    extra=()
    if [ "$s" = answer ]; then
        extra=(--reuse-from docs/studies/finite-size-standard
               --reuse-from docs/studies/insertion-standard)
    fi
    exec 9> "$out.lock"
    if ! flock -n 9; then
        echo "$s held by another lane: skipped $(date -u +%FT%TZ)"
        continue
    fi
    echo "$s start $(date -u +%FT%TZ)"
    "$gd" study "$s" --scale standard --out "$out" --order grouped "${lane[@]}" "${extra[@]}"
    echo "$s done $(date -u +%FT%TZ)"
    exec 9>&-
done
echo "done $(date -u +%FT%TZ)"
