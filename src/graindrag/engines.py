"""The engine protocol: what a device's engine provides to the Simulation that holds it.

A :class:`graindrag.simulation.Simulation` holds one engine (HOOMD-blue's device object,
ASE's calculator): ``cpu.engine.CpuEngine`` or ``cuda.engine.CudaEngine``, picked by
``device``.  The Simulation owns the step order and asks the engine for each part of the
step; the engine owns the particles (in its own index order; ``ids[k]`` the particle id
at index k) and their neighbour list.  Both engines implement :class:`Engine`
(tests/contact/test_contact_tier.py checks that they do); a feature only one has (the CPU
engine's sleeping grains and re-sorting) stays off the protocol and is asked for where it
is used.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Engine(Protocol):
    """The particles of a Simulation on one device, and the parts of its step."""

    device: str  # "cpu" or "cuda"
    precision: str  # "double" or "single"
    integrator: object  # the integrator's state (``name``: "verlet" or "ab4")

    @property
    def n_builds(self) -> int:
        """Neighbour-list builds so far."""
        ...

    # -------------------------------------------------- the step's parts
    def neighbours_due(self) -> bool:
        """Whether a particle has moved half the skin since the last build."""
        ...

    def rebuild(self) -> None:
        """Rebuild the neighbour list (and re-sort, where the engine does)."""
        ...

    def compute_forces(self, update: bool, step: int) -> None:
        """Contact, wall and gravity forces of the present positions; ``update``: advance
        the tangential springs."""
        ...

    def add_gas_forces(self, gas, grid, u_m_per_s) -> None:
        """Add the gas flow's force on every free grain."""
        ...

    def add_forces(self, ids, forces) -> None:
        """Add forces (k, 3) to the bodies ``ids``."""
        ...

    def apply_holds(self, fresh: bool) -> None:
        """Set the held components of the held bodies' forces (``set_holds``) to 0, and
        keep what that took as each hold's force (``fresh``: of a new evaluation)."""
        ...

    def set_bodies(self, ids, pos, vel) -> None:
        """Driven bodies at their prescribed unwrapped positions and velocities."""
        ...

    def check(self, step: int, max_overlap_fraction: float) -> None:
        """Raise ``SimulationBlowUp`` on non-finite values or a runaway overlap."""
        ...

    # -------------------------------------------------- changes to the particles
    def stop_grains(self, skip_ids=()) -> None: ...

    def set_free(self, ids, inv_mass, inv_inertia) -> None: ...

    def set_velocity(self, ids, vel) -> None: ...

    def set_radius(self, particle_id: int, radius_m: float) -> None: ...

    def set_forces(self, f_by_id, tau_by_id) -> None: ...

    def set_holds(self, ids, mask, hold=None) -> None:
        """Bodies (by id) whose translation is held along the axes of ``mask`` (k, 3),
        with each hold's force of now (``hold``, default 0)."""
        ...

    def hold_forces(self) -> tuple:
        """The held bodies' ids and each hold's force (k, 3), N."""
        ...

    def seed_history(self, h) -> None:
        """Give the listed contacts the springs of a ``state.ContactHistory``."""
        ...

    # -------------------------------------------------- reading
    def index_of(self) -> np.ndarray:
        """Internal index of each particle id."""
        ...

    def host(self):
        """The arrays in index order (on the host)."""
        ...

    def pairs(self):
        """(rows, cols, hist): each listed pair once, in index order, with its spring."""
        ...

    def floor_force_by_index(self) -> np.ndarray: ...

    def particle(self, particle_id: int) -> dict: ...

    def count_moving_along(self, direction, speeds_m_per_s, exclude_id=None): ...

    def contacts_of(self, particle_id: int, touching) -> int: ...

    def contact_history(self): ...

    def contact_stats(self) -> dict: ...

    # -------------------------------------------------- checkpoints
    def exact_state(self) -> dict:
        """Everything needed to continue bit for bit (copies)."""
        ...

    def has_exact(self, saved) -> bool: ...

    def restore_exact(self, saved: dict) -> None: ...


__all__ = ["Engine"]
