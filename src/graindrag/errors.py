"""Errors raised by graindrag.

Bad input raises :class:`ConfigError`, which names the field and the value.  A
scenario (or one of its sections) that does not validate raises
:class:`ScenarioError`, a ConfigError with one problem per line::

    grains.restitution: must be greater than 0 (got -0.7)
    bed.lenght_x_m: unknown key, did you mean length_x_m? (got 0.03)

(``section.field: what is wrong (got VALUE)``, no URL, no dump of the input).  A
ScenarioError is also a ``pydantic.ValidationError`` (``.errors()`` as pydantic's),
so code that caught pydantic's error still catches it.
"""

from __future__ import annotations

import difflib
import math

from pydantic_core import ValidationError as _PydanticValidationError


class _NoValue:
    def __repr__(self):
        return "NO_VALUE"


NO_VALUE = _NoValue()  # a problem without a value to show (a missing field)


def show_value(value, limit: int = 60) -> str:
    """A value as a problem line shows it: repr, floats as Python writes them, cut to
    ``limit`` characters."""
    if isinstance(value, float) and not math.isfinite(value):
        text = str(value)  # nan, inf, -inf
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def problem_line(field: str, value, reason: str) -> str:
    """``field: reason (got VALUE)``; without ``(got ...)`` for NO_VALUE."""
    line = f"{field}: {reason}"
    return line if value is NO_VALUE else f"{line} (got {show_value(value)})"


class ConfigError(ValueError):
    """A configuration value is invalid; names the field and the value.

    ``field``, ``value`` and ``reason`` are those of the (first) problem; ``problems``
    lists every ``(field, value, reason)`` and ``lines`` gives one
    ``field: reason (got VALUE)`` line per problem (what the command line prints).
    """

    def __init__(self, field: str, value, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        self.problems = [(field, value, reason)]
        super().__init__(f"{field} = {value!r}: {reason}")

    @classmethod
    def of(cls, problems) -> "ConfigError":
        """One error for several ``(field, value, reason)`` problems (one line each)."""
        problems = list(problems)
        err = cls(*problems[0])
        err.problems = problems
        if len(problems) > 1:
            err.args = ("\n".join(err.lines),)
        return err

    @property
    def lines(self) -> list[str]:
        return [problem_line(*p) for p in self.problems]

    def __reduce__(self):  # picklable (Dask workers send errors back)
        return _rebuild_config_error, (type(self), self.problems)


def _rebuild_config_error(cls, problems):
    return cls.of(problems)


_PHRASES = (  # pydantic's wording -> ours
    ("Input should be", "must be"),
    ("Extra inputs are not permitted", "unknown key"),
    ("Field required", "missing (required)"),
)


def _model_at(model, loc):
    """The pydantic model class at ``loc`` below ``model`` (None if not a model)."""
    import typing

    from pydantic import BaseModel

    for part in loc:
        fields = getattr(model, "model_fields", None)
        if not fields or part not in fields:
            return None
        ann = fields[part].annotation
        options = [
            a
            for a in (typing.get_args(ann) or (ann,))
            if isinstance(a, type) and issubclass(a, BaseModel)
        ]
        if not options:
            return None
        model = options[0]
    return model


def _problems(line_errors, model=None, prefix: str = ""):
    """``(field, value, reason)`` for each of pydantic's line errors."""
    out = []
    for e in line_errors:
        kind, loc, ctx = e["type"], tuple(e.get("loc", ())), e.get("ctx") or {}
        err = ctx.get("error")
        if isinstance(err, ConfigError):  # raised by our validators: names its field
            out.extend(err.problems)
            continue
        parts = ([prefix] if prefix else []) + [str(p) for p in loc]
        field = ".".join(parts) or (prefix or "scenario")
        value = e.get("input", NO_VALUE)
        if kind == "missing":
            reason, value = "missing (required)", NO_VALUE
        elif kind == "extra_forbidden":
            reason = "unknown key"
            parent = _model_at(model, loc[:-1]) if model is not None and loc else None
            if parent is not None:
                near = difflib.get_close_matches(str(loc[-1]), list(parent.model_fields), 1, 0.6)
                if near:
                    reason += f", did you mean {near[0]}?"
        elif kind in ("value_error", "assertion_error"):
            reason = str(err) if err is not None else e.get("msg", kind)
        else:
            reason = e.get("msg", kind)
        for theirs, ours in _PHRASES:
            reason = reason.replace(theirs, ours)
        out.append((field, value, reason))
    return out


class ScenarioError(ConfigError, _PydanticValidationError):
    """A scenario or one of its sections did not validate: one line per problem.

    Made from pydantic's ValidationError by :meth:`from_validation_error`; it is both a
    :class:`ConfigError` and a ``pydantic.ValidationError``.
    """

    def __init__(self, *args, **kwargs):  # pydantic-core's constructor has made it
        pass

    @classmethod
    def from_validation_error(
        cls, exc: _PydanticValidationError, model=None, prefix: str = ""
    ) -> "ScenarioError":
        """``model``: the pydantic model that was validated (for 'did you mean');
        ``prefix``: the section its fields are in (``grains`` for GrainSpec)."""
        keep = ("type", "loc", "input", "ctx")
        raw = [{k: e[k] for k in keep if k in e} for e in exc.errors(include_url=False)]
        return cls._made(exc.title, raw, model, prefix)

    @classmethod
    def _made(cls, title, raw, model, prefix):
        err = cls.from_exception_data(title, raw)
        err.problems = _problems(err.errors(include_url=False), model, prefix)
        err.field, err.value, err.reason = err.problems[0]
        err._made_from = (title, raw, model, prefix)
        return err

    def __str__(self):
        return "\n".join(self.lines)

    def __repr__(self):
        return f"ScenarioError({self.lines!r})"

    def __reduce__(self):
        title, raw, model, prefix = self._made_from
        return _rebuild_scenario_error, (title, raw, model, prefix)


def _rebuild_scenario_error(title, raw, model, prefix):
    return ScenarioError._made(title, raw, model, prefix)


class SimulationBlowUp(RuntimeError):
    """The run became unphysical (non-finite values or a runaway overlap).

    ``step``: for a runaway overlap, the step whose forces saw the largest overlap since
    the last check (the run stops at the check after it); otherwise the step of the
    check."""

    def __init__(self, step: int, particle: int, reason: str):
        self.step = step
        self.particle = particle
        self.reason = reason
        super().__init__(f"simulation blew up at step {step}, particle id {particle}: {reason}")

    def __reduce__(self):
        return type(self), (self.step, self.particle, self.reason)


class NotSettled(RuntimeError):
    """A bed (or a bed around the intruder) did not meet its settle criterion in time."""

    def __reduce__(self):
        return type(self), self.args


class CapacityError(RuntimeError):
    """A fixed-capacity buffer is too small."""


class CorruptFile(ValueError):
    """A file graindrag wrote (cached bed, checkpoint) is damaged: names it and why."""

    def __init__(self, path, reason: str):
        self.path = path
        self.reason = reason
        super().__init__(f"{path}: {reason}")

    def __reduce__(self):
        return type(self), (self.path, self.reason)


class MissingExtra(ImportError):
    """An optional part of graindrag was asked for without the extra that provides it
    (graindrag.extras): one line naming the extra, the install command and the modules."""
