"""Like run-response.py, for a chosen set of the response study's runs: each argument after the
folder is PART or PART:REPLICA (e.g. depth convergence:2); the runs in the order given, serially,
checkpointed, resumable by digest. Same code, same run definitions: only the subset differs."""
import sys, time
from pathlib import Path
from graindrag.studies import response, sweep
from graindrag.cli import _warm_kernels

folder = Path(sys.argv[1])
picks = sys.argv[2:]
_warm_kernels()
all_runs = response.runs("standard")
chosen = []
for pick in picks:
    part, _, rep = pick.partition(":")
    chosen += [r for r in all_runs if r.params.get("part") == part
               and (rep == "" or r.params.get("replica") == int(rep)) and r not in chosen]
def progress(run, status, wall):
    print(time.strftime("%H:%M:%S"), f"{run.variant}/{run.label} (replica {run.params.get('replica')}): {status} ({wall:.0f} s)", flush=True)
t0 = time.time()
print(time.strftime("%H:%M:%S"), "runs chosen:", len(chosen), picks, flush=True)
st = sweep.execute(chosen, folder, scheduler="serial", workers=1, threads_per_run=1,
                   backend="graindrag", progress=progress, name="response",
                   scale_name="standard", order="grouped")
print(time.strftime("%H:%M:%S"), "finished:", {v: sum(1 for x in st.values() if x == v) for v in set(st.values())}, f"{time.time()-t0:.0f} s", flush=True)
