"""The particle state: a struct of arrays with checked shapes, and the box."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from graindrag.errors import ConfigError
from graindrag.materials import Material


def minimum_image(d, length_x_m: float, length_z_m: float):
    """Displacements ``d`` (k, 3) brought to their minimum image in the periodic x and z
    (a copy; the kernels have their own, ``kernels.contact.min_image``)."""
    d = np.array(d, np.float64)
    d[:, 0] -= length_x_m * np.round(d[:, 0] / length_x_m)
    d[:, 2] -= length_z_m * np.round(d[:, 2] / length_z_m)
    return d


class Box(BaseModel):
    """Periodic in x and z with these lengths; a floor at y = 0; open above (y up)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    length_x_m: float = Field(gt=0, allow_inf_nan=False)
    length_z_m: float = Field(gt=0, allow_inf_nan=False)
    floor: bool = True

    def minimum_image(self, d):
        """``d`` (k, 3) to its minimum image in this box (a copy)."""
        return minimum_image(d, self.length_x_m, self.length_z_m)


def _as(arr, shape, dtype, name):
    a = np.array(arr, dtype=dtype, copy=True)
    if a.shape != shape:
        raise ConfigError(name, f"array of shape {a.shape}", f"expected shape {shape}")
    return a


@dataclass
class ContactHistory:
    """The tangential springs of a packing, by particle id (thesis Eqn 3.3's xi).

    ``pair_ids[p] = (a, b)`` with ``pair_xi_m[p]`` the accumulated tangential
    displacement of a relative to b at their contact (m; the pair (b, a) has
    ``-pair_xi_m[p]``); ``floor_ids[q]`` with ``floor_xi_m[q]`` that of a grain on the
    floor.  Only non-zero springs are listed.  A settled bed carries its frictional
    support in them: a bed rebuilt without them resettles from zeroed springs.

    A law that keeps a 4th float per contact (``hertz_mindlin``'s ``mindlin_rescale``
    kinds: the contact radius of the last update, m) has it as a 4th column of both
    arrays; it is the pair's, not negated for (b, a).  ``with_width`` pads (zeros: as a
    contact that starts) or drops it for an engine of the other width.
    """

    pair_ids: np.ndarray
    pair_xi_m: np.ndarray
    floor_ids: np.ndarray
    floor_xi_m: np.ndarray

    def __post_init__(self):
        p = len(np.asarray(self.pair_ids).reshape(-1, 2))
        q = len(np.asarray(self.floor_ids).reshape(-1))
        self.pair_ids = _as(
            np.asarray(self.pair_ids).reshape(-1, 2), (p, 2), np.int64, "history.pair_ids"
        )
        w = np.shape(self.pair_xi_m)[1] if np.ndim(self.pair_xi_m) == 2 else 3
        w = w if w in (3, 4) else 3
        self.pair_xi_m = _as(self.pair_xi_m, (p, w), np.float64, "history.pair_xi_m")
        self.floor_ids = _as(
            np.asarray(self.floor_ids).reshape(-1), (q,), np.int64, "history.floor_ids"
        )
        self.floor_xi_m = _as(self.floor_xi_m, (q, w), np.float64, "history.floor_xi_m")

    @property
    def width(self) -> int:
        """Floats per contact: 3, or 4 with the contact radius of the last update."""
        return self.pair_xi_m.shape[1]

    def with_width(self, width: int) -> "ContactHistory":
        """This history with ``width`` columns (itself if it has them): a 4th column of
        zeros added, or dropped."""
        if width == self.width:
            return self

        def fit(a):
            out = np.zeros((a.shape[0], width))
            k = min(width, a.shape[1])
            out[:, :k] = a[:, :k]
            return out

        return ContactHistory(
            self.pair_ids, fit(self.pair_xi_m), self.floor_ids, fit(self.floor_xi_m)
        )

    @classmethod
    def empty(cls) -> "ContactHistory":
        return cls(
            np.zeros((0, 2), np.int64), np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros((0, 3))
        )

    def renumbered(self, new_id_of_old: np.ndarray) -> "ContactHistory":
        """The springs after a renumbering (``new_id_of_old[i] < 0``: particle removed,
        its springs dropped)."""
        new = np.asarray(new_id_of_old, np.int64)
        a, b = new[self.pair_ids[:, 0]], new[self.pair_ids[:, 1]]
        keep = (a >= 0) & (b >= 0)
        f = new[self.floor_ids]
        return ContactHistory(
            np.stack([a[keep], b[keep]], axis=1),
            self.pair_xi_m[keep],
            f[f >= 0],
            self.floor_xi_m[f >= 0],
        )

    def pair_springs(self, a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
        """xi of a relative to b for each pair (a[p], b[p]) of ids below ``n`` (zero for a
        pair without a spring; -xi where the spring is stored as (b, a); a 4th column as
        it is)."""
        out = np.zeros((len(a), self.width))
        if not self.pair_ids.shape[0] or not len(a):
            return out
        key = self.pair_ids[:, 0] * n + self.pair_ids[:, 1]
        order = np.argsort(key)
        ks = key[order]
        for sign, k in ((1.0, a * n + b), (-1.0, b * n + a)):
            at = np.minimum(np.searchsorted(ks, k), ks.size - 1)
            hit = ks[at] == k
            out[hit] = self.pair_xi_m[order[at[hit]]]
            out[hit, :3] *= sign
        return out

    def arrays(self) -> dict:
        return dict(
            pair_ids=self.pair_ids,
            pair_xi_m=self.pair_xi_m,
            floor_ids=self.floor_ids,
            floor_xi_m=self.floor_xi_m,
        )


@dataclass
class State:
    """Positions, velocities and properties of N spheres (SI units, y up).

    ``driven`` marks bodies whose motion is prescribed (the intruder): forces
    never move them; their own mass still enters the contacts' effective mass,
    m_i m_j / (m_i + m_j), as for atoms moved by LAMMPS ``fix move``.  Moments of
    inertia are those of solid spheres, 2/5 m r^2.
    """

    position_m: np.ndarray
    velocity_m_per_s: np.ndarray
    omega_rad_per_s: np.ndarray
    radius_m: np.ndarray
    mass_kg: np.ndarray
    species: np.ndarray
    driven: np.ndarray = field(default=None)
    history: ContactHistory | None = field(default=None)

    def __post_init__(self):
        n = len(np.asarray(self.radius_m))
        self.position_m = _as(self.position_m, (n, 3), np.float64, "position_m")
        self.velocity_m_per_s = _as(self.velocity_m_per_s, (n, 3), np.float64, "velocity_m_per_s")
        self.omega_rad_per_s = _as(self.omega_rad_per_s, (n, 3), np.float64, "omega_rad_per_s")
        self.radius_m = _as(self.radius_m, (n,), np.float64, "radius_m")
        self.mass_kg = _as(self.mass_kg, (n,), np.float64, "mass_kg")
        self.species = _as(self.species, (n,), np.int64, "species")
        if self.driven is None:
            self.driven = np.zeros(n, dtype=bool)
        self.driven = _as(self.driven, (n,), bool, "driven")
        for name in ("position_m", "velocity_m_per_s", "omega_rad_per_s", "radius_m", "mass_kg"):
            a = getattr(self, name)
            if not np.all(np.isfinite(a)):
                i = int(np.argwhere(~np.isfinite(a))[0][0])
                raise ConfigError(f"{name}[{i}]", a[i].tolist(), "must be finite")
        for name in ("radius_m", "mass_kg"):
            a = getattr(self, name)
            if n and a.min() <= 0:
                i = int(np.argmin(a))
                raise ConfigError(f"{name}[{i}]", float(a[i]), "must be > 0")
        if n and self.species.min() < 0:
            i = int(np.argmin(self.species))
            raise ConfigError(f"species[{i}]", int(self.species[i]), "must be >= 0")
        if self.history is not None:
            h = self.history
            for name, ids in (("history.pair_ids", h.pair_ids), ("history.floor_ids", h.floor_ids)):
                if ids.size and (ids.min() < 0 or ids.max() >= n):
                    raise ConfigError(
                        name,
                        int(ids.max() if ids.max() >= n else ids.min()),
                        f"must be particle ids in [0, {n})",
                    )

    @property
    def n(self) -> int:
        return self.radius_m.shape[0]

    @property
    def inertia_kg_m2(self) -> np.ndarray:
        return 0.4 * self.mass_kg * self.radius_m**2

    def copy(self) -> "State":
        return State(
            self.position_m,
            self.velocity_m_per_s,
            self.omega_rad_per_s,
            self.radius_m,
            self.mass_kg,
            self.species,
            self.driven,
            None if self.history is None else ContactHistory(**self.history.arrays()),
        )

    @classmethod
    def spheres(
        cls,
        position_m,
        radius_m,
        materials: list[Material],
        species=0,
        velocity_m_per_s=None,
        omega_rad_per_s=None,
        driven=None,
    ) -> "State":
        """Spheres whose masses follow from their radii and their materials' densities."""
        position_m = np.asarray(position_m, dtype=np.float64)
        n = position_m.shape[0]
        radius_m = np.broadcast_to(np.asarray(radius_m, dtype=np.float64), (n,))
        species = np.broadcast_to(np.asarray(species, dtype=np.int64), (n,))
        if n and species.max() >= len(materials):
            raise ConfigError(
                "species", int(species.max()), f"only {len(materials)} material(s) given"
            )
        density = np.array([m.density_kg_per_m3 for m in materials])[species]
        mass = density * (4.0 / 3.0) * math.pi * radius_m**3
        zeros = np.zeros((n, 3))
        return cls(
            position_m,
            zeros if velocity_m_per_s is None else velocity_m_per_s,
            zeros if omega_rad_per_s is None else omega_rad_per_s,
            radius_m,
            mass,
            species,
            driven,
        )


def cubic_lattice(
    box: Box, radius_m: float, spacing_m: float, n_layers: int, y0_m: float | None = None
) -> np.ndarray:
    """Centres of a simple cubic lattice filling the box footprint, n_layers high.

    The lattice has ``floor(L / spacing)`` sites along x and z and starts at
    ``y0_m`` (default: one radius above the floor plus half the spare spacing).
    """
    nx = int(box.length_x_m // spacing_m)
    nz = int(box.length_z_m // spacing_m)
    if nx < 1 or nz < 1:
        raise ConfigError("spacing_m", spacing_m, "larger than the box")
    if y0_m is None:
        y0_m = radius_m + 0.5 * (spacing_m - 2 * radius_m)
    ix, iy, iz = np.meshgrid(np.arange(nx), np.arange(n_layers), np.arange(nz), indexing="ij")
    dx = box.length_x_m / nx
    dz = box.length_z_m / nz
    pos = np.stack(
        [(ix.ravel() + 0.5) * dx, y0_m + iy.ravel() * spacing_m, (iz.ravel() + 0.5) * dz], axis=1
    )
    return pos
