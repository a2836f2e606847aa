#!/usr/bin/env bash
# Commit the standard studies' finished run files (and their study.json) as they appear,
# every ${1:-600} seconds, beside scripts/standard_studies.sh:
#   nohup setsid scripts/commit_study_runs.sh > commit-runs.log 2>&1 &
# A study's report (report.html, summary.json, figures/), which its sweep writes when its
# last run is done, is committed the same way once it appears or changes.
# Only those paths go into each commit (`git commit -- paths`): whatever else is staged or
# changed in the work tree stays out of it.
set -uo pipefail
cd "$(dirname "$0")/.."
every=${1:-600}
while true; do
    sleep "$every"
    mapfile -t reports < <(git ls-files --others --modified --exclude-standard -- \
        'docs/studies/*-standard/report.html' 'docs/studies/*-standard/summary.json' \
        'docs/studies/*-standard/figures/*' | sort -u)
    if [ "${#reports[@]}" -gt 0 ]; then
        git add -- "${reports[@]}" &&
            git commit -q -m "studies: a standard study's report committed" -- "${reports[@]}" &&
            echo "$(date -u +%T) committed ${reports[*]}"
    fi
    mapfile -t new < <(git ls-files --others --exclude-standard -- 'docs/studies/*-standard/runs/*.nc')
    [ "${#new[@]}" -eq 0 ] && continue
    manifests=()
    for f in "${new[@]}"; do manifests+=("$(dirname "$(dirname "$f")")/study.json"); done
    mapfile -t manifests < <(printf '%s\n' "${manifests[@]}" | sort -u)
    git add -- "${new[@]}" "${manifests[@]}" &&
        git commit -q -m "studies: ${#new[@]} finished standard run(s) committed" \
            -- "${new[@]}" "${manifests[@]}" &&
        echo "$(date -u +%T) committed ${new[*]}"
done
