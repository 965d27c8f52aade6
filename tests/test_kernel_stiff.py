"""The fast pass's phi1 for stiff branches (relaxation times below the step)."""

import math

import numpy as np

from tissuesim import library
from tissuesim.rheology import Elements, NonlinearFractionalWiechert, kernel


def test_doubled_phi1_is_expm1_over_z_within_3_ulp():
    """phi1(2y) = phi1(y) (1 + y phi1(y) / 2) twelve times from the series: against the
    library's expm1(z) / z over the whole range it is used for; the series bit for bit
    where |z| < 0.02 (so a branch that needs no doubling gets what the node path gets)."""
    z = -np.geomspace(kernel._PHI1_SERIES, kernel.PHI1_STIFF, 20000)[:-1]
    got = np.array([kernel.phi1_doubled.py_func(v) for v in z])
    exact = np.expm1(z) / z
    assert np.max(np.abs(got / exact - 1)) <= 3 * 2.0**-52  # achieved 3.0 ulp
    small = np.linspace(-0.0199, 0.0199, 401)
    assert all(kernel.phi1_doubled.py_func(v) == kernel.phi1_series.py_func(v) for v in small)


def _drive(net, depth, dt=1e-3):
    e = Elements(net)
    touch, totals = np.zeros(net.n, np.uint8), np.zeros(2)
    scratch = kernel.contact_scratch(net.n, net.nb)
    driven = Elements(net)
    worst, fast = 0.0, []
    for k, d in enumerate(depth):
        h = dt if k else 0.0
        s = np.full(net.n, d)
        assert (
            kernel.contact_advance(
                s, h, e.pe, e.pb, e.pid, e.gated, e.se, e.sb, touch, totals, scratch
            )
            == 0
        )
        driven.step(np.full(net.n, d), h)
        fast.append(bool(scratch[-1].all()))
        if not k:  # step 0 at the surface leaves the nodes untouched (at rest)
            continue
        for got, want in (
            (e.force, driven.force),
            (e.d, driven.d),
            (e.tangent_stiffness(), driven.tangent_stiffness()),
        ):
            worst = max(worst, np.abs(got - want).max() / np.abs(want).max())
    return np.array(fast), worst


def test_a_springpot_tissue_takes_the_fast_pass_and_equals_the_node_path():
    """15 branches, relaxation times 0.27 ms to 2e4 s at 1 ms steps (-z up to about 60):
    every loading and holding step is taken by the fast pass, one parameter set or one per
    node, and the state is the node-by-node elements' (achieved 3.3e-16)."""
    nw = library.get("beef-liver-nonlinear-specific").specific_params()
    m = NonlinearFractionalWiechert(k0=nw.k0, kappa0=nw.kappa0, c=nw.k1, alpha=0.3, kappa=nw.kappa1)
    depth = np.interp(np.arange(0, 0.6, 1e-3), [0, 0.4, 0.6], [0, 3e-3, 3e-3])
    for net in (m.network().tile(8), m.network().scaled(np.linspace(0.5, 2.0, 8))):
        fast, worst = _drive(net, depth)
        assert fast[1:].all() and not fast[0]
        assert worst <= 1e-14
    assert math.isclose(kernel.PHI1_STIFF, 81.92)
