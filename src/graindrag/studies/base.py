"""The shape every study has (the studies' ``AnalysisBase``): what it runs, what it
computes from its folder, and how its report shows it.

A study is one module that builds its :class:`Study` (or, for the thesis's, several) in a
module-level tuple ``STUDIES``; ``registry.MODULES`` names the module.  The sweep and the
CLI ask the registry for a study by name; ``report.write`` renders any of them with one
template.  Nothing outside a study's module branches on its name.

The pieces of a study, each a plain function:

``scales``
    its configuration per scale (``{scale name: frozen dataclass}``);
``runs(scale, replicas)``
    every :class:`plan.Run` it makes at a scale (``replicas``: independent beds, None for
    the scale's own; studies without replicas take ``lead_in_D`` instead, see
    ``options``);
``summarize(folder)``
    every number its report shows, from a :class:`collect.StudyFolder` (private items,
    curves and models for the figures, under keys starting with ``_``);
``summary_json(s)``
    the ``summary.json`` of a summary (None: the study writes none);
``figures(s, out)``
    draws its figures into ``out`` (PNG and PDF); returns ``[(name, png path, caption)]``;
``page(s)``
    the report's text: a :class:`Page` (title, header, lead, disagreements, sections).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping


@dataclass
class Page:
    """A report's text: the title and the header paragraph (HTML), the lead paragraphs
    (boxed, first), the disagreements with the thesis, the sections (``{"title", "html"}``)
    before the figures and the appendix sections after them."""

    title: str
    header: str = ""
    lead: list = field(default_factory=list)
    disagreements: list = field(default_factory=list)
    sections: list = field(default_factory=list)
    appendix: list = field(default_factory=list)


@dataclass(frozen=True)
class Study:
    """One study: its name (the CLI's and the sweep's), configuration per scale and the
    functions of the module docstring.  ``options``: the sweep options it takes beyond
    the scale (``"replicas"`` or ``"lead_in_D"``)."""

    name: str
    scales: Mapping[str, object]
    runs: Callable
    summarize: Callable
    figures: Callable
    page: Callable
    summary_json: Callable | None = None
    options: tuple[str, ...] = ("replicas",)
    about: str = ""  # one line for the CLI's help
