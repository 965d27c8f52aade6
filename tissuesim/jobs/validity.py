"""The range a tissue was measured over, as a job checks it: refusals (beyond the
tissue's thickness; outside the measured range unless forced) and the words that say so."""

from tissuesim.errors import ValidityError
from tissuesim.jobs.protocol import Protocol
from tissuesim.library import Entry, Violation


def check_range(
    command: str,
    entry: Entry | None,
    p: Protocol,
    depth: float,
    force: bool,
    thickness: float | None,
) -> str:
    """Refuse a job beyond the tissue's thickness, and one outside the range ``entry`` was
    measured over unless ``force``.

    Args:
        depth: deepest indentation of the job [m]; thickness: of the tissue [m] (None:
            unknown).

    Returns:
        The warning line to print when the forced run starts ("" when inside the range).
    """
    if thickness is not None and depth >= thickness:
        raise ValidityError(
            f"depth {_g(depth, 1e3)} mm is at or beyond the tissue's {_g(thickness, 1e3)} mm "
            "thickness: no tissue is left to compress (--force does not override this)"
        )
    if entry is None or entry.validity is None:
        return ""
    v = entry.validity
    found = v.violations(p.kind, depth, p.rate, p.hold)  # a cycle's dwell is a hold too
    if not found:
        return ""
    what = "; ".join(_violation(x) for x in found)
    if not force:
        where = v.source.split(":")[0].split(" (")[0]
        raise ValidityError(
            f"{what}: tissue {entry.name!r} was measured over {describe_range(v)} ({where}); "
            "use --force to run it anyway"
        )
    return (
        f"tissuesim {command}: warning: {what}: outside the range {entry.name!r} was measured "
        f"over ({describe_range(v)}), run anyway (--force)"
    )


def range_violations(entry: Entry | None, p: Protocol, depth: float) -> list[str]:
    """The violations :func:`check_range` reports, as text (for a JSON summary)."""
    if entry is None or entry.validity is None:
        return []
    return [_violation(x) for x in entry.validity.violations(p.kind, depth, p.rate, p.hold)]


def _violation(x: Violation) -> str:
    if x.quantity == "depth":
        return f"depth {_g(x.value, 1e3)} mm is beyond the {_g(x.high, 1e3)} mm measured"
    if x.quantity == "hold":
        return f"hold {x.value:g} s is longer than the {x.high:g} s measured"
    if x.quantity == "step":
        return "an ideal step was not measured (the set comes from finite-rate loadings)"
    unit, factor = _rate_unit(x.low, x.high)
    return f"rate {_g(x.value, factor)} {unit} is outside the measured {_rates(x.low, x.high)}"


def describe_range(v) -> str:
    """A measured range in words, e.g. "depths up to 4 mm, rates 20 to 750 mm/min"."""
    parts = [f"depths up to {_g(v.depth_m, 1e3)} mm", f"rates {_rates(*v.rate_m_s)}"]
    if v.hold_s is not None:
        parts.append(f"holds up to {v.hold_s:g} s" if v.hold_s > 0 else "no hold")
    if v.ideal_step:
        parts.append("ideal steps")
    return ", ".join(parts)


def _rate_unit(lo: float | None, hi: float | None) -> tuple[str, float]:
    """mm/min for ranges that start below 1 mm/s and stay within 1000 mm/min, else mm/s:
    (unit, factor from m/s)."""
    known = [v for v in (lo, hi) if v is not None] or [0.0]
    slow = min(known) < 1e-3 and max(known) * 6e4 <= 1000
    return ("mm/min", 6e4) if slow else ("mm/s", 1e3)


def _rates(lo: float | None, hi: float | None) -> str:
    unit, f = _rate_unit(lo, hi)
    if lo is None and hi is None:
        return "of any value"
    if lo is None:
        return f"up to {_g(hi, f)} {unit}"
    if hi is None:
        return f"from {_g(lo, f)} {unit}"
    return f"{_g(lo, f)} to {_g(hi, f)} {unit}"


def _g(value: float, factor: float) -> str:
    return f"{value * factor:.4g}"
