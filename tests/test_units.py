import pint
import pytest

from tissuesim.errors import UnitError
from tissuesim.units import _UNITS, parameter_dimension, parse_quantity, si_unit

UREG = pint.UnitRegistry()

# where pint spells a unit of the table differently
PINT_SPELLING = {
    "m2": "m**2",
    "cm2": "cm**2",
    "mm2": "mm**2",
    "Ns/m": "N*s/m",
    "Ns/mm": "N*s/mm",
    "/m": "1/m",
    "/mm": "1/mm",
}

TABLE = [(dim, unit) for dim, units in _UNITS.items() for unit in units]


@pytest.mark.parametrize(("dim", "unit"), TABLE, ids=[f"{d}:{u}" for d, u in TABLE])
def test_every_unit_converts_as_pint_says(dim, unit):
    """Each entry of the table against an independent unit library (its factor to SI, and
    that the unit has the dimension it is filed under: pint refuses a wrong one)."""
    si = UREG.Quantity(2.5, PINT_SPELLING.get(unit, unit)).to(
        PINT_SPELLING.get(si_unit(dim), si_unit(dim))
    )
    # the same product of two doubles, up to pint's own rounding (achieved <= 1 ulp)
    assert parse_quantity(f"2.5{unit}", dim) == pytest.approx(si.magnitude, rel=1e-15, abs=0)


def test_no_unit_starts_with_a_digit():
    """A unit that starts with a digit would run into the number ('2.51/m': 2.5 per metre,
    or 2.51?): the table has none, so '2.51/m' is 2.51 per metre and '2.5 1/m' an error."""
    assert not [u for units in _UNITS.values() for u in units if u[:1].isdigit()]
    assert parse_quantity("2.51/m", "inverse_length") == 2.51
    with pytest.raises(UnitError, match="not an inverse length unit"):
        parse_quantity("2.5 1/m", "inverse_length")


@pytest.mark.parametrize(
    ("text", "dim", "si"),
    [
        ("4mm", "length", 4e-3),
        ("-4mm", "length", -4e-3),
        ("100mm/min", "rate", 100e-3 / 60),
        ("60s", "time", 60.0),
        ("1ms", "time", 1e-3),
        ("0.5N", "force", 0.5),
        ("400mm2", "area", 400e-6),
        ("1.5e3 N/m", "stiffness", 1500.0),
        (" .5 mN ", "force", 5e-4),
        ("9987Ns/m", "damping", 9987.0),
        ("1522/m", "inverse_length", 1522.0),
        ("1.5/mm", "inverse_length", 1500.0),
    ],
)
def test_parse_quantity_to_si(text, dim, si):
    assert parse_quantity(text, dim) == pytest.approx(si, rel=1e-15, abs=0)


@pytest.mark.parametrize(
    ("text", "dim", "message"),
    [
        ("4", "length", "no unit"),
        ("4s", "length", "not a length unit"),
        ("4MM", "length", "not a length unit"),
        ("abc", "time", "cannot read"),
        ("4 m m", "length", "cannot read"),
        ("1e400mm", "length", "not finite"),
    ],
)
def test_parse_quantity_refuses(text, dim, message):
    with pytest.raises(UnitError, match=message):
        parse_quantity(text, dim, name="depth")


def test_errors_name_the_quantity_and_the_accepted_units():
    with pytest.raises(UnitError, match=r"^depth: '4' has no unit; write e\.g\. 4m \(accepted: m,"):
        parse_quantity("4", "length", name="depth")
    with pytest.raises(
        UnitError,
        match=r"^quantity: unit 's' is not a length unit "
        r"\(accepted: m, cm, mm, um\)$",
    ):
        parse_quantity("4s", "length")


@pytest.mark.parametrize(
    ("name", "dim"),
    [
        ("kappa2", "inverse_length"),
        ("kappa", "inverse_length"),
        ("k0", "stiffness"),
        ("k", "stiffness"),
        ("b1", "damping"),
        ("delta", "length"),
        ("A", "force"),
        ("B", "inverse_length"),
        ("g2", "dimensionless"),
        ("tau3", "time"),
        ("c", "stiffness"),
        ("alpha", "dimensionless"),
        ("C", "dimensionless"),
    ],
)
def test_parameter_dimension(name, dim):
    assert parameter_dimension(name) == dim


@pytest.mark.parametrize("name", ["kappa_1", "kb", "x0", "deltas", "K0", "g0x", "alphas"])
def test_unknown_parameter_names_are_refused(name):
    with pytest.raises(UnitError, match="unknown quantity"):
        parameter_dimension(name)


def test_a_dimensionless_parameter_takes_a_bare_number_and_only_that():
    """Fractions and exponents have no unit to confuse: '0.3' is 0.3; '0.3N' is refused."""
    assert parse_quantity("0.3", "dimensionless") == 0.3
    with pytest.raises(UnitError, match=r"not a dimensionless unit \(accepted: a bare number\)"):
        parse_quantity("0.3N", "dimensionless")
    with pytest.raises(UnitError, match="has no unit"):
        parse_quantity("0.3", "stiffness")


def test_every_registered_model_parameter_has_a_unit():
    """Every fitted parameter name of every model has a dimension (simulate --param and
    fit's unit column read it from the one table)."""
    from tissuesim.rheology import MODELS

    for cls in MODELS.values():
        for name in cls.parameter_names():
            assert si_unit(parameter_dimension(name)) is not None, (cls.name, name)
