"""What every contact model shares."""

from __future__ import annotations

import numpy as np

from graindrag.errors import ConfigError


class ContactModelBase:
    """``name`` and ``required`` (the Material fields the model reads) are set by each
    model; ``check_materials`` refuses a material without one, naming the field."""

    name: str = ""
    required: tuple[str, ...] = ()
    # floats of tangential history per contact the law keeps (the engines' history
    # arrays have this many columns; ``kernels.contact.make_contact_law``)
    history_width: int = 3

    def check_materials(self, materials):
        for k, m in enumerate(materials):
            for name in self.required:
                if getattr(m, name) is None:
                    raise ConfigError(name, None, f"material {k} needs it for the {self.name} "
                                      "contact model")

    def tangential_overlap_coupling(self, p, delta, reff, xi, normal):
        """(kc, tdir) per contact for the stability analysis: how the tangential force
        changes with the overlap at the stored spring ``xi`` (rows, m), a separation d_n
        changing the force on i by kc d_n tdir (N/m, unit vectors in the tangent plane of
        ``normal``).  None for a model whose tangential stiffness does not depend on the
        overlap (this default)."""
        return np.zeros(np.shape(delta)), np.zeros((np.shape(delta)[0], 3))
