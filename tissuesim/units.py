"""Quantities with units at the edges (command line), converted to SI.

A bare number is refused on purpose: ``--depth 4`` could be metres or
millimetres, and a silent factor of 1000 is the worst kind of bug in a
palpation experiment.
"""

import math
import re

from tissuesim.errors import UnitError

# unit -> factor to SI, per physical dimension
_UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6},
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "min": 60.0, "h": 3600.0},
    "rate": {
        "m/s": 1.0,
        "mm/s": 1e-3,
        "cm/s": 1e-2,
        "mm/min": 1e-3 / 60.0,
        "m/min": 1.0 / 60.0,
        "um/s": 1e-6,
    },
    "force": {"N": 1.0, "mN": 1e-3, "kN": 1e3},
    "angle": {"rad": 1.0, "mrad": 1e-3, "deg": math.pi / 180.0},
    "area": {"m2": 1.0, "cm2": 1e-4, "mm2": 1e-6},
    "frequency": {"Hz": 1.0, "kHz": 1e3},
    # model parameters (lumped)
    "stiffness": {"N/m": 1.0, "N/mm": 1e3, "mN/mm": 1.0},
    "damping": {"Ns/m": 1.0, "N*s/m": 1.0, "Ns/mm": 1e3, "N*s/mm": 1e3},
    # no "1/m" spelling: a unit starting with a digit would run into the number
    # ("2.51/m": 2.5 per metre or 2.51?)
    "inverse_length": {"/m": 1.0, "/mm": 1e3},
    # fractions and exponents: a bare number is unambiguous here, and the only spelling
    "dimensionless": {"": 1.0},
}

_SI_NAME = {
    "length": "m",
    "angle": "rad",
    "time": "s",
    "rate": "m/s",
    "force": "N",
    "area": "m2",
    "frequency": "Hz",
    "stiffness": "N/m",
    "damping": "Ns/m",
    "inverse_length": "1/m",
    "dimensionless": "",
}

_PARAMETER_DIMENSIONS = (
    (r"kappa[0-9]*", "inverse_length"),  # exponents of the exponential springs
    (r"k[0-9]*|c", "stiffness"),  # springs; c: a spring-pot's, at the reference time 1 s
    (r"b[0-9]*", "damping"),
    (r"delta", "length"),  # engagement depth
    (r"A", "force"),  # QLV's elastic force scale
    (r"B", "inverse_length"),  # QLV's elastic exponent
    (r"tau[0-9]*", "time"),  # relaxation times (Prony terms, Fung's spectrum bounds)
    (r"g[0-9]+|alpha|C", "dimensionless"),  # Prony fractions, spring-pot order, Fung's C
)
"""Model-parameter name -> dimension: the one table (the CLI, the library and the fit
read their units from it)."""


def parameter_dimension(name: str) -> str:
    """Dimension of a model parameter from its name (:data:`_PARAMETER_DIMENSIONS`)."""
    for pattern, dimension in _PARAMETER_DIMENSIONS:
        if re.fullmatch(pattern, name):
            return dimension
    raise UnitError(f"parameter {name!r}: unknown quantity")


_PATTERN = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z/0-9*]*)\s*$")


def parse_quantity(text: str, dimension: str, name: str = "quantity") -> float:
    """Parse ``"4mm"``, ``"100mm/min"``, ``"1ms"`` ... into SI.

    Args:
        text: number immediately followed by a unit, e.g. ``"0.5N"``.
        dimension: a key of ``_UNITS`` (``length, time, rate, force, area, ...``;
            ``dimensionless`` takes a bare number).
        name: what the quantity is, used in the error message.

    Returns:
        The value in SI units ([m], [s], [m/s], [N], [m^2], [Hz]).

    Raises:
        UnitError: no unit, an unknown unit, or a unit of another dimension.
    """
    units = _UNITS[dimension]
    match = _PATTERN.match(text)
    if match is None:
        raise UnitError(f"{name}: cannot read {text!r} as a number with a unit")
    number, unit = match.groups()
    if not unit and "" not in units:
        raise UnitError(
            f"{name}: {text!r} has no unit; write e.g. {text}{next(iter(units))} "
            f"(accepted: {', '.join(units)})"
        )
    if unit not in units:
        kind = dimension.replace("_", " ")
        article = "an" if kind[0] in "aeiou" else "a"
        raise UnitError(
            f"{name}: unit {unit!r} is not {article} {kind} unit "
            f"(accepted: {', '.join(u or 'a bare number' for u in units)})"
        )
    value = float(number) * units[unit]
    if not math.isfinite(value):
        raise UnitError(f"{name}: {text!r} is not finite")
    return value


def si_unit(dimension: str) -> str:
    """The SI unit name used in files and JSON for ``dimension``."""
    return _SI_NAME[dimension]


def parameter_unit(name: str, per_area: bool = False) -> str:
    """SI unit of a model parameter for people to read, e.g. ``N/m``, ``Ns/m``, ``1/m``;
    ``per_area``: of its specific value (Eq. 4.10), e.g. ``N/m/m^2`` (as 'tissuesim
    tissues' writes it)."""
    unit = si_unit(parameter_dimension(name))
    return unit + "/m^2" if per_area else unit
