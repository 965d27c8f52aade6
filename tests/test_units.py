import pytest

from tissuesim.errors import UnitError
from tissuesim.units import parameter_dimension, parse_quantity


@pytest.mark.parametrize(
    ("text", "dim", "si"),
    [
        ("4mm", "length", 4e-3),
        ("100mm/min", "rate", 100e-3 / 60),
        ("60s", "time", 60.0),
        ("1ms", "time", 1e-3),
        ("0.5N", "force", 0.5),
        ("400mm2", "area", 400e-6),
        ("1.5e3 N/m", "stiffness", 1500.0),
        ("9987Ns/m", "damping", 9987.0),
        ("1522/m", "inverse_length", 1522.0),
        ("1.5/mm", "inverse_length", 1500.0),
    ],
)
def test_parse_quantity_to_si(text, dim, si):
    assert parse_quantity(text, dim) == pytest.approx(si, rel=1e-12)


@pytest.mark.parametrize(
    ("text", "dim", "message"),
    [
        ("4", "length", "no unit"),
        ("4s", "length", "not a length unit"),
        ("abc", "time", "cannot read"),
    ],
)
def test_parse_quantity_refuses(text, dim, message):
    with pytest.raises(UnitError, match=message):
        parse_quantity(text, dim)


def test_parameter_dimension():
    assert parameter_dimension("kappa2") == "inverse_length"
    assert parameter_dimension("k0") == "stiffness"
    assert parameter_dimension("b1") == "damping"
    assert parameter_dimension("delta") == "length"
