#!/usr/bin/env python3
"""Write docs/reference/scenario.md from the scenario's pydantic models.

Every section of a scenario TOML (``graindrag.scenario``) and every field in it: its type,
its unit (from the field name's suffix: SI, the unit in every dimensional name), its
default, its allowed values or bounds, and its description. The text comes from the models
themselves (``Field(description=...)`` and the section classes' docstrings); a field
without a description of its own takes one from ``FALLBACK`` below, which says so.

    .venv/bin/python scripts/gen_scenario_reference.py          # rewrite the page
    .venv/bin/python scripts/gen_scenario_reference.py --check  # exit 1 if it is stale

tests/project/test_docs_site.py runs the check: change a field in scenario.py, run this
script, commit the page with it.
"""

from __future__ import annotations

import argparse
import inspect
import sys
import types
import typing
from pathlib import Path

import annotated_types as at
from pydantic import BaseModel
from pydantic_core import PydanticUndefined

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "reference" / "scenario.md"

# unit from the field name's suffix, longest suffix first
UNITS = [
    ("_m_per_s2", "m/s²"),
    ("_m_per_s", "m/s"),
    ("_kg_per_m3", "kg/m³"),
    ("_N_per_m", "N/m"),
    ("_pa_s", "Pa s"),
    ("_Pa", "Pa"),
    ("_N_m", "N m"),
    ("_N", "N"),
    ("_hz", "Hz"),
    ("_every_steps", "steps"),
    ("_every_s", "s (wall clock)"),
    ("_s", "s"),
    ("_m", "m"),
    ("_cell_d", "grain diameters"),
    ("_fraction", "1"),
    ("_factor", "1"),
    ("_ratio", "1"),
    ("_sigma", "1 (of ln d)"),
]
DIMENSIONLESS = {"restitution", "friction", "poisson_ratio"}

# descriptions for the fields whose Field() has none (better moved into scenario.py's
# Field(description=...), where this script reads them first)
FALLBACK = {
    "MaterialSpec.density_kg_per_m3": "material density",
    "MaterialSpec.stiffness_normal_N_per_m": "linear_history: normal spring constant k_n "
    "(thesis Eqn 3.2)",
    "MaterialSpec.stiffness_tangential_N_per_m": "linear_history: tangential spring constant "
    "k_t (thesis Eqn 3.3)",
    "MaterialSpec.restitution": "coefficient of restitution e; sets the normal dashpot "
    "eta_n = 2 zeta sqrt(k_n m_eff) per pair",
    "MaterialSpec.friction": "Coulomb friction coefficient mu (the thesis's Tables 3-2 and "
    "3-3 give 0.2, its text 0.1)",
    "MaterialSpec.tangential_damping_ratio": "eta_t / eta_n (the thesis is silent: 0.5)",
    "MaterialSpec.poisson_ratio": "hertz_mindlin: Poisson's ratio (with youngs_modulus_Pa)",
    "GrainSpec.diameter_m": "grain diameter d_p (the median of a lognormal distribution)",
    "GrainSpec.diameter_min_m": "uniform or lognormal: the smallest diameter",
    "GrainSpec.diameter_max_m": "uniform or lognormal: the largest diameter (at most twice "
    "diameter_min_m)",
    "GrainSpec.diameter_log_sigma": "lognormal: the standard deviation of ln d",
    "IntruderSpec.diameter_m": "intruder diameter D",
    "IntruderSpec.grow_time_s": "insertion 'grow': how long the intruder grows",
    "IntruderSpec.grow_from_fraction": "insertion 'grow': the starting radius, as a "
    "fraction of the intruder's",
    "BedSpec.length_x_m": "box length along the motion (periodic)",
    "BedSpec.length_z_m": "box width across the motion (periodic)",
    "BedSpec.seed": "random seed of the pour (the lattice's velocities, and the grain "
    "sizes of a size distribution)",
    "BedSpec.lattice_spacing_factor": "the pour's cubic lattice spacing, in grain diameters",
    "BedSpec.initial_speed_m_per_s": "the pour's random initial grain speeds (standard deviation)",
    "BedSpec.max_settle_time_s": "no settled bed by then: error",
    "MotionSpec.kind": "steady: constant velocity along x; accelerating: v = v_i + a t along "
    "x; vertical: constant velocity downwards; table: piecewise-linear v(t) along x",
    "MotionSpec.velocity_m_per_s": "steady and vertical: the intruder's speed",
    "MotionSpec.initial_velocity_m_per_s": "accelerating: the speed at the start (and "
    "through the lead-in)",
    "MotionSpec.times_s": "table: the times of the velocity table (increasing, at least 2)",
    "MotionSpec.velocities_m_per_s": "table: the speeds at those times",
    "NumericsSpec.dt_s": "time step; refused beyond the integrator's stability limit",
    "NumericsSpec.integrator": "verlet: velocity Verlet (as LAMMPS nve/sphere); ab4: "
    "Adams-Bashforth 4 (the thesis's; needs dt <= ~4.8e-6 s on a packed bed of thesis "
    "grains)",
    "OutputSpec.record_every_steps": "the drag series' sampling interval",
    "FloorSpec.vibration_amplitude_m": "A of s(t) = A (1 - cos 2 pi f t); 0: a fixed floor",
    "FloorSpec.vibration_frequency_hz": "f of s(t) = A (1 - cos 2 pi f t)",
    "CompanionSpec.diameter_m": "its diameter (unset: the first intruder's)",
    "CompanionSpec.motion": "its own motion, any field of [motion] (unset: the first intruder's)",
    "Scenario.name": "the run's name: results go to NAME-DIGEST.nc",
}

HEADER = """\
# Scenario reference

<!-- GENERATED by scripts/gen_scenario_reference.py from src/graindrag/scenario.py:
     do not edit by hand; run the script after changing a field. -->

A scenario is a TOML file, validated before any computation
(`graindrag.scenario.Scenario.from_toml`, `Scenario.load`). SI units, with the unit in every
dimensional name (`_m`, `_s`, `_m_per_s`, ...). Unknown keys, values out of bounds, an
intruder that does not fit under the free surface, a domain narrower than 5 intruder
diameters and a time step beyond the stability limit each give one line,
`section.field: what is wrong (got VALUE)`, every problem of the file at once;
`graindrag run bad.toml` prints them and exits with status 2. `Scenario.to_toml()` writes
one. A commented, runnable scenario for each kind of experiment is in the repository's
`examples/` folder ([Examples](../examples.md)); the [tutorial](../tutorial.md) writes one.

Every section but `[bed]` may be left out (its defaults apply); in `[bed]` the box and
height are required. Besides each field's own bounds, the scenario checks the fields
together (for example a vibration needs both an amplitude and a frequency, a Hertz-Mindlin
option needs `contact_model = "hertz_mindlin"`, a companion may not overlap the first
intruder): the error names the field.

Columns: **unit** from the name's suffix (1: dimensionless); **default** as TOML
(*required*: no default; *unset*: leave the key out); **allowed** the values a string takes,
or a number's bounds (*finite*: no inf or nan).
"""


def unit(name: str) -> str:
    if name in DIMENSIONLESS:
        return "1"
    for suffix, u in UNITS:
        if name.endswith(suffix):
            return u
    return ""


def _models(tp):
    """The BaseModel classes in a type (through Optional and list)."""
    if inspect.isclass(tp) and issubclass(tp, BaseModel):
        return [tp]
    return [m for a in typing.get_args(tp) for m in _models(a)]


def type_name(tp) -> str:
    origin = typing.get_origin(tp)
    if origin is typing.Literal:
        return "string"
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return " or ".join(type_name(a) for a in args)
    if origin in (tuple, list):
        args = [a for a in typing.get_args(tp) if a is not Ellipsis]
        inner = type_name(args[0]) if args else "value"
        return f"array of {inner}" if not _models(args[0]) else "array of tables"
    if inspect.isclass(tp) and issubclass(tp, BaseModel):
        return "table"
    return {float: "float", int: "integer", bool: "boolean", str: "string"}.get(
        tp, getattr(tp, "__name__", str(tp))
    )


def toml_value(v) -> str:
    if v is None:
        return "*unset*"
    if v is PydanticUndefined:
        return "*required*"
    if isinstance(v, bool):
        return "`true`" if v else "`false`"
    if isinstance(v, str):
        return f'`"{v}"`'
    if isinstance(v, float):
        return f"`{v:g}`" if v != int(v) or abs(v) >= 1e6 else f"`{v:.1f}`"
    if isinstance(v, (tuple, list)):
        return "`[" + ", ".join(toml_value(x).strip("`") for x in v) + "]`"
    if isinstance(v, BaseModel):
        return "see below"
    return f"`{v}`"


def allowed(field) -> str:
    tp = field.annotation
    lits = [a for a in [tp, *typing.get_args(tp)] if typing.get_origin(a) is typing.Literal]
    if lits:
        return ", ".join(f'`"{v}"`' for v in typing.get_args(lits[0]))
    bounds = []
    for m in field.metadata:
        for cls, sym, attr in (
            (at.Gt, ">", "gt"),
            (at.Ge, "≥", "ge"),
            (at.Lt, "<", "lt"),
            (at.Le, "≤", "le"),
        ):
            if isinstance(m, cls):
                bounds.append(f"{sym} {getattr(m, attr):g}")
        if type(m).__name__ == "AllowInfNan" and not m.allow_inf_nan:
            bounds.append("finite")
    return ", ".join(bounds)


def description(cls, name, field) -> str:
    if field.description:
        return field.description
    for klass in cls.__mro__:
        key = f"{klass.__name__}.{name}"
        if key in FALLBACK:
            return FALLBACK[key]
    return ""


def cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def table(cls, nested=()) -> list[str]:
    """The fields of a section; nested sections get their own heading, but those named in
    ``nested``, which get a row."""
    rows = [
        "| field | type | unit | default | allowed | description |",
        "|---|---|---|---|---|---|",
    ]
    for name, f in cls.model_fields.items():
        if _models(f.annotation) and name not in nested:
            continue  # a nested section: its own heading
        default = f.default if f.default_factory is None else f.default_factory()
        rows.append(
            "| "
            + " | ".join(
                cell(c)
                for c in (
                    f"`{name}`",
                    type_name(f.annotation),
                    unit(name),
                    toml_value(default),
                    allowed(f),
                    description(cls, name, f),
                )
            )
            + " |"
        )
    return rows


def docstring(cls) -> list[str]:
    doc = cls.__doc__
    if not doc or cls.__doc__ == BaseModel.__doc__ or "\n    A section of a scenario" in doc:
        return []
    return [inspect.cleandoc(doc), ""]


def section(path: str, field, owner, level: int) -> list[str]:
    """The heading, text and table of a section (a field whose type is a model), then its
    own sections, one heading level down; a union of models gives one table each."""
    models = _models(field.annotation)
    if not models:
        return []
    name = path.rsplit(".", 1)[-1]
    if name == "motion" and owner.__name__ == "CompanionSpec":
        parent = path.rsplit(".", 1)[0]
        return [
            f"`{path}` (`[{path}]` under each `[[{parent}]]`) takes every field of "
            "[`[motion]`](#motion).",
            "",
        ]
    is_list = typing.get_origin(field.annotation) is list
    out = []
    for cls in models:
        head = f"[[{path}]]" if is_list else f"[{path}]"
        which = f" ({cls.__name__})" if len(models) > 1 else ""
        out += ["#" * level + f" `{head}`{which}", ""]
        text = description(owner, name, field)
        if text:
            out += [cell(text[0].upper() + text[1:]).rstrip(".") + ".", ""]
        nested = tuple(
            n
            for n, sf in cls.model_fields.items()
            if n == "motion" and cls.__name__ == "CompanionSpec"
        )
        out += docstring(cls) + table(cls, nested=nested) + [""]
        for sub, sf in cls.model_fields.items():
            out += section(f"{path}.{sub}", sf, cls, min(level + 1, 6))
    return out


def render() -> str:
    from graindrag import scenario

    lines = [HEADER, "## Top level", "", *table(scenario.Scenario), ""]
    for name, f in scenario.Scenario.model_fields.items():
        lines += section(name, f, scenario.Scenario, level=2)
    lines += [
        "## Presets",
        "",
        "`graindrag run NAME` and `Scenario.load(NAME)` take a preset's name for a "
        "file (`graindrag.scenario.preset`); each is the default scenario in its bed "
        "(velocity Verlet, dt = 1e-5 s, thesis grains of 1.2 mm, an intruder of 5 d_p "
        "moving 1 D at 0.1 m/s).",
        "",
        "| preset | bed (x × z × height, d_p) | intruder centre depth (d_p) | grains (estimate) |",
        "|---|---|---|---|",
    ]
    for pname in scenario.PRESETS:
        sc = scenario.preset(pname)
        d = sc.grains.diameter_m
        b = sc.bed
        lines.append(
            f"| `{pname}` | {b.length_x_m / d:g} × {b.length_z_m / d:g} × "
            f"{b.height_m / d:g} | {sc.intruder.depth_m / d:g} | "
            f"{sc.n_grains_estimate():,} |"
        )
    lines += [
        "",
        "## A whole scenario",
        "",
        '`graindrag.scenario.preset("tiny").to_toml()`, every field written out:',
        "",
        "```toml",
        scenario.preset("tiny").to_toml().rstrip(),
        "```",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the page is stale")
    args = ap.parse_args(argv)
    text = render()
    if args.check:
        if not OUT.exists() or OUT.read_text() != text:
            print(
                f"{OUT.relative_to(ROOT)} is out of date: run "
                f"python {Path(__file__).relative_to(ROOT)}",
                file=sys.stderr,
            )
            return 1
        return 0
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text)
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
