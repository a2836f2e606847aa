"""A study folder read back (``StudyFolder``: its manifest and every run's results) and
the helpers every study's summary uses to go through its runs."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from graindrag.results import Results
from graindrag.scenario import Scenario
from graindrag.studies.sweep import result_path


@dataclass
class Entry:
    key: str
    study: str
    variant: str
    label: str
    params: dict
    scenario: Scenario
    ds: object  # xarray.Dataset, or None when the run has no result


class StudyFolder:
    """The runs of a study folder and their results (``entries``), read-only."""

    def __init__(self, study_dir):
        self.dir = Path(study_dir)
        self.manifest = json.loads((self.dir / "study.json").read_text())
        cache = {}
        self.entries = []
        for r in self.manifest["runs"]:
            key = r["key"]
            if key not in cache:
                p = result_path(self.dir, key)
                cache[key] = Results.read(p).dataset if p.exists() else None
            self.entries.append(
                Entry(
                    key,
                    r["study"],
                    r["variant"],
                    r["label"],
                    r["params"],
                    Scenario.from_toml(r["scenario_toml"]),
                    cache[key],
                )
            )

    def select(self, study=None, variant=None, kind=None, done=True):
        out = []
        for e in self.entries:
            if study and e.study != study or variant and e.variant != variant:
                continue
            if kind and e.scenario.motion.kind != kind:
                continue
            if done and e.ds is None:
                continue
            out.append(e)
        return out

    @property
    def missing(self):
        return sorted({e.key for e in self.entries if e.ds is None})


def run_report(e) -> dict:
    """A run's own report (``experiment``'s ``run_report`` attribute of its results): its
    bed, insertion, settle, steady stop, floor and gas; {} where it has none."""
    try:
        return json.loads(e.ds.attrs.get("run_report", "{}"))
    except ValueError:
        return {}


def uniq(entries) -> list:
    """``entries`` without repeats (one per key, a run listed under several labels or
    parts once, its first)."""
    return list({e.key: e for e in entries}.values())


def groups(entries, key) -> dict:
    """``entries`` grouped by ``key(entry)``, in the order of first appearance."""
    out = {}
    for e in entries:
        out.setdefault(key(e), []).append(e)
    return out


def sweep_wall(sweeps: list, unit: str = "h") -> str:
    """The study's sweeps' wall time for a report, in hours ("h") or minutes ("min"):
    their sum, how many, and how many stopped part way (a sweep's entry is brought up to
    date as each of its runs finishes, so a stopped one counts to its last finished
    run; entries from before that carry only a finished sweep's time)."""
    if not sweeps:
        return "n/a"
    total = sum(w.get("wall_s", 0.0) for w in sweeps) / (3600 if unit == "h" else 60)
    stopped = sum(1 for w in sweeps if w.get("started") and not w.get("finished"))
    out = f"{total:.{2 if unit == 'h' else 1}f} {unit} over {len(sweeps)} sweep(s)"
    return out + (
        f", {stopped} stopped part way or running (counted to their last finished run)"
        if stopped
        else ""
    )
