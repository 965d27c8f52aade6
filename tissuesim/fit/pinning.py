"""What measurement would pin an undetermined parameter.

A parameter the curves leave undetermined (:mod:`tissuesim.fit.uncertainty`)
usually belongs to a time constant or a depth the curves do not reach. The
hint compares the parameter's own scale with the data's: a relaxation time
against the longest hold after loading and the sampling interval, a spring's
exponent against the deepest indentation.
"""

import re

import numpy as np

from tissuesim.fit.curves import FitCurve, loading_end

HOLD_PER_TAU = 5.0
"""Hold durations per relaxation time that show a branch relax to 1 % (e^-5 = 0.7 %)."""


NO_STIFFENING = 0.05
"""Exponent x deepest depth below which a spring is linear over the curves (e^0.05: 5 %)."""


def _time_constant(name: str, values: dict[str, float]) -> tuple[str, float] | None:
    """(branch label, relaxation time [s]) that ``name`` belongs to, or None."""
    m = re.fullmatch(r"(k|b|g|tau)([1-9][0-9]*)", name)
    if m is None:
        return None
    j = m.group(2)
    if f"tau{j}" in values and f"g{j}" in values:  # QLV's Prony terms
        return f"term {j}", values[f"tau{j}"]
    if f"tau{j}" in values:  # Fung's spectrum bounds
        return f"the spectrum's bound tau{j}", values[f"tau{j}"]
    if f"k{j}" in values and f"b{j}" in values:  # a Maxwell branch
        return f"branch {j}", values[f"b{j}"] / values[f"k{j}"]
    return None


def data_scales(curves: list[FitCurve]) -> dict[str, float]:
    """The curves' time and depth scales: the longest hold after loading and the longest
    record [s], the shortest sampling interval [s], the deepest indentation [m]."""
    holds, records, steps, depths = [], [], [], []
    for c in curves:
        t, x = c.t, c.x
        end, _ = loading_end(x, t)
        holds.append(float(t[-1] - t[end]))
        records.append(float(t[-1] - t[0]))
        steps.append(float(np.min(np.diff(t))) if t.size > 1 else np.inf)
        depths.append(float(np.max(np.abs(x))))
    return {
        "hold_s": max(holds),
        "record_s": max(records),
        "dt_s": min(steps),
        "depth_m": max(depths),
    }


def hint(name: str, values: dict[str, float], scales: dict[str, float]) -> str:
    """One line: why ``name`` is undetermined and which curve would pin it."""
    branch = _time_constant(name, values)
    if branch is not None:
        label, tau = branch
        if tau > scales["record_s"] / HOLD_PER_TAU:
            return (
                f"{name} undetermined: the curves do not reach the time constant of "
                f"{label} ({tau:.3g} s; longest record {scales['record_s']:.3g} s); a "
                f"hold of {HOLD_PER_TAU * tau:.3g} s would pin it"
            )
        if tau < 1e-2 * scales["dt_s"]:
            return (
                f"{name} undetermined: {label} relaxes within {tau:.3g} s, far faster than "
                f"the sampling ({scales['dt_s']:.3g} s): no curve can pin it; fit fewer "
                "branches (--branches)"
            )
        if tau < 3 * scales["dt_s"]:
            return (
                f"{name} undetermined: the time constant of {label} ({tau:.3g} s) is "
                f"shorter than the sampling ({scales['dt_s']:.3g} s); samples every "
                f"{tau / 3:.3g} s during a ramp of about {tau:.3g} s would pin it"
            )
        return (
            f"{name} undetermined: the time constant of {label} ({tau:.3g} s) lies within "
            "the curves, but its weight trades off against the other branches'; a ramp "
            f"of about {tau:.3g} s to the same depth would pin it"
        )
    if name.startswith("kappa") or name == "B":
        stiffening = values[name] * scales["depth_m"]
        if stiffening < NO_STIFFENING:
            return (
                f"{name} undetermined: the curves show no stiffening (exponent x depth = "
                f"{stiffening:.2g} at {scales['depth_m'] * 1e3:.3g} mm): a linear spring "
                "describes them; only deeper indentation of a stiffening tissue would pin it"
            )
        if stiffening < 1.0:
            depth = 1.0 / max(values[name], 1e-300)
            return (
                f"{name} undetermined: the curves barely reach the stiffening (exponent "
                f"x depth = {stiffening:.2g} at {scales['depth_m'] * 1e3:.3g} mm); an "
                f"indentation to {depth * 1e3:.3g} mm would pin it"
            )
    if name in ("alpha", "c"):
        return (
            f"{name} undetermined: a power law needs relaxation over decades of time; a "
            f"hold of {100 * scales['dt_s']:.3g}-{1000 * scales['dt_s']:.3g} s or more "
            "after a fast ramp would pin it"
        )
    return (
        f"{name} undetermined: it trades off against the other parameters over these "
        "curves; ramps at other rates or a longer hold would separate them"
    )


def hints(undetermined: list[str], values: dict[str, float], curves: list[FitCurve]) -> dict:
    """``name -> hint`` for every undetermined parameter."""
    scales = data_scales(curves)
    return {n: hint(n, values, scales) for n in undetermined}
