"""How a tissue map's node element is formed from the base and a region's tissue.

Lateral transition: a region's weight ``w`` at a node is the fraction of the
node's cell it covers, a smoothstep across ``transition`` centred on the
region's boundary (antisymmetric about it: a straight edge keeps its area, a
disc of radius ``r`` gains ``pi t^2 / 20``, t the transition). The
node's element is the two elements **in parallel** over the cell, ``(1 - w)``
of one and ``w`` of the other: springs and dampers add; the exponents are
matched to first order in the deformation (``k kappa`` adds).

Buried inclusion (the surface-element approximation): a node's element is the
whole column of tissue under it, ``L`` = the grid's thickness. An inclusion
whose top is at ``depth`` (and that reaches ``thickness`` down, default: to
the bottom of the column) replaces the fraction ``1 - beta`` of the column;
the healthy rest, ``beta = 1 - min(thickness, L - depth) / L``, acts **in
series** with it. A sub-column of fraction ``f`` has spring ``k / f`` and
exponent ``kappa / f`` (the same material over a shorter length). The series
of two Wiechert elements is not a Wiechert element (solving it per step would
need a second state per node), so springs and dampers are paired one by one:

.. math::

    \\frac{1}{K} = \\frac{\\beta}{k_h} + \\frac{1 - \\beta}{k_i},\\qquad
    \\frac{1}{B} = \\frac{\\beta}{b_h} + \\frac{1 - \\beta}{b_i}

(``h`` healthy, ``i`` inclusion: the compliances add, exact at small
deformation), and each pair's exponent is the one that makes ``K d e^{kappa
d}`` equal the exact series of the two progressive springs (one force, the
extensions add) at :data:`CALIBRATION_DEPTH`. Exact: linear springs, and any
linear element whose inclusion is the base scaled (``stiffness_scale``: the
whole compliance adds); the limits, an inclusion at the surface (``depth`` 0,
full column: the inclusion's own element) and one at or beyond the column's
bottom (the healthy element). In between, the single exponential falls below
the exact series' force: by up to 6.6 % for a 3x stiffer inclusion with half
the column healthy, 24 % for 8.2x with a quarter (the liver's equilibrium
spring; tests/test_maps.py measures it). A one-dimensional column has no lateral
spreading of stress, so it overstates what a deep, small inclusion adds (in an
elastic half-space the stress under a loaded circle of radius ``a`` falls to
about a third at depth ``2a``: the Boussinesq-Love solution, K. L. Johnson,
Contact Mechanics, Cambridge University Press, 1985, chapter 3);
docs/inclusions.md.
"""

import math

import numpy as np

from tissuesim.rheology import Network

CALIBRATION_DEPTH = 4e-3
"""[m] where a buried inclusion's combined springs match the exact series of the two
sub-columns' springs: the deepest indentation of the Table 4.4 liver's measured range
(thesis section 4.1.3); exact at small deformation too (module doc)."""


def arrays(net: Network) -> dict[str, np.ndarray]:
    return {name: getattr(net, name) for name in ("k0", "kappa0", "b0", "k", "kappa", "b", "delta")}


def series(h: dict, i: dict, beta: float) -> dict:
    """Healthy fraction ``beta`` of the column in series with the inclusion (module doc);
    one-element arrays in and out."""
    if beta <= 0.0 or beta >= 1.0:  # the limits, exactly
        return dict(i if beta <= 0.0 else h)

    def springs(kh, ah, ki, ai):
        K = 1.0 / (beta / kh + (1.0 - beta) / ki)
        kappa = np.array(
            [
                series_exponent(*v, beta)
                for v in zip(kh.ravel(), ah.ravel(), ki.ravel(), ai.ravel(), K.ravel(), strict=True)
            ]
        )
        return K, kappa.reshape(K.shape)

    k0, kappa0 = springs(h["k0"], h["kappa0"], i["k0"], i["kappa0"])
    k, kappa = springs(h["k"], h["kappa"], i["k"], i["kappa"])
    b = 1.0 / (beta / h["b"] + (1.0 - beta) / i["b"])
    both = (h["b0"] > 0) & (i["b0"] > 0)  # no parallel damper in one layer: none in series
    bh, bi = np.where(both, h["b0"], 1.0), np.where(both, i["b0"], 1.0)
    b0 = np.where(both, 1.0 / (beta / bh + (1.0 - beta) / bi), 0.0)
    return {
        "k0": k0,
        "kappa0": kappa0,
        "b0": b0,
        "k": k,
        "kappa": kappa,
        "b": b,
        "delta": h["delta"],
    }


def series_exponent(kh: float, ah: float, ki: float, ai: float, K: float, beta: float) -> float:
    """The exponent [1/m] that gives the spring ``K`` [N/m] the force of the two springs in
    series at :data:`CALIBRATION_DEPTH`: the healthy sub-column ``(kh / beta, ah / beta)``
    and the inclusion's ``(ki / (1 - beta), ai / (1 - beta))`` carry one force, their
    extensions add (solved in logarithms: no overflow)."""
    if ah == 0.0 and ai == 0.0:
        return 0.0  # linear springs: the series is linear, exactly
    d = CALIBRATION_DEPTH
    lh, li = math.log(kh / beta), math.log(ki / (1.0 - beta))
    eh, ei = ah / beta, ai / (1.0 - beta)

    def gap(x):  # ln f_h(x) - ln f_i(d - x), increasing in x
        return lh + math.log(x) + eh * x - li - math.log(d - x) - ei * (d - x)

    from scipy.optimize import brentq  # here: scipy.optimize costs 0.3 s of every start

    tiny = d * 1e-15
    x = brentq(gap, tiny, d - tiny, xtol=1e-18, rtol=1e-15)
    log_force = lh + math.log(x) + eh * x
    return (log_force - math.log(K * d)) / d


def tile(one: dict, m: int) -> dict:
    """One element's arrays repeated over ``m`` elements."""
    return {n: np.repeat(v, m, axis=-1) for n, v in one.items()}


def parallel(a: dict, b: dict, w: np.ndarray) -> dict:
    """``1 - w`` of ``a`` and ``w`` of ``b`` side by side over the cell (module doc)."""
    out = {}
    for spring, exponent in (("k0", "kappa0"), ("k", "kappa")):
        k = (1.0 - w) * a[spring] + w * b[spring]
        out[spring] = k
        out[exponent] = ((1.0 - w) * a[spring] * a[exponent] + w * b[spring] * b[exponent]) / k
    for damper in ("b0", "b"):
        out[damper] = (1.0 - w) * a[damper] + w * b[damper]
    out["delta"] = a["delta"]
    return {n: np.where(w == 0, a[n], np.where(w == 1, b[n], v)) for n, v in out.items()}
