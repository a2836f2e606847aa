#!/usr/bin/env bash
# The committed standard studies, one after another, each resumed where it stopped (a
# sweep skips the runs whose results are in its folder, by digest, and resumes a run
# from its checkpoint): the answer study, then the future-work studies (depth,
# fluidised, intruders). Each writes its report when its last run is done.
#   nohup setsid scripts/standard_studies.sh > standard-studies.log 2>&1 &
# Commit docs/studies/*-standard/runs/*.nc and study.json as they appear: only
# committed results survive a fresh machine (scripts/commit_study_runs.sh does it every
# 10 min). Stops at the first study that fails.
set -euo pipefail
cd "$(dirname "$0")/.."
# yield the cores to interactive work (the autogroup setsid made; Linux only)
echo 19 > /proc/self/autogroup 2>/dev/null || true
gd=${GRAINDRAG:-.venv/bin/graindrag}
echo "start $(date -u +%FT%TZ)"
"$gd" study answer --scale standard --out docs/studies/answer-standard \
    --reuse-from docs/studies/finite-size-standard \
    --reuse-from docs/studies/insertion-standard --order shortest
for s in depth fluidised intruders; do
    echo "$s start $(date -u +%FT%TZ)"
    "$gd" study "$s" --scale standard --out "docs/studies/$s-standard" --order shortest
done
echo "done $(date -u +%FT%TZ)"
