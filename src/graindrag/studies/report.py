"""The one report framework of every study: ``write(study, folder)`` reads the folder,
asks the study for its summary (``summary.json``), its figures (300 dpi PNG and PDF
unless the study says otherwise) and its page, and renders them with one template into
``report.html``, figures embedded.

The helpers every study's report uses: :func:`plt` and :func:`save` (the one figure
helper), :func:`public` (a summary made JSON-ready), :func:`table`, :func:`pm`,
:func:`pct` and :func:`header` (the page's first paragraph).

A report never hides a disagreement: the studies put theirs in the page's
``disagreements`` (in red, before the sections) and mark a failed check ``class="bad"``.
"""

from __future__ import annotations

import base64
import json
import math
from html import escape
from pathlib import Path

import jinja2
import numpy as np

from graindrag._files import atomic_write
from graindrag.studies.base import Study
from graindrag.studies.collect import StudyFolder, sweep_wall

TEMPLATE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>graindrag: {{ page.title }}</title>
<style>
body { font-family: system-ui, sans-serif; max-width: 1050px; margin: 2em auto; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.2em; font-size: 0.88em; }
td, th { border: 1px solid #ccc; padding: 3px 7px; text-align: right; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
.bad { color: #b00; font-weight: bold; } .ok { color: #070; }
.answer { border: 2px solid #333; padding: 0.6em 1em; background: #fafafa; }
figure { margin: 1em 0 2em; } figure img { max-width: 100%; }
figcaption { font-size: 0.85em; color: #444; }
pre { background: #f7f7f7; padding: 0.6em; font-size: 0.75em; overflow-x: auto; }
details { margin: 0.3em 0; }
</style></head><body>
<h1>{{ page.title }}</h1>
{{ page.header|safe }}
{% for p in page.lead %}<div class="answer">{{ p|safe }}</div>{% endfor %}
{% if page.disagreements %}<h2>Where we disagree with the thesis</h2><ul>
{% for d in page.disagreements %}<li class="bad">{{ d }}</li>{% endfor %}</ul>{% endif %}
{% for sec in page.sections %}<h2>{{ sec.title }}</h2>{{ sec.html|safe }}{% endfor %}
{% for f in figures %}<figure><img src="data:image/png;base64,{{ f.data }}" alt="{{ f.name }}">
<figcaption><b>Figure {{ loop.index }} ({{ f.name }}).</b> {{ f.caption }}</figcaption></figure>
{% endfor %}{% for sec in page.appendix %}<h2>{{ sec.title }}</h2>{{ sec.html|safe }}{% endfor %}
</body></html>
"""


def write(study: Study, folder) -> Path:
    """``summary.json`` (where the study writes one), ``figures/`` and ``report.html`` of
    the study folder ``folder``; returns the report's path."""
    folder = Path(folder)
    f = StudyFolder(folder)
    s = study.summarize(f)
    if study.summary_json is not None:
        summ = study.summary_json(s)
        atomic_write(
            folder / "summary.json", lambda tmp: tmp.write_text(json.dumps(summ, indent=1))
        )
    figs = study.figures(s, folder / "figures")
    page = study.page(s, f)
    html = (
        jinja2.Environment(autoescape=True)
        .from_string(TEMPLATE)
        .render(
            page=page,
            figures=[
                dict(name=n, caption=c, data=base64.b64encode(Path(p).read_bytes()).decode())
                for n, p, c in figs
                if p
            ],
        )
    )
    path = folder / "report.html"
    atomic_write(path, lambda tmp: tmp.write_text(html))
    return path


def header(s: dict, folder: StudyFolder, wall_unit: str = "h") -> str:
    """The page's first paragraph: version, study, scale, runs and replicas (``s``'s
    ``study``, ``scale``, ``runs``, ``replicas``, ``missing``), machine, sweep time."""
    man = folder.manifest
    n = s["replicas"]
    done = (
        f'<span class="bad">{len(s["missing"])} runs not finished yet (left out of every'
        "\nnumber below)</span>"
        if s["missing"]
        else "every run finished"
    )
    return (
        f"<p>graindrag {escape(str(man.get('graindrag_version')))}; study "
        f"<code>{escape(s['study'])}</code> at scale <code>{escape(s['scale'])}</code>;\n"
        f"{s['runs']} runs, {n} replica(s) (independent beds, seeds 0..{n - 1});\n"
        f"{done}; machine {escape(machine(man))};\n"
        f"sweep wall time {escape(sweep_wall(man.get('sweeps', []), wall_unit))}.</p>"
    )


def machine(manifest: dict) -> str:
    m = manifest.get("machine", {})
    return f"{m.get('platform', '?')}, {m.get('cpus', '?')} CPUs"


# ------------------------------------------------------------------- figures


def plt():
    """matplotlib's pyplot on the Agg backend with the reports' style (imported here:
    matplotlib is needed only to draw)."""
    import matplotlib  # lazily: the [studies] extra

    matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot  # lazily: the [studies] extra

    pyplot.rcParams.update(
        {"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "savefig.dpi": 300}
    )
    return pyplot


def save(fig, out: Path, name: str, dpi: int = 300) -> Path:
    """``out/name.png`` (at ``dpi``) and ``out/name.pdf``; closes the figure; returns the
    PNG's path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / f"{name}.png", dpi=dpi)
    fig.savefig(out / f"{name}.pdf")
    plt().close(fig)
    return out / f"{name}.png"


def plain_log_ticks(ax, axis="x", most=6):
    """On a log axis spanning less than about 1.5 decades (where Matplotlib labels ticks
    as 4x10^-1): ticks at round values (1, 1.5, 2, 3, 4, 5, 6, 8 times a power of ten)
    inside the limits, labelled plainly (0.4, 1.5); wider axes keep their decades."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter  # drawing only

    lo, hi = sorted(ax.get_xlim() if axis == "x" else ax.get_ylim())
    if not (lo > 0 and hi / lo < 10**1.5):
        return []
    k0, k1 = int(np.floor(np.log10(lo))), int(np.ceil(np.log10(hi)))
    ticks = [
        m * 10.0**k
        for k in range(k0, k1 + 1)
        for m in (1, 1.5, 2, 3, 4, 5, 6, 8)
        if lo <= m * 10.0**k <= hi
    ]
    while len(ticks) > most:  # every other one, keeping the powers of ten
        ticks = [
            t
            for i, t in enumerate(ticks)
            if i % 2 == 0 or abs(np.log10(t) - round(np.log10(t))) < 1e-9
        ]
        if len(ticks) > most:
            ticks = ticks[::2]
    a = ax.xaxis if axis == "x" else ax.yaxis
    a.set_major_locator(FixedLocator(ticks))
    a.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    a.set_minor_formatter(NullFormatter())
    return ticks


# ---------------------------------------------------------------- summaries


def jsonable(x):
    """``x`` with numpy scalars and arrays as Python numbers and lists, non-finite floats
    as None, dict keys as strings and callables left out."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items() if not callable(v)}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def public(x):
    """A summary (or part of one) for ``summary.json``: :func:`jsonable`, its private
    items (keys starting with ``_``) left out at every level."""
    if isinstance(x, dict):
        return {
            str(k): public(v)
            for k, v in x.items()
            if not str(k).startswith("_") and not callable(v)
        }
    return jsonable(x) if not isinstance(x, (list, tuple)) else [public(v) for v in x]


# --------------------------------------------------------------------- HTML


def table(head, rows) -> str:
    h = "".join(f"<th>{c}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def pct(x, spec=".1f") -> str:
    return f"{100 * x:{spec}}" if x is not None and np.isfinite(x) else "n/a"


def pm(e, spec=".3g") -> str:
    """An ensemble value (``added_mass.ensemble``) as "mean +- se", flagged where its
    error is one replica's within-run error."""
    if not e or e.get("mean") is None or not np.isfinite(e["mean"]):
        return "n/a"
    se = e.get("se")
    tail = f" +- {se:{spec}}" if se is not None and np.isfinite(se) else ""
    flag = "" if e.get("scatter", True) else " (1 replica: within-run error)"
    return f"{e['mean']:{spec}}{tail}{flag}"


def span(xs) -> str:
    lo, hi = min(xs), max(xs)
    return f"{lo:.2g}" if f"{lo:.2g}" == f"{hi:.2g}" else f"{lo:.2g}-{hi:.2g}"
