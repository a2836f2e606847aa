"""Sleeping grains: work only where the grains move (issue 38).

A free grain whose speed |v|, spin |omega| and net force |f| (contacts, floor and
gravity) all stay below the thresholds for ``steps`` consecutive steps goes to sleep, at
the next step that is a multiple of ``every_steps``: its velocity and spin are set to
0 and it is no longer integrated.  The pair forces between two sleeping grains are
frozen at their elastic values of that moment (v = omega = 0: the spring terms, with the
tangential springs as they are, unchanged while both sleep) and kept as one sum per
grain; the pair loop no longer visits those pairs, nor the rows of grains whose partners
all sleep.  A pair with an awake grain (or a body) is computed as without sleep, and its
force enters the sleeping grain's net force every step.

A sleeping grain wakes at once (in the same step, before its second half kick) when

* its net force (frozen part + awake part + gravity + floor) exceeds the wake
  threshold (at least the sleep threshold),
* an awake grain touches it anew (a touching pair that has no tangential history yet),
* a body (an intruder, a driven or large particle) touches it, or
* anything drives every grain: while the floor vibrates or the gas blows nothing sleeps.

The step order (``Simulation.step``) with sleep: kick + drift (awake grains) -> motions ->
neighbours -> forces (frozen sums + live pairs) -> gas, loads -> wakes -> kick (awake
grains) -> calm counts, and every ``every_steps`` steps the calm grains fall asleep.

Bodies never sleep; the CPU engine with velocity Verlet only (the CUDA engine, AB4 and
the LAMMPS backend refuse it in one line).  Zero thresholds: nothing ever sleeps (every
comparison is strict) and the run equals one without sleep to round-off
(``tests/test_sleeping_grains.py``).  The error at the chosen thresholds is measured,
not assumed: ``scripts/sleep_comparison.py`` and ``docs/guide/sleep.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from graindrag.errors import ConfigError


@dataclass(frozen=True)
class SleepThresholds:
    """When a grain goes to sleep and wakes (SI; see the module docstring).

    speed_m_per_s : a grain sleeps only while |v| < this
    spin_rad_per_s : ... and |omega| < this
    force_weight_fraction : ... and |f| < this x its weight m |g|
    steps : consecutive calm steps before it may sleep (>= 1)
    every_steps : grains fall asleep at steps that are multiples of this (>= 1): the
        frozen sums are brought up to date once for the whole batch
    wake_force_weight_fraction : a sleeping grain wakes when |f| > this x m |g| (None:
        ``force_weight_fraction``; at least it).  Above the sleep threshold it leaves a
        margin for the force changes that putting a neighbour to sleep makes (its
        dashpots lose its velocity: eta_n |v| per contact) and for the ringing of a
        bed an intruder pushes, which would otherwise wake the sleepers' neighbours and
        they theirs.
    """

    speed_m_per_s: float
    spin_rad_per_s: float
    force_weight_fraction: float
    steps: int = 200
    every_steps: int = 50
    wake_force_weight_fraction: float | None = None

    def __post_init__(self):
        if self.wake_force_weight_fraction is None:
            object.__setattr__(self, "wake_force_weight_fraction", self.force_weight_fraction)
        for name in (
            "speed_m_per_s",
            "spin_rad_per_s",
            "force_weight_fraction",
            "wake_force_weight_fraction",
        ):
            val = getattr(self, name)
            if (
                isinstance(val, bool)
                or not isinstance(val, (int, float))
                or not math.isfinite(val)
                or val < 0
            ):
                raise ConfigError(f"sleep.{name}", val, "must be a finite number >= 0")
        for name in ("steps", "every_steps"):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, int) or val < 1:
                raise ConfigError(f"sleep.{name}", val, "must be an integer >= 1")
        if self.wake_force_weight_fraction < self.force_weight_fraction:
            raise ConfigError(
                "sleep.wake_force_weight_fraction",
                self.wake_force_weight_fraction,
                "must be at least "
                f"force_weight_fraction ({self.force_weight_fraction:g}): a "
                "grain put to sleep would wake at once",
            )

    def as_array(self):
        """The thresholds as a checkpoint keeps them."""
        import numpy as np

        return np.array(
            [
                self.speed_m_per_s,
                self.spin_rad_per_s,
                self.force_weight_fraction,
                self.steps,
                self.every_steps,
                self.wake_force_weight_fraction,
            ],
            np.float64,
        )

    @classmethod
    def from_array(cls, a) -> "SleepThresholds":
        return cls(
            float(a[0]),
            float(a[1]),
            float(a[2]),
            int(a[3]),
            int(a[4]),
            float(a[5]) if len(a) > 5 else None,
        )

    @classmethod
    def scaled(
        cls,
        grain_diameter_m: float,
        gravity_m_per_s2: float,
        speed_fraction: float,
        spin_fraction: float,
        force_fraction: float,
        steps: int,
        every_steps: int,
        wake_force_fraction: float | None = None,
    ):
        """Thresholds in the grain's units: speed in sqrt(g d), spin in sqrt(g / d), force
        in the grain's weight (the scenario's ``numerics.sleep_*``)."""
        g, d = float(gravity_m_per_s2), float(grain_diameter_m)
        return cls(
            speed_fraction * math.sqrt(g * d),
            spin_fraction * math.sqrt(g / d),
            float(force_fraction),
            int(steps),
            int(every_steps),
            None if wake_force_fraction is None else float(wake_force_fraction),
        )
