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
                   LAMMPS ``gran/hooke/history``), :class:`LinearHistory`
``hertz_mindlin``  Hertz normal force, Mindlin tangential stiffness with history,
                   damping that gives the restitution (LAMMPS ``pair granular
                   hertz/material ... damping coeff_restitution tangential mindlin``;
                   ``tsuji`` and ``viscoelastic`` reachable), :class:`HertzMindlin`
=================  ================================================================

Adding a model: its law (a plain function of scalars and arrays in ``kernels/``, the
signature of ``kernels.contact.make_contact_law``), one branch in that dispatch, a class
here and its tests.
"""

from __future__ import annotations

from graindrag.contact_models.hertz_mindlin import HertzMindlin
from graindrag.contact_models.linear_history import LinearHistory
from graindrag.errors import ConfigError

MODELS = {"linear_history": LinearHistory, "hertz_mindlin": HertzMindlin}


def model_named(model) -> LinearHistory | HertzMindlin:
    """The contact model of this name (or the model itself)."""
    if isinstance(model, (LinearHistory, HertzMindlin)):
        return model
    if model not in MODELS:
        raise ConfigError("contact_model", model, f"must be one of {sorted(MODELS)}")
    return MODELS[model]()


__all__ = ["MODELS", "HertzMindlin", "LinearHistory", "model_named"]
