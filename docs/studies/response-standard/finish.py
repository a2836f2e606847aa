"""Once every run of the response study is in: take the second and third sweeps' runs
into this folder and write the report (run from the repository root, main's code):

    PYTHONPATH=src python docs/studies/response-standard/finish.py [FOLDER ...]

FOLDER: the other sweeps' study folders (default: the worktree's response-standard-b and
-c, see RUNNING.md). The manifest is rewritten with every planned run (the first sweep's
names only the parts it ran), the other folders' finished runs and timings are adopted
(``sweep.adopt``: timings marked ``adopted_from``), their sweeps' entries appended with the
folder they ran in, and the report written (``registry.write_report``).
"""

import json
import sys
from pathlib import Path

from graindrag.studies import registry, response, sweep

here = Path(__file__).resolve().parent
others = [Path(p) for p in sys.argv[1:]] or [
    Path("/work/wt-response/docs/studies/response-standard-b"),
    Path("/work/wt-response/docs/studies/response-standard-c"),
]
runs = response.runs("standard")
man = sweep.write_manifest(here, "response", "standard", runs)
n = sweep.adopt(here, man, runs, [o for o in others if (o / "study.json").exists()])
for o in others:
    if (o / "study.json").exists():
        other = json.loads((o / "study.json").read_text())
        # runs already copied here by the sync script: their timings too
        for key, t in other.get("timings", {}).items():
            if key not in man["timings"] and sweep.result_path(here, key).exists():
                man["timings"][key] = dict(t, adopted_from=str(o))
        for s in other.get("sweeps", []):
            entry = dict(s, folder=o.name)
            if entry not in man["sweeps"]:
                man["sweeps"].append(entry)
sweep._atomic_write_json(here / "study.json", man)
missing = [r.key for r in sweep.unique_runs(runs) if not sweep.result_path(here, r.key).exists()]
print(f"adopted {n} runs; {len(missing)} planned runs missing: {missing}")
print(registry.write_report(here))
