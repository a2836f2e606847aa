"""Every study by name, for the CLI and the sweep: ``MODULES`` lists the modules that
define studies (each a module-level tuple ``STUDIES`` of :class:`base.Study`), and
:func:`get` finds a study by the name it declares.  Adding a study is one module and one
line here.

The study modules are imported when first asked for (``importlib``): they import the
framework below them (``plan``, ``report``, ``collect``, ...), never this module.
"""

from __future__ import annotations

import importlib
import json
from functools import cache
from pathlib import Path

from graindrag.errors import ConfigError
from graindrag.studies import report
from graindrag.studies.base import Study
from graindrag.studies.plan import Run

MODULES = (
    "thesis",  # steady, vertical, unsteady, parametric, thesis
    "finite_size",
    "insertion",
    "answer",
    "depth",
    "fluidised",
    "intruders",
    "response",
    "impact",
    "pull",
)


@cache
def studies() -> dict[str, Study]:
    """{name: study} of every module of ``MODULES``, in their order."""
    out = {}
    for m in MODULES:
        for st in importlib.import_module(f"graindrag.studies.{m}").STUDIES:
            if st.name in out:
                raise ValueError(f"study {st.name!r} is declared twice")
            out[st.name] = st
    return out


def names() -> list[str]:
    return list(studies())


def get(name: str) -> Study:
    if name not in studies():
        raise ConfigError("study", name, f"must be one of {names()}")
    return studies()[name]


def runs(
    name: str, scale_name: str, lead_in_D: float = 0.0, replicas: int | None = None
) -> list[Run]:
    """Every run of a study at a scale (duplicates share a key and run once):
    ``lead_in_D`` for the thesis's studies (their accelerating runs' steady lead-in, in
    intruder diameters), ``replicas`` (independent beds per run) for the others."""
    st = get(name)
    if "lead_in_D" in st.options:
        if replicas not in (None, 1):
            takes = [n for n, s in studies().items() if "replicas" in s.options]
            raise ConfigError(
                "replicas",
                replicas,
                f"the {name} study has one bed per run (replicas are for {takes})",
            )
        return st.runs(scale_name, lead_in_D=lead_in_D)
    if lead_in_D:
        raise ConfigError("lead_in", lead_in_D, f"the {name} study sets its own lead-ins")
    if replicas is not None and replicas < 1:
        raise ConfigError("replicas", replicas, "must be >= 1")
    return st.runs(scale_name, replicas)


def study_of(folder) -> Study:
    """The study a study folder holds (its ``study.json``'s name)."""
    return get(json.loads((Path(folder) / "study.json").read_text())["study"])


def write_report(folder) -> Path:
    """``report.write`` of the folder's study: summary.json, figures and report.html."""
    return report.write(study_of(folder), folder)
