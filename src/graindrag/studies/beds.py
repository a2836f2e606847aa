"""What the studies behind the answer share in their summaries and reports: how settled
each run's bed and immersed state were (``settling``), whether the runs of one bed
started from one packing (``packings``), the summary's head (study, scale, runs,
replicas, both checks) and the page that puts each study's part after them.

A study of this kind is ``summarize = lambda folder: dict(beds.summary(folder),
its_key=its_part(folder))`` and ``page = lambda s, folder: beds.page(s, folder, title,
[its_part_page])``: see ``depth``.
"""

from __future__ import annotations

from html import escape

import numpy as np

from graindrag.studies import report
from graindrag.studies.base import Page
from graindrag.studies.collect import StudyFolder, run_report, uniq


def summary(folder: StudyFolder) -> dict:
    """The head of every such study's summary: its name, scale, missing runs, run and
    replica counts, ``settling`` and ``packings``."""
    s = dict(
        study=folder.manifest["study"],
        scale=folder.manifest["scale"],
        missing=folder.missing,
        runs=len({e.key for e in folder.entries}),
    )
    s["replicas"] = len({e.params.get("replica", 0) for e in folder.entries})
    s["settling"] = settling(folder)
    s["packings"] = packings(folder)
    return s


def summary_head(s) -> dict:
    """The head of ``summary.json`` (from :func:`summary`)."""
    return dict(
        study=s["study"],
        scale=s["scale"],
        replicas=s["replicas"],
        runs=s["runs"],
        runs_missing=len(s["missing"]),
        settling=s["settling"],
        packings=s.get("packings"),
    )


def page(s, folder: StudyFolder, title: str, parts: list[Page]) -> Page:
    """The report of such a study: the header, the settling section, then each part's
    lead, disagreements and sections in order."""
    out = Page(title=title, header=report.header(s, folder, "h"))
    sec = settling_section(s)
    if sec:
        out.sections.append(sec)
    for p in parts:
        out.lead += p.lead
        out.disagreements += p.disagreements
        out.sections += p.sections
    return out


def short_of_target_html(rows, where) -> str:
    """The steady values short of their precision target as an HTML list, each marked
    kept (its MSER cut inside the run: in the ensemble mean, its scatter in the +-) or
    left out (MSER at its limit); ``where(row)`` names the run."""
    if not rows:
        return ""

    def err(x):
        e = x["relative_error"]
        return (
            f"relative error {100 * e:.1f} %"
            if np.isfinite(e)
            else "no error (fewer than 2 whole cycles)"
        )

    items = "".join(
        f"<li>{where(x)}: {err(x)}, "
        + (
            "kept (MSER cut inside the run)"
            if x.get("mser_inside")
            else "left out (MSER at its limit)"
        )
        + "</li>"
        for x in rows
    )
    return (
        "<p class='bad'>Not steady (short of the precision target, or MSER at its "
        "limit): kept in the ensemble means where the MSER cut lies inside the run "
        "(their scatter is in the +-), left out where MSER hit its limit:</p>"
        f"<ul>{items}</ul>"
    )


# ------------------------------------------------------------------- settling


def settling(study: StudyFolder) -> dict:
    """How settled each bed and each immersed state was when its run started: the
    criterion (every grain slower than the limit) and what was reached. A run on a
    vibrated floor or in a gas flow (``driven``) has no speed criterion (such a bed never
    settles): it starts after its fixed vibration or flow time, counted apart."""
    rows = []
    for e in uniq(study.select()):
        rr = run_report(e)
        st, bd = rr.get("settle") or {}, rr.get("bed") or {}
        if not st:
            continue
        rows.append(
            dict(
                key=e.key,
                limit=st.get("speed_limit_m_per_s"),
                vmax=st.get("max_speed_m_per_s"),
                time_s=st.get("time_s"),
                quenches=st.get("quenches"),
                start_speed=st.get("starting_speed_m_per_s"),
                bed_limit=bd.get("speed_limit_m_per_s"),
                reference=st.get("reference_speed_m_per_s"),
                driven=st.get("speed_limit_m_per_s") is None
                and bool(rr.get("floor") or rr.get("gas")),
                bed_vmax=bd.get("max_speed_m_per_s"),
                bed_quenches=bd.get("quenches"),
            )
        )
    if not rows:
        return dict(runs=0)

    def arr(k, rs=rows):
        return np.array([r[k] if r[k] is not None else np.nan for r in rs], float)

    crit = [r for r in rows if r["limit"] is not None]
    driven = [r for r in rows if r["driven"]]
    common = dict(settle_time_s=[float(np.nanmin(arr("time_s"))), float(np.nanmax(arr("time_s")))])
    if not crit and not driven:  # settle_speed_fraction = 0 (a smoke test)
        return dict(runs=len(rows), speed_criterion=False, **common)
    out = dict(
        runs=len(rows),
        speed_criterion=bool(crit),
        criterion_runs=len(crit),
        driven_runs=len(driven),
        **common,
        quenches_max=int(np.nanmax(arr("quenches"))),
        bed_limit_m_per_s=[float(np.nanmin(arr("bed_limit"))), float(np.nanmax(arr("bed_limit")))],
        bed_worst_vmax_over_limit=float(np.nanmax(arr("bed_vmax") / arr("bed_limit"))),
    )
    if crit:
        ratio = arr("vmax", crit) / arr("limit", crit)
        over_start = arr("limit", crit) / arr("start_speed", crit)
        over_ref = arr("limit", crit) / arr("reference", crit)
        out.update(
            all_below=bool(np.all(ratio < 1)),
            worst_vmax_over_limit=float(np.nanmax(ratio)),
            limit_over_start_speed=float(np.nanmax(over_start)),
            limit_over_start_speed_range=[
                float(np.nanmin(over_start)),
                float(np.nanmax(over_start)),
            ],
            limit_over_reference_speed=(
                float(np.nanmax(over_ref)) if np.isfinite(over_ref).any() else None
            ),
        )
    if driven:
        v = arr("vmax", driven) / arr("start_speed", driven)
        out.update(driven_vmax_over_start_speed=[float(np.nanmin(v)), float(np.nanmax(v))])
    return out


def _bed_key(e, rr):
    """Which cached bed a run started from: its bed digest (every insertion but
    ``pour_around`` takes the one cached bed of that digest), and for ``pour_around`` also
    the intruder it was poured around (cached by digest, intruder and centre)."""
    how = (rr.get("insertion") or {}).get("method", "")
    digest = e.ds.attrs.get("bed_digest", "")
    if how != "pour_around":
        return (digest,), how
    i = getattr(getattr(e, "scenario", None), "intruder", None)
    return (digest, how, getattr(i, "diameter_m", None), getattr(i, "depth_m", None)), how


def packings(study: StudyFolder) -> dict:
    """Whether the runs that share a cached bed started from one packing. A bed digest
    hashes the inputs of the pour; a bed poured again on a machine whose build rounds
    differently (a fresh machine of another CPU, another Numba thread count) is another
    packing of the same seed, so the runs of one replica may not share the packing the
    bed-level interval assumes. Runs are compared by their recorded state checksum where
    every run of the bed has one (files from 2026-12-18 on), else by the poured bed's
    packing fraction to the last bit (which every file records). Per bed: the packings
    seen and the runs on each; ``mixed`` lists the beds with more than one."""
    beds = {}
    for e in uniq(study.select()):
        rr = run_report(e)
        bd = rr.get("bed") or {}
        if bd.get("packing_fraction_bulk") is None and not bd.get("state_sha256"):
            continue
        key, how = _bed_key(e, rr)
        b = beds.setdefault(
            key, dict(bed_digest=key[0], insertion=how, replica=e.params.get("replica", 0), runs=[])
        )
        b["runs"].append((bd.get("state_sha256"), bd.get("packing_fraction_bulk"), e.label))
    mixed = []
    for b in beds.values():
        runs = b.pop("runs")
        use_sha = all(sha for sha, _, _ in runs)
        groups = {}
        for sha, phi, label in runs:
            fp = str(sha) if use_sha else f"phi={float(phi)!r}" if phi is not None else "?"
            groups.setdefault(fp, []).append(label)
        b["packings"] = groups
        b["compared_by"] = "state checksum" if use_sha else "packing fraction"
        if len(groups) > 1:
            mixed.append(dict(b, runs_per_packing=[len(v) for v in groups.values()]))
    return dict(beds=len(beds), mixed=mixed)


def packings_html(pk) -> str:
    """One paragraph: whether every bed's runs started from one packing."""
    if not pk or not pk.get("beds"):
        return ""
    if not pk["mixed"]:
        return (
            f"<p>One packing per bed: the runs on each of the {pk['beds']} beds started "
            "from the same poured state (its checksum, or in older files its packing "
            "fraction to the last bit).</p>"
        )
    items = "".join(
        f"<li>bed {m['bed_digest']} (replica {m['replica']}): {len(m['packings'])} packings, "
        f"runs per packing {m['runs_per_packing']}; "
        + "; ".join(
            f"{escape(', '.join(v[:3]))}{' ...' if len(v) > 3 else ''}"
            for v in m["packings"].values()
        )
        + f" (compared by {m['compared_by']})</li>"
        for m in pk["mixed"]
    )
    return (
        f"<p class='bad'>{len(pk['mixed'])} of {pk['beds']} beds were poured more than "
        "once into different packings (a fresh machine whose build rounds differently: "
        "another CPU's code generation, another Numba thread count). Their runs are "
        "counted under their replica, so that replica's per-bed values mix "
        "packings:</p><ul>" + items + "</ul>"
    )


def settling_section(s) -> dict | None:
    """The report's section on how settled the runs were (None: no run says)."""
    st = s["settling"]
    if st.get("runs") and not st.get("speed_criterion") and not st.get("driven_runs"):
        return dict(
            title="Settling",
            html=(
                f"<p class='bad'>The {st['runs']} runs settled for a fixed time only "
                f"({st['settle_time_s'][0]:.3g} - {st['settle_time_s'][1]:.3g} s; "
                "motion.settle_speed_fraction = 0): a smoke test, not settled for the run.</p>"
                + packings_html(s.get("packings"))
            ),
        )
    if st.get("runs"):
        html = ""
        if st.get("criterion_runs"):
            lo, hi = st["limit_over_start_speed_range"]
            frac = f"{hi:.2g}" if abs(hi - lo) <= 1e-9 * hi else f"{lo:.2g} - {hi:.2g}"
            ref = (
                f" ({st['limit_over_reference_speed']:.2g} of the settle's reference "
                "speed, the slowest of the runs sharing the bed and intruder placement: "
                "motion.settle_reference_speed_m_per_s)"
                if st.get("limit_over_reference_speed")
                and abs(st["limit_over_reference_speed"] - hi) > 1e-9 * hi
                else ""
            )
            who = (
                f"Every one of the {st['criterion_runs']} runs"
                if not st.get("driven_runs")
                else f"The {st['criterion_runs']} run(s) settled to the speed criterion"
            )
            html += (
                f"<p>{who} started once every "
                f"grain was slower than {frac} of the intruder's starting speed{ref} (and the "
                f"kinetic energy per grain below 1e-6 m_p g d_p): the fastest grain at the "
                f"start was at most {st['worst_vmax_over_limit']:.2f} of that limit "
                f"({'all below' if st['all_below'] else 'NOT all below'}).</p>"
            )
        if st.get("driven_runs"):
            lo, hi = st["driven_vmax_over_start_speed"]
            html += (
                f"<p>{st['driven_runs']} run(s) on a vibrated floor or in a gas flow had no "
                "speed criterion (such a bed never settles): each started after its fixed "
                "vibration or flow time, its fastest grain then at "
                f"{lo:.2g} - {hi:.2g} of the intruder's starting speed.</p>"
            )
        html += (
            f"<p>The immersed beds settled in {st['settle_time_s'][0]:.3g} - "
            f"{st['settle_time_s'][1]:.3g} s with up to {st['quenches_max']} quench(es) "
            "(rattlers stopped, see bed.settle_check). The beds were poured until every grain "
            f"was slower than {st['bed_limit_m_per_s'][0]:.2g} - "
            f"{st['bed_limit_m_per_s'][1]:.2g} m/s (fastest at most "
            f"{st['bed_worst_vmax_over_limit']:.2f} of it).</p>"
        )
        return dict(title="Settled for each run", html=html + packings_html(s.get("packings")))
    return None
