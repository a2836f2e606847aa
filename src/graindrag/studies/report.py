"""``graindrag report STUDY_DIR``: one self-contained HTML page (figures embedded).

It sets our numbers beside the thesis's and states every difference; it never
hides a disagreement: where our value lies outside the thesis's by more than two
of our standard errors (or 10 % where we have no error) it says so in red.
"""

from __future__ import annotations

import base64
import math
import os
from pathlib import Path

import jinja2
import numpy as np

from graindrag.studies import analysis as A
from graindrag.studies.collect import Study, summarize, sweep_wall
from graindrag.studies.figures import draw_all

TEMPLATE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>graindrag study {{ name }} ({{ scale }})</title>
<style>
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
td, th { border: 1px solid #ccc; padding: 3px 8px; text-align: right; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
.bad { color: #b00; font-weight: bold; } .ok { color: #070; }
figure { margin: 1em 0 2em; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.85em; color: #444; }
pre { background: #f7f7f7; padding: 0.6em; font-size: 0.75em; overflow-x: auto; }
details { margin: 0.3em 0; }
</style></head><body>
<h1>graindrag study <code>{{ name }}</code>, scale <code>{{ scale }}</code></h1>
<p>graindrag {{ version }}; {{ nruns }} runs ({{ ndone }} with results{% if missing %},
<span class="bad">{{ missing|length }} missing: {{ missing|join(", ") }}</span>{% endif %});
machine: {{ machine }}; sweep wall time {{ wall }}.</p>
<p>{{ scale_note }}</p>

<h2>Our numbers beside the thesis's</h2>
<table><tr><th class="l">quantity</th><th>thesis</th><th>graindrag</th><th class="l">verdict</th></tr>
{% for r in comparison %}<tr><td class="l">{{ r.what }}</td><td>{{ r.thesis }}</td><td>{{ r.ours }}</td>
<td class="l {{ r.cls }}">{{ r.verdict }}</td></tr>
{% endfor %}</table>

<h2>Steady drag (Fig 3-11)</h2>
<p>Steady state starts where the MSER-5 rule puts it (the truncation that minimises the standard
error of the remaining mean, searched over the first half of each run); errors are batch-means
standard errors. Fit: F* = F0 + s max(Fr - 1, 0).</p>
<table><tr><th>Fr</th><th>F*</th><th>+-</th><th>steady from (mm)</th><th>samples</th></tr>
{% for r in steady %}<tr><td>{{ "%.3g"|format(r.froude) }}</td><td>{{ "%.2f"|format(r.mean) }}</td>
<td>{{ "%.2f"|format(r.se) }}</td><td>{{ "%.2f"|format(r.start_displacement_m * 1000) }}</td>
<td>{{ r.samples }}</td></tr>{% endfor %}</table>

<h2>Accelerating intruders: Eqn 4.2 fits (Table 4-1)</h2>
<p>F'_unsteady = a Fr^b + c fitted to the binned F' of each acceleration (weights: the bins'
errors). F'(0.01) is the fit at Fr = 0.01; "F' Fr&lt;0.02" the mean of the raw samples there.</p>
{% for var, rows in fits.items() %}<h3>{{ var }}</h3>
<table><tr><th>a (m/s2)</th><th>a</th><th>b</th><th>c</th><th>F'(0.01)</th><th>F' Fr&lt;0.02</th>
<th>Fr reached</th><th class="l">thesis a, b, c (F'(0.01))</th></tr>
{% for r in rows %}<tr><td>{{ r.acc }}</td><td>{{ r.a }}</td><td>{{ r.b }}</td><td>{{ r.c }}</td>
<td>{{ r.f001 }}</td><td>{{ r.low }}</td><td>{{ r.frmax }}</td><td class="l">{{ r.thesis }}</td></tr>
{% endfor %}</table>{% endfor %}

<h2>Parametric study: drag reductions at Fr = 0.01</h2>
<table><tr><th class="l">change</th><th>a (m/s2)</th><th>thesis (%)</th><th>graindrag (%)</th>
<th class="l">from</th><th class="l">verdict</th></tr>
{% for r in reductions %}<tr><td class="l">{{ r.change }}</td><td>{{ r.acceleration }}</td>
<td>{{ r.thesis }}</td><td>{{ r.ours }}</td><td class="l">{{ r.how }}</td>
<td class="l {{ r.cls }}">{{ r.verdict }}</td></tr>{% endfor %}</table>

<h2>Vertical penetration (Fig 3-13)</h2>
<table><tr><th>v (m/s)</th><th>exponent n</th><th>+-</th><th>points</th></tr>
{% for r in vertical %}<tr><td>{{ r.v }}</td><td>{{ r.n }}</td><td>{{ r.se }}</td><td>{{ r.points }}</td></tr>
{% endfor %}</table>

<h2>Force-chain fabric</h2>
<p>Force-weighted fabric tensor of the contact normals within 2 D of the intruder at the end of
each run; anisotropy = (l1 - l3) / trace; angle of the major axis from the direction of motion in
the x-y plane.</p>
<table><tr><th class="l">run</th><th>Fr at the end</th><th>contacts</th><th>anisotropy</th>
<th>major axis (deg)</th></tr>
{% for r in fabric %}<tr><td class="l">{{ r.label }} ({{ r.kind }})</td><td>{{ "%.3g"|format(r.froude_end) }}</td>
<td>{{ r.contacts }}</td><td>{{ "%.3f"|format(r.anisotropy) }}</td><td>{{ "%.0f"|format(r.major_angle_deg) }}</td></tr>
{% endfor %}</table>

<h2>Figures</h2>
{% for f in figures %}<figure><img alt="{{ f.name }}" src="data:image/png;base64,{{ f.data }}">
<figcaption><b>{{ f.name }}</b>: {{ f.caption }}</figcaption></figure>
{% endfor %}

<h2>Runs</h2>
<p>Each run is keyed by its scenario digest; its results are <code>runs/KEY.nc</code> (netCDF,
with the scenario and provenance in its attributes).</p>
{% for r in runs %}<details><summary><code>{{ r.key }}</code> {{ r.study }} / {{ r.variant }} /
{{ r.label }} {{ r.timing }}</summary><pre>{{ r.toml }}</pre></details>
{% endfor %}
</body></html>
"""

SCALE_NOTES = {
    "tiny": ("Scale tiny: a 26 x 26 x 10 d_p bed (the intruder only 5 d_p below the surface), "
             "0.3 diameters of travel, accelerations up to Fr = 1 and few points per curve. "
             "It checks that every study, fit and figure works; its numbers are not expected "
             "to match the thesis."),
    "small": ("Scale small: a 48 x 26 x 24 d_p bed (the thesis's: 160 x 65 x 40), vertical bed "
              "26 x 26 x 40 d_p (thesis: 80 x 80 x 140), fewer Froude numbers and "
              "accelerations, parametric variants on the baseline bed."),
    "thesis": "Scale thesis: the thesis's beds and sweeps.",
}


def _fmt(x, spec=".3g"):
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        format(x, spec)


def _verdict(ours, theirs, se=None, rel=0.1):
    if ours is None or not np.isfinite(ours):
        return "not measured", "bad"
    tol = 2 * se if se is not None and np.isfinite(se) and se > 0 else rel * abs(theirs)
    diff = ours - theirs
    pct = f" ({100 * diff / theirs:+.0f} %)" if theirs else ""
    if abs(diff) <= tol:
        return f"agrees within {'2 SE' if se else f'{rel:.0%}'}", "ok"
    return f"DISAGREES by {diff:+.3g}{pct}", "bad"


def comparison_rows(s) -> list[dict]:
    rows = []
    n, se = s["vertical_exponent"]
    v, c = _verdict(n, A.THESIS_EXPONENT, se)
    rows.append(dict(what="vertical penetration exponent n (F ~ z^n)", thesis="1.3",
                     ours=f"{_fmt(n)} +- {_fmt(se)}", verdict=v, cls=c))
    st = s["steady"]
    if st["fit"]:
        f = st["fit"]
        rows.append(dict(what="steady plateau F0 (Fr < 1)", thesis="constant (no value given)",
                         ours=f"{_fmt(f['plateau'])} +- {_fmt(f['plateau_se'])}",
                         verdict="-", cls=""))
        rows.append(dict(what="steady slope dF*/dFr above Fr = 1",
                         thesis="linear increase (no value given)",
                         ours=f"{_fmt(f['slope'])} +- {_fmt(f['slope_se'])}",
                         verdict="increases" if f["slope"] > 0 else "DOES NOT INCREASE",
                         cls="ok" if f["slope"] > 0 else "bad"))
    base = s["variants"].get("baseline", {}).get("unsteady", {})
    for a, (ta, tb, tc) in A.THESIS_TABLE_4_1.items():
        theirs = ta * 0.01**tb + tc
        u = base.get(a)
        ours = u["f_prime_001"] if u else None
        v, c = _verdict(ours, theirs)
        how = u["f_prime_001_how"] if u else "not run at this scale"
        rows.append(dict(what=f"F'(Fr = 0.01) at a = {a:g} m/s2 (thesis: its Table 4-1 fit; "
                              f"ours: {how})",
                         thesis=f"{theirs:.3f}", ours=_fmt(ours), verdict=v, cls=c))
    return rows


def _reduction_rows(s):
    out = []
    for r in s["reductions"]:
        ours = r["ours_percent"]
        if ours is None or not np.isfinite(ours):
            v, c = "not measured", "bad"
        else:
            diff = ours - r["thesis_percent"]
            ok = abs(diff) <= max(1.0, 0.25 * abs(r["thesis_percent"]))
            v = "agrees (within 1 point or 25 %)" if ok else f"DISAGREES by {diff:+.1f} points"
            c = "ok" if ok else "bad"
        out.append(dict(change=r["change"], acceleration=f"{r['acceleration']:g}",
                        thesis=f"{r['thesis_percent']:.1f}", ours=_fmt(ours, ".1f"),
                        how=r["how"], verdict=v, cls=c))
    return out


def _fit_rows(s):
    fits = {}
    for var, d in s["variants"].items():
        rows = []
        for a, u in sorted(d["unsteady"].items()):
            f = u["fit"]
            t = A.THESIS_TABLE_4_1.get(a)
            pm = (lambda k: f"{f[k]:.4g} +- {f[k + '_se']:.2g}") if np.isfinite(f["a"]) else \
                (lambda k: "fit failed")
            rows.append(dict(acc=f"{a:g}", a=pm("a"), b=pm("b"), c=pm("c"),
                             f001=_fmt(u["fit_at_001"]),
                             low=f"{_fmt(u['low']['mean'])} +- {_fmt(u['low']['se'], '.2g')}",
                             frmax=_fmt(u["froude_max"]),
                             thesis=(f"{t[0]}, {t[1]}, {t[2]} ({t[0] * 0.01**t[1] + t[2]:.3f})"
                                     if t and var == "baseline" else "-")
                             + ("" if f["ok"] else f"; ours: {f['reason']}")))
        if rows:
            fits[var] = rows
    return fits


def write_report(study_dir) -> Path:
    import json

    from graindrag.studies.plan import ANSWER_STUDIES

    from graindrag.studies.registry import STUDY_MODULES

    name = json.loads((Path(study_dir) / "study.json").read_text()).get("study")
    if name in STUDY_MODULES:   # a study of its own module: its own report
        return STUDY_MODULES[name]().write_report(study_dir)
    if name in ANSWER_STUDIES:
        from graindrag.studies import answer_report

        return answer_report.write(study_dir)
    study = Study(study_dir)
    s = summarize(study)
    figs = draw_all(study, s, Path(study_dir) / "figures")
    man = study.manifest
    sweeps = man.get("sweeps", [])
    wall = sweep_wall(sweeps, "min")
    m = man.get("machine", {})
    seen, runs = set(), []
    for e in study.entries:
        if e.key in seen:
            continue
        seen.add(e.key)
        t = man.get("timings", {}).get(e.key, {})
        timing = f"({t['wall_s']:.0f} s)" if "wall_s" in t else \
            (f"(FAILED: {t['error']})" if "error" in t else "(not run)")
        runs.append(dict(key=e.key, study=e.study, variant=e.variant, label=e.label,
                         timing=timing, toml=e.scenario.to_toml()))
    page = jinja2.Environment(autoescape=True).from_string(TEMPLATE).render(
        name=s["name"], scale=s["scale"], version=man.get("graindrag_version"),
        nruns=len(seen), ndone=len(seen) - len(s["missing"]), missing=s["missing"],
        machine=f"{m.get('platform', '?')}, {m.get('cpus', '?')} CPUs", wall=wall,
        scale_note=SCALE_NOTES.get(s["scale"], ""), comparison=comparison_rows(s),
        steady=s["steady"]["rows"], fits=_fit_rows(s), reductions=_reduction_rows(s),
        vertical=[dict(v=f"{v['velocity']:g}", n=_fmt(v["fit"]["exponent"]),
                       se=_fmt(v["fit"]["exponent_se"]), points=v["fit"]["points"])
                  for v in s["vertical"]],
        fabric=s["fields"].get("fabric", []),
        figures=[dict(name=k, caption=c, data=base64.b64encode(p.read_bytes()).decode())
                 for k, (p, c) in figs.items()],
        runs=runs)
    out = Path(study_dir) / "report.html"
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(page)
    os.replace(tmp, out)
    return out
