"""graindrag: discrete element simulations of granular drag.

The engine: soft spheres with a linear spring-dashpot normal force, a tangential
spring and dashpot capped by Coulomb friction (thesis Eqns 3.1-3.3), torques and
rotation, gravity, a box periodic in x and z with a floor at y = 0, and velocity
Verlet or fourth-order Adams-Bashforth time integration.
"""

from graindrag._numba_cache import configure as _configure_numba_cache

_configure_numba_cache()  # before any kernel is compiled or loaded

from graindrag.errors import ConfigError, CorruptFile, SimulationBlowUp  # noqa: E402
from graindrag.materials import (
    ContactTable,
    Material,  # noqa: E402
    clamped_restitution,
    contact_time,
    damping_ratio,
    thesis_grain,
)
from graindrag.simulation import Simulation  # noqa: E402
from graindrag.state import Box, State, cubic_lattice  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "Box",
    "ConfigError",
    "ContactTable",
    "CorruptFile",
    "Material",
    "Simulation",
    "SimulationBlowUp",
    "State",
    "clamped_restitution",
    "contact_time",
    "cubic_lattice",
    "damping_ratio",
    "thesis_grain",
    "__version__",
]
