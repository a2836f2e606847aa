"""Every study's run digests (``Run.key``, the scenario digest a sweep resumes by) at every
scale are those recorded in ``tests/data/study_run_keys.json`` (taken before the study
framework's refactor, at the commit its ``note`` names): a refactor of the studies that
changed a digest would make a running or committed study run its finished runs again.
``meaning_sha256`` also pins what each run stands for (its study, variant, label and
params, which the reports group by).

To record a deliberate change:
``PYTHONPATH=src python tests/studies/test_study_run_keys.py NOTE``."""

import hashlib
import json
import sys
from pathlib import Path

import pytest

from graindrag.errors import ConfigError
from graindrag.studies import registry

# the path itself, not helpers.DATA: the file also runs as a script (the module docstring)
DATA = Path(__file__).resolve().parents[1] / "data" / "study_run_keys.json"
RECORDED = json.loads(DATA.read_text())


def _table(studies) -> tuple[dict, dict]:
    keys, meaning = {}, {}
    for s, scales in studies.items():
        for sc in scales:
            try:
                runs = registry.runs(s, sc)
            except ConfigError:
                continue
            keys.setdefault(s, {})[sc] = sorted({r.key for r in runs})
            rows = sorted(
                json.dumps(
                    [r.key, r.study, r.variant, r.label, r.params], sort_keys=True, default=str
                )
                for r in runs
            )
            meaning.setdefault(s, {})[sc] = hashlib.sha256("\n".join(rows).encode()).hexdigest()
    return keys, meaning


@pytest.mark.parametrize("study", sorted(RECORDED["keys"]))
def test_run_digests_of_every_scale_are_unchanged(study):
    scales = RECORDED["keys"][study]
    keys, meaning = _table({study: tuple(scales)})
    for sc in scales:
        assert keys[study][sc] == scales[sc], (study, sc)
        assert meaning[study][sc] == RECORDED["meaning_sha256"][study][sc], (study, sc)


if __name__ == "__main__":  # every registered study at every one of its scales
    k, m = _table({n: tuple(st.scales) for n, st in registry.studies().items()})
    DATA.write_text(json.dumps(dict(note=sys.argv[1], keys=k, meaning_sha256=m), indent=1))
