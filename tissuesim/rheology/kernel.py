"""The compiled time step of the element engine (numba), node by node.

One scheme, the exponential Rosenbrock-Euler step documented in
:mod:`tissuesim.rheology.elements`, in one node-level function that every path
shares, :func:`node` (force and consistent tangent at a trial depth, written
into the state or not), and :func:`free_depth` (the depth at which a node's
force is zero: a free surface).

Entry points: :func:`advance` (every element to given depths: simulation,
fitting, the MuJoCo-contact grid, the layer), :func:`run` (a whole sampled
history in one call), :func:`contact_advance` (the quasi-static tissue surface
under an indenter: each node at the deeper of the indenter's surface and its
own free position), :func:`free_depths` and :func:`layer_commit` (the
layer's bounds and its step). Beside them, for identification only: :func:`run_sensitivities`
(:func:`run` with the forces' derivatives with respect to every parameter, the
step differentiated as it is computed: an exact Jacobian for least squares) and
:func:`qlv_run` (Fung's quasi-linear viscoelasticity, which does not map onto
the network). One thread: the step costs tens of ns per element, and a second
thread that must wait for a busy core costs milliseconds (measured on 2
cores: 11 ms instead of 0.3 ms per 64 x 64 step).

Arrays (float64, C order), ``n`` elements, ``nb`` branches:

- parameters of ``m`` sets, ``pe`` ``(4, m)``: ``k0, kappa0, b0, delta``,
  ``pb`` ``(3, nb, m)``: ``k, kappa, k/b`` (:data:`PE_ROWS`, :data:`PB_ROWS`),
  and ``pid`` ``(n,)`` the set of each element: one set for a uniform tissue
  (no per-node parameter traffic), or one per element (``pid`` the identity);
- state ``se`` ``(5, n)``: ``x0, r, rate, force, tangent``; ``sb`` ``(3, nb, n)``:
  ``d, exp(kappa d), branch force`` (:data:`SE_ROWS`, :data:`SB_ROWS`), with
  ``r = max(x0 - delta, 0)`` the branch input.

Arrays go to :func:`node` one by one (unpacking a tuple of arrays inside an
inlined function costs reference counting per call: 250 instead of 40 us per
1024-element step), and it keeps everything in registers (a scratch array
for the branch update cost 25 ns per element: 56 instead of 31, measured).

The element law
---------------
Every spring of every model is the thesis's progressive spring (Eqs.
4.14-4.16; ``kappa = 0`` gives a linear spring):

.. math::

    f(d) = k\\,d\\,e^{\\kappa d}, \\qquad
    f'(d) = k\\,e^{\\kappa d}(1 + \\kappa d), \\qquad
    E(d) = \\int_0^d f = \\frac{k\\,(e^{\\kappa d}(\\kappa d - 1) + 1)}{\\kappa^2}

and the step needs ``phi1(z) = (e^z - 1) / z``. Each is written here once as
a scalar function, compiled inline for the loops of this module, and over
arrays for Python callers (:func:`spring_force`, :func:`spring_slope`,
:func:`spring_energy`: the element wrapper's tangents and energy, the
force-control model), compiled on first use (numba's ``vectorize`` would
compile at import: 0.7 s of start-up). It lives in this module because numba's
on-disk cache is keyed on the source file of each compiled function, not on
the files of the functions it inlines: compiled code never calls compiled
code of another module here, so a change to the law can never leave a stale
compiled kernel behind.
"""

import math

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

_PHI1_SERIES = 0.02
"""|z| below which phi1 is its Taylor series to z^6 (truncation < z^7/40320 = 3e-17)."""

_ENERGY_SERIES = 1e-4
"""|kappa d| below which the energy is its series (the closed form cancels there)."""

_LN2_HI, _LN2_LO = 6.93147180369123816490e-01, 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
FAST_EXP_RANGE = (-600.0, 700.0)
"""Arguments of the fast pass's exponential: a node with one outside leaves the fast pass
(the node-by-node path takes it: a released node, whose surface is at -inf, or a spring
far beyond its validity, which overflows there and is reported). The fast pass clips the
argument to the range so that its refused lanes stay cheap: clipped at -708, products
with small parameters became subnormal numbers (about 100 cycles per operation), which
tripled the cost of every released node."""


def _ln2_reduced(x: float) -> tuple[float, float]:
    """Cody-Waite reduction ``x = k ln2 + r``, ``|r| <= ln2 / 2`` (``ln2`` in two parts,
    so ``r`` is exact): returns ``(k, r)``."""
    k = math.floor(x * _INV_LN2 + 0.5)
    return k, (x - k * _LN2_HI) - k * _LN2_LO


ln2_reduced = njit(inline="always", cache=True)(_ln2_reduced)


def _estrin12(r: float, r2: float, r4: float, c: tuple) -> float:
    """``sum c[n] r^n``, ``n = 0..11`` (``r2 = r^2``, ``r4 = r^4``), by Estrin's scheme."""
    a0 = c[0] + r * c[1]
    a1 = c[2] + r * c[3]
    a2 = c[4] + r * c[5]
    a3 = c[6] + r * c[7]
    a4 = c[8] + r * c[9]
    a5 = c[10] + r * c[11]
    return (a0 + r2 * a1) + r4 * ((a2 + r2 * a3) + r4 * (a4 + r2 * a5))


estrin12 = njit(inline="always", cache=True)(_estrin12)

_EXP_TAIL = tuple(1.0 / math.factorial(n + 2) for n in range(12))
"""``1 / (n + 2)!``: ``(e^r - 1 - r) / r^2 = sum of r^n / (n + 2)!``."""
_PHI1_TAIL = tuple(1.0 / math.factorial(n + 3) for n in range(12))
"""``1 / (n + 3)!``: ``(phi1(r) - 1 - r / 2) / r^2 = sum of r^n / (n + 3)!``."""


def _exp_reduced(x: float) -> tuple[float, float]:
    """``exp(x) = p 2^k`` for ``x`` in :data:`FAST_EXP_RANGE`: returns ``(p, k)``.

    :func:`_ln2_reduced`, and the Taylor polynomial of exp(r) to r^13 (truncation
    below 4e-18 relative), as ``1 + (r + r^2 q(r))`` with ``q`` by Estrin's scheme (a
    dependency chain of 8 operations where Horner's has 26: the fast pass's loops are
    bound by that latency, not by their operation count). Within 1 ulp of ``math.exp`` (measured,
    tests/test_kernel_stiff.py), written as plain arithmetic so that a loop of it
    vectorises (numba's ``math.exp`` is a scalar library call).
    """
    k, r = ln2_reduced(x)
    r2 = r * r
    r4 = r2 * r2
    q = estrin12(r, r2, r4, _EXP_TAIL)  # (e^r - 1 - r) / r^2
    return 1.0 + (r + r2 * q), k


exp_reduced = njit(inline="always", cache=True)(_exp_reduced)


@intrinsic
def _float_from_bits(typingctx, bits):
    """The float64 whose bit pattern is the int64 ``bits``: a register move, so that a loop
    that builds ``2^k`` with it vectorises (through an integer array viewed as floats it
    needed a loop of its own: a store and a load of one address in one iteration stop the
    loop vectorising)."""

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], context.get_value_type(types.float64))

    return types.float64(types.int64), codegen


@njit(inline="always", cache=True)
def pow2(k):
    """``2^k``, exactly, for an integer ``-1022 <= k <= 1023`` (the exponent of
    :func:`exp_reduced`)."""
    return _float_from_bits((np.int64(k) + 1023) << 52)


def _spring(k: float, kappa: float, d: float) -> tuple[float, float, float]:
    """(f, f', exp(kappa d)): one exponential for the three (``math.exp`` here, a library
    call: 5 ns, against 16 ns for :func:`_exp_reduced` computed alone; in the vectorised
    fast pass the polynomial costs about 1 ns, and the two agree to 1 ulp)."""
    a = kappa * d
    e = math.exp(a)
    return k * d * e, k * e * (1.0 + a), e


def _energy(k: float, kappa: float, d: float) -> float:
    a = kappa * d
    if abs(a) < _ENERGY_SERIES:
        return k * d * d * (0.5 + a * (1.0 / 3.0 + a / 8.0))
    return k * (math.exp(a) * (a - 1.0) + 1.0) / (kappa * kappa)


def _phi1_series(z: float) -> float:
    """phi1 for |z| < ``_PHI1_SERIES``: Horner of 1 + z/2 + z^2/6 + ... + z^6/5040."""
    p = 1.0 / 5040.0
    p = p * z + 1.0 / 720.0
    p = p * z + 1.0 / 120.0
    p = p * z + 1.0 / 24.0
    p = p * z + 1.0 / 6.0
    p = p * z + 0.5
    return p * z + 1.0


phi1_series = njit(inline="always", cache=True)(_phi1_series)

PHI1_STIFF = 600.0
"""-z down to which the fast pass evaluates phi1 by range reduction (the low end of
:data:`FAST_EXP_RANGE`): a branch whose relaxation time is far shorter than the step (the
spring-pot's 1 ms branches at 1 ms)."""


def _phi1_reduced(z: float) -> float:
    """phi1 for ``-PHI1_STIFF < z < _PHI1_SERIES`` as plain arithmetic (no library call:
    a loop of it vectorises; its one division needs ``error_model="numpy"`` in the loop's
    function): ``e^z - 1 = 2^k (e^r - 1) + (2^k - 1)`` with the reduction of
    :func:`_ln2_reduced`, ``e^r - 1 = r phi1(r)`` and ``phi1(r)`` its Taylor polynomial to
    r^13 (truncation below 3e-19) by Estrin's scheme; ``2^k - 1`` is exact, the sum does
    not cancel (``k <= -1`` only where ``z < -ln2 / 2``), so ``phi1(z) = (e^z - 1) / z``
    is within 2 ulp of ``expm1(z) / z`` (measured, tests/test_kernel_stiff.py; the 12
    doublings of phi1 this replaces: 3 ulp, at 1.5 times the cost); ``phi1(r)`` itself
    where ``k = 0``; the series, bit for bit, where ``|z| < _PHI1_SERIES``."""
    k, r = ln2_reduced(z)
    r2 = r * r
    r4 = r2 * r2
    q = estrin12(r, r2, r4, _PHI1_TAIL)  # phi1(r) = 1 + r / 2 + r^2 q
    g = r * 0.5 + r2 * q  # phi1(r) - 1
    s = pow2(k)
    p = 1.0 + g if k == 0 else (s * (r + r * g) + (s - 1.0)) / z
    return phi1_series(z) if abs(z) < _PHI1_SERIES else p


phi1_reduced = njit(inline="always", cache=True)(_phi1_reduced)


def _phi1(z: float) -> float:
    if abs(z) < _PHI1_SERIES:
        return phi1_series(z)
    return math.expm1(z) / z


# compiled scalars, inlined into the loops below
spring_scalar = njit(inline="always", cache=True)(_spring)
energy_scalar = njit(inline="always", cache=True)(_energy)
phi1_scalar = njit(inline="always", cache=True)(_phi1)


@njit(inline="always", cache=True)
def _law_one(which, k, kappa, d):
    """Force (0), slope (1) or energy (2) of one spring."""
    if which == 2:
        return energy_scalar(k, kappa, d)
    return spring_scalar(k, kappa, d)[which]


@njit(cache=True)
def _law_flat(which, k, kappa, d, out):
    for i in range(out.shape[0]):
        out[i] = _law_one(which, k[i], kappa[i], d[i])


def _law(which: int, k, kappa, d) -> np.ndarray:
    """The law over broadcast arrays (compiled on first use: no start-up cost); three
    scalars give a 0-d array without building any (about 3 us a call: the force
    controller's step went from 116 to 39 us)."""
    if np.ndim(k) == 0 and np.ndim(kappa) == 0 and np.ndim(d) == 0:
        return np.asarray(_law_one(which, float(k), float(kappa), float(d)))
    shape = np.broadcast_shapes(np.shape(k), np.shape(kappa), np.shape(d))
    k, kappa, d = (
        np.ascontiguousarray(np.broadcast_to(a, shape), dtype=float).ravel() for a in (k, kappa, d)
    )
    out = np.empty(d.size)
    _law_flat(which, k, kappa, d, out)
    return out.reshape(shape)


def spring_force(k, kappa, d) -> np.ndarray:
    """f(d) [N] of springs ``k`` [N/m], ``kappa`` [1/m] at extensions ``d`` [m] (broadcast)."""
    return _law(0, k, kappa, d)


def spring_slope(k, kappa, d) -> np.ndarray:
    """f'(d) [N/m] (broadcast)."""
    return _law(1, k, kappa, d)


def spring_energy(k, kappa, d) -> np.ndarray:
    """Stored energy E(d) [J] (broadcast)."""
    return _law(2, k, kappa, d)


PE_ROWS = ("k0", "kappa0", "b0", "delta")
PB_ROWS = ("k", "kappa", "k_over_b")
SE_ROWS = ("x0", "r", "rate", "force", "tangent")
SB_ROWS = ("d", "ekd", "branch_forces")

FREE_ITERATIONS = 100
"""Newton-bisection iterations allowed for a free node's depth (it needs 2-4)."""


@njit(inline="always", cache=True)
def node(i, q, x, h, inv_h, pe, pb, gated, se, sb, write):
    """One step of element ``i`` (parameter set ``q``) to depth ``x`` [m] over ``h`` [s]
    (0: a jump; ``inv_h`` = 1/h or 0): its force [N] and consistent tangent dF/dx
    [N/m] (parallel damper ``b0 / h`` included). With ``write`` (a constant at every
    call site, so the stores vanish from trial evaluations) ``x`` becomes its state.

    Each branch: ``p = phi1(-h g'(d))``, ``w = -h g(d)``, ``D = d + p (dr + w)``,
    fixed by the state at the start of the step, so ``D`` is affine in ``x``.
    """
    r_new = max(x - pe[3, q], 0.0) if gated else x
    dr = r_new - se[1, i]
    engaged = not gated or x > pe[3, q]  # two-phase: branches push only once engaged
    f = 0.0
    kt = 0.0
    for j in range(pb.shape[1]):
        if h > 0.0:
            a = -pb[2, j, q] * h * sb[1, j, i]
            work = a * sb[0, j, i]  # -h g(d)
            p = phi1_scalar(pb[1, j, q] * work + a)  # phi1(-h g'(d))
        else:  # a jump: the springs follow, the dampers stay
            work = 0.0
            p = 1.0
        dj = sb[0, j, i] + p * (dr + work)
        fj, slope, e = spring_scalar(pb[0, j, q], pb[1, j, q], dj)
        if engaged:
            f += fj
            kt += slope * p
        if write:
            sb[0, j, i] = dj
            sb[1, j, i] = e
            sb[2, j, i] = fj
    v = (x - se[0, i]) * inv_h  # a jump's impulse is not representable: v = 0
    f0, slope0, _ = spring_scalar(pe[0, q], pe[1, q], x)
    f += f0 + pe[2, q] * v
    kt += slope0 + pe[2, q] * inv_h
    if write:
        se[0, i] = x
        se[1, i] = r_new
        se[2, i] = v
        se[3, i] = f
        se[4, i] = kt
    return f, kt


@njit(inline="always", cache=True)
def free_depth(i, q, lo, h, inv_h, pe, pb, gated, se, sb):
    """Depth [m] where element ``i``'s force is zero this step, above ``lo`` (F(lo) < 0).

    Safeguarded Newton from the last depth or, in a smooth recovery (the last
    step's rate moves it by at most 1 %), from where that rate extrapolates to:
    a recovering node is then found in one evaluation and one Newton step. The
    iterate stays inside the bracket the evaluations build; bisection when a
    Newton step leaves it or the tangent is not positive. Returns NaN if it does
    not converge.
    """
    x = se[0, i]
    guess = x + se[2, i] * h
    if not gated and abs(guess - x) <= 0.01 * abs(x):  # a smooth recovery, not a jump
        x = guess  # (a two-phase node's force jumps at delta: it keeps its own side)
    x = max(x, lo)
    lo_b, hi_b = lo, math.inf
    f, kt = node(i, q, x, h, inv_h, pe, pb, gated, se, sb, False)
    for _ in range(FREE_ITERATIONS):
        if f == 0.0:
            return x
        if f < 0.0:
            lo_b = max(lo_b, x)
        else:
            hi_b = min(hi_b, x)
        xn = x - f / kt if kt > 0.0 else math.nan
        if not (lo_b < xn < hi_b):
            if math.isfinite(lo_b) and math.isfinite(hi_b):
                xn = 0.5 * (lo_b + hi_b)
            else:
                step = max(abs(x), 1e-6)
                xn = x + step if f < 0.0 else x - step
        if abs(xn - x) <= 1e-16 + 1e-12 * abs(x):
            return xn
        x = xn
        f, kt = node(i, q, x, h, inv_h, pe, pb, gated, se, sb, False)
    return math.nan


@njit(cache=True)
def advance(x_new, h, pe, pb, pid, gated, se, sb):
    """Step every element to depths ``x_new`` [m] over ``h`` [s] (0: a jump).

    Returns False as soon as a force is not finite (the caller raises).
    """
    inv_h = 1.0 / h if h > 0.0 else 0.0
    total = 0.0
    for i in range(x_new.shape[0]):
        f, _ = node(i, pid[i], x_new[i], h, inv_h, pe, pb, gated, se, sb, True)
        total += f
    return math.isfinite(total)


@njit(cache=True)
def trial(x, h, pe, pb, pid, gated, se, sb, force, tangent):
    """Forces [N] and tangents [N/m] every element would have at depths ``x`` [m] after
    a step of ``h`` [s], into ``force`` and ``tangent``; the state is not changed."""
    inv_h = 1.0 / h if h > 0.0 else 0.0
    for i in range(x.shape[0]):
        force[i], tangent[i] = node(i, pid[i], x[i], h, inv_h, pe, pb, gated, se, sb, False)


@njit(cache=True, error_model="numpy")  # a division in a vectorised loop (_phi1_reduced)
def contact_advance(s, h, pe, pb, pid, gated, se, sb, in_contact, totals, scratch):
    """The quasi-static surface under an indenter, one step of ``h`` [s].

    Every node goes to the deeper of ``s`` [m] (the indenter's surface above
    it; ``-inf`` where there is none) and its free depth (force zero): the
    indenter only pushes. ``in_contact`` receives 1 where it pushes. A node
    exactly at rest that the indenter does not reach below the undeformed
    surface stays untouched (force 0). A free node that comes back within
    1e-15 m of rest is snapped to rest. ``totals`` receives the total force [N]
    and the deepest node's depth [m]; ``scratch`` is :func:`contact_scratch`'s.

    Fast path: every node is first evaluated at ``s``, together, in loops over
    nodes that vectorise (:func:`_fast_pass`: the same arithmetic as
    :func:`node`, with its own exponential and phi1, within 1 and 2 ulp). A node is committed
    at ``s`` from that evaluation where the node-by-node path would commit it
    there too: loading or holding (``s >= x_old >= 0`` with no branch in
    tension: the force cannot be negative, every spring being compressed and
    the step's update keeping branch extensions positive, for ``kappa >= 0``),
    or unloading with the force at ``s`` still not negative (a held indenter's
    sub-micrometre jitter, a slow retraction). The others (released nodes,
    arguments outside the fast exponential's range or phi1's, ``-PHI1_STIFF < z <
    0.02``) go node by node.

    Returns 0 on success, 1 if a force is not finite, 2 if a free depth did
    not converge.
    """
    inv_h = 1.0 / h if h > 0.0 else 0.0
    F, KT, D, E, stiff, fast = scratch
    n_fast = 0
    uniform = pe.shape[1] == 1
    if h > 0.0 and not gated:
        _fast_pass(s, h, inv_h, pe, pb, uniform, se, sb, F, KT, D, E, stiff, fast)
        for i in range(s.shape[0]):
            n_fast += fast[i]
    else:
        fast[:] = 0
    if n_fast == s.shape[0]:  # every node loading or holding: commit them all at once
        code = 0
        se[2] = (s - se[0]) * inv_h
        se[0] = s
        se[1] = s
        se[3] = F
        se[4] = KT
        _commit_fast_branches(sb, D, E, pb, uniform, fast, True)
        in_contact[:] = 1
        for i in range(s.shape[0]):
            if not math.isfinite(F[i]):
                code = 1
    else:
        if n_fast:
            _commit_fast_branches(sb, D, E, pb, uniform, fast, False)
        code = _contact_nodes(s, h, inv_h, pe, pb, pid, gated, se, sb, in_contact, F, KT, fast)
    total, deepest = 0.0, -math.inf
    for i in range(s.shape[0]):
        total += se[3, i]
        deepest = max(deepest, se[0, i])
    totals[0], totals[1] = total, deepest
    return code


@njit(inline="always", cache=True)
def _at_rest(i, se, sb):
    """Element ``i`` exactly at rest: no depth, no branch input, every branch relaxed."""
    if se[0, i] != 0.0 or se[1, i] != 0.0:
        return False
    for j in range(sb.shape[1]):
        if sb[0, j, i] != 0.0:
            return False
    return True


@njit(cache=True)
def free_depths(h, pe, pb, pid, gated, se, sb, which, out):
    """The depth [m] at which each element in ``which`` would carry no force after a
    step of ``h`` [s], into ``out`` (the layer's bound: a node off the indenter carries
    no pressure); 0 for an element exactly at rest. Returns False if one did not
    converge."""
    inv_h = 1.0 / h if h > 0.0 else 0.0
    for i in range(out.shape[0]):
        if not which[i]:
            continue
        if _at_rest(i, se, sb):
            out[i] = 0.0
            continue
        x = free_depth(i, pid[i], -math.inf, h, inv_h, pe, pb, gated, se, sb)
        if not math.isfinite(x):
            return False
        out[i] = x
    return True


@njit(cache=True)
def layer_commit(x, h, pe, pb, pid, gated, se, sb, active, pull, undo):
    """Step every element to its equivalent depth ``x`` [m] over ``h`` [s], unless an
    element of ``active`` (pressed by the indenter) would pull there: then ``pull``
    marks those, nothing is changed, and their number is returned (the contact set is
    wrong). An element at rest that stays at depth 0 is skipped (it stays at rest).
    Returns 0 when committed, -1 if a force is not finite.

    The pressed elements are stepped first, each state kept in ``undo`` ``(5 + 3 nb,
    n)`` and put back if one pulls: a pull is rare (a contact set being found), and
    a trial evaluation of every pressed element beside its step cost as much again."""
    inv_h = 1.0 / h if h > 0.0 else 0.0
    nb = sb.shape[1]
    count = 0
    total = 0.0
    for i in range(x.shape[0]):
        if not active[i]:
            pull[i] = False
            continue
        for r in range(5):
            undo[r, i] = se[r, i]
        for r in range(3):
            for j in range(nb):
                undo[5 + r * nb + j, i] = sb[r, j, i]
        pull[i] = False
        if x[i] == 0.0 and _at_rest(i, se, sb):  # as below
            se[2, i] = se[3, i] = 0.0
            continue
        f, _ = node(i, pid[i], x[i], h, inv_h, pe, pb, gated, se, sb, True)
        pull[i] = f < 0.0
        count += f < 0.0
        total += f
    if count:
        for i in range(x.shape[0]):
            if active[i]:
                for r in range(5):
                    se[r, i] = undo[r, i]
                for r in range(3):
                    for j in range(nb):
                        sb[r, j, i] = undo[5 + r * nb + j, i]
        return count
    for i in range(x.shape[0]):
        if active[i]:
            continue
        if x[i] == 0.0 and _at_rest(i, se, sb):  # its tangent is left as it was: no
            se[2, i] = se[3, i] = 0.0  # pressed node is at rest
            continue
        f, _ = node(i, pid[i], x[i], h, inv_h, pe, pb, gated, se, sb, True)
        total += f
    return 0 if math.isfinite(total) else -1


def contact_scratch(n: int, nb: int) -> tuple:
    """Work arrays of :func:`contact_advance` for ``n`` nodes of ``nb`` branches (see
    :func:`_fast_pass`): ``F, KT, D, E, stiff, fast``. ``stiff`` marks from step to step
    the branches that take the wide phi1 (it decides the cost alone, not the results)."""
    return (
        np.zeros(n),
        np.zeros(n),
        np.zeros((nb, n)),
        np.zeros((nb, n)),
        np.zeros(nb, dtype=np.uint8),
        np.zeros(n, dtype=np.uint8),
    )


@njit(inline="always", cache=True)
def _fast_branch(kob, kap, h, d_old, ekd, dr, lo, hi, stiff):
    """One branch of :func:`node` at a trial depth, as plain arithmetic: the new extension,
    ``exp(kap`` times it``)`` (:func:`_exp_reduced`, its ``2^k`` by :func:`pow2`), phi1,
    and the fast pass's flags for it (phi1 in range and the exponential in range; and the
    branch not in tension), and whether ``-z`` reached the series range. phi1 is its
    series, or with ``stiff`` :func:`_phi1_reduced` (a wider range)."""
    a = -kob * h * ekd
    work = a * d_old
    z = kap * work + a
    p = phi1_reduced(z) if stiff else phi1_series(z)
    dj = d_old + p * (dr + work)
    x = kap * dj
    poly, k = exp_reduced(min(max(x, lo), hi))
    # bit 0: the arithmetic is in range; bit 1: also no branch in tension (see _fast_pass)
    z_lo = -PHI1_STIFF if stiff else -_PHI1_SERIES
    ok = (z > z_lo) & (z < _PHI1_SERIES) & (x < hi) & (x > lo)
    flags = np.uint8(ok) * np.uint8(1 + 2 * (d_old >= 0.0))
    return dj, poly * pow2(k), p, flags, z <= -_PHI1_SERIES


@njit(inline="always", cache=True)
def _fast_branch_nodes(j, s, h, pb, uniform, se, sb, F, KT, Dj, Ej, fast, stiff):
    """Branch ``j`` of every node (:func:`_fast_branch`), in one loop: its extension and
    exponential into ``Dj``, ``Ej``, its force and tangent added to ``F``, ``KT``, its flags
    and-ed into ``fast``; returns whether some node's ``-z`` reached phi1's series range."""
    lo, hi = FAST_EXP_RANGE
    d_old, ekd, r0 = sb[0, j], sb[1, j], se[1]
    seen = False
    if uniform:
        kj, kob, kap = pb[0, j, 0], pb[2, j, 0], pb[1, j, 0]
        for i in range(s.shape[0]):
            dj, e, p, ok, beyond = _fast_branch(
                kob, kap, h, d_old[i], ekd[i], s[i] - r0[i], lo, hi, stiff
            )
            fast[i] &= ok
            seen |= beyond
            Dj[i], Ej[i] = dj, e
            F[i] += kj * dj * e
            KT[i] += kj * e * (1.0 + kap * dj) * p
    else:
        k_n, kob_n, kap_n = pb[0, j], pb[2, j], pb[1, j]
        for i in range(s.shape[0]):
            kj, kap = k_n[i], kap_n[i]
            dj, e, p, ok, beyond = _fast_branch(
                kob_n[i], kap, h, d_old[i], ekd[i], s[i] - r0[i], lo, hi, stiff
            )
            fast[i] &= ok
            seen |= beyond
            Dj[i], Ej[i] = dj, e
            F[i] += kj * dj * e
            KT[i] += kj * e * (1.0 + kap * dj) * p
    return seen


@njit(inline="always", cache=True)
def _fast_pass(s, h, inv_h, pe, pb, uniform, se, sb, F, KT, D, E, stiff, fast):
    """Evaluate every node at ``s`` as :func:`node` would: force ``F``, tangent ``KT``,
    and per branch the extension ``D`` and ``exp(kappa D)`` ``E``; mark in ``fast`` the
    nodes whose result can be committed as it is (phi1 in range, no exponential beyond
    the fast range, and either the loading condition of :func:`contact_advance` or a
    force at ``s`` that is not negative). While the pass runs, ``fast`` holds two bits per
    node: 1, the arithmetic is in range; 2, the node is also loading with no branch in
    tension.

    One loop over nodes per branch, on one-dimensional arrays without calls, so that it
    vectorises: with one parameter set (``uniform``) the parameters are loop constants,
    otherwise one set per node in order (``pid`` the identity, see
    :func:`tissuesim.rheology.elements.kernel_params`). Not for gated (two-phase)
    networks or jumps (``h = 0``). The exponential is :func:`_exp_reduced` (within 1 ulp
    of the node path's), its ``2^k`` built in a register (:func:`pow2`). phi1 is its
    series (bit for bit the node path's) or, in a branch marked in ``stiff`` ``(nb,)``,
    :func:`_phi1_reduced` (the same series where ``|z| < 0.02``, and ``-z`` up to
    :data:`PHI1_STIFF` within 2 ulp of the node path). A branch is marked, for good, at
    the first step where some node's ``-z`` reaches the series range, and that step's
    pass is repeated: every such node gets the reduced phi1, whatever the history, so a
    node's result depends on its own state only; the mark decides the cost alone."""
    n, nb = s.shape[0], pb.shape[1]
    lo, hi = FAST_EXP_RANGE
    x0 = se[0]
    for _attempt in range(2):  # again only if a branch became stiff (then it is marked)
        for i in range(n):
            fast[i] = np.uint8(1 + 2 * ((s[i] >= x0[i]) & (x0[i] >= 0.0)))
            F[i] = 0.0
            KT[i] = 0.0
        again = False
        for j in range(nb):
            Dj, Ej = D[j], E[j]
            # (constant last arguments: each inlined copy compiles to one loop, no select)
            if stiff[j]:
                _fast_branch_nodes(j, s, h, pb, uniform, se, sb, F, KT, Dj, Ej, fast, True)
            elif _fast_branch_nodes(j, s, h, pb, uniform, se, sb, F, KT, Dj, Ej, fast, False):
                stiff[j] = 1  # a node left phi1's series range: wide from now on
                again = True
        if not again:
            break
    for i in range(n):
        q = 0 if uniform else i
        a0 = pe[1, q] * s[i]
        fast[i] &= np.uint8(3 * ((a0 < hi) & (a0 > lo)))
        poly, k = exp_reduced(min(max(a0, lo), hi))
        e0 = poly * pow2(k)
        v = (s[i] - x0[i]) * inv_h
        F[i] += pe[0, q] * s[i] * e0 + pe[2, q] * v
        KT[i] += pe[0, q] * e0 * (1.0 + a0) + pe[2, q] * inv_h
        fast[i] = (fast[i] >> 1) | (fast[i] & np.uint8(F[i] >= 0.0))


@njit(inline="always", cache=True)
def _commit_fast_branches(sb, D, E, pb, uniform, fast, every):
    """The branch states of the nodes marked ``fast`` (``every``: all of them) from the
    fast pass's ``D, E``, with the branch force ``k D E`` (the product the pass summed),
    row by row (contiguous, a select per node: it vectorises; node by node the rows are
    strided: about 3 ns per branch and node, 100 us of a 15-branch 1024-node step)."""
    for j in range(sb.shape[1]):
        d, e, fj, Dj, Ej, k_n = sb[0, j], sb[1, j], sb[2, j], D[j], E[j], pb[0, j]
        if uniform:
            kj = k_n[0]
            for i in range(fast.shape[0]):
                old = not every and fast[i] == 0
                d[i] = d[i] if old else Dj[i]
                e[i] = e[i] if old else Ej[i]
                fj[i] = fj[i] if old else kj * Dj[i] * Ej[i]
        else:
            for i in range(fast.shape[0]):
                old = not every and fast[i] == 0
                d[i] = d[i] if old else Dj[i]
                e[i] = e[i] if old else Ej[i]
                fj[i] = fj[i] if old else k_n[i] * Dj[i] * Ej[i]


@njit(inline="always", cache=True)
def _contact_nodes(s, h, inv_h, pe, pb, pid, gated, se, sb, in_contact, F, KT, fast):
    nb = pb.shape[1]
    for i in range(s.shape[0]):
        q = pid[i]
        si = s[i]
        if fast[i]:  # evaluated by _fast_pass: commit (its branches are, already)
            se[2, i] = (si - se[0, i]) * inv_h
            se[0, i] = si
            se[1, i] = si
            se[3, i] = F[i]
            se[4, i] = KT[i]
            in_contact[i] = 1
            if not math.isfinite(F[i]):
                return 1
            continue
        x_old = se[0, i]
        relaxed = True  # no branch in tension
        at_rest = x_old == 0.0 and se[1, i] == 0.0
        for j in range(nb):
            dj = sb[0, j, i]
            relaxed = relaxed and dj >= 0.0
            at_rest = at_rest and dj == 0.0
        if si <= 0.0 and at_rest:
            in_contact[i] = 0
            se[2, i] = se[3, i] = 0.0
            continue
        if si >= x_old and x_old >= 0.0 and relaxed:
            f, _ = node(i, q, si, h, inv_h, pe, pb, gated, se, sb, True)
            in_contact[i] = 1
            if not math.isfinite(f):
                return 1
            continue
        if si > -math.inf:
            f, _ = node(i, q, si, h, inv_h, pe, pb, gated, se, sb, False)
            if f >= 0.0:
                f, _ = node(i, q, si, h, inv_h, pe, pb, gated, se, sb, True)
                in_contact[i] = 1
                if not math.isfinite(f):
                    return 1
                continue
        x = free_depth(i, q, si, h, inv_h, pe, pb, gated, se, sb)
        if not math.isfinite(x):
            return 2
        f, _ = node(i, q, x, h, inv_h, pe, pb, gated, se, sb, True)
        in_contact[i] = 0
        if not math.isfinite(f):
            return 1
        near_rest = abs(x) < 1e-15
        for j in range(nb):
            near_rest = near_rest and abs(sb[0, j, i]) < 1e-15
        if near_rest:
            se[:, i] = 0.0
            for j in range(nb):
                sb[0, j, i] = sb[2, j, i] = 0.0
                sb[1, j, i] = 1.0
    return 0


@njit(cache=True)
def run(t, x, pe, pb, pid, gated, out):
    """Forces ``out`` [N], ``(T, n)``, under depths ``x`` [m], ``(T, n)``, at times ``t`` [s].

    Starts from rest; the first sample is reached by a jump. Returns False as
    soon as a force is not finite (the caller raises), True otherwise.
    """
    n, nb = x.shape[1], pb.shape[1]
    se, sb = np.zeros((5, n)), np.zeros((3, nb, n))
    sb[1] = 1.0
    for s in range(t.shape[0]):
        h = t[s] - t[s - 1] if s > 0 else 0.0
        if not advance(x[s], h, pe, pb, pid, gated, se, sb):
            return False
        out[s] = se[3]
    return True


def new_state(n: int, nb: int) -> tuple[np.ndarray, np.ndarray]:
    """``(se, sb)`` at rest, undeformed."""
    sb = np.zeros((3, nb, n))
    sb[1] = 1.0
    return np.zeros((5, n)), sb


# ------------------------------------------------------------ sensitivities
SENS_E_ROWS = ("k0", "kappa0", "b0", "delta")
SENS_B_ROWS = ("k_at_fixed_k_over_b", "kappa", "k_over_b")
"""Rows of :func:`run_sensitivities`'s derivatives: the element's ``SENS_E_ROWS``, then
for every branch ``j`` the ``SENS_B_ROWS`` (row ``4 + r nb + j`` for branch row ``r``)."""


def _dphi1_series(z: float) -> float:
    """phi1'(z) for |z| < ``_PHI1_SERIES``: sum of n z^(n-1) / (n+1)!, to z^6 (truncation
    below 8 z^7 / 9! = 3e-17)."""
    p = 1.0 / 5760.0
    p = p * z + 1.0 / 840.0
    p = p * z + 1.0 / 144.0
    p = p * z + 1.0 / 30.0
    p = p * z + 1.0 / 8.0
    p = p * z + 1.0 / 3.0
    return p * z + 0.5


dphi1_series = njit(inline="always", cache=True)(_dphi1_series)


@njit(inline="always", cache=True)
def _phi1_and_slope(z):
    """(phi1(z), phi1'(z)); phi1 exactly as :func:`_phi1` computes it, so that the force of
    :func:`run_sensitivities` is bit for bit that of :func:`run`."""
    if abs(z) < _PHI1_SERIES:
        return phi1_series(z), dphi1_series(z)
    em1 = math.expm1(z)
    p = em1 / z
    return p, (em1 + 1.0 - p) / z  # phi1' = (e^z - phi1) / z


@njit(cache=True)
def run_sensitivities(t, x, pe, pb, pid, gated, out, dout):
    """:func:`run` with forward sensitivities: forces ``out`` [N] ``(T, n)`` and their
    derivatives ``dout`` ``(T, 4 + 3 nb, n)`` with respect to the kernel's parameters
    (rows :data:`SENS_E_ROWS`, then per branch :data:`SENS_B_ROWS`: ``k_j`` at fixed
    ``c_j = k_j / b_j``, ``kappa_j``, ``c_j``), in the units of force per unit of each.

    The derivatives are those of the discrete simulation: the exponential
    Rosenbrock-Euler step of :func:`node` differentiated as it is computed (the
    state ``e = exp(kappa d)`` is carried from the end of the last step, ``phi1`` and
    its slope, the gate ``r = max(x - delta, 0)``), with the branch extension's
    sensitivities ``dd/dkappa_j``, ``dd/dc_j``, ``dd/ddelta`` carried from step to
    step (a branch depends only on its own parameters and the gate). The force is
    bit for bit :func:`run`'s. Returns False as soon as a force is not finite.
    """
    n, nb = x.shape[1], pb.shape[1]
    d = np.zeros((nb, n))
    e = np.ones((nb, n))
    s_kap = np.zeros((nb, n))
    s_c = np.zeros((nb, n))
    s_del = np.zeros((nb, n))
    x_old = np.zeros(n)
    r_old = np.zeros(n)
    for s in range(t.shape[0]):
        h = t[s] - t[s - 1] if s > 0 else 0.0
        inv_h = 1.0 / h if h > 0.0 else 0.0
        total = 0.0
        for i in range(n):
            q = pid[i]
            xi = x[s, i]
            delta = pe[3, q]
            r_new = max(xi - delta, 0.0) if gated else xi
            dr = r_new - r_old[i]
            # d r / d delta: -1 where the gate is open
            ddr = (-1.0 if gated and xi > delta else 0.0) - (
                -1.0 if gated and x_old[i] > delta else 0.0
            )
            engaged = not gated or xi > delta
            f = 0.0
            f_del = 0.0
            for j in range(nb):
                k, kap, c = pb[0, j, q], pb[1, j, q], pb[2, j, q]
                d0, e0 = d[j, i], e[j, i]
                if h > 0.0:
                    a = -c * h * e0
                    work = a * d0
                    p, dp = _phi1_and_slope(kap * work + a)
                else:  # a jump: the springs follow, the dampers stay
                    a = 0.0
                    work = 0.0
                    p, dp = 1.0, 0.0
                dj = d0 + p * (dr + work)
                drive = dr + work
                # kappa_j: e depends on it explicitly and through d; z explicitly
                sk = s_kap[j, i]
                de = e0 * (kap * sk + d0)
                da = -c * h * de
                dwork = da * d0 + a * sk
                dz = work + kap * dwork + da
                sk_new = sk + dp * dz * drive + p * dwork
                # c_j = k_j / b_j: a explicitly
                sc = s_c[j, i]
                de = e0 * kap * sc
                da = -h * e0 - c * h * de
                dwork = da * d0 + a * sc
                dz = kap * dwork + da
                sc_new = sc + dp * dz * drive + p * dwork
                # delta: through the branch input r
                sd = s_del[j, i]
                de = e0 * kap * sd
                da = -c * h * de
                dwork = da * d0 + a * sd
                dz = kap * dwork + da
                sd_new = sd + dp * dz * drive + p * (ddr + dwork)
                fj, slope, ej = spring_scalar(k, kap, dj)
                if engaged:
                    f += fj
                    dout[s, 4 + j, i] = dj * ej
                    dout[s, 4 + nb + j, i] = slope * sk_new + fj * dj
                    dout[s, 4 + 2 * nb + j, i] = slope * sc_new
                    f_del += slope * sd_new
                else:
                    dout[s, 4 + j, i] = 0.0
                    dout[s, 4 + nb + j, i] = 0.0
                    dout[s, 4 + 2 * nb + j, i] = 0.0
                d[j, i], e[j, i] = dj, ej
                s_kap[j, i], s_c[j, i], s_del[j, i] = sk_new, sc_new, sd_new
            v = (xi - x_old[i]) * inv_h
            f0, _, e_0 = spring_scalar(pe[0, q], pe[1, q], xi)
            f += f0 + pe[2, q] * v
            out[s, i] = f
            dout[s, 0, i] = xi * e_0
            dout[s, 1, i] = f0 * xi
            dout[s, 2, i] = v
            dout[s, 3, i] = f_del
            x_old[i] = xi
            r_old[i] = r_new
            total += f
        if not math.isfinite(total):
            return False
    return True


# ---------------------------------------------------- quasi-linear viscoelasticity
@njit(cache=True)
def qlv_run(t, x, A, B, g_inf, g, tau, out):
    """Fung's quasi-linear viscoelastic force ``out`` [N] ``(T, n)`` under depths ``x`` [m]
    ``(T, n)`` at times ``t`` [s], from rest (the first sample reached by a jump).

    ``F(t) = int G(t - s) d sigma_e(x(s))``, ``sigma_e(x) = A (exp(B x) - 1)`` [N]
    (``A`` [N], ``B`` [1/m], ``(n,)``), ``G(t) = g_inf + sum_j g_j exp(-t / tau_j)``
    (``g``, ``tau`` [s] ``(nb, n)``). Each Prony term is a state ``h_j`` with
    ``h_j' = -h_j / tau_j + g_j sigma_e'``; over a step ``sigma_e`` is taken linear in
    time between its values at the two samples, and the step is then exact:

    ``h_j <- exp(-u) h_j + g_j (sigma_new - sigma_old) phi1(-u)``, ``u = h / tau_j``,

    (a jump: ``h_j += g_j (sigma_new - sigma_old)``). Exact for a linear elastic
    response under piecewise-linear depth (the generalized Maxwell model); second
    order in the step otherwise. Returns False as soon as a force is not finite.
    """
    n, nb = x.shape[1], g.shape[0]
    state = np.zeros((nb, n))
    sigma_old = np.zeros(n)
    for s in range(t.shape[0]):
        h = t[s] - t[s - 1] if s > 0 else 0.0
        total = 0.0
        for i in range(n):
            sigma = A[i] * math.expm1(B[i] * x[s, i])
            ds = sigma - sigma_old[i]
            f = g_inf[i] * sigma
            for j in range(nb):
                if h > 0.0:
                    u = h / tau[j, i]
                    hj = math.exp(-u) * state[j, i] + g[j, i] * ds * phi1_scalar(-u)
                else:
                    hj = state[j, i] + g[j, i] * ds
                state[j, i] = hj
                f += hj
            out[s, i] = f
            sigma_old[i] = sigma
            total += f
        if not math.isfinite(total):
            return False
    return True
