"""Lumped viscoelastic tissue models (thesis section 1.3.1 and 4.3.1).

Each model is a frozen, validated parameter type (SI) that maps onto one
vectorised engine, :class:`Elements`, stepping many elements at once.
"""

from tissuesim.errors import ParameterError
from tissuesim.rheology.base import LinearModel, ModelParams, Prony
from tissuesim.rheology.elements import Elements
from tissuesim.rheology.fractional import FractionalWiechert, NonlinearFractionalWiechert
from tissuesim.rheology.generalized_maxwell import GeneralizedMaxwell
from tissuesim.rheology.kelvin import Kelvin
from tissuesim.rheology.kelvin_voigt import KelvinVoigt
from tissuesim.rheology.maxwell import Maxwell
from tissuesim.rheology.maxwell_kelvin import MaxwellKelvin
from tissuesim.rheology.network import Network
from tissuesim.rheology.nonlinear_wiechert import NonlinearWiechert
from tissuesim.rheology.nonlinear_wiechert_n import NonlinearWiechertN
from tissuesim.rheology.qlv import QuasiLinearViscoelastic
from tissuesim.rheology.qlv_fractional import FractionalQLV
from tissuesim.rheology.qlv_fung import FungQLV
from tissuesim.rheology.qlv_spectrum import SpectrumQLV
from tissuesim.rheology.two_phase import TwoPhaseWiechert
from tissuesim.rheology.wiechert import Wiechert
from tissuesim.rheology.wiechert_spectrum import SpectrumWiechert

MODELS: dict[str, type[ModelParams]] = {
    cls.name: cls
    for cls in (
        KelvinVoigt,
        Maxwell,
        Kelvin,
        MaxwellKelvin,
        Wiechert,
        GeneralizedMaxwell,
        TwoPhaseWiechert,
        NonlinearWiechert,
        QuasiLinearViscoelastic,
        NonlinearWiechertN,
        FractionalWiechert,
        NonlinearFractionalWiechert,
        FungQLV,
        FractionalQLV,
        SpectrumQLV,
        SpectrumWiechert,
    )
}


def model_class(name: str) -> type[ModelParams]:
    """The parameter type registered under ``name``."""
    try:
        return MODELS[name]
    except KeyError:
        raise ParameterError(
            "model", f"unknown model {name!r} (known: {', '.join(MODELS)})"
        ) from None


__all__ = [
    "MODELS",
    "Elements",
    "FractionalQLV",
    "FractionalWiechert",
    "FungQLV",
    "GeneralizedMaxwell",
    "Kelvin",
    "KelvinVoigt",
    "LinearModel",
    "Maxwell",
    "MaxwellKelvin",
    "ModelParams",
    "Network",
    "NonlinearFractionalWiechert",
    "NonlinearWiechert",
    "NonlinearWiechertN",
    "Prony",
    "QuasiLinearViscoelastic",
    "SpectrumQLV",
    "SpectrumWiechert",
    "TwoPhaseWiechert",
    "Wiechert",
    "model_class",
]
