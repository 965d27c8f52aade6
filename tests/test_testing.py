"""tissuesim.testing: comparisons with measured curves, the assertion and the fixture.

Measured data: the Ecoflex 00-30 and 00-10 specimens of tests/data/ecoflex-specimens
(CC BY 4.0, Dawood et al. 2026; see its SOURCE.md).
"""

import numpy as np
import pytest

from tissuesim import fit, library, testing
from tissuesim.curves import Curve
from tissuesim.errors import DataFileError, LibraryError, ParameterError
from tissuesim.protocols import History
from tissuesim.simulate import simulate
from tissuesim.testing_plugin import measured_curve  # noqa: F401 - the fixture under test

FACE = 1963.5e-6  # [m^2] the specimens' 50 mm diameter face (SOURCE.md)


@pytest.fixture(scope="module")
def ef30():
    """The nonlinear Wiechert element fitted to Ecoflex 00-30 specimen A1 (one start)."""
    curve = testing.measured_curve("ecoflex-specimens/EF30_0T_A1")
    return fit.fit("nonlinear-wiechert", [fit.prepare(curve, name="EF30_0T_A1")], starts=1)


def test_the_fixture_reads_the_shipped_curves(measured_curve):  # noqa: F811
    names = testing.measured_curve_names()
    assert (
        "ecoflex-specimens/EF10_0T_A2" in names and "ecoflex-compression-ramp/EF30_0T_A1" in names
    )
    c = measured_curve("ecoflex-specimens/EF30_0T_A2.csv")
    # the file's last row: 22.8 s, 3.796580 mm, 28.35254 N (SOURCE.md: 2.5 Hz, to 3.8 mm)
    assert (c.t.size, c.t[-1], c.x[-1], c.f[-1]) == (58, 22.8, 3.79658 * 1e-3, 28.35254)
    with pytest.raises(DataFileError, match="unknown measured curve 'EF30'"):
        measured_curve("EF30")


def test_a_fit_compared_with_its_own_curve_gives_the_fits_errors(ef30):
    cmp = testing.compare_curve(ef30.model, testing.measured_curve("ecoflex-specimens/EF30_0T_A1"))
    # the same simulation as the fit's: equal to the last bit
    assert cmp.rmse_N == ef30.curves[0].rmse_N  # 0.0715 N, 0.254 % of peak
    assert cmp.max_fraction == ef30.curves[0].max_error_fraction_of_peak


def test_errors_equal_an_independent_simulation_and_numpy(ef30):
    c = testing.measured_curve("ecoflex-specimens/EF30_0T_A2")
    cmp = testing.compare_curve(ef30.model, c)
    # independent: the element simulated at 1 ms under the file's depths (not the 20 ms
    # sub-steps of fit.prepare), read at the samples; errors by numpy
    h = History.from_knots(c.t, c.x, 1e-3)
    f = np.interp(c.t, h.t, simulate(ef30.model, h).force)
    assert np.max(np.abs(f - cmp.simulated)) <= 1e-6 * cmp.peak_N  # achieved 9.3e-8 of peak
    r = cmp.simulated - c.f
    assert cmp.rmse_N == pytest.approx(np.sqrt(np.mean(r**2)), rel=1e-12)
    assert cmp.max_N == pytest.approx(np.max(np.abs(r)), rel=1e-12)
    assert cmp.peak_N == np.max(np.abs(c.f))
    assert cmp.rmse_fraction == pytest.approx(cmp.rmse_N / cmp.peak_N, rel=1e-12)
    i = int(np.argmax(np.abs(r)))
    assert (cmp.worst_time_s, cmp.worst_depth_m) == (c.t[i], c.x[i])  # 7.6 s, 1.263 mm


def test_the_same_grade_is_close_and_the_other_is_not(ef30):
    for name in ("EF30_0T_A2", "EF30_0T_A3"):  # RMSE 0.48 and 0.56 %, max 0.77 and 1.14 %
        testing.assert_force_curve_close(
            testing.compare_curve(ef30.model, testing.measured_curve(f"ecoflex-specimens/{name}")),
            testing.measured_curve(f"ecoflex-specimens/{name}"),
            rmse=0.01,
            max=0.02,
        )
    ef10 = testing.measured_curve("ecoflex-specimens/EF10_0T_A1")
    cmp = testing.compare_curve(ef30.model, ef10)
    with pytest.raises(AssertionError) as info:  # RMSE 48.6 %, max 88 % of peak
        testing.assert_force_curve_close(cmp, ef10, rmse=0.01, max=0.02)
    msg = str(info.value)
    assert f"RMSE {cmp.rmse_N:.4g} N = {100 * cmp.rmse_fraction:.3g} % of peak 15.02 N" in msg
    assert f"largest error {cmp.max_N:.4g} N = {100 * cmp.max_fraction:.3g} % of peak" in msg
    assert "at sample 57, t = 22.8 s, depth 3.79662 mm" in msg  # the file's last row
    assert "RMSE 48.6 % of peak exceeds 1 %" in msg and "exceeds 2 %" in msg


def test_arrays_and_curves_on_other_grids_are_accepted():
    t = np.linspace(0.0, 2.0, 21)
    meas = Curve(t=t, x=1e-3 * t, f=t**2, source="m")
    sim = 1.1 * meas.f  # 10 % high everywhere: errors known in closed form
    cmp = testing.assert_force_curve_close(sim, meas, rmse=0.1)
    assert cmp.max_fraction == pytest.approx(0.1, rel=1e-12)  # at the peak, t = 2 s
    assert cmp.rmse_fraction == pytest.approx(0.1 * np.sqrt(np.mean(t**4)) / 4, rel=1e-12)
    with pytest.raises(AssertionError, match=r"at sample 20, t = 2 s, depth 2 mm"):
        testing.assert_force_curve_close(sim, meas, max_N=0.3)  # 0.4 N at the peak
    with pytest.raises(AssertionError, match=r"at sample 20 \(measured"):  # no times given
        testing.assert_force_curve_close(sim, meas.f, rmse=0.01)
    # a simulation on a finer grid is read at the measured times (the line t**2 between)
    fine = Curve(t=np.linspace(0.0, 2.0, 201), x=np.zeros(201), f=1.1 * np.linspace(0, 2, 201) ** 2)
    cmp = testing.assert_force_curve_close(fine, meas, rmse=0.11)
    assert cmp.max_fraction == pytest.approx(0.1, rel=1e-12)
    with pytest.raises(ParameterError, match="at least one"):
        testing.assert_force_curve_close(sim, meas)
    with pytest.raises(ParameterError, match="20 forces against 21"):
        testing.assert_force_curve_close(sim[1:], meas.f, rmse=0.1)
    with pytest.raises(ParameterError, match="do not span"):
        testing.assert_force_curve_close(Curve(t[:5], t[:5], t[:5]), meas, rmse=0.1)


def test_an_area_applies_to_specific_entries_and_must_match_a_lumped_one():
    specific = library.get("beef-liver-nonlinear-specific")  # Table 4.6, per m^2
    params, name, area = testing.lumped_params(specific, FACE)
    assert params == specific.specific_params().scaled(FACE) and area == FACE  # Eq. 4.9
    with pytest.raises(LibraryError, match="is specific"):
        testing.lumped_params(specific)
    lumped = library.get("beef-liver-nonlinear")  # Table 4.4, 400 mm^2
    assert testing.lumped_params(lumped, 400.0e-6)[0] == lumped.model_params()
    assert testing.lumped_params(lumped, 400.2e-6)[2] == 4e-4  # typed as printed: 5e-4 off
    with pytest.raises(LibraryError, match="lumped values of a 400 mm2 face, not 1963.5 mm2"):
        testing.lumped_params(lumped, FACE)
    with pytest.raises(LibraryError, match="unknown area"):
        testing.lumped_params(library.get("phase2-2"), FACE)
    with pytest.raises(ParameterError, match="no area"):
        testing.lumped_params(lumped.model_params(), FACE)


def test_a_curve_beyond_the_measured_range_is_reported():
    c = testing.measured_curve("ecoflex-compression-ramp/EF30_0T_A1")  # to 20 mm
    cmp = testing.compare_curve("beef-liver-nonlinear", c)  # measured to 4 mm
    assert cmp.outside_range == ("depth 20 mm is beyond the 4 mm measured",)
    assert cmp.summary()["outside_measured_range"] == list(cmp.outside_range)
