"""Work in a loop as operations on triggers (HOOMD-blue's ``Simulation.operations`` with
its ``Trigger``s, ASE's ``dyn.attach(fn, interval=n)``).

A :class:`Loop` steps a simulation from stop to stop: the next stop is the first step at
which one of its operations' triggers fires (or ``until``, or ``max_stretch`` steps on).
At a stop every operation whose trigger fires there acts, in the order attached:
a recorder, a checkpoint, a snapshot, a steady-state stop, a progress bar. An operation
is any callable of one argument, the loop's ``context`` (``graindrag.experiment`` passes
its :class:`~graindrag.experiment.Experiment`: ``sim``, ``recorder``, ``step``,
``stop(reason)``). An operation attached with ``before=True`` (an updater: the intruder
growing in stages) acts at the start of each stretch instead, before the steps, and so
also at the step a loop starts (or resumes) from.

Steps count from the loop's ``origin`` (a drag run's motion: from the step the bed was
settled). Stepping is split at the stops only; ``Simulation.run(a)`` then ``run(b)`` is
``run(a + b)`` bit for bit, so where the stops fall changes nothing but where the
operations act.

    >>> from graindrag.operations import Periodic
    >>> Periodic(100).next_step(250), Periodic(100, phase=30)(130)
    (300, True)
"""

from __future__ import annotations

import bisect
import time
from dataclasses import dataclass, field
from typing import Any, Callable


class Trigger:
    """When an operation acts. ``trigger(step)``: whether it fires at this stop;
    ``next_step(step)``: the first step after ``step`` at which it fires (a stop the
    loop makes for it), or None: it makes no stops of its own and fires at stops the
    other operations make (:class:`After`, :class:`WallClock`)."""

    def __call__(self, step: int) -> bool:
        raise NotImplementedError

    def next_step(self, step: int) -> int | None:
        return None


class Periodic(Trigger):
    """Every ``period`` steps from ``phase`` on: at phase, phase + period, ..."""

    def __init__(self, period: int, phase: int = 0):
        if int(period) != period or period < 1:
            raise ValueError(f"period = {period!r}: must be a whole number of steps >= 1")
        self.period, self.phase = int(period), int(phase)

    def __call__(self, step: int) -> bool:
        return step >= self.phase and (step - self.phase) % self.period == 0

    def next_step(self, step: int) -> int:
        if step < self.phase:
            return self.phase
        return step + self.period - (step - self.phase) % self.period

    def __repr__(self):
        return f"Periodic({self.period}, phase={self.phase})"


class On(Trigger):
    """At the given steps (the samples of a run, whose spacing changes along a ramp)."""

    def __init__(self, steps):
        self.steps = sorted({int(s) for s in steps})
        self._set = set(self.steps)

    def __call__(self, step: int) -> bool:
        return step in self._set

    def next_step(self, step: int) -> int | None:
        i = bisect.bisect_right(self.steps, step)
        return self.steps[i] if i < len(self.steps) else None

    def __repr__(self):
        return f"On({len(self.steps)} steps)"


class After(Trigger):
    """At every stop after ``step`` (HOOMD-blue's ``After``); makes no stops itself."""

    def __init__(self, step: int):
        self.step = int(step)

    def __call__(self, step: int) -> bool:
        return step > self.step


class WallClock(Trigger):
    """At the first stop more than ``every_s`` seconds of wall time after it last fired
    (or was made); makes no stops itself. It restarts its clock when it fires: call it
    only where its operation then acts (a loop does)."""

    def __init__(self, every_s: float):
        self.every_s = float(every_s)
        self.last = time.perf_counter()

    def __call__(self, step: int) -> bool:
        now = time.perf_counter()
        if now - self.last > self.every_s:
            self.last = now
            return True
        return False


@dataclass
class Operation:
    """``act(context)`` where ``trigger`` fires (``before``: at the start of a stretch)."""

    act: Callable[[Any], None]
    trigger: Trigger
    name: str = ""
    before: bool = False


def as_operation(
    act,
    trigger: Trigger | None = None,
    interval: int | None = None,
    name: str | None = None,
    before: bool = False,
) -> Operation:
    """An Operation of a callable and a trigger, or ``interval`` steps (``Periodic``)."""
    if isinstance(act, Operation):
        return act
    if not callable(act):
        raise TypeError(f"operation {act!r}: must be callable (it is called with the run)")
    if (trigger is None) == (interval is None):
        raise ValueError("give an operation either a trigger or an interval (steps)")
    trigger = Periodic(interval) if trigger is None else trigger
    return Operation(act, trigger, name or getattr(act, "__name__", type(act).__name__), before)


@dataclass
class Loop:
    """Steps ``sim`` from stop to stop, acting the operations due at each (see the
    module docstring). ``stop(reason)`` from an operation ends the loop after the other
    operations of that stop have acted."""

    sim: Any
    context: Any = None
    origin: int = 0
    max_stretch: int | None = None
    operations: list = field(default_factory=list)
    stopped: str | None = None

    @property
    def step(self) -> int:
        """Steps since the origin."""
        return self.sim.step_count - self.origin

    def attach(
        self,
        act,
        trigger: Trigger | None = None,
        interval: int | None = None,
        name: str | None = None,
        before: bool = False,
    ) -> Operation:
        """Add an operation (ASE's ``attach``): ``act(context)`` where ``trigger`` fires,
        or every ``interval`` steps."""
        op = as_operation(act, trigger, interval, name, before)
        self.operations.append(op)
        return op

    def stop(self, reason: str = "stopped") -> None:
        self.stopped = reason

    def _act(self, before: bool, step: int) -> None:
        context = self if self.context is None else self.context
        for op in self.operations:
            if op.before == before and op.trigger(step):
                op.act(context)

    def _next_stop(self, step: int, until: int | None) -> int:
        candidates = [
            t for t in (op.trigger.next_step(step) for op in self.operations) if t is not None
        ]
        if until is not None:
            candidates.append(until)
        if self.max_stretch is not None:
            candidates.append(step + self.max_stretch)
        if not candidates:
            raise RuntimeError(
                "the loop has no stop ahead: give it `until`, `max_stretch` "
                "or an operation whose trigger makes stops"
            )
        return max(min(candidates), step + 1)

    def run(self, until: int | None = None) -> str | None:
        """Step to ``until`` (steps since the origin; None: until an operation stops the
        loop); returns the reason it was stopped, or None."""
        self.stopped = None
        step = self.step
        if until is not None and step >= until:
            return None
        self._act(True, step)
        while True:
            target = self._next_stop(step, until)
            self.sim.run(target - step)
            step = target
            self._act(False, step)
            if self.stopped is not None or (until is not None and step >= until):
                return self.stopped
            self._act(True, step)
