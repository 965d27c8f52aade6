"""Teleoperation architectures, one per module: direct, model-mediated, passive (TDPA).

:data:`ARCHITECTURES` maps the command-line names to their classes;
:func:`make` builds one for a tissue model (the model-mediated architecture
renders it; the others ignore it).
"""

from tissuesim.errors import ParameterError
from tissuesim.rheology import ModelParams
from tissuesim.teleop.architectures.base import Architecture, MasterPacket, SlavePacket
from tissuesim.teleop.architectures.direct import Direct
from tissuesim.teleop.architectures.model_mediated import ModelMediated
from tissuesim.teleop.architectures.passive import Passive

ARCHITECTURES: dict[str, type[Architecture]] = {
    cls.name: cls for cls in (Direct, ModelMediated, Passive)
}


def make(name: str, model: ModelParams | None = None, **options) -> Architecture:
    """The architecture ``name``; ``model`` (lumped, SI) is the model-mediated one's
    local model, ``options`` its keyword options."""
    if name not in ARCHITECTURES:
        raise ParameterError(
            "architecture", f"unknown architecture {name!r} (known: {', '.join(ARCHITECTURES)})"
        )
    if name == ModelMediated.name:
        if model is None:
            raise ParameterError("model", "model-mediated feedback needs the tissue's model")
        return ModelMediated(model, **options)
    return ARCHITECTURES[name]()


__all__ = [
    "ARCHITECTURES",
    "Architecture",
    "Direct",
    "MasterPacket",
    "ModelMediated",
    "Passive",
    "SlavePacket",
    "make",
]
