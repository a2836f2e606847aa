"""Regenerate committed studies' reports into a temporary folder and compare them with the
committed ones: every key and value of summary.json (numbers to a relative 1e-12), and
report.html's text with its embedded figures left out.

    PYTHONPATH=src python scripts/check_study_reports.py [NAME ...] [--keep DIR]

NAME: folders of docs/studies (default: every one with a summary.json). The runs are
read from the committed folder (linked, not copied); each study's time is printed.
Exit status 1 if any summary differs.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "docs" / "studies"


def diff(a, b, path="", out=None) -> list[str]:
    """Every difference between two JSON values (floats to a relative 1e-12)."""
    out = [] if out is None else out
    if isinstance(a, dict) and isinstance(b, dict):
        for k in list(a) + [k for k in b if k not in a]:
            if k not in b:
                out.append(f"{path}/{k}: only in the committed one")
            elif k not in a:
                out.append(f"{path}/{k}: only in the regenerated one")
            else:
                diff(a[k], b[k], f"{path}/{k}", out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}: {len(a)} items against {len(b)}")
        for i, (x, y) in enumerate(zip(a, b)):
            diff(x, y, f"{path}[{i}]", out)
    elif (
        isinstance(a, (int, float))
        and isinstance(b, (int, float))
        and not isinstance(a, bool)
        and not isinstance(b, bool)
    ):
        if not (a == b or math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-300)):
            out.append(f"{path}: {a!r} against {b!r}")
    elif a != b:
        out.append(f"{path}: {json.dumps(a)[:60]} against {json.dumps(b)[:60]}")
    return out


def text(html: str) -> str:
    return re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "data:image/png;base64,...", html)


def main(argv=None) -> int:
    try:
        from graindrag.studies.registry import write_report
    except ImportError:  # before the study framework (to compare the old code)
        from graindrag.studies.report import write_report

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*")
    ap.add_argument("--keep", type=Path, help="regenerate into this folder (kept)")
    args = ap.parse_args(argv)
    names = args.names or sorted(p.parent.name for p in STUDIES.glob("*/summary.json"))
    root = args.keep or Path(tempfile.mkdtemp(prefix="graindrag-reports-"))
    bad = 0
    for name in names:
        src, dst = STUDIES / name, root / name
        dst.mkdir(parents=True, exist_ok=True)
        (dst / "study.json").write_text((src / "study.json").read_text())
        if not (dst / "runs").exists():
            (dst / "runs").symlink_to(src / "runs")
        t0 = time.perf_counter()
        write_report(dst)
        wall = time.perf_counter() - t0
        d = diff(
            json.loads((src / "summary.json").read_text()),
            json.loads((dst / "summary.json").read_text()),
        )
        same_html = text((src / "report.html").read_text()) == text(
            (dst / "report.html").read_text()
        )
        print(
            f"{name}: {wall:.0f} s; summary.json: {len(d)} difference(s); report.html "
            f"text {'identical' if same_html else 'differs'}",
            flush=True,
        )
        for line in d[:40]:
            print("   ", line)
        bad += bool(d)
    print(f"regenerated into {root}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
