"""The tissue library: table consistency, plausibility, stability of every entry."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tissuesim import library
from tissuesim.errors import LibraryError


@pytest.fixture(scope="module")
def lib():
    return library.entries()


@pytest.fixture(scope="module")
def runs(lib):
    usable = [e for e in lib.values() if e.status.usable]
    return library.run_protocols(usable, dt=1e-3)


def test_every_table_is_present(lib):
    tables = {e.source.split(",")[0].split(" (")[0] for e in lib.values()}
    assert tables == {f"Table {t}" for t in ("4.1", "4.3", "4.4", "4.5", "4.6", "6.1", "6.3")}
    counts = {
        t: sum(e.source.startswith(f"Table {t}") for e in lib.values())
        for t in ("4.3", "6.1", "6.3")
    }
    assert counts == {"4.3": 7, "6.1": 5, "6.3": 7}


def test_table_4_3_average_row_is_the_mean_of_its_rows(lib):
    rows = [lib[f"beef-liver-{s}"] for s in "ABCDEF"]
    avg = lib["beef-liver-average"]
    for name in ("k0", "k1", "k2", "b1", "b2"):
        mean = np.mean([r.params[name] for r in rows])
        assert avg.params[name] == pytest.approx(mean, abs=0.06, rel=1e-3)  # printed to 0.1
    surfaces = np.mean([r.extra["specimen_area_m2"] for r in rows])
    assert avg.extra["specimen_area_m2"] == pytest.approx(surfaces, rel=1e-4)


def test_table_4_6_is_table_4_4_over_the_reference_surface(lib):
    lumped, specific = lib["beef-liver-nonlinear"], lib["beef-liver-nonlinear-specific"]
    for name in ("k0", "k1", "k2"):  # printed values; the dampings are garbled in the source
        assert specific.params[name] == pytest.approx(lumped.params[name] / 4e-4, rel=1e-3)
    for name in ("kappa0", "kappa1", "kappa2"):
        assert specific.params[name] == lumped.params[name]
    # Eq. 4.9-4.10 round trip through the entry API
    back = specific.model_params(4e-4).as_dict()
    for name, value in lumped.params.items():
        assert back[name] == pytest.approx(value, rel=1e-3)


def test_stored_status_equals_the_plausibility_check(lib):
    """Keeps the data files honest: rerun scripts/check_library.py after a change."""
    statuses = library.check(list(lib.values()))
    for name, entry in lib.items():
        assert (entry.status.usable, entry.status.reason) == (
            statuses[name].usable,
            statuses[name].reason,
        ), name


def test_absurd_entry_is_kept_but_refuses_to_run(lib):
    e = lib["phase1-E-chicken-liver"]  # kappa0 = 8830.2 1/m: about 1e13 N at 4 mm
    assert not e.status.usable and "outside" in e.status.reason
    with pytest.raises(LibraryError, match="unusable"):
        library.get(e.name)
    assert library.get(e.name, force=True) is e


def test_every_usable_entry_runs_its_protocols_stably_at_1ms(runs):
    assert len(runs) >= 30
    for run in runs:
        f, h = run.force, run.history
        assert np.all(np.isfinite(f)), run.entry.name
        # under a hold at constant depth every model relaxes monotonically
        # (non-increasing force): an unstable integrator would oscillate here
        hold = h.x == h.x.max()
        if h.description.get("hold_s", 0) > 0:
            held = f[np.flatnonzero(hold)[1:]]
            assert np.all(np.diff(held) <= 1e-12 * np.abs(held).max()), run.entry.name


def test_unknown_tissue_is_a_library_error():
    with pytest.raises(LibraryError, match="unknown tissue 'pork'"):
        library.get("pork")


def test_user_library_is_searched(tmp_path, monkeypatch):
    (tmp_path / "mine.json").write_text(
        '{"entries": [{"name": "my-gel", "model": "kelvin", "params": {"k0": 1, "k1": 2, "b1": 3},'
        ' "area_m2": 1e-4, "source": "my lab", "status": {"usable": true, "reason": "fit"}}]}'
    )
    monkeypatch.setenv(library.USER_LIBRARY_ENV, str(tmp_path))
    assert library.get("my-gel").model_params().k1 == 2.0


def test_leong_set_reproduces_its_published_curve_fit(lib):
    """Table 4.1: A = y0 k2, B = y0 k1, C = y0 k0, Y = k1/b1 (Eqs. 4.3-4.7), y0 = 7 mm.

    X = k2/b2 is off by a factor of 10 from the printed 0.003606 1/s (docs/thesis.md
    A1 flags it as a typo); this test pins that inconsistency too.
    """
    e = lib["leong-liver"]
    p, fit, y0 = e.params, e.extra["fit"], 7e-3
    assert y0 * p["k2"] == pytest.approx(fit["A_N"], rel=2e-3)
    assert y0 * p["k1"] == pytest.approx(fit["B_N"], rel=2e-3)
    assert y0 * p["k0"] == pytest.approx(fit["C_N"], rel=2e-3)
    assert p["k1"] / p["b1"] == pytest.approx(fit["Y_per_s"], rel=2e-3)
    assert p["k2"] / p["b2"] == pytest.approx(10 * fit["X_per_s"], rel=2e-3)


def test_every_entry_carries_the_range_it_was_measured_over(lib):
    for e in lib.values():
        v = e.validity
        assert v is not None and v.source.startswith("thesis section"), e.name
        # its own source protocols lie inside it (the range was read from the same text)
        for p in e.protocols:
            rate = p.get("rate_m_s")
            assert v.violations(p["protocol"], p["depth_m"], rate, p.get("hold_s")) == [], e.name
    liver = lib["beef-liver-nonlinear"].validity  # section 4.1.3: 4 mm at 20..750 mm/min
    assert liver.depth_m == 4e-3 and liver.hold_s == 120.0 and liver.thickness_m == 0.02
    assert liver.rate_m_s == pytest.approx((20e-3 / 60, 750e-3 / 60))
    phase = lib["phase2-2"].validity  # section 6.3.2: 4 mm at 50 mm/s, 30 s relaxation
    assert phase.rate_m_s == (None, 0.05) and phase.hold_s == 30.0 and not phase.ideal_step


def test_validity_names_what_is_outside():
    v = library.Validity(depth_m=4e-3, rate_m_s=(1e-4, 1e-2), hold_s=60.0, ideal_step=False)
    found = v.violations("ramp-hold", 5e-3, 2e-2, 90.0)
    assert [x.quantity for x in found] == ["depth", "rate", "hold"]
    assert v.violations("step", 4e-3, None, 10.0)[0].quantity == "step"
    assert v.violations("ramp", 4e-3, 1.04e-2) == []  # within the 5 % slack on rates
    assert v.violations("file", 4e-3, 1.0, 1e6) == []  # a file: depth only


def test_a_depth_or_hold_typed_as_printed_is_within_the_range():
    """Issue 22: a tissue fitted on curves reaching 0.2258 mm refused a curve of the same set,
    "depth 0.2258 mm is beyond the 0.2258 mm measured"."""
    v = library.Validity(depth_m=0.22576e-3, hold_s=60.0)  # printed "0.2258 mm"
    assert v.violations("file", 0.2258 * 1e-3) == []  # typed as printed: 1.8e-4 deeper
    assert v.violations("file", 0.22576e-3 * (1 + 1e-12)) == []  # a unit conversion's rounding
    assert v.violations("ramp-hold", 0.2259e-3, 1e-3, 60.05) == []  # 6.2e-4, 8.3e-4 beyond
    found = v.violations("ramp-hold", 0.2261e-3, 1e-3, 60.1)  # 1.5e-3, 1.7e-3 beyond: refused
    assert [x.quantity for x in found] == ["depth", "hold"]
    assert v.violations("ramp-hold", 4e-3, 1e-3, 1e-9)[1:] == []  # no hold measured: any is
    assert library.Validity(depth_m=4e-3, hold_s=0.0).violations("ramp-hold", 4e-3, 1e-3, 1e-9)


@settings(max_examples=300)
@given(
    mantissa=st.floats(1.0, 9.9999),
    exponent=st.integers(-6, -1),
    excess=st.floats(0.0, 3e-3),  # the tolerance is 1e-3: both sides of it
)
def test_a_refused_depth_always_prints_beyond_its_bound(mantissa, exponent, excess):
    """Messages print 4 significant digits: whatever is refused must read deeper."""
    from tissuesim.jobs.validity import _violation

    bound = mantissa * 10.0**exponent  # [m], 1 um to 1 m
    found = library.Validity(depth_m=bound).violations("file", bound * (1 + excess))
    if found:
        msg = _violation(found[0])  # "depth A mm is beyond the B mm measured"
        value, limit = msg.split(" mm is beyond the ")
        assert float(value.removeprefix("depth ")) > float(limit.removesuffix(" mm measured"))
    else:
        assert excess <= library.RANGE_TOLERANCE + 1e-12  # the product's rounding


def _kelvin_voigt(name, area, k):
    """An entry whose peak force under its ramp to 20 mm (10 mm/min) is about k * 20 mm."""
    return {
        "name": name,
        "model": "kelvin-voigt",
        "params": {"k": k, "b": 1.0},
        "area_m2": area,
        "protocols": [{"protocol": "ramp", "depth_m": 0.02, "rate_m_s": 1e-2 / 60}],
    }


def test_the_plausibility_check_scales_with_the_face():
    """1500 N is implausible on the 400 mm^2 reference face (ceiling 1000 N) but not on a
    1963.5 mm^2 cylinder face (ceiling 4909 N); the reason says which face was assumed."""
    stiff = 75e3  # [N/m]: 1500 N at 20 mm
    unknown = library.plausibility(_kelvin_voigt("a", None, stiff))
    assert not unknown.usable and "reference face: its own area is unknown" in unknown.reason
    small = library.plausibility(_kelvin_voigt("b", 4e-4, stiff))
    assert not small.usable and "outside 0.0001..1000 N" in small.reason
    big = library.plausibility(_kelvin_voigt("c", 1963.5e-6, stiff))
    assert big.usable and "within 0.0004909..4909 N" in big.reason
    assert "peak force 1500 N" in big.reason
