"""Numba kernels: functions of arrays and scalars only, writing into preallocated outputs.

No classes, no configuration objects, no I/O.  ``contact`` holds the contact law
(one scalar function shared by every backend), ``neighbors`` the cell and Verlet
lists, ``forces`` the pair, floor and gravity passes, ``integrate`` the time
integrators.
"""
