"""Numba kernels: functions of arrays and scalars only, writing into preallocated outputs.

No classes, no configuration objects, no I/O.  ``contact`` holds the contact law
(one scalar function shared by every backend), ``neighbours`` the cell and Verlet
lists, ``forces`` the pair, floor and gravity passes, ``integrate`` the time
integrators, ``cuda`` the same step as CUDA kernels.
"""

# The engine's physics version: change it with any change of the contact law, the
# damping rule or an integrator that changes trajectories.  It is part of every cached
# bed's digest (``Scenario.bed_digest``), so a bed poured by other physics is never
# reused.
PHYSICS_VERSION = "2026-12-16"
