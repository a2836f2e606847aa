"""Contact models: the tier that binds materials to a contact law.

A model (as Yade's ``Ip2`` functor binds materials to the ``Law2`` that uses them, and
JAX-MD's ``soft_sphere_pair`` binds parameters to ``soft_sphere``) turns the materials
of the species and the floor into one packed parameter array ``params[S + 1, S + 1, P]``
(the last species the floor), names the law the kernels apply to it
(``kernel_id``, dispatched in ``kernels.contact.make_contact_law``), gives the
oscillator modes of each kind of contact for the time-step check, and maps itself to
LAMMPS.

=================  ================================================================
``linear_history`` linear spring-dashpot with tangential history (thesis Eqns 3.1-3.5;
                   LAMMPS ``gran/hooke/history``), :class:`LinearHistory`; with
                   ``style="pair_granular"`` the same law written as LAMMPS ``pair
                   granular hooke``, :class:`LinearHistoryPairGranular`
``hertz_mindlin``  Hertz normal force, Mindlin tangential stiffness with history,
                   damping that gives the restitution (LAMMPS ``pair granular
                   hertz/material ... damping coeff_restitution tangential mindlin``;
                   ``tsuji`` and ``viscoelastic`` reachable), :class:`HertzMindlin`
=================  ================================================================

What a model provides is :class:`ContactModel` (``base``); nothing outside this package
tests a model's name (tests/contact/test_contact_tier.py).  In a scenario a model is
``[grains] contact_model = NAME`` and its options, or the same as a table
``[grains.contact]``: ``model = NAME`` and the model's own keys (its ``scenario_fields``).
The scenario holds (and digests) them as the flat ``[grains]`` fields
(``contact_section``) and writes them as the table (``contact_table``,
``Scenario.to_toml``), so a TOML file written by graindrag names the model in one place.

Adding a model: its law (a plain function of scalars and arrays in ``kernels/``, the
signature of ``kernels.contact.make_contact_law``), one branch in that dispatch, a class
here (a :class:`ContactModelBase`), its entry in ``MODELS`` and its tests.
"""

from __future__ import annotations

from graindrag.contact_models.base import ONE_GAMMA_N, PER_PAIR, ContactModel, ContactModelBase
from graindrag.contact_models.hertz_mindlin import HertzMindlin
from graindrag.contact_models.linear_history import LinearHistory, LinearHistoryPairGranular
from graindrag.errors import ConfigError

MODELS = {m.name: m for m in (LinearHistory, HertzMindlin)}
MODEL_NAMES = tuple(MODELS)  # the values of ``grains.contact_model``
DEFAULT_MODEL = LinearHistory.name
# the flat [grains] fields of every model's options: {field: (its model, its default)}
OPTION_FIELDS = {
    field: (cls.name, cls.scenario_defaults[field])
    for cls in MODELS.values()
    for field in cls.scenario_fields.values()
}


def model_named(model=DEFAULT_MODEL) -> ContactModelBase:
    """The contact model of this name (or the model itself)."""
    if isinstance(model, ContactModelBase):
        return model
    if model not in MODELS:
        raise ConfigError("contact_model", model, f"must be one of {sorted(MODELS)}")
    return MODELS[model]()


def model_of(name: str, options: dict, impact_speed_m_per_s: float = 1.0) -> ContactModelBase:
    """The model ``name`` with its options {flat [grains] field: value}: the scenario's
    (``GrainSpec.contact``)."""
    cls = MODELS[name]
    return cls.from_options(
        {key: options[field] for key, field in cls.scenario_fields.items() if field in options},
        impact_speed_m_per_s,
    )


def check_options(name: str, options: dict, field_of=lambda f: f"grains.{f}"):
    """Refuse another model's option set away from its default, naming the field."""
    for field, (owner, default) in OPTION_FIELDS.items():
        if owner != name and options.get(field, default) != default:
            raise ConfigError(field_of(field), options[field], f"only with contact_model {owner!r}")


def contact_section(data: dict, where: str = "grains") -> dict:
    """``data`` (a [grains] table) with its ``contact`` table, ``model = NAME`` and the
    model's own keys, written as the flat fields they are stored as (``contact_model``
    and each key's ``scenario_fields`` field); a key unknown to the model, or given both
    ways with different values, is refused naming it."""
    if not isinstance(data, dict) or "contact" not in data:
        return data
    out = dict(data)
    section = out.pop("contact")
    if not isinstance(section, dict):
        raise ConfigError(
            f"{where}.contact",
            section,
            "must be a table (model = NAME, and the model's own fields)",
        )
    section = dict(section)
    name = section.pop("model", out.get("contact_model", DEFAULT_MODEL))
    if name not in MODELS:
        raise ConfigError(f"{where}.contact.model", name, f"must be one of {list(MODELS)}")
    flat = {"contact_model": name}
    cls = MODELS[name]
    for key, value in section.items():
        if key not in cls.scenario_fields:
            raise ConfigError(
                f"{where}.contact.{key}",
                value,
                f"not a field of the {name} contact model (its fields: "
                f"{['model', *cls.scenario_fields]})",
            )
        flat[cls.scenario_fields[key]] = value
    for field, value in flat.items():
        if field in out and out[field] != value:
            raise ConfigError(
                f"{where}.{field}",
                out[field],
                f"given again as [{where}.contact] {value!r}: write it once",
            )
        out[field] = value
    return out


def contact_table(data: dict) -> dict:
    """The inverse of :func:`contact_section`: ``data`` (a [grains] table of flat fields)
    with ``contact_model`` and its model's options written as the table
    ``contact = {model = NAME, key = value, ...}`` (the model's own keys only; another
    model's options are at their defaults, ``check_options``, and are left out).  A table
    without ``contact_model`` is returned as it is."""
    if not isinstance(data, dict) or "contact_model" not in data:
        return data
    out = {k: v for k, v in data.items() if k != "contact_model" and k not in OPTION_FIELDS}
    name = data["contact_model"]
    table = {"model": name}
    for key, field in MODELS[name].scenario_fields.items():
        if field in data:
            table[key] = data[field]
    out["contact"] = table
    return out


def section_doc() -> str:
    """The ``[grains.contact]`` table's keys, per model (for the scenario reference)."""
    rows = []
    for name, cls in MODELS.items():
        keys = ", ".join(f"`{k}` (`{f}`)" for k, f in cls.scenario_fields.items())
        rows.append(f'`model = "{name}"`' + (f": {keys}" if keys else ""))
    return "; ".join(rows)


__all__ = [
    "DEFAULT_MODEL",
    "MODELS",
    "MODEL_NAMES",
    "ONE_GAMMA_N",
    "OPTION_FIELDS",
    "PER_PAIR",
    "ContactModel",
    "ContactModelBase",
    "HertzMindlin",
    "LinearHistory",
    "LinearHistoryPairGranular",
    "check_options",
    "contact_section",
    "contact_table",
    "model_named",
    "model_of",
    "section_doc",
]
