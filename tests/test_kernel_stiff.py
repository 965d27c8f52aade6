"""The fast pass's phi1 for stiff branches (relaxation times below the step)."""

import numpy as np
from numba import njit

from tissuesim import library
from tissuesim.rheology import Elements, NonlinearFractionalWiechert, kernel


@njit(error_model="numpy")  # as contact_advance, whose fast pass inlines them
def _fast_phi1(z, out):
    for i in range(z.shape[0]):
        out[i] = kernel.phi1_reduced(z[i])


@njit
def _fast_exp(x, out):
    for i in range(x.shape[0]):
        p, k = kernel.exp_reduced(x[i])
        out[i] = p * kernel.pow2(k)


def test_reduced_phi1_is_expm1_over_z_within_2_ulp():
    """phi1 by range reduction, ``(2^k (e^r - 1) + 2^k - 1) / z``, compiled as the fast
    pass compiles it: against the library's expm1(z) / z over the whole range it is used
    for; the series bit for bit where |z| < 0.02 (so a branch that needs no reduction gets
    what the node path gets)."""
    z = -np.geomspace(kernel._PHI1_SERIES, kernel.PHI1_STIFF, 200000)
    got = np.empty_like(z)
    _fast_phi1(z, got)
    exact = np.expm1(z) / z
    assert np.max(np.abs(got / exact - 1)) <= 2 * 2.0**-52  # achieved 2.0 ulp
    small = np.linspace(-0.0199, 0.0199, 401)
    out = np.empty_like(small)
    _fast_phi1(small, out)
    assert all(out[i] == kernel.phi1_series.py_func(v) for i, v in enumerate(small))


def test_fast_exponential_is_within_1_ulp_of_the_library():
    """The fast pass's exponential (Cody-Waite reduction, Estrin's polynomial, ``2^k`` from
    its exponent bits) over its whole range, and densely where ``k = 0``."""
    lo, hi = kernel.FAST_EXP_RANGE
    x = np.concatenate([np.linspace(lo, hi, 400001), np.linspace(-0.35, 0.35, 100001)])
    got = np.empty_like(x)
    _fast_exp(x, got)
    assert np.max(np.abs(got - np.exp(x)) / np.spacing(np.exp(x))) <= 1.0  # achieved 1.0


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
    """11 branches and a damper, relaxation times 1 ms to 3e3 s at 1 ms steps (-z up to 1.0):
    every loading and holding step is taken by the fast pass, one parameter set or one per
    node, and the state is the node-by-node elements' (achieved 3.2e-16)."""
    nw = library.get("beef-liver-nonlinear-specific").specific_params()
    m = NonlinearFractionalWiechert(k0=nw.k0, kappa0=nw.kappa0, c=nw.k1, alpha=0.3, kappa=nw.kappa1)
    depth = np.interp(np.arange(0, 0.6, 1e-3), [0, 0.4, 0.6], [0, 3e-3, 3e-3])
    for net in (m.network().tile(8), m.network().scaled(np.linspace(0.5, 2.0, 8))):
        fast, worst = _drive(net, depth)
        assert fast[1:].all() and not fast[0]
        assert worst <= 1e-14
    assert kernel.PHI1_STIFF == -kernel.FAST_EXP_RANGE[0]
