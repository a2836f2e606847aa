"""The bed's angle of repose and macroscopic friction (issue 35, item 2).

A periodic bed (x and z periodic) of the grains on a rough base (its own lowest grains,
fixed), tilted about z by rotating gravity, g = |g| (sin theta, -cos theta, 0) (downslope
is +x; the floor stays the plane y = 0 under the base), until it avalanches, then tilted
back until the flowing layer stops:

1. the tilt rises at ``rate_deg_per_s`` (from ``start_deg``, reached first at
   ``approach_rate_deg_per_s``); every ``sample_every_steps`` the free grains' mean
   downslope speed <v_x> (mass-weighted) is read;
2. once <v_x> >= ``flow_speed`` sqrt(g d_p) the bed is flowing: the tilt is held there
   for ``flow_hold_s`` (the avalanche develops into a flow of the layer), then falls at
   ``down_rate_deg_per_s`` until <v_x> stays below ``onset_speed`` sqrt(g d_p) for
   ``stop_hold_s``;
   a flow that has fallen below ``flow_speed`` by the end of the hold was a slip the bed
   arrested at constant tilt, not an avalanche: the tilt rises again from there;
3. from the recorded series: **theta_max** (the maximum angle of stability) is the tilt
   at the last upward crossing of ``onset_speed`` before the avalanche, **theta_r** (the
   angle of repose after the avalanche) the tilt at the downward crossing that began the
   final stop, both interpolated between samples; mu = tan(theta) of each.

The tilt's lag: the bed needs time to reach ``flow_speed`` after it fails (theta_max is
read at the crossing of the lower ``onset_speed``, so the lag is the time from failure to
that crossing), and a flow decelerates for a time after the tilt has passed its stopping
angle (theta_r comes out low by about sqrt(2 v rate / g) for a flow at v); both shrink
with the rate: ``docs/studies/repose.md`` shows the rate halved.

The measurement only reads the simulation (velocities, copies); the tilt program writes
``sim.gravity`` (both engines read it at every force evaluation).  A checkpoint does not
hold the gravity vector: a tilted run is not checkpointed (each run is minutes), and
:func:`tilt_simulation` refuses the CUDA engine, whose tilting has not been checked.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from graindrag import bed
from graindrag._files import atomic_write
from graindrag.bed import make_simulation
from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.contact_models import HertzMindlin
from graindrag.errors import ConfigError
from graindrag.extras import require
from graindrag.results import build_info, code_version
from graindrag.scenario import GrainSpec, MaterialSpec, preset
from graindrag.state import State

G = STANDARD_GRAVITY_M_PER_S2

#: the materials measured: the grains' fields (``[grains]`` of a scenario), the time
#: step and the tilt the slow ramp starts from (reached at the approach rate; below where
#: the bed creeps: for friction 0.2, theta_max was 18.51 deg from 0 and 18.70 from 8 deg
#: at 10 deg/s, seed 0).  The glass beads: soda-lime glass's density and Poisson ratio,
#: a glass bead's restitution 0.9, friction 0.5 (Silbert et al., Phys. Rev. E 64, 051302, 2001), and
#: Young's modulus softened from glass's ~63 GPa to 5 MPa (as tests/contact/test_hertz_mindlin.py
#: and examples/hertz_mindlin_polydisperse.toml: a 1.2 mm grain's contact then lasts
#: ~1e-4 s at 1 m/s, 10 steps of 1e-5 s; at 63 GPa dt would be ~3e-7 s)
MATERIALS = {
    "thesis-0.2": dict(
        grains=dict(friction=0.2),
        dt_s=1e-5,
        start_deg=8.0,
        label=r"thesis grains, $\mu_p = 0.2$ (Table 3-2)",
    ),
    "thesis-0.1": dict(
        grains=dict(friction=0.1),
        dt_s=1e-5,
        start_deg=5.0,
        label=r"thesis grains, $\mu_p = 0.1$ (Sec. 3.2)",
    ),
    "thesis-0.5": dict(
        grains=dict(friction=0.5), dt_s=1e-5, start_deg=12.0, label=r"thesis grains, $\mu_p = 0.5$"
    ),
    "glass-hm": dict(
        grains=dict(
            contact_model=HertzMindlin.name,
            density_kg_per_m3=2500.0,
            youngs_modulus_Pa=5e6,
            poisson_ratio=0.22,
            restitution=0.9,
            friction=0.5,
        ),
        dt_s=1e-5,
        start_deg=12.0,
        label=r"glass beads (Hertz-Mindlin, $E$ = 5 MPa), "
        r"$\mu_p = 0.5$",
    ),
}
# Student's t(0.975, n - 1) for the 95 % interval of a mean of n beds
T975 = {2: 12.706, 3: 4.303, 4: 3.182, 5: 2.776, 6: 2.571, 7: 2.447, 8: 2.365, 9: 2.306, 10: 2.262}


def _positive(field, value, integer=False, zero=False):
    ok = (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(value)
        and (value >= 0 if zero else value > 0)
    )
    if integer:
        ok = ok and isinstance(value, int)
    if not ok:
        raise ConfigError(
            field,
            value,
            f"must be a finite {'integer' if integer else 'number'} {'>=' if zero else '>'} 0",
        )


@dataclass(frozen=True)
class TiltProtocol:
    """How the bed is tilted and how its avalanche and stop are read (see the module
    docstring); speeds in units of sqrt(g d_p)."""

    rate_deg_per_s: float = 10.0
    down_rate_deg_per_s: float | None = None  # None: rate_deg_per_s
    start_deg: float = 0.0
    approach_rate_deg_per_s: float = 50.0
    onset_speed: float = 0.01
    flow_speed: float = 0.1
    stop_hold_s: float = 0.05
    flow_hold_s: float = 0.1
    max_tilt_deg: float = 45.0
    sample_every_steps: int = 100

    def __post_init__(self):
        for name in (
            "rate_deg_per_s",
            "approach_rate_deg_per_s",
            "onset_speed",
            "flow_speed",
            "stop_hold_s",
            "max_tilt_deg",
        ):
            _positive(f"protocol.{name}", getattr(self, name))
        if self.down_rate_deg_per_s is not None:
            _positive("protocol.down_rate_deg_per_s", self.down_rate_deg_per_s)
        _positive("protocol.start_deg", self.start_deg, zero=True)
        _positive("protocol.flow_hold_s", self.flow_hold_s, zero=True)
        _positive("protocol.sample_every_steps", self.sample_every_steps, integer=True)
        if self.flow_speed <= self.onset_speed:
            raise ConfigError(
                "protocol.flow_speed",
                self.flow_speed,
                f"must exceed onset_speed ({self.onset_speed:g})",
            )
        if not self.max_tilt_deg < 90:
            raise ConfigError("protocol.max_tilt_deg", self.max_tilt_deg, "must be < 90")
        if self.start_deg >= self.max_tilt_deg:
            raise ConfigError(
                "protocol.start_deg",
                self.start_deg,
                f"must be below max_tilt_deg ({self.max_tilt_deg:g})",
            )

    @property
    def down_rate(self) -> float:
        return self.rate_deg_per_s if self.down_rate_deg_per_s is None else self.down_rate_deg_per_s


class TiltController:
    """The tilt program, theta(t) in degrees, driven by what the bed does: up (the approach
    to ``start_deg``, then ``rate``) until the flow speed is reached, held there for
    ``flow_hold_s``, then down until the bed has stayed below the onset speed for
    ``stop_hold_s``.  A flow slower than the flow speed at the end of the hold was a slip
    that the bed arrested at constant tilt, not an avalanche: the tilt rises again from
    there (``slips`` counts them).  Pure Python: it is told the speed (:meth:`observe`)
    and says the angle (:meth:`angle`)."""

    def __init__(self, protocol: TiltProtocol, speed_scale_m_per_s: float):
        self.p = protocol
        self.vs = float(speed_scale_m_per_s)
        # up -> hold -> down -> stopped (or hold -> up again: a slip); up -> no_avalanche;
        # down -> not_stopped
        self.phase = "up"
        self.t_turn = None
        self.theta_turn = None
        self.slips = 0
        # the rising segment: theta = theta_up + rate (t - t_up) after the approach
        self._t_up = protocol.start_deg / protocol.approach_rate_deg_per_s
        self._theta_up = protocol.start_deg
        self._stop_since = None

    @property
    def done(self) -> bool:
        return self.phase in ("stopped", "no_avalanche", "not_stopped")

    def angle(self, t_s: float) -> float:
        p = self.p
        if self.phase == "up" or self.t_turn is None:
            if self.slips == 0 and t_s <= self._t_up:
                return p.approach_rate_deg_per_s * t_s
            return self._theta_up + p.rate_deg_per_s * (t_s - self._t_up)
        t_down = t_s - self.t_turn - p.flow_hold_s
        return self.theta_turn if t_down <= 0 else max(self.theta_turn - p.down_rate * t_down, 0.0)

    def observe(self, t_s: float, speed_m_per_s: float):
        p = self.p
        theta = self.angle(t_s)
        if self.phase == "up":
            if speed_m_per_s >= p.flow_speed * self.vs:
                self.phase, self.t_turn, self.theta_turn = "hold", t_s, theta
            elif theta >= p.max_tilt_deg:
                self.phase = "no_avalanche"
        elif self.phase == "hold":
            if t_s - self.t_turn >= p.flow_hold_s:
                if speed_m_per_s >= p.flow_speed * self.vs:
                    self.phase = "down"
                else:  # arrested at constant tilt: a slip; rise again from here
                    self.phase, self.slips = "up", self.slips + 1
                    self._t_up, self._theta_up = t_s, self.theta_turn
                    self.t_turn = self.theta_turn = None
        elif self.phase == "down":
            if speed_m_per_s < p.onset_speed * self.vs:
                if self._stop_since is None:
                    self._stop_since = t_s
                elif t_s - self._stop_since >= p.stop_hold_s:
                    self.phase = "stopped"
            else:
                self._stop_since = None
            if self.phase == "down" and theta <= 0.0:
                self.phase = "not_stopped"


def set_tilt(sim, theta_deg: float, g_m_per_s2: float = G):
    """Gravity of a bed tilted by theta about z, downslope +x: g (sin theta, -cos theta, 0)
    (written into ``sim.gravity``, which the engines read at every force evaluation)."""
    th = math.radians(theta_deg)
    sim.gravity[:] = (g_m_per_s2 * math.sin(th), -g_m_per_s2 * math.cos(th), 0.0)


def run_tilt(sim, free, protocol: TiltProtocol, speed_scale_m_per_s: float, progress=None) -> dict:
    """Tilt ``sim`` by the protocol until the controller is done; the series of time (from
    the start of the tilt), tilt, mean downslope speed and kinetic energy per free grain,
    one row each ``sample_every_steps``, and the controller's end phase."""
    ctl = TiltController(protocol, speed_scale_m_per_s)
    m = sim.mass_kg[free]
    t0, dt = sim.time_s, sim.dt
    rows = []
    while not ctl.done:
        for _ in range(protocol.sample_every_steps):
            # the forces of a Verlet step are evaluated at t + dt
            set_tilt(sim, ctl.angle(sim.time_s - t0 + dt))
            sim.step()
        t = sim.time_s - t0
        v = sim.velocity_m_per_s[free]
        vx = float(np.dot(m, v[:, 0]) / m.sum())
        ke = float(0.5 * np.dot(m, (v * v).sum(axis=1)) / m.size)
        rows.append((t, ctl.angle(t), vx, ke, ctl.phase))
        ctl.observe(t, vx)
        if progress is not None:
            progress(rows[-1])
    return dict(
        time_s=np.array([r[0] for r in rows]),
        tilt_deg=np.array([r[1] for r in rows]),
        speed_m_per_s=np.array([r[2] for r in rows]),
        kinetic_J=np.array([r[3] for r in rows]),
        phase=[r[4] for r in rows],
        end=ctl.phase,
        theta_turn_deg=ctl.theta_turn,
        slips=ctl.slips,
    )


def _crossing(theta, v, k, level):
    """The tilt where v crosses ``level`` between samples k - 1 and k (linear in v)."""
    if k == 0:
        return float(theta[0])
    v0, v1 = v[k - 1], v[k]
    f = 0.0 if v1 == v0 else (level - v0) / (v1 - v0)
    return float(theta[k - 1] + min(max(f, 0.0), 1.0) * (theta[k] - theta[k - 1]))


def read_angles(series: dict, protocol: TiltProtocol, speed_scale_m_per_s: float) -> dict:
    """theta_max, theta_r (degrees) and the precursors from a tilt's series (module
    docstring); NaN where the bed did not avalanche or did not stop."""
    theta, v = series["tilt_deg"], series["speed_m_per_s"]
    phase = series["phase"]
    on = protocol.onset_speed * speed_scale_m_per_s
    out = dict(
        theta_max_deg=math.nan,
        theta_r_deg=math.nan,
        precursors=0,
        theta_turn_deg=series["theta_turn_deg"],
        end=series["end"],
        slips=series.get("slips", 0),
    )
    up = [k for k, p in enumerate(phase) if p == "up"]
    if series["theta_turn_deg"] is None or not up:
        return out
    k_flow = up[-1]  # the sample at which the flow speed was reached
    above = v[: k_flow + 1] >= on
    rises = [k for k in range(1, k_flow + 1) if above[k] and not above[k - 1]]
    k_on = rises[-1] if rises else 0
    out["theta_max_deg"] = _crossing(theta, v, k_on, on)
    out["precursors"] = len(rises) - 1 if rises else 0
    if series["end"] == "stopped":
        down = np.array([p != "up" for p in phase])
        below = v < on
        k = len(v) - 1  # the stop's first sample: the start of the last run below onset
        while k > 0 and below[k - 1] and down[k - 1]:
            k -= 1
        out["theta_r_deg"] = _crossing(theta, v, k, on)
    return out


# ------------------------------------------------------------------ the bed
def material_grains(material) -> tuple[dict, float, str]:
    """(grains fields, dt_s, name) of a named material of :data:`MATERIALS`, or of a dict
    ``{"grains": {...}, "dt_s": ...}`` of one's own."""
    if isinstance(material, str):
        if material not in MATERIALS:
            raise ConfigError(
                "material",
                material,
                f"must be one of {sorted(MATERIALS)} or a dict with 'grains' and 'dt_s'",
            )
        spec = MATERIALS[material]
        return dict(spec["grains"]), float(spec["dt_s"]), material
    if (
        not isinstance(material, dict)
        or set(material) - {"grains", "dt_s", "name"}
        or "grains" not in material
    ):
        raise ConfigError(
            "material",
            material,
            "must be a name or a dict with 'grains' "
            "(grain fields) and optionally 'dt_s' and 'name'",
        )
    dt = material.get("dt_s", 1e-5)
    _positive("material.dt_s", dt)
    return dict(material["grains"]), float(dt), str(material.get("name", "custom"))


def bed_scenario(
    material="thesis-0.2",
    length_x_d: float = 20.0,
    length_z_d: float = 10.0,
    height_d: float = 12.0,
    seed: int = 0,
):
    """The scenario whose bed is poured for the tilt (``graindrag.bed``: poured, settled,
    cached by its digest): the grains of ``material`` in a box length_x_d x length_z_d
    grain diameters, height_d deep.  Its intruder is a placeholder that fits the box (the
    tilt has none): the bed's digest does not depend on it."""
    grains, dt, _ = material_grains(material)
    GrainSpec(**grains)  # a bad field is named once, as grains.<field>
    for name, v in (("length_x_d", length_x_d), ("length_z_d", length_z_d), ("height_d", height_d)):
        _positive(name, v)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ConfigError("seed", seed, "must be an integer >= 0")
    if height_d < 3:
        raise ConfigError("height_d", height_d, "must be >= 3 (a base and a bed above it)")
    d = float(grains.get("diameter_m", 1.2e-3))
    size = min(d, min(length_x_d, length_z_d) * d / 5)
    placeholder = {k: v for k, v in grains.items() if k in MaterialSpec.model_fields}
    return preset("tiny").with_changes(
        name="repose",
        grains=grains,
        intruder={**placeholder, "diameter_m": size, "depth_m": size},
        bed={
            "length_x_m": length_x_d * d,
            "length_z_m": length_z_d * d,
            "height_m": height_d * d,
            "seed": seed,
            "max_settle_time_s": 3.0,
        },
        numerics={"dt_s": dt},
    )


def tilt_simulation(sc, state, base_d: float = 1.0):
    """The simulation of the tilt: the settled bed's grains whose centre is below
    ``base_d`` grain diameters become the fixed base (driven, at rest: the integrator
    leaves them where they are); the others are free.  Returns (sim, free mask by id)."""
    _positive("base_d", base_d)
    if sc.numerics.device != "cpu":
        raise ConfigError(
            "numerics.device",
            sc.numerics.device,
            "the tilt is checked on the CPU engine only (tests/physics/test_repose.py)",
        )
    d = sc.grains.diameter_m
    base = state.position_m[:, 1] < base_d * d
    if not base.any() or base.all():
        raise ConfigError("base_d", base_d, "leaves no base or no free grain")
    v, w = state.velocity_m_per_s.copy(), state.omega_rad_per_s.copy()
    v[base], w[base] = 0.0, 0.0
    st = State(
        state.position_m,
        v,
        w,
        state.radius_m,
        state.mass_kg,
        state.species,
        driven=base,
        history=state.history,
    )
    sim = make_simulation(sc, st, [sc.grains.material()])
    return sim, ~base


def measure(
    material="thesis-0.2",
    *,
    length_x_d: float = 20.0,
    length_z_d: float = 10.0,
    height_d: float = 12.0,
    seed: int = 0,
    base_d: float = 1.0,
    protocol: TiltProtocol | None = None,
    use_cache: bool = True,
    progress=None,
    keep_every: int = 2,
) -> dict:
    """One bed's maximum angle of stability and angle of repose (module docstring).

    ``material``: a name of :data:`MATERIALS` or ``{"grains": {...}, "dt_s": ...}``.
    The bed is poured (or read from the bed cache, ``graindrag.bed``), its lowest
    ``base_d`` d_p fixed, and tilted by ``protocol``.  Returns a JSON-ready dict: the
    angles and mu = tan of each, the bed (its digest and state fingerprint), the protocol,
    the series (every ``keep_every``-th sample), the cost and the provenance."""
    protocol = protocol or TiltProtocol()
    _positive("keep_every", keep_every, integer=True)
    grains, dt, name = material_grains(material)
    sc = bed_scenario(material, length_x_d, length_z_d, height_d, seed)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    state, rep = bed.bed(sc, use_cache=use_cache)
    pour_wall, pour_cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    sim, free = tilt_simulation(sc, state, base_d)
    d = sc.grains.diameter_m
    vs = math.sqrt(G * d)
    cpu1, wall1, steps0 = time.process_time(), time.perf_counter(), sim.step_count
    series = run_tilt(sim, free, protocol, vs, progress)
    angles = read_angles(series, protocol, vs)
    steps = sim.step_count - steps0
    on_floor = int(np.count_nonzero(np.abs(sim.floor_force_N[free]).sum(axis=1) > 0))
    keep = slice(None, None, keep_every)
    m_p = sc.grain_mass_kg
    out = dict(
        material=name,
        label=MATERIALS.get(name, {}).get("label", name),
        grains=sc.grains.model_dump(mode="json"),
        contact_model=sc.grains.contact_model,
        dt_s=dt,
        seed=seed,
        theta_max_deg=angles["theta_max_deg"],
        theta_r_deg=angles["theta_r_deg"],
        mu_max=math.tan(math.radians(angles["theta_max_deg"])),
        mu_r=math.tan(math.radians(angles["theta_r_deg"])),
        theta_turn_deg=angles["theta_turn_deg"],
        precursors=angles["precursors"],
        slips=angles["slips"],
        end=angles["end"],
        avalanched=angles["end"] != "no_avalanche",
        # a bed that failed within 2 deg of the start may have failed in the approach
        near_start=bool(angles["theta_max_deg"] < protocol.start_deg + 2.0),
        stopped=angles["end"] == "stopped",
        bed=dict(
            length_x_d=length_x_d,
            length_z_d=length_z_d,
            height_d=height_d,
            base_d=base_d,
            n_grains=int(sim.n),
            n_base=int((~free).sum()),
            n_free=int(free.sum()),
            free_surface_d=rep["free_surface_m"] / d,
            packing_fraction_bulk=rep["packing_fraction_bulk"],
            coordination_number=rep["coordination_number"],
            bed_digest=sc.bed_digest(),
            state_sha256=rep["state_sha256"],
            cached=bool(rep.get("cached", False)),
            free_grains_on_floor_at_end=on_floor,
        ),
        protocol=asdict(protocol),
        speed_scale_m_per_s=vs,
        series=dict(
            time_s=_rounded(series["time_s"][keep]),
            tilt_deg=_rounded(series["tilt_deg"][keep]),
            speed_over_sqrt_gd=_rounded(series["speed_m_per_s"][keep] / vs),
            kinetic_over_mgd=_rounded(series["kinetic_J"][keep] / (m_p * G * d)),
            down=[p != "up" for p in series["phase"][keep]],
        ),
        cost=dict(
            tilt_steps=int(steps),
            particle_steps=int(steps) * int(sim.n),
            tilt_wall_s=time.perf_counter() - wall1,
            tilt_cpu_s=time.process_time() - cpu1,
            pour_wall_s=pour_wall,
            pour_cpu_s=pour_cpu,
            simulated_s=float(series["time_s"][-1]),
        ),
        code_version=code_version(),
        build=build_info(),
    )
    return out


def _rounded(a, digits: int = 5) -> list:
    return [float(f"{x:.{digits}g}") for x in np.asarray(a, float)]


# ------------------------------------------------------------------ files and summary
def run_name(result: dict) -> str:
    rate = result["protocol"]["rate_deg_per_s"]
    return f"{result['material']}-seed{result['seed']}-rate{rate:g}"


def write_json(path, obj) -> Path:
    """``obj`` as JSON, written atomically (a reader sees the old file or the new one)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: tmp.write_text(json.dumps(obj, indent=1, allow_nan=True)))
    return path


def mean_ci95(values) -> dict:
    """Mean of independent beds with its 95 % Student-t interval (n >= 2; else none)."""
    x = np.asarray([v for v in values if math.isfinite(v)], float)
    n = x.size
    out = dict(mean=float(x.mean()) if n else math.nan, n=int(n), values=x.tolist())
    if n >= 2:
        half = T975.get(n, 1.96) * x.std(ddof=1) / math.sqrt(n)
        out.update(sd=float(x.std(ddof=1)), ci95=[float(x.mean() - half), float(x.mean() + half)])
    return out


def summarize(folder) -> dict:
    """The summary of a folder of runs (``runs/*.json``): per material and rate, theta_max,
    theta_avalanche (the tilt at which the avalanche reached the flow speed), theta_r and
    mu = tan(theta) over the beds, mean and 95 % interval (mu from each bed's
    own tan); ``angle_of_repose``: per material, the slowest rate measured on the most
    beds; ``rate_check``: each material's angles at its rates side by side."""
    folder = Path(folder)
    runs = [json.loads(p.read_text()) for p in sorted((folder / "runs").glob("*.json"))]
    if not runs:
        raise ConfigError("folder", str(folder), "holds no runs/*.json")
    groups: dict = {}
    for r in runs:
        groups.setdefault(r["material"], {}).setdefault(r["protocol"]["rate_deg_per_s"], []).append(
            r
        )
    by_material, chosen, check = {}, {}, {}
    for mat, rates in sorted(groups.items()):
        by_rate = {}
        for rate, rs in sorted(rates.items()):
            ok = [r for r in rs if r["stopped"]]
            by_rate[f"{rate:g}"] = dict(
                rate_deg_per_s=rate,
                beds=sorted(r["seed"] for r in rs),
                down_rate_deg_per_s=rs[0]["protocol"]["down_rate_deg_per_s"] or rate,
                theta_max_deg=mean_ci95(r["theta_max_deg"] for r in rs if r["avalanched"]),
                theta_avalanche_deg=mean_ci95(r["theta_turn_deg"] for r in rs if r["avalanched"]),
                theta_r_deg=mean_ci95(r["theta_r_deg"] for r in ok),
                mu_max=mean_ci95(r["mu_max"] for r in rs if r["avalanched"]),
                mu_r=mean_ci95(r["mu_r"] for r in ok),
                theta_peak_deg=mean_ci95(peak_angle(r["series"])[0] for r in ok),
                peak_speed_over_sqrt_gd=[peak_angle(r["series"])[1] for r in ok],
                not_avalanched=[r["seed"] for r in rs if not r["avalanched"]],
                not_stopped=[r["seed"] for r in rs if r["avalanched"] and not r["stopped"]],
                precursors=[r["precursors"] for r in rs],
                slips=[r.get("slips", 0) for r in rs],
                tilt_cpu_s=[r["cost"]["tilt_cpu_s"] for r in rs],
                tilt_wall_s=[r["cost"]["tilt_wall_s"] for r in rs],
                particle_steps=[r["cost"]["particle_steps"] for r in rs],
            )
        best = max(by_rate.values(), key=lambda s: (len(s["beds"]), -s["rate_deg_per_s"]))
        first = next(iter(rates.values()))[0]
        by_material[mat] = dict(
            label=first["label"],
            grains=first["grains"],
            contact_model=first["contact_model"],
            dt_s=first["dt_s"],
            bed={k: first["bed"][k] for k in ("length_x_d", "length_z_d", "height_d", "base_d")},
            rates=by_rate,
        )
        chosen[mat] = dict(
            rate_deg_per_s=best["rate_deg_per_s"],
            beds=best["beds"],
            theta_max_deg=best["theta_max_deg"],
            theta_avalanche_deg=best["theta_avalanche_deg"],
            theta_peak_deg=best["theta_peak_deg"],
            theta_r_deg=best["theta_r_deg"],
            mu=best["mu_r"],
            mu_max=best["mu_max"],
        )
        if len(by_rate) > 1:
            check[mat] = _rate_check(rates)
    return dict(
        what="the bed's maximum angle of stability theta_max and angle of repose theta_r "
        "(tilted periodic bed on fixed grains, graindrag.repose); mu = tan(theta_r)",
        angle_of_repose=chosen,
        rate_check=check,
        materials=by_material,
        runs=[
            dict(
                file=f"runs/{run_name(r)}.json",
                bed_digest=r["bed"]["bed_digest"],
                state_sha256=r["bed"]["state_sha256"],
                code_version=r["code_version"],
            )
            for r in runs
        ],
        code_versions=sorted({r["code_version"] for r in runs}),
        summarized_by=_code_version(),
    )


def results_table(summary: dict) -> str:
    """The summary's angles as a Markdown table: mean [95 % interval] over the beds."""

    def cell(stat, fmt="{:.2f}"):
        if not stat.get("n"):
            return "-"
        text = fmt.format(stat["mean"])
        if "ci95" in stat:
            text += " [" + ", ".join(fmt.format(x) for x in stat["ci95"]) + "]"
        return text

    lines = [
        "| material | beds | rate up / down (deg/s) | theta_max (deg) | theta_aval (deg) "
        "| theta_r (deg) | mu = tan theta_r | tan theta_max | theta_peak (deg) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for mat, s in summary["angle_of_repose"].items():
        rate = s["rate_deg_per_s"]
        down = summary["materials"][mat]["rates"][f"{rate:g}"].get("down_rate_deg_per_s")
        lines.append(
            f"| {mat} | {len(s['beds'])} | {rate:g} / {down:g} | "
            f"{cell(s['theta_max_deg'])} | {cell(s['theta_avalanche_deg'])} | "
            f"{cell(s['theta_r_deg'])} | {cell(s['mu'], '{:.3f}')} | "
            f"{cell(s['mu_max'], '{:.3f}')} | {cell(s['theta_peak_deg'])} |"
        )
    return "\n".join(lines)


def peak_angle(series: dict, window: int = 11) -> tuple[float, float]:
    """(tilt, speed / sqrt(g d_p)) where the falling tilt's flow was fastest, from a run
    file's series (its speed smoothed over ``window`` kept samples): there dv/dt = 0, so
    tan(tilt) is the flowing layer's friction at that speed (mu(I) above its arrest
    value)."""
    th = np.asarray(series["tilt_deg"], float)
    v = np.convolve(
        np.asarray(series["speed_over_sqrt_gd"], float), np.ones(window) / window, mode="same"
    )
    down = np.asarray(series["down"], bool)
    falling = down & (np.diff(th, prepend=th[0]) < 0)
    if not falling.any():
        return math.nan, math.nan
    k = np.flatnonzero(falling)[int(np.argmax(v[falling]))]
    return float(th[k]), float(v[k])


def _code_version():
    return code_version()


def _rate_check(rates: dict) -> dict:
    """The angles at the fastest and the slowest rate, on the beds measured at both: the
    mean of the per-bed differences (slow - fast) with its 95 % interval."""
    fast, slow = max(rates), min(rates)
    a = {r["seed"]: r for r in rates[fast]}
    b = {r["seed"]: r for r in rates[slow]}
    both = sorted(set(a) & set(b))
    out = dict(fast_rate_deg_per_s=fast, slow_rate_deg_per_s=slow, beds=both)
    for key in ("theta_max_deg", "theta_turn_deg", "theta_r_deg"):
        out[f"{key}_slow_minus_fast"] = mean_ci95(b[s][key] - a[s][key] for s in both)
    out["theta_peak_deg_slow_minus_fast"] = mean_ci95(
        peak_angle(b[s]["series"])[0] - peak_angle(a[s]["series"])[0] for s in both
    )
    return out


def figure(folder, out=None) -> Path:
    """Mean downslope speed against tilt for every run of the folder, one panel per
    material (the rise in solid lines, the fall dashed; the markers: theta_max and
    theta_r)."""
    require("studies", "the repose figure")
    import matplotlib  # lazily: the [studies] extra

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazily: the [studies] extra

    folder = Path(folder)
    runs = [json.loads(p.read_text()) for p in sorted((folder / "runs").glob("*.json"))]
    mats = sorted({r["material"] for r in runs})
    rates = sorted({r["protocol"]["rate_deg_per_s"] for r in runs}, reverse=True)
    fig, axes = plt.subplots(
        1,
        len(mats),
        figsize=(3.4 * len(mats), 3.2),
        squeeze=False,
        sharey=True,
        constrained_layout=True,
    )
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, mat in zip(axes[0], mats):
        for r in runs:
            if r["material"] != mat:
                continue
            s = r["series"]
            th, v = np.array(s["tilt_deg"]), np.abs(np.array(s["speed_over_sqrt_gd"]))
            down = np.array(s["down"])
            c = colours[r["seed"] % len(colours)]
            ls_up, ls_dn = (
                ("-", "--") if r["protocol"]["rate_deg_per_s"] == rates[0] else (":", "-.")
            )
            v = np.maximum(v, 1e-5)
            ax.plot(th[~down], v[~down], ls_up, color=c, lw=0.9)
            ax.plot(th[down], v[down], ls_dn, color=c, lw=0.9)
            on = r["protocol"]["onset_speed"]
            if math.isfinite(r["theta_max_deg"]):
                ax.plot(r["theta_max_deg"], on, "^", color=c, ms=4)
            if math.isfinite(r["theta_r_deg"]):
                ax.plot(r["theta_r_deg"], on, "v", color=c, ms=4)
            if r["theta_turn_deg"] is not None:
                ax.plot(
                    r["theta_turn_deg"], r["protocol"]["flow_speed"], "o", color=c, ms=3, mfc="none"
                )
        on = runs[0]["protocol"]["onset_speed"]
        ax.axhline(on, color="0.5", lw=0.6, ls=":")
        ax.set_yscale("log")
        ax.set_ylim(1e-5, 2.0)
        ax.set_xlabel(r"tilt $\theta$ (deg)")
        ax.set_title(next(r["label"] for r in runs if r["material"] == mat), fontsize=8)
    axes[0][0].set_ylabel(r"$\langle v_x \rangle / \sqrt{g\,d_p}$")
    from matplotlib.lines import Line2D  # lazily: the [studies] extra

    k = "0.3"
    down = {
        r["protocol"]["rate_deg_per_s"]: r["protocol"]["down_rate_deg_per_s"]
        or r["protocol"]["rate_deg_per_s"]
        for r in runs
    }
    handles = [
        Line2D([], [], color=k, ls="-", label=f"rising, {rates[0]:g} deg/s"),
        Line2D([], [], color=k, ls="--", label=f"falling, {down[rates[0]]:g} deg/s"),
    ]
    if len(rates) > 1:
        handles += [
            Line2D([], [], color=k, ls=":", label=f"rising, {rates[-1]:g} deg/s"),
            Line2D([], [], color=k, ls="-.", label=f"falling, {down[rates[-1]]:g} deg/s"),
        ]
    handles += [
        Line2D([], [], color=k, ls="", marker="^", label=r"$\theta_{max}$"),
        Line2D([], [], color=k, ls="", marker="o", mfc="none", label=r"$\theta_{aval}$"),
        Line2D([], [], color=k, ls="", marker="v", label=r"$\theta_r$"),
    ]
    axes[0][0].legend(handles=handles, fontsize=6, loc="upper left", frameon=False)
    out = Path(out) if out is not None else folder / "repose.png"
    atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=200, format=out.suffix[1:]))
    plt.close(fig)
    return out
