"""Studies written one module each (the first: ``response``): the name the CLI and the
sweep know each by, and the module that defines its runs (``runs(scale, replicas)``) and
its report (``write_report(folder)``).  Adding such a study is one module and one line
here.  The modules are imported when asked for (they import ``studies.plan``'s run
builders, which looks studies up here)."""

from __future__ import annotations

import importlib


def _module(name):
    return lambda: importlib.import_module(f"graindrag.studies.{name}")


STUDY_MODULES = {
    "response": _module("response"),
}
