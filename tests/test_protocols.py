import numpy as np
import pytest

from tissuesim import protocols
from tissuesim.errors import DataFileError, ProtocolError


def test_ramp_hold_has_its_corner_as_a_sample():
    h = protocols.ramp_hold(4e-3, 750e-3 / 60, 60.0, 1e-3)
    assert 0.32 in np.round(h.t, 12) and h.x.max() == pytest.approx(4e-3)
    assert h.t[-1] == pytest.approx(60.32)
    assert np.all(np.diff(h.t) > 0.9e-6)


def test_step_starts_at_depth_and_cycles_return_to_zero():
    s = protocols.ideal_step(4e-3, 1.0, 1e-3)
    assert s.x[0] == 4e-3 and np.all(s.x == 4e-3)
    c = protocols.cycles(2e-3, 1e-3, 3, 1e-3)
    assert c.x[-1] == 0 and c.t[-1] == pytest.approx(12.0)
    assert np.sum(np.isclose(c.x, 2e-3)) == 3


@pytest.mark.parametrize(
    "call",
    [
        lambda: protocols.ramp(-1e-3, 1e-3, 1e-3),
        lambda: protocols.ramp(1e-3, 0.0, 1e-3),
        lambda: protocols.ramp_hold(1e-3, 1e-3, float("nan"), 1e-3),
        lambda: protocols.ideal_step(1e-3, 1.0, 0.0),
        lambda: protocols.from_samples([0.0, 1.0, 1.0], [0, 1e-3, 2e-3]),
        lambda: protocols.from_samples([0.0, 1.0], [0, float("nan")]),
    ],
)
def test_bad_protocols_raise(call):
    with pytest.raises(ProtocolError):
        call()


def test_file_history_round_trip(tmp_path):
    p = tmp_path / "h.csv"
    p.write_text("time_s,depth_m\n0,0\n0.5,1e-3\n1.0,1e-3\n")
    h = protocols.from_file(p)
    assert np.array_equal(h.x, [0, 1e-3, 1e-3])
    p.write_text("time_s,depth\n0,0\n1,1\n")
    with pytest.raises(DataFileError, match="missing column 'depth_m'"):
        protocols.from_file(p)
