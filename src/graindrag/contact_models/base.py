"""What every contact model shares."""

from __future__ import annotations

from graindrag.errors import ConfigError


class ContactModelBase:
    """``name`` and ``required`` (the Material fields the model reads) are set by each
    model; ``check_materials`` refuses a material without one, naming the field."""

    name: str = ""
    required: tuple[str, ...] = ()

    def check_materials(self, materials):
        for k, m in enumerate(materials):
            for name in self.required:
                if getattr(m, name) is None:
                    raise ConfigError(name, None, f"material {k} needs it for the {self.name} "
                                      "contact model")
