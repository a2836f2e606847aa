"""The pull study (``graindrag study pull``; issue 35 item 4): the intruder pulled
horizontally at the standard bed's depth by a constant force and through a spring, its
motion decided by its own dynamics (``motion.kind = "force"`` and ``"spring"``), against
the prescribed-motion laws.

* **Constant force.** Several forces F spanning the rising branch of the ensemble
  steady law F_steady(Fr) of the standard answer study (``docs/studies/answer-standard/
  summary.json``, ``steady_table``, interpolated linearly in log Fr as the response
  study reads it), 3 beds. The intruder starts from rest at depth after the immersion
  settle and is pushed along x. The measured terminal speed v_T (the steady part of
  v(t) found by MSER-5, its batch-means error; a run whose MSER start sits at its limit
  is flagged and left out) is set against the law's v where F_steady(v) = F, both with
  95 % intervals over beds. The transient from rest is **predicted** by the response
  law the response study chose (``docs/studies/response-standard/summary.json``
  ``response_models``; its models are ``response_report.MODELS`` evaluated by
  ``response_report.basis``): m_i dv/dt = F - F_steady(v) - Delta F[a history],
  integrated from rest, against the measured v(t) and x(t) in units of the run noise:
  the out-of-sample test of that law, beside "no response" (Delta F = 0) for scale.
* **Spring.** A linear spring (zero rest length) from the centre to a puller moving at
  a low speed (quasi-static, Fr of the puller ``puller_froude``), 3 stiffnesses: the
  spring force's stick-slip (drops beyond the noise), the distribution of drop sizes
  and the mean force against the steady law at the puller's speed, beside Albert et
  al. 2001 (PRE 64, 031307).

What "a pull at fixed depth" means here. A laboratory pull holds the intruder on a rod:
the rod holds it at its depth and across the pull, carries its weight and the bed's
lift, and holds its rotation. Both runs hold its translation in y and z
(``motion.held_axes = ["y", "z"]``: LAMMPS ``fix setforce NULL 0.0 0.0``; it moves
along x only, its depth exactly the release's) and its rotation (``hold_rotation``, as
the prescribed runs, whose intruder does not spin). Gravity stays on the intruder:
with y held it does not change the motion (the held component of its force is set to
0 whatever it holds; the path along x is the same bit for bit with the weight
cancelled), only what the rod carries. (Free vertically, a pushed intruder rose 0.24 -
0.40 d_p in 12 ms in this study's first runs: the lift of the moving bed is ~3 times
its weight.) The study reports the bed's mean lift on each run's intruder, the
vertical contact force fy_N = m_i g - the hold's y force (``hold_force_N``), over the
intruder's weight m_i g, and flags a run whose depth was not held (one recorded
without held_axes).

Scales: ``tiny`` (CI: two forces and one spring, each ~0.01 s, in the smoke-test bed
shared by the tiny studies) and ``standard`` (the issue's: the standard bed 45 x 37.5
d_p, 5 d_p below the intruder, cover 11.25 d_p, thesis grains at friction 0.2; the beds
those of the response study's beds 0-2, the same digests; 5 forces x 3 beds, each
until 3 D of travel or its time limit; 3 stiffnesses x 3 beds at Fr_puller = 0.05 over
the spring's loading plus 0.8 D).

Cost of the standard scale, estimated 2026-12-25 before any ran, from the response
study's standard runs on this project's 2-core VM in the same bed (0.42 s of motion in
180-470 s of one core, one 1170 s: 430-1100 s of a core per simulated second, the
immersion settle cached) and these runs' simulated times: the forces 3 D at the law's
v_T plus ~0.04 s of transient, 0.56 + 0.34 + 0.21 + 0.14 + 0.11 s per bed (4.1 s over
3 beds), the springs (the loading F/k plus 0.8 D at 4.3 mm/s) 1.63 + 1.25 + 1.15 s per
bed (12.1 s), the immersion settle ~0.2 s per bed: ~17 s of motion, about 3.5 CPU-h
(2-5 at the rates above), plus ~0.3 CPU-h per pour where the response study's beds (the
same digests) are not in the cache. ``--dry-run`` here (a lattice's rate, 9.0e6
particle-steps/s, optimistic) says 3.0 h, counting each force run its 0.6 s limit (9 s
of motion where 4.1 s are expected: travel ends the fast ones). Cut to fit: the spring
runs' sliding travel (0.8 D, 4 grain diameters) and one puller speed (Fr 0.05; the
speed independence is read off the prescribed law's plateau, Fr 0.03-0.3); no force
above Fr 3 or on the plateau (the law's inversion is tested on its rising branch, Fr
0.4-3: below Fr 0.3 F_steady is flat within 1 %, so a force does not fix a speed
there). The tiny study: ~1 min of one core once its bed is poured (the bed shared with
the other tiny studies).

    graindrag study pull --scale standard --out docs/studies/pull-standard --workers 2
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from html import escape
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from scipy import stats

from graindrag.constants import STANDARD_GRAVITY_M_PER_S2 as G
from graindrag.scenario import preset
from graindrag.steady_state import batch_means_se, mser_start, steady_error
from graindrag.studies import added_mass, beds, report, response_report
from graindrag.studies.base import Page, Study
from graindrag.studies.collect import StudyFolder, run_report, uniq
from graindrag.studies.plan import Run, bed_base, bed_rules, scale_of, shared_settle

NAME = "pull"
DOCS = Path(__file__).resolve().parents[3] / "docs" / "studies"
ANSWER_SUMMARY = DOCS / "answer-standard" / "summary.json"
RESPONSE_SUMMARY = DOCS / "response-standard" / "summary.json"
STEADY_TARGET = 0.05  # the terminal speed's batch-means error over its mean, at most
SLIP_SIGMAS = 5.0  # a slip: a fall beyond this many sigmas of a two-sample difference
GRID_STEPS = 400  # the response integration's time steps over the compared window


@dataclass(frozen=True)
class PullScale:
    """Constant forces ``forces_mpg`` (F / (m_p g)) each run until ``force_travel_D``
    of travel or ``force_max_time_s``; springs of ``stiffnesses_N_per_m`` pulled at
    ``puller_froude`` (the puller's Fr) over the loading (F_load / k, ``load_mpg``: the
    force expected, m_p g) plus ``spring_travel_D``; samples every ``record_every_steps``
    steps; ``replicas`` beds (None: the scale's)."""

    forces_mpg: tuple[float, ...]
    stiffnesses_N_per_m: tuple[float, ...]
    puller_froude: float = 0.05
    force_travel_D: float = 3.0
    force_max_time_s: float = 0.6
    spring_travel_D: float = 0.8
    load_mpg: float = 1980.0
    record_every_steps: int = 20
    replicas: int | None = None


SCALES = {
    # a smoke test: its bed (cover 2 d_p) is far shallower than the law's, so its
    # forces are the shallow bed's (~F_steady there), its runs ~0.01 s each
    "tiny": PullScale(
        forces_mpg=(250.0, 500.0),
        stiffnesses_N_per_m=(100.0,),
        puller_froude=0.5,
        force_travel_D=0.3,
        force_max_time_s=0.012,
        spring_travel_D=0.05,
        load_mpg=150.0,
        record_every_steps=10,
    ),
    # F* at Fr_T ~ 0.4, 0.7, 1.24, 2, 3 on the standard answer study's steady law
    "standard": PullScale(
        forces_mpg=(1985.0, 2040.0, 2150.0, 2320.0, 2500.0),
        stiffnesses_N_per_m=(20.0, 80.0, 320.0),
    ),
}


def runs(scale_name: str, replicas: int | None = None) -> list[Run]:
    """Per replica one bed (the scale's bed rules, seed = replica) settled around the
    intruder once for every run (to 10 % of the puller's speed); a constant-force run
    per force and a spring run per stiffness, each held at its depth and across the pull
    (y and z) with its rotation held, its weight on the rod."""
    sc = scale_of(SCALES, scale_name, NAME)
    rules = bed_rules(scale_name, NAME)
    tiny = preset("tiny")
    D = tiny.intruder.diameter_m
    v_pull = tiny.velocity_for_froude(sc.puller_froude)
    mpg = tiny.grain_mass_kg * G
    out = []
    for rep in range(replicas or sc.replicas or rules.replicas):
        # the beds poured to 1 mm/s (the response study's beds 0-2, the same digests); the
        # immersed state settles to 10 % of the puller's speed
        base = bed_base(rules, rules.bed, f"pull-r{rep}", rep, slowest_m_per_s=max(v_pull, 0.01))
        base = shared_settle(base, v_pull).with_changes(
            output={"record_every_steps": sc.record_every_steps}
        )
        room = base.bed.length_x_m - 2 * D
        held = {"hold_rotation": True, "held_axes": ["y", "z"]}
        info = dict(replica=rep, shape=rules.bed.describe())
        for f in sc.forces_mpg:
            s = base.with_changes(
                name=f"pull-force{f:g}-r{rep}",
                motion={
                    "kind": "force",
                    "applied_force_N": (f * mpg, 0.0, 0.0),
                    "max_time_s": sc.force_max_time_s,
                    "travel_m": min(sc.force_travel_D * D, room),
                    **held,
                },
            )
            out.append(
                Run(NAME, "force", f"force {f:g} m_p g", s, dict(info, kind="force", force_mpg=f))
            )
        for k in sc.stiffnesses_N_per_m:
            travel = min(sc.load_mpg * mpg / k + sc.spring_travel_D * D, room)
            s = base.with_changes(
                name=f"pull-spring{k:g}-r{rep}",
                motion={
                    "kind": "spring",
                    "spring_stiffness_N_per_m": k,
                    "puller_velocity_m_per_s": v_pull,
                    "travel_m": travel,
                    **held,
                },
            )
            out.append(
                Run(
                    NAME,
                    "spring",
                    f"spring {k:g} N/m",
                    s,
                    dict(
                        info,
                        kind="spring",
                        stiffness_N_per_m=k,
                        puller_froude=sc.puller_froude,
                    ),
                )
            )
    return out


# ============================================================ the laws read back


def steady_law(path=None) -> dict | None:
    """The standard answer study's ensemble steady law: its ``steady_table`` (F* = F /
    (m_p g) against Fr, with each point's standard error), ``law(Fr)`` interpolated
    linearly in log Fr and held at its end values outside the table
    (``added_mass.interpolated_steady``, as ``response_report.steady_shape`` reads it),
    ``se(Fr)`` likewise; None where the file is not there (``path``: ``ANSWER_SUMMARY``
    unless given)."""
    path = path or ANSWER_SUMMARY
    try:
        table = json.loads(Path(path).read_text())["steady_table"]
        fr = np.array([r["froude"] for r in table], float)
        f = np.array([r["fstar"]["mean"] for r in table], float)
        se = np.array([r["fstar"].get("se", math.nan) for r in table], float)
    except (OSError, KeyError, ValueError, TypeError):
        return None
    order = np.argsort(fr)
    fr, f, se = fr[order], f[order], se[order]
    law = added_mass.interpolated_steady(fr, f)
    return dict(
        source=_rel(path),
        froude=fr.tolist(),
        fstar=f.tolist(),
        se=se.tolist(),
        law=law,
        se_at=lambda x: np.interp(
            np.log(np.clip(np.asarray(x, float), 1e-12, None)), np.log(fr), se
        ),
    )


def _rel(path) -> str:
    p = Path(path)
    return str(p.relative_to(DOCS.parents[1])) if DOCS.parents[1] in p.parents else str(p)


def invert_law(froude, fstar, target: float) -> float:
    """The Fr where the law through the points (``froude``, ``fstar``), linear in log Fr
    between them, rises through ``target``: the stable root of F_steady(Fr) = F (dF/dFr
    > 0; on a law that dips and rises, the crossing on the rising branch with the
    largest Fr). NaN where the law never rises through it (below its minimum: the
    intruder stops or creeps; above its last point: beyond the table)."""
    fr = np.asarray(froude, float)
    f = np.asarray(fstar, float)
    order = np.argsort(fr)
    lfr, f = np.log(fr[order]), f[order]
    for i in range(len(f) - 2, -1, -1):
        lo, hi = f[i], f[i + 1]
        if hi > lo and lo <= target <= hi:
            return float(np.exp(lfr[i] + (target - lo) / (hi - lo) * (lfr[i + 1] - lfr[i])))
    return math.nan


def law_terminal_froude(law: dict, fstar: float) -> dict:
    """The steady law's terminal Froude number at F* = ``fstar`` with its 95 % interval:
    the roots at F* -+ 1.96 se of the law there (se: the law's table's standard errors,
    over beds where the table has several, else the run's own)."""
    fr = invert_law(law["froude"], law["fstar"], fstar)
    if not np.isfinite(fr):
        return dict(froude=math.nan, ci95=[math.nan, math.nan])
    h = 1.96 * float(law["se_at"](fr))
    lo = invert_law(law["froude"], law["fstar"], fstar - h) if np.isfinite(h) else math.nan
    hi = invert_law(law["froude"], law["fstar"], fstar + h) if np.isfinite(h) else math.nan
    return dict(froude=fr, ci95=[lo, hi], law_se_mpg=h / 1.96)


def response_law(path=None) -> dict:
    """The response law the response study chose (its ``summary.json``
    ``response_models``): the model's name, its parameters (amplitudes in units of phi
    rho_p V, its length or time scale), formula and validity; ``available`` False, with
    the reason, where the file or a chosen law is not there (``path``:
    ``RESPONSE_SUMMARY`` unless given)."""
    path = path or RESPONSE_SUMMARY
    try:
        rm = json.loads(Path(path).read_text())["response_models"]
    except OSError:
        return dict(available=False, reason=f"{_rel(path)} is not there (no response study yet)")
    except (KeyError, ValueError) as exc:
        return dict(available=False, reason=f"{_rel(path)} has no response_models ({exc})")
    chosen = (rm.get("selection") or {}).get("chosen")
    if chosen is None or chosen not in response_report.MODELS:
        return dict(
            available=False,
            reason=f"the response study chose no law ({(rm.get('selection') or {}).get('rule')})",
        )
    row = rm["models"][chosen]
    return dict(
        available=True,
        source=_rel(path),
        model=chosen,
        label=response_report.MODELS[chosen]["label"],
        formula=response_report.MODELS[chosen]["formula"],
        params=dict(row["params"]),
        validity=rm.get("validity") or {},
    )


# ====================================================== the transient predicted

#: the models whose memory runs over the travel since the motion began (not per segment)
SINCE_START = ("mobilised", "mobilised_momentum")
#: the models with a memory of earlier segments, and what it decays in (the others'
#: Delta F is the present segment's alone: their basis is zero outside the ramp)
MEMORY = {"memory_travel": "s", "memory_time": "t", "asymmetric_memory": "s"}
FORGOTTEN = 50.0  # a segment this many memory scales behind is left out (exp(-50))


def _piece(model, t0, t1, s0, s1, a, t, s, v, D, m_disp, carry_v=False):
    """One segment of constant acceleration ``a`` on (t0, t1] (travel s0..s1) as the
    ramp run ``response_report.basis`` evaluates, at one sample (t, s, v): a history of
    piecewise constant acceleration is the sum of its segments (the models are linear in
    the acceleration history, the quadratic one segment by segment). The mobilised
    momentum's velocity term, d/dt of M(s) v beyond M a, is carried by one piece of zero
    acceleration (``carry_v``), the others at v = 0."""
    start = 0.0 if model in SINCE_START else s0
    return SimpleNamespace(
        t=np.array([t]),
        s=np.array([s]),
        v=np.array([v if carry_v else 0.0]),
        sigma=np.array([s - start]),
        t0=t0,
        t1=t1,
        s0=s0,
        s1=s1,
        v0=0.0,
        acceleration=a,
        D=D,
        m_disp=m_disp,
    )


def _amplitudes(model, params):
    m = response_report.MODELS[model]
    coef = np.array([params[p] for p in m["params"]], float)
    return coef, (params[m["theta"]] if m["theta"] is not None else None)


def predict_transient(
    force_N: float,
    steady_N,
    mass_kg: float,
    duration_s: float,
    model: str | None = None,
    params: dict | None = None,
    m_disp_kg: float = 1.0,
    D_m: float = 1.0,
    steps: int = GRID_STEPS,
) -> dict:
    """The motion from rest under a constant force by the response law:
    m_i dv/dt = F - F_steady(v) - Delta F[a history], F_steady = ``steady_N(v)`` (N),
    Delta F the model's (``response_report.MODELS``, evaluated by
    ``response_report.basis`` on the history as segments of constant acceleration;
    ``model`` None: no response, Delta F = 0). Steps of ``duration_s / steps``: each
    step's acceleration solves the balance at its end with its own segment's response
    implicit (the instantaneous added mass on the left-hand side) and F_steady at its
    mid-point speed; the intruder does not move backwards (F_steady resists motion).
    Returns t, s, v, a (s, m/s, m/s2)."""
    dt = duration_s / steps
    coef, theta = _amplitudes(model, params) if model else (None, None)
    t = np.zeros(steps + 1)
    s, v, a = np.zeros(steps + 1), np.zeros(steps + 1), np.zeros(steps + 1)
    segs = []

    def response(pieces):
        return sum(float(response_report.basis(p, model, theta)[0] @ coef) for p in pieces)

    for n in range(steps):
        t1 = t[n] + dt
        guess = a[n - 1] if n else 0.0
        s1, v1 = s[n] + v[n] * dt + 0.5 * guess * dt * dt, v[n] + guess * dt
        history = 0.0
        if model:
            here = (t1, s1, v1, D_m, m_disp_kg)
            if model in MEMORY:
                by_s = MEMORY[model] == "s"
                scale = theta * D_m if by_s else theta
                now = s1 if by_s else t1
                history = response(
                    [
                        _piece(model, *g, *here)
                        for g in segs
                        if now - (g[3] if by_s else g[1]) < FORGOTTEN * scale
                    ]
                )
            if model == "mobilised_momentum":
                history += response([_piece(model, 0.0, 0.0, 0.0, 0.0, 0.0, *here, carry_v=True)])
        acc = guess
        for _ in range(4):  # the step's own segment at the travel its acceleration gives
            unit, own = 0.0, 0.0
            if model:
                s1 = s[n] + v[n] * dt + 0.5 * acc * dt * dt
                here = (t1, s1, v[n] + acc * dt, D_m, m_disp_kg)
                unit = response([_piece(model, t[n], t1, s[n], s1, 1.0, *here)])
                if model == "quadratic":  # not linear in the acceleration
                    own = response([_piece(model, t[n], t1, s[n], s1, acc, *here)]) - unit * acc
            net = force_N - float(steady_N(max(v[n] + 0.5 * acc * dt, 0.0))) - history - own
            acc = net / (mass_kg + unit)
        if v[n] + acc * dt < 0:  # at rest it stays (the resistance does not push back)
            acc = -v[n] / dt
        a[n] = acc
        t[n + 1] = t1
        v[n + 1] = v[n] + acc * dt
        s[n + 1] = s[n] + v[n] * dt + 0.5 * acc * dt * dt
        segs.append((t[n], t1, s[n], s[n + 1], acc))
    a[-1] = a[-2] if steps > 1 else a[-1]
    return dict(t=t, s=s, v=v, a=a)


# ============================================================ the measurements


def _series(ds, name):
    return np.asarray(ds[name].values, float) if name in ds else np.full(ds.sizes["time"], np.nan)


def motion_of(e) -> dict:
    """A free run's motion along the pull (+x) from its release: t (s from the first
    sample), the travel s (m), v (m/s), Fr, the vertical drift of the centre (d_p: 0
    where y is held), the contact force along the pull (N), the bed's lift on the
    intruder over its weight (fy_N / (m_i g)), whether its depth was held
    (``hold_force_N`` recorded) and the run report's ``free`` (how it ended)."""
    ds, sc = e.ds, e.scenario
    t = _series(ds, "time")
    s = _series(ds, "displacement_m")
    v = _series(ds, "vx_m_per_s")
    y = _series(ds, "y_m")
    return dict(
        lift_over_weight=_series(ds, "fy_N") / _intruder_weight_N(e),
        held=bool(sc.motion.held[1]) and "hold_force_N" in ds,
        t=t - t[0] if len(t) else t,
        s=s - s[0] if len(s) else s,
        v=v,
        fr=np.array([sc.froude(x) for x in v]),
        drift_d=(y - y[0]) / sc.grains.diameter_m if len(y) else y,
        fx=_series(ds, "fx_N"),
        free=run_report(e).get("free") or {},
    )


def terminal_speed(t, v, fr) -> dict:
    """The steady part of a run's speed (MSER-5 start on Fr(t)), its mean Fr with the
    batch-means error, the steady part's sample spread (the speed noise) and the flag:
    ``steady`` where the MSER start lies inside its search range
    (``steady_state.steady_error``) and the relative error is below ``STEADY_TARGET``."""
    fr = np.asarray(fr, float)
    if len(fr) < 8 or not np.isfinite(fr).all():
        return dict(steady=False, froude=math.nan, se=math.nan, reason="too few samples")
    d = mser_start(fr)
    tail = fr[d:]
    rel, inside = steady_error(fr)
    return dict(
        froude=float(tail.mean()),
        se=batch_means_se(tail),
        start_index=int(d),
        start_time_s=float(t[d]),
        samples=int(len(tail)),
        relative_error=float(rel),
        mser_inside=bool(inside),
        steady=bool(inside and rel < STEADY_TARGET),
        v_noise=float(np.std(np.asarray(v, float)[d:], ddof=1)) if len(tail) > 1 else math.nan,
    )


def x_noise(t, s, start: int) -> float:
    """The travel's wander about uniform motion over the steady part (from ``start``):
    the standard deviation of s(t) less its least-squares line (m)."""
    tt, ss = np.asarray(t, float)[start:], np.asarray(s, float)[start:]
    if len(tt) < 3:
        return math.nan
    p = np.polyfit(tt, ss, 1)
    return float(np.std(ss - np.polyval(p, tt), ddof=2))


# ------------------------------------------------------------------ stick-slip


def increment_noise(f) -> float:
    """The noise of a series sampled densely: the robust spread of its sample-to-sample
    increments about their median (1.4826 x the median absolute deviation, so that a
    steady loading and rare large drops do not enter), over sqrt 2 (the increments of
    independent noise of sigma have sigma sqrt 2)."""
    df = np.diff(np.asarray(f, float))
    if len(df) < 3:
        return math.nan
    return float(1.4826 * np.median(np.abs(df - np.median(df))) / math.sqrt(2))


def slip_threshold(noise: float) -> float:
    """The smallest slip: ``SLIP_SIGMAS`` standard deviations of the difference of two
    samples of the noise (sigma sqrt 2): a peak and a trough are two noisy samples, and
    the extremes of a few thousand samples of noise alone reach about +-3.5 sigma."""
    return SLIP_SIGMAS * math.sqrt(2) * noise


def detect_slips(f, threshold: float) -> list[tuple[int, int]]:
    """The slips of a force series: every fall of more than ``threshold`` from a peak to
    the following trough, the peak the highest value since the last rise of more than
    ``threshold`` (a zigzag filter: swings smaller than the threshold are noise).
    Returns [(peak index, trough index)]."""
    f = np.asarray(f, float)
    out = []
    if len(f) < 2 or not np.isfinite(threshold):
        return out
    falling, i_max, i_min = False, 0, 0
    for i in range(1, len(f)):
        if not falling:
            if f[i] > f[i_max]:
                i_max = i
            elif f[i_max] - f[i] > threshold:
                falling, i_min = True, i
        elif f[i] < f[i_min]:
            i_min = i
        elif f[i] - f[i_min] > threshold:
            out.append((i_max, i_min))
            falling, i_max = False, i
    if falling:
        out.append((i_max, i_min))
    return out


def stick_slip_of(t, f, puller_m: np.ndarray, d_m: float) -> dict:
    """A spring run's stick-slip: the force's noise (``increment_noise``), the slips
    beyond ``slip_threshold`` of it (``detect_slips``), and from the first slip's peak on
    (before it the spring only loads): the mean force, the drops (N), the slips per
    grain diameter of the puller's travel, the intervals between slips and the time
    spent sticking (the force rising)."""
    t, f = np.asarray(t, float), np.asarray(f, float)
    noise = increment_noise(f)
    thr = slip_threshold(noise)
    slips = detect_slips(f, thr)
    if not slips:
        return dict(noise_N=noise, threshold_N=thr, slips=0, drops_N=[])
    first = slips[0][0]
    drops = np.array([f[p] - f[q] for p, q in slips])
    peaks = np.array([t[p] for p, _ in slips])
    slipping = sum(q - p for p, q in slips)
    travel = float(puller_m[-1] - puller_m[first]) / d_m
    gaps = np.diff(peaks)
    return dict(
        noise_N=noise,
        threshold_N=thr,
        slips=len(slips),
        slip_indices=slips,
        sliding_from_s=float(t[first]),
        mean_force_N=float(f[first:].mean()),
        mean_force_se_N=batch_means_se(f[first:]),
        drops_N=drops.tolist(),
        slips_per_d=len(slips) / travel if travel > 0 else math.nan,
        interval_cv=float(gaps.std(ddof=1) / gaps.mean()) if len(gaps) > 2 else math.nan,
        slipping_fraction=float(slipping / max(len(f) - first, 1)),
    )


def drop_stats(drops, mean_force: float, threshold: float) -> dict:
    """Drop sizes in units of the mean force: count, mean, median, largest, spread (CV)
    and an exponential test above the threshold (Kolmogorov-Smirnov of drop - threshold
    against an exponential of their mean: the scale estimated from the same drops, so the
    p value is approximate, Lilliefors)."""
    x = np.asarray(drops, float) / mean_force
    if not len(x):
        return dict(n=0)
    out = dict(
        n=int(len(x)),
        mean=float(x.mean()),
        median=float(np.median(x)),
        max=float(x.max()),
        cv=float(x.std(ddof=1) / x.mean()) if len(x) > 1 else math.nan,
    )
    over = x - threshold / mean_force
    if len(x) >= 5 and over.mean() > 0:
        out["exponential_ks_p"] = float(stats.kstest(over, "expon", args=(0, over.mean())).pvalue)
    return out


# ================================================================== summary


def _m_p_g(e) -> float:
    return e.scenario.grain_mass_kg * G


def _intruder_weight_N(e) -> float:
    """m_i g of the run's intruder."""
    sc = e.scenario
    return sc.intruder.density_kg_per_m3 * math.pi / 6 * sc.intruder.diameter_m**3 * G


def _lift(each) -> dict:
    """The beds' mean lift over the intruder's weight (each run's mean over its samples),
    with its 95 % t interval over beds, and each bed's."""
    per = [float(np.nanmean(x["motion"]["lift_over_weight"])) for x in each]
    return dict(response_report.t_interval(per), each=per)


def _not_held(variant, key, each) -> list:
    """The runs whose depth was not held (recorded without held_axes: their centre free
    to rise or sink), with their largest vertical drift (d_p)."""
    return [
        dict(
            {key[0]: key[1]},
            replica=x["replica"],
            drift_d=float(np.nanmax(np.abs(x["motion"]["drift_d"]))),
            variant=variant,
        )
        for x in each
        if not x["motion"]["held"]
    ]


def _phi(entries) -> float:
    vals = [(run_report(e).get("bed") or {}).get("packing_fraction_bulk") for e in entries]
    vals = [v for v in vals if v]
    return float(np.mean(vals)) if vals else 0.6


def terminal_part(folder: StudyFolder, law: dict | None) -> dict | None:
    """Per force: the measured terminal Fr (mean over the steady beds, 95 % t interval)
    against the law's (its root, 95 % interval from the law's error), the steady runs'
    mean contact force over the force (-1 at a terminal speed), the bed's mean lift over
    the intruder's weight; the runs not steady (flagged, left out) and those whose depth
    was not held (flagged)."""
    es = uniq(folder.select(study=NAME, variant="force"))
    if not es:
        return None
    rows, flagged, not_held = [], [], []
    for f_mpg in sorted({e.params["force_mpg"] for e in es}):
        mine = sorted(
            (e for e in es if e.params["force_mpg"] == f_mpg), key=lambda e: e.params["replica"]
        )
        each, frs, balance = [], [], []
        for e in mine:
            m = motion_of(e)
            ts = terminal_speed(m["t"], m["v"], m["fr"])
            ended = m["free"].get("ended")
            each.append(dict(replica=e.params["replica"], motion=m, terminal=ts, key=e.key))
            if ts["steady"]:
                frs.append(ts["froude"])
                F = f_mpg * _m_p_g(e)
                balance.append(float(np.mean(m["fx"][ts["start_index"] :]) / F))
            else:
                flagged.append(
                    dict(
                        force_mpg=f_mpg,
                        replica=e.params["replica"],
                        ended=ended,
                        relative_error=ts.get("relative_error"),
                        mser_inside=ts.get("mser_inside"),
                    )
                )
        not_held += _not_held("force", ("force_mpg", f_mpg), each)
        sc0 = mine[0].scenario
        meas = response_report.t_interval(frs)
        pred = (
            law_terminal_froude(law, f_mpg)
            if law
            else dict(froude=math.nan, ci95=[math.nan, math.nan])
        )
        diff = meas["mean"] - pred["froude"]
        rows.append(
            dict(
                force_mpg=f_mpg,
                force_N=f_mpg * _m_p_g(mine[0]),
                measured_froude=meas,
                measured_m_per_s=sc0.velocity_for_froude(meas["mean"])
                if np.isfinite(meas["mean"])
                else math.nan,
                law_froude=pred,
                law_m_per_s=sc0.velocity_for_froude(pred["froude"])
                if np.isfinite(pred["froude"])
                else math.nan,
                difference_froude=float(diff),
                relative_difference=float(diff / pred["froude"])
                if np.isfinite(pred["froude"])
                else math.nan,
                within_intervals=_overlap(meas["ci95"], pred["ci95"]),
                steady_beds=len(frs),
                beds=len(mine),
                contact_over_force=response_report.t_interval(balance),
                lift_over_weight=_lift(each),
                drift_max_d=[float(np.nanmax(np.abs(x["motion"]["drift_d"]))) for x in each],
                final_froude=[float(x["motion"]["fr"][-1]) for x in each],
                _each=each,
            )
        )
    return dict(
        rows=rows,
        not_steady=flagged,
        not_held=not_held,
        rule=(
            "terminal Fr: the mean of Fr(t) after its MSER-5 start, kept where that "
            "start lies inside its search range and the batch-means error is below "
            f"{100 * STEADY_TARGET:g} % of the mean (else flagged and left out); 95 % "
            "t intervals over the steady beds. The law's: the Fr where the answer "
            "study's ensemble F*_steady(Fr) (linear in log Fr) rises through F*, its "
            "interval the roots at F* -+ 1.96 se of the law. The lift: the bed's vertical "
            "force on the intruder (fy_N; the rod carries it and the weight: hold_force_N y "
            "= m_i g - fy_N), each run's mean over its samples, over m_i g; 95 % t "
            "intervals over beds"
        ),
    )


def _overlap(a, b) -> bool | None:
    if not all(np.isfinite(x) for x in (*a, *b)):
        return None
    return bool(a[0] <= b[1] and b[0] <= a[1])


def _rms(x) -> float:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if len(x) else math.nan


def _outside(validity: dict, fr, a, s_D) -> np.ndarray:
    """Which samples lie outside the response law's validity (its ramps' Fr range, |a|
    up to its largest ramp's, travel up to its longest)."""
    out = np.zeros(len(fr), bool)
    if validity.get("froude"):
        lo, hi = validity["froude"]
        out |= (fr < lo) | (fr > hi)
    if validity.get("a_over_g"):
        out |= np.abs(a) / G > max(abs(x) for x in validity["a_over_g"]) * (1 + 1e-9)
    if validity.get("travel_since_ramp_start_D"):
        out |= s_D > validity["travel_since_ramp_start_D"][1]
    return out


def response_part(folder: StudyFolder, law: dict | None, resp: dict, term: dict | None):
    """Per force: the transient from rest predicted by the chosen response law and by no
    response, against every bed's measured v(t) and x(t) over the window, in units of
    the run noise (``NOISE``); the part of the window outside the law's validity."""
    if not term:
        return None
    if law is None:
        return dict(available=False, reason="the answer study's steady law is not there")
    out = dict(
        law=({k: v for k, v in resp.items() if k != "available"} if resp["available"] else None),
        available=resp["available"],
        reason=resp.get("reason"),
        noise=NOISE,
        window=WINDOW,
        rows=[],
    )
    for row in term["rows"]:
        each = row["_each"]
        e0 = next(e for e in folder.select(study=NAME, variant="force") if e.key == each[0]["key"])
        sc = e0.scenario
        D = sc.intruder.diameter_m
        mass = sc.intruder.density_kg_per_m3 * math.pi / 6 * D**3
        mpg = _m_p_g(e0)
        m_disp = _phi([e0]) * sc.grains.density_kg_per_m3 * math.pi / 6 * D**3
        F = row["force_N"]

        def steady_N(v, sc=sc, mpg=mpg):
            return float(law["law"](sc.froude(v))) * mpg

        t_end = min(float(x["motion"]["t"][-1]) for x in each)
        free = predict_transient(F, steady_N, mass, t_end, steps=GRID_STEPS)
        v_law = row["law_m_per_s"]
        window = t_end
        if np.isfinite(v_law) and v_law > 0 and np.any(free["v"] >= 0.9 * v_law):
            window = min(t_end, 2 * float(free["t"][np.argmax(free["v"] >= 0.9 * v_law)]))
        preds = {"no_response": predict_transient(F, steady_N, mass, window)}
        if resp["available"]:
            preds["chosen"] = predict_transient(
                F, steady_N, mass, window, resp["model"], resp["params"], m_disp, D
            )
        sv = _rms([x["terminal"].get("v_noise", math.nan) for x in each])
        sx = _rms(
            [
                x_noise(x["motion"]["t"], x["motion"]["s"], x["terminal"].get("start_index", 0))
                for x in each
            ]
        )
        # the samples where the chosen law's own prediction lies outside its validity
        masks = []
        for x in each:
            m = x["motion"]
            w = m["t"] <= window * (1 + 1e-9)
            if resp["available"]:
                p = preds["chosen"]
                vp = np.interp(m["t"][w], p["t"], p["v"])
                masks.append(
                    _outside(
                        resp["validity"],
                        np.array([sc.froude(q) for q in vp]),
                        np.interp(m["t"][w], p["t"], p["a"]),
                        np.interp(m["t"][w], p["t"], p["s"]) / D,
                    )
                )
            else:
                masks.append(np.zeros(int(w.sum()), bool))
        per = {}
        for name, p in preds.items():
            zv, zx, inside_v, inside_x = [], [], [], []
            for x, off in zip(each, masks):
                m = x["motion"]
                w = m["t"] <= window * (1 + 1e-9)
                dv = (m["v"][w] - np.interp(m["t"][w], p["t"], p["v"])) / sv
                dx = (m["s"][w] - np.interp(m["t"][w], p["t"], p["s"])) / sx
                zv.append(dv)
                zx.append(dx)
                inside_v.append(dv[~off])
                inside_x.append(dx[~off])
            cat = lambda z: np.concatenate(z) if z else np.array([])  # noqa: E731
            per[name] = dict(
                v_error=_rms(cat(zv)),
                x_error=_rms(cat(zx)),
                v_bias=float(np.mean(cat(zv))) if len(cat(zv)) else math.nan,
                v_error_in_validity=_rms(cat(inside_v)) if resp["available"] else None,
                x_error_in_validity=_rms(cat(inside_x)) if resp["available"] else None,
                per_bed_v_error=[_rms(z) for z in zv],
            )
        outside = None
        if resp["available"]:
            p = preds["chosen"]
            off = _outside(
                resp["validity"], np.array([sc.froude(v) for v in p["v"]]), p["a"], p["s"] / D
            )
            outside = dict(
                fraction=float(off.mean()),
                froude_below=float(
                    np.mean(
                        [sc.froude(v) < resp["validity"].get("froude", [0, 0])[0] for v in p["v"]]
                    )
                ),
                until_s=float(p["t"][off].max()) if off.any() else 0.0,
            )
        out["rows"].append(
            dict(
                force_mpg=row["force_mpg"],
                window_s=window,
                beds=len(each),
                noise_v_m_per_s=sv,
                noise_x_m=sx,
                models=per,
                outside_validity=outside,
                m_i_over_m_disp=mass / m_disp,
                _pred=preds,
                _each=each,
            )
        )
    return out


NOISE = (
    "v: the standard deviation of the run's speed samples after its MSER-5 start (its "
    "fluctuation at the terminal speed); x: the standard deviation of the travel about "
    "its least-squares line over the same steady part (its wander about uniform "
    "motion); each the root mean square over the force's beds. An error in noise units "
    "is the root mean square over the window's samples of every bed of (measured - "
    "predicted) / noise; the bias the mean of the speed's. x errors add up along the "
    "run (x is the integral of v)"
)
WINDOW = (
    "from the release to twice the time the no-response prediction takes to reach 90 % "
    "of the law's terminal speed (the whole run where the law has none), at most the "
    "shortest bed's run"
)


def stick_slip_part(folder: StudyFolder, law: dict | None) -> dict | None:
    """Per stiffness: slips, drop sizes (over the run's mean force), the intervals'
    spread, and the mean force against the steady law at the puller's Fr."""
    es = uniq(folder.select(study=NAME, variant="spring"))
    if not es:
        return None
    rows, not_held = [], []
    for k in sorted({e.params["stiffness_N_per_m"] for e in es}):
        mine = sorted(
            (e for e in es if e.params["stiffness_N_per_m"] == k), key=lambda e: e.params["replica"]
        )
        each, ratios, drops, thr = [], [], [], []
        for e in mine:
            sc, ds = e.scenario, e.ds
            t = _series(ds, "time")
            t = t - t[0]
            f = _series(ds, "spring_force_N")
            vp = float(np.linalg.norm(sc.motion.puller_velocity()))
            ss = stick_slip_of(t, f, vp * t, sc.grains.diameter_m)
            mpg = _m_p_g(e)
            fr_p = sc.froude(vp)
            ref = float(law["law"](fr_p)) * mpg if law else math.nan
            if ss["slips"]:
                ratios.append(ss["mean_force_N"] / ref)
                drops += [x / ss["mean_force_N"] for x in ss["drops_N"]]
                thr.append(ss["threshold_N"] / ss["mean_force_N"])
            each.append(
                dict(
                    replica=e.params["replica"],
                    motion=motion_of(e),
                    t=t,
                    f=f,
                    stick_slip=ss,
                    mean_force_mpg=ss.get("mean_force_N", math.nan) / mpg,
                )
            )
        m0 = mine[0]
        fr_p = m0.scenario.froude(float(np.linalg.norm(m0.scenario.motion.puller_velocity())))
        cvs = [x["stick_slip"].get("interval_cv", math.nan) for x in each]
        cv = float(np.nanmean(cvs)) if np.isfinite(cvs).any() else math.nan
        rows.append(
            dict(
                stiffness_N_per_m=k,
                puller_froude=fr_p,
                beds=len(mine),
                slips=[x["stick_slip"]["slips"] for x in each],
                slips_per_d=[x["stick_slip"].get("slips_per_d", math.nan) for x in each],
                drops=drop_stats(drops, 1.0, float(np.mean(thr)) if thr else math.nan),
                interval_cv=cv,
                character=_character(cv),
                slipping_fraction=[
                    x["stick_slip"].get("slipping_fraction", math.nan) for x in each
                ],
                mean_force_mpg=[x["mean_force_mpg"] for x in each],
                law_mpg=float(law["law"](fr_p)) if law else math.nan,
                mean_over_law=response_report.t_interval(ratios),
                lift_over_weight=_lift(each),
                _each=each,
            )
        )
        not_held += _not_held("spring", ("stiffness_N_per_m", k), each)
    plateau = None
    if law:
        f = np.array([x for x, r in zip(law["fstar"], law["froude"]) if r <= 0.3])
        if len(f) >= 2:
            plateau = dict(froude=[min(law["froude"]), 0.3], spread=float(np.ptp(f) / f.mean()))
    return dict(
        rows=rows,
        not_held=not_held,
        law_plateau=plateau,
        albert=albert_comparison(rows),
        rule=(
            "a slip: a fall of the spring force from a peak to the next trough (a zigzag "
            f"filter) of more than {SLIP_SIGMAS:g} sigma sqrt 2 (sigma sqrt 2: the noise of "
            "a difference of two samples); sigma the robust spread "
            "of the force's sample-to-sample increments (1.4826 MAD / sqrt 2); drops, mean "
            "force and slip rate from the first slip on (before it the spring only loads)"
        ),
    )


def albert_comparison(rows) -> list[dict]:
    """What Albert et al. 2001 report, set against the spring runs: each claim, what the
    runs show and whether they agree (None: the runs cannot tell)."""
    out = []
    slipping = [r for r in rows if sum(r["slips"])]
    out.append(
        dict(
            claim="stick-slip: the force rises while the grains ahead jam and drops when "
            "the jammed state gives way",
            ours=f"slips at {len(slipping)} of {len(rows)} stiffnesses ("
            + ", ".join(f"{r['stiffness_N_per_m']:g} N/m: {sum(r['slips'])}" for r in rows)
            + " over their beds)",
            agrees=bool(slipping) if rows else None,
        )
    )
    out.append(
        dict(
            claim="periodic at small depths, irregular ('stepped') at large depths",
            ours=", ".join(f"{r['stiffness_N_per_m']:g} N/m: {r['character']}" for r in rows),
            agrees=None,  # which regime a depth falls in is their apparatus's
        )
    )
    ratios = [r["mean_over_law"] for r in slipping if np.isfinite(r["mean_over_law"]["mean"])]
    within = [q for q in ratios if np.isfinite(q["ci95"][0]) and q["ci95"][0] <= 1 <= q["ci95"][1]]
    out.append(
        dict(
            claim="the mean drag independent of the speed at low speed (Albert et al. 1999): "
            "the spring's mean force equals the prescribed motion's steady drag",
            ours="mean spring force over the steady law at the puller's Fr: "
            + ", ".join(_ci(q) for q in ratios),
            agrees=(len(within) == len(ratios))
            if ratios and all(np.isfinite(q["ci95"][0]) for q in ratios)
            else None,
        )
    )
    spread = [r for r in slipping if np.isfinite(r["drops"].get("cv", math.nan))]
    sizes = [(r["stiffness_N_per_m"], r["drops"].get("mean")) for r in slipping]
    sizes = [(k, m) for k, m in sizes if m is not None and np.isfinite(m)]
    trend = None
    if len(sizes) >= 2:
        ks, ms = zip(*sizes)
        trend = "falls" if ms[int(np.argmax(ks))] < ms[int(np.argmin(ks))] else "rises"
    out.append(
        dict(
            claim="drops spread over a range of sizes (a distribution, not one size)",
            ours=", ".join(
                f"{r['stiffness_N_per_m']:g} N/m: drop CV {_f(r['drops'].get('cv'), '.2f')}, "
                f"exponential KS p {_f(r['drops'].get('exponential_ks_p'), '.2g')}"
                for r in slipping
            )
            + (f"; the mean drop {trend} with the stiffness" if trend else ""),
            agrees=any(r["drops"]["cv"] > 0.3 for r in spread) if spread else None,
        )
    )
    return out


def _character(cv) -> str:
    if not np.isfinite(cv):
        return "too few slips"
    return "periodic" if cv < 0.3 else "irregular (stepped)" if cv > 0.7 else "intermediate"


def summarize(folder: StudyFolder) -> dict:
    law = steady_law()
    resp = response_law()
    s = dict(beds.summary(folder))
    term = terminal_part(folder, law)
    s.update(
        laws=dict(
            steady=(
                dict(source=law["source"], froude=law["froude"], fstar=law["fstar"])
                if law
                else None
            ),
            response=resp,
            bed_is_the_laws=s["scale"] == "standard",
        ),
        terminal_speed=term,
        response_prediction=response_part(folder, law, resp, term),
        stick_slip=stick_slip_part(folder, law),
    )
    return s


def summary_json(s) -> dict:
    return dict(
        beds.summary_head(s),
        laws=report.public(s["laws"]),
        terminal_speed=report.public(s["terminal_speed"]),
        response_prediction=report.public(s["response_prediction"]),
        stick_slip=report.public(s["stick_slip"]),
    )


# ================================================================== figures


def figure_terminal(s, out):
    """The law F*_steady(Fr) (line, band: 1.96 se) and each force's measured terminal Fr
    (points, horizontal bars: 95 % t intervals over beds)."""
    term, law = s["terminal_speed"], s["laws"]["steady"]
    rows = [r for r in (term or {}).get("rows", [])]
    if not rows:
        return None
    plt = report.plt()
    fig, ax = plt.subplots(figsize=(4.6, 3.4), constrained_layout=True)
    if law:
        fr = np.geomspace(min(law["froude"]), max(law["froude"]), 200)
        full = steady_law()
        ax.plot(fr, full["law"](fr), "k-", lw=1, label=r"steady law $F^*_\mathrm{steady}(Fr)$")
        band = 1.96 * full["se_at"](fr)
        ax.fill_between(fr, full["law"](fr) - band, full["law"](fr) + band, color="0.85")
    for r in rows:
        m = r["measured_froude"]
        if not np.isfinite(m["mean"]):
            continue
        lo, hi = m["ci95"]
        err = [[m["mean"] - lo], [hi - m["mean"]]] if np.isfinite(lo) else None
        ax.errorbar(m["mean"], r["force_mpg"], xerr=err, fmt="o", color="C3", capsize=3, ms=4)
        p = r["law_froude"]
        if np.isfinite(p["froude"]):
            ax.plot(p["froude"], r["force_mpg"], "x", color="k", ms=5)
    for r in rows:  # the runs not steady: their last speed, open
        for x in r["_each"]:
            if not x["terminal"]["steady"] and len(x["motion"]["fr"]):
                ax.plot(x["motion"]["fr"][-1], r["force_mpg"], "o", mfc="none", color="C3", ms=4)
    ax.errorbar(
        [],
        [],
        xerr=[],
        fmt="o",
        color="C3",
        capsize=3,
        ms=4,
        label="measured $v_T$ (95 % over beds)",
    )
    ax.plot([], [], "x", color="k", label="law's root $F^*_\\mathrm{steady}(Fr_T) = F^*$")
    ax.plot([], [], "o", mfc="none", color="C3", ms=4, label="not steady: Fr at the run's end")
    ax.set_xscale("log")
    ax.set_xlabel(r"terminal Froude number $Fr_T = 2 v_T / \sqrt{g R}$")
    ax.set_ylabel(r"applied force $F^* = F / (m_p g)$")
    report.plain_log_ticks(ax, "x")
    ax.legend(fontsize=7)
    return report.save(fig, out, "terminal_speed")


def figure_transients(s, out):
    """Per force: the measured v(t) of each bed (thin) against the chosen law's and no
    response's predictions (top), x(t) likewise (bottom)."""
    rp = s["response_prediction"]
    rows = (rp or {}).get("rows") or []
    if not rows:
        return None
    plt = report.plt()
    fig, axes = plt.subplots(
        2, len(rows), figsize=(2.3 * len(rows) + 0.6, 4.4), constrained_layout=True, squeeze=False
    )
    for j, r in enumerate(rows):
        for x in r["_each"]:
            m = x["motion"]
            w = m["t"] <= r["window_s"] * (1 + 1e-9)
            axes[0][j].plot(1e3 * m["t"][w], 1e3 * m["v"][w], color="0.55", lw=0.7)
            axes[1][j].plot(1e3 * m["t"][w], 1e3 * m["s"][w], color="0.55", lw=0.7)
        for name, style, lab in (
            ("chosen", "C3-", "chosen response law"),
            ("no_response", "C0--", r"no response ($\Delta F = 0$)"),
        ):
            p = r["_pred"].get(name)
            if p is None:
                continue
            axes[0][j].plot(1e3 * p["t"], 1e3 * p["v"], style, lw=1.2, label=lab)
            axes[1][j].plot(1e3 * p["t"], 1e3 * p["s"], style, lw=1.2)
        axes[0][j].set_title(f"$F^*$ = {r['force_mpg']:g}", fontsize=8)
        axes[1][j].set_xlabel("t (ms)")
    axes[0][0].plot([], [], color="0.55", lw=0.7, label="measured (each bed)")
    axes[0][0].set_ylabel(r"$v$ (mm s$^{-1}$)")
    axes[1][0].set_ylabel(r"$x$ (mm)")
    axes[0][0].legend(fontsize=6)
    return report.save(fig, out, "transients")


def figure_stick_slip(s, out):
    """Left: the spring force of the first bed at each stiffness, its slips marked
    (peak and trough); right: the drops' complementary distribution over the mean force."""
    ss = s["stick_slip"]
    rows = (ss or {}).get("rows") or []
    if not rows:
        return None
    plt = report.plt()
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(7.4, 3.2), constrained_layout=True)
    for j, r in enumerate(rows):
        c = f"C{j}"
        x = r["_each"][0]
        a0.plot(x["t"], 1e3 * x["f"], color=c, lw=0.7, label=f"k = {r['stiffness_N_per_m']:g} N/m")
        for p, q in x["stick_slip"].get("slip_indices", []):
            a0.plot(
                [x["t"][p], x["t"][q]], [1e3 * x["f"][p], 1e3 * x["f"][q]], "v", color=c, ms=2.5
            )
        d = []
        for y in r["_each"]:
            m = y["stick_slip"].get("mean_force_N")
            if m:
                d += [z / m for z in y["stick_slip"]["drops_N"]]
        if d:
            d = np.sort(d)
            a1.step(
                d,
                1 - np.arange(len(d)) / len(d),
                where="post",
                color=c,
                label=f"k = {r['stiffness_N_per_m']:g} N/m ({len(d)} slips)",
            )
    a0.set_xlabel("t (s)")
    a0.set_ylabel("spring force (mN)")
    a0.legend(fontsize=6)
    a1.set_xlabel(r"drop $\Delta F / \langle F \rangle$")
    a1.set_ylabel(r"fraction of drops $\geq \Delta F$")
    a1.set_yscale("log")
    if a1.get_legend_handles_labels()[0]:
        a1.legend(fontsize=6)
    return report.save(fig, out, "stick_slip")


def figures(s, out) -> list:
    out_list = []
    p = figure_terminal(s, out)
    if p:
        out_list.append(
            (
                "terminal_speed",
                p,
                "Terminal speed under a constant force against the prescribed-motion "
                "steady law: the law F*_steady(Fr) of the standard answer study (line; grey "
                "band: +- 1.96 of its standard error), the law's root for each force (x) and "
                "the measured terminal Froude number (points; error bars: 95 % t intervals "
                "over the steady beds; open circles: runs not steady, at their last speed, "
                "left out).",
            )
        )
    p = figure_transients(s, out)
    if p:
        out_list.append(
            (
                "transients",
                p,
                "The transient from rest under each constant force: measured speed (top) and "
                "travel (bottom) of each bed (grey), the chosen response law's prediction "
                "(red, where the response study's summary is there) and no response "
                "(Delta F = 0, blue dashed), integrated from rest with the steady law.",
            )
        )
    p = figure_stick_slip(s, out)
    if p:
        out_list.append(
            (
                "stick_slip",
                p,
                "Spring-driven pulls: the spring force of the first bed at each stiffness "
                "with its slips (triangles: peak and trough of each drop beyond "
                f"{SLIP_SIGMAS:g} sqrt 2 noise sigmas), and the complementary distribution of the "
                "drops over the run's mean force, pooled over beds.",
            )
        )
    return out_list


# ===================================================================== page


def _f(x, spec=".3g") -> str:
    return f"{x:{spec}}" if x is not None and np.isfinite(x) else "n/a"


def _ci(q, spec=".3g") -> str:
    if not q or q.get("mean") is None or not np.isfinite(q["mean"]):
        return "n/a"
    lo, hi = q.get("ci95", [math.nan, math.nan])
    tail = f" [{lo:{spec}}, {hi:{spec}}]" if np.isfinite(lo) and np.isfinite(hi) else " (1 bed)"
    return f"{q['mean']:{spec}}{tail}"


def terminal_section(s) -> tuple[str, list, list]:
    term = s["terminal_speed"]
    rows, lead, bad = [], [], []
    for r in term["rows"]:
        p = r["law_froude"]
        rows.append(
            [
                f"{r['force_mpg']:g}",
                _ci(r["measured_froude"]),
                f"{_f(p['froude'])} [{_f(p['ci95'][0])}, {_f(p['ci95'][1])}]",
                report.pct(r["relative_difference"], "+.1f"),
                {True: "yes", False: "<span class='bad'>no</span>", None: "n/a"}[
                    r["within_intervals"]
                ],
                f"{r['steady_beds']} / {r['beds']}",
                _ci(r["contact_over_force"]),
                _ci(r["lift_over_weight"], ".2f"),
            ]
        )
    ok = [r for r in term["rows"] if r["within_intervals"] is not None]
    agree = [r for r in ok if r["within_intervals"]]
    if ok:
        worst = max(ok, key=lambda r: abs(r["relative_difference"]))
        lead.append(
            f"<b>Terminal speed</b>: at {len(agree)} of {len(ok)} forces the measured "
            "terminal Fr and the steady law's root of F_steady(Fr) = F overlap at 95 %; "
            f"the largest difference {report.pct(worst['relative_difference'], '+.1f')} % "
            f"(F* = {worst['force_mpg']:g})."
        )
        bad += [
            f"F* = {r['force_mpg']:g}: terminal Fr {_f(r['measured_froude']['mean'])} against "
            f"the steady law's {_f(r['law_froude']['froude'])} "
            f"({report.pct(r['relative_difference'], '+.1f')} %), outside both intervals"
            for r in ok
            if not r["within_intervals"]
        ]
    flag = ""
    if term["not_steady"]:
        flag = (
            "<p class='bad'>Not steady (left out of the terminal speed): "
            + "; ".join(
                f"F* = {x['force_mpg']:g}, bed {x['replica']} (ended: {x['ended']}, relative "
                f"error {report.pct(x['relative_error'])} %, MSER start "
                f"{'inside' if x['mser_inside'] else 'at its limit'})"
                for x in term["not_steady"]
            )
            + ".</p>"
        )
    flag += _not_held_html(term.get("not_held"), "F* = {force_mpg:g}")
    html = (
        f"<p>{escape(term['rule'])}.</p>"
        + report.table(
            [
                "F* = F / (m_p g)",
                "measured Fr_T, 95 %",
                "law's Fr_T, 95 %",
                "difference (%)",
                "intervals overlap",
                "steady beds",
                "mean contact force / F",
                "mean lift / weight, 95 %",
            ],
            rows,
        )
        + flag
    )
    return html, lead, bad


def _not_held_html(rows, label) -> str:
    if not rows:
        return ""
    return (
        "<p class='bad'>Depth not held (recorded without motion.held_axes; their centre "
        "free to rise): "
        + "; ".join(
            f"{label.format(**x)}, bed {x['replica']}: drift {x['drift_d']:.2f} d_p" for x in rows
        )
        + ".</p>"
    )


def response_section(s) -> tuple[str, list]:
    rp = s["response_prediction"]
    if not rp:
        return "", []
    if rp.get("law") is None and rp.get("reason") and not rp.get("rows"):
        return f"<p class='bad'>{escape(rp['reason'])}.</p>", []
    law = rp.get("law")
    head = (
        f"<p>The response law: <b>{escape(law['label'])}</b>, {escape(law['formula'])}, "
        f"parameters {escape(json.dumps(report.jsonable(law['params'])))} (amplitudes in "
        f"units of phi rho_p V; from {escape(law['source'])}), valid over Fr "
        f"{_f((law['validity'].get('froude') or [math.nan])[0])} - "
        f"{_f((law['validity'].get('froude') or [0, math.nan])[1])}, |a| / g up to "
        f"{_f(max([abs(x) for x in law['validity'].get('a_over_g', [])] or [math.nan]))}.</p>"
        if law
        else f"<p class='bad'>No response law to test: {escape(rp['reason'])}; only the "
        "no-response prediction is compared.</p>"
    )
    rows, lead = [], []
    for r in rp["rows"]:
        ch = r["models"].get("chosen")
        nr = r["models"]["no_response"]
        out = r["outside_validity"]
        rows.append(
            [
                f"{r['force_mpg']:g}",
                _f(1e3 * r["window_s"]),
                _f(ch["v_error"], ".2f") if ch else "n/a",
                _f(ch["x_error"], ".2f") if ch else "n/a",
                _f(ch["v_error_in_validity"], ".2f") if ch else "n/a",
                _f(nr["v_error"], ".2f"),
                _f(nr["x_error"], ".2f"),
                _f(ch["v_bias"], "+.2f") if ch else "n/a",
                report.pct(out["fraction"], ".0f") if out else "n/a",
            ]
        )
    chosen = [r for r in rp["rows"] if r["models"].get("chosen")]
    if chosen:
        better = [
            r
            for r in chosen
            if r["models"]["chosen"]["v_error"] < r["models"]["no_response"]["v_error"]
        ]
        med = float(np.median([r["models"]["chosen"]["v_error"] for r in chosen]))
        med0 = float(np.median([r["models"]["no_response"]["v_error"] for r in rp["rows"]]))
        lead.append(
            f"<b>Response law out of sample</b> ({escape(law['label'])}): the transient from "
            f"rest predicted within a median {med:.2f} speed-noise units (no response: "
            f"{med0:.2f}); better than no response at {len(better)} of {len(chosen)} forces."
        )
    html = (
        head
        + f"<p>Noise: {escape(rp['noise'])}. Window: {escape(rp['window'])}.</p>"
        + report.table(
            [
                "F*",
                "window (ms)",
                "chosen: v error",
                "chosen: x error",
                "chosen: v error in validity",
                "no response: v error",
                "no response: x error",
                "chosen: v bias",
                "window outside validity (%)",
            ],
            rows,
        )
    )
    return html, lead


def stick_slip_section(s) -> tuple[str, list]:
    ss = s["stick_slip"]
    rows, lead = [], []
    for r in ss["rows"]:
        d = r["drops"]
        rows.append(
            [
                f"{r['stiffness_N_per_m']:g}",
                f"{r['puller_froude']:.3g}",
                ", ".join(str(x) for x in r["slips"]),
                ", ".join(_f(x, ".2g") for x in r["slips_per_d"]),
                " / ".join(_f(d.get(q), ".3f") for q in ("mean", "median", "max")),
                _f(d.get("cv"), ".2f"),
                _f(d.get("exponential_ks_p"), ".2g"),
                f"{_f(r['interval_cv'], '.2f')} ({r['character']})",
                _ci(r["mean_over_law"]),
                _ci(r["lift_over_weight"], ".2f"),
            ]
        )
    with_slips = [r for r in ss["rows"] if sum(r["slips"])]
    if with_slips:
        ratio = [r["mean_over_law"]["mean"] for r in with_slips]
        lead.append(
            "<b>Stick-slip</b>: slips at "
            f"{len(with_slips)} of {len(ss['rows'])} stiffnesses ("
            + ", ".join(f"{r['stiffness_N_per_m']:g} N/m: {r['character']}" for r in with_slips)
            + "); the mean spring force "
            + ", ".join(f"{x:.3f}" for x in ratio)
            + " of the steady law at the puller's Fr."
        )
    plateau = ss.get("law_plateau")
    albert = (
        "<p>Albert et al. 2001 (PRE 64, 031307) dragged a vertical cylinder through glass "
        "beads at low speed through a spring: the force rises linearly while the grains "
        "ahead jam and drops suddenly when the jammed state collapses (stick-slip), "
        "periodically at small depths and in irregular 'steps' at large depths; the mean "
        "drag force is independent of the speed at low speed (Albert et al. 1999, PRL 82, "
        "205). Here: the character of the slips from the spread of the intervals between "
        "them (a CV below 0.3 periodic, above 0.7 irregular), the drops' spread and their "
        "exponential test, and the mean force against the prescribed-motion law at the "
        "puller's speed"
        + (
            f"; that law is flat within {100 * plateau['spread']:.1f} % over Fr "
            f"{plateau['froude'][0]:g} - {plateau['froude'][1]:g} (the speed independence "
            "of the prescribed motion)"
            if plateau
            else ""
        )
        + ".</p>"
    )
    verdict = {
        True: "<span class='ok'>agrees</span>",
        False: "<span class='bad'>does not</span>",
        None: "cannot tell",
    }
    albert += report.table(
        ["Albert et al.", "here", "agrees"],
        [[escape(x["claim"]), escape(x["ours"]), verdict[x["agrees"]]] for x in ss["albert"]],
    )
    html = (
        albert
        + f"<p>{escape(ss['rule'])}.</p>"
        + report.table(
            [
                "k (N/m)",
                "puller Fr",
                "slips per bed",
                "slips per d_p of puller travel",
                "drop / mean force: mean / median / max",
                "drop CV",
                "exponential KS p",
                "interval CV",
                "mean force / steady law, 95 %",
                "mean lift / weight, 95 %",
            ],
            rows,
        )
        + _not_held_html(ss.get("not_held"), "k = {stiffness_N_per_m:g} N/m")
    )
    return html, lead


def page(s, folder: StudyFolder) -> Page:
    part = Page(title="")
    laws = s["laws"]
    notes = []
    if laws["steady"] is None:
        notes.append(
            "<p class='bad'>The standard answer study's summary (its steady law) is not "
            "there: no law to compare the terminal speeds and mean forces with.</p>"
        )
    else:
        notes.append(
            f"<p>Steady law: {escape(laws['steady']['source'])} (F* against Fr at "
            + ", ".join(f"{x:g}" for x in laws["steady"]["froude"])
            + "), linear in log Fr between its points.</p>"
        )
    if not laws["bed_is_the_laws"]:
        notes.append(
            f"<p class='bad'>At scale {escape(s['scale'])} the bed is not the laws' standard "
            "bed (45 x 37.5 d_p, cover 11.25 d_p): the comparisons only exercise the "
            "analysis.</p>"
        )
    notes.append(
        "<p>A pull at fixed depth: the intruder held in y and z (motion.held_axes, as a rod "
        "holds it; it moves along x only, its depth the release's) and its rotation held; "
        "the rod carries its weight and the bed's lift (the tables give the mean lift "
        "over the intruder's weight; gravity on the intruder does not change a motion "
        "held in y).</p>"
    )
    part.sections.append(dict(title="The laws and the pull", html="".join(notes)))
    if s["terminal_speed"]:
        html, lead, bad = terminal_section(s)
        part.sections.append(dict(title="Terminal speed under a constant force", html=html))
        part.lead += lead
        part.disagreements += bad
    if s["response_prediction"]:
        html, lead = response_section(s)
        part.sections.append(
            dict(title="The transient from rest: the response law out of sample", html=html)
        )
        part.lead += lead
    if s["stick_slip"]:
        html, lead = stick_slip_section(s)
        part.sections.append(dict(title="Spring-driven pulls: stick-slip", html=html))
        part.lead += lead
    return beds.page(
        s, folder, f"Pulled intruders: constant force and spring ({s['scale']})", [part]
    )


STUDIES = (
    Study(
        name=NAME,
        scales=SCALES,
        runs=runs,
        summarize=summarize,
        figures=figures,
        page=page,
        summary_json=summary_json,
        about="the intruder pulled by a constant force and through a spring (free motion)",
    ),
)
