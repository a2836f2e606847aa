"""A vibrated floor (the thesis's future work: a fluidised bed by vibration).

The floor stays the plane the contact tier knows (``kernels.contact.make_floor_contact``)
but moves: :class:`FloorVibration` gives its height and velocity at any time, with the
convention of LAMMPS ``fix wall/gran ... wiggle dim A period`` so that the two backends
run the same motion:

    floor displacement along ``axis``:  s(t) = A (1 - cos w t),  w = 2 pi f
    floor velocity:                      v(t) = A w sin w t
    floor acceleration:                  a(t) = A w^2 cos w t

with t counted from the start of the vibration.  Along ``y`` the floor rises from y = 0
to 2A and back (its mean height is A); along ``x`` or ``z`` the plane stays at y = 0 and
only its velocity, felt through the tangential law, moves.  The dimensionless peak
acceleration is Gamma = A w^2 / g: a grain resting on the floor leaves it when the floor
decelerates faster than gravity, a(t) = -g, i.e. at the first w t with
cos w t = -1 / Gamma (possible only for Gamma > 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graindrag.constants import STANDARD_GRAVITY_M_PER_S2
from graindrag.errors import ConfigError

AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class FloorVibration:
    """Sinusoidal floor motion (LAMMPS ``wiggle``): amplitude A (m), frequency f (Hz),
    along ``axis`` ("y": up and down; "x" or "z": shaken in its own plane), starting at
    ``start_time_s`` of the simulation clock (at rest before it)."""

    amplitude_m: float
    frequency_hz: float
    axis: str = "y"
    start_time_s: float = 0.0

    def __post_init__(self):
        for name in ("amplitude_m", "frequency_hz"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"floor.{name}", v, "must be a finite number >= 0")
        if self.axis not in AXES:
            raise ConfigError("floor.axis", self.axis, f"must be one of {sorted(AXES)}")
        if not math.isfinite(self.start_time_s):
            raise ConfigError("floor.start_time_s", self.start_time_s, "must be finite")

    @property
    def omega_rad_per_s(self) -> float:
        return 2 * math.pi * self.frequency_hz

    def gamma(self, g_m_per_s2: float = STANDARD_GRAVITY_M_PER_S2) -> float:
        """Peak acceleration over gravity, A w^2 / g."""
        return self.amplitude_m * self.omega_rad_per_s**2 / g_m_per_s2

    @property
    def top_m(self) -> float:
        """The highest the floor gets (2A for a vertical vibration, else 0)."""
        return 2 * self.amplitude_m if self.axis == "y" else 0.0

    def state(self, t_s: float) -> np.ndarray:
        """(y of the plane, vx, vy, vz) at time ``t_s`` of the simulation clock."""
        out = np.zeros(4)
        t = t_s - self.start_time_s
        if t <= 0 or self.amplitude_m == 0:
            return out
        w = self.omega_rad_per_s
        k = AXES[self.axis]
        if k == 1:
            out[0] = self.amplitude_m * (1 - math.cos(w * t))
        out[1 + k] = self.amplitude_m * w * math.sin(w * t)
        return out

    def lammps_keyword(self) -> str:
        """The ``wiggle`` keyword of LAMMPS ``fix wall/gran`` for this motion."""
        return f"wiggle {self.axis} {self.amplitude_m!r} {1.0 / self.frequency_hz!r}"
