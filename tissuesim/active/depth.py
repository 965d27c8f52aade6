"""A buried inclusion's depth, from the force curves of presses at its centre.

The maps bury an inclusion by putting, under each node it covers, the healthy tissue's
top ``z`` of the column in series with the inclusion's element for the rest
(:func:`tissuesim.tissue.mixing.series`, docs/tissue-maps.md). The two sub-columns share
one force and their extensions add, so a buried inclusion's element stiffens with depth
differently from a surface one: at small indentation the series reads the linear series
of the two stiffnesses, deeper the thin healthy layer's exponent takes over. A press's
force curve ``F(x)`` over its ramp and hold therefore carries ``z`` in its shape, and
``F`` at the hold the combination of ``z`` and the ratio ``r`` that the map's contrast
shows.

The forward model of one press on the surface-element tissue, for an outline fitted by
:mod:`tissuesim.active.fit`: a point of the contact disc at distance ``rho`` from the
sphere's axis is touched when the probe's depth ``x(t)`` passes
``s = R - sqrt(R^2 - rho^2)`` and follows ``u(t) = max(x(t) - s, 0)``; inside the outline
it carries the buried element ``(z, r)``, outside the healthy one, and the press reads
``A`` times the sum, ``A`` the background's scale at the press. The contact disc is
collapsed onto :data:`S_NODES` touch offsets (linear in ``s``), so that one press costs
one batch of element simulations per hypothesis.

The estimate is Bayesian on a grid: ``z`` uniform on :data:`DEPTHS`, ``ln r`` uniform on
:data:`RATIOS` (the published lesion ratios' span), ``A`` profiled with a Gaussian prior
from the map's background plane (its fitted standard deviation at the press, and the
grid's ripple); each sample's noise is the
sensor's (quantisation and white noise) plus :data:`RIPPLE` of the force. The result is
the posterior mean and standard deviation of ``z`` with ``r`` marginalised.

How much a press can tell is set by the sensor: the thesis's 2.5 mN resolution against
the 5-35 mN a 3 mm sphere pressed 3 mm reads on the Table 4.6 liver
(docs/palpation-benchmark.md, section 6, gives the Fisher information per press).
"""

import functools
import math
from dataclasses import dataclass

import numpy as np

from tissuesim.active.footprint import QUADRATURE, contact_disc
from tissuesim.active.press import PressSetup
from tissuesim.errors import ProtocolError
from tissuesim.rheology.base import ModelParams, Network
from tissuesim.simulate import simulate_batch
from tissuesim.tissue import mixing
from tissuesim.tissue.regions import Disc

PRESS_DEPTHS = (3e-3, 2e-3)
"""[m] the depths of the presses made at an inclusion's centre (two depths, as the issue
asks; the 3 mm press's ramp also sweeps every shallower depth)."""

DEPTHS = np.arange(0.0, 10e-3 + 1e-9, 0.25e-3)
"""[m] the depth hypotheses: the surface to half the 20 mm column (uniform prior)."""

RATIOS = np.exp(np.linspace(math.log(1.1), math.log(20.0), 36))
"""The inclusion's stiffness-ratio hypotheses (uniform in ``ln r``): from a barely
stiffer lesion to beyond the 13-fold of Samani et al. 2007 (docs/inclusions.md)."""

S_NODES = 31
"""Touch offsets the contact disc is collapsed onto (0.1 mm apart for a 3 mm press)."""

RIPPLE = 0.005
"""Relative model error per sample: the 32 x 32 grid's ripple against the continuum
(0.3-0.5 % measured with an ideal sensor, tests/test_active_depth.py)."""

BACKGROUND_SD = 0.02
"""Prior standard deviation of ``ln A``, the background's scale at the press, where the
map's plane gives no standard deviation of its own: a healthy press reads its stiffness
to about 5 % through the thesis's sensor (5 mN against 2.5 mN steps), and the plane rests
on ten or more of them (rounded up)."""


@dataclass(frozen=True)
class DepthEstimate:
    """A buried inclusion's depth: the posterior ``mean`` and ``sd`` [m], the 95 %
    credible interval ``low, high`` [m], the most probable ratio ``ratio`` [-] at the
    posterior mode ``mode`` [m], and the posterior ``p`` over :data:`DEPTHS`."""

    mean: float
    sd: float
    low: float
    high: float
    mode: float
    ratio: float
    p: np.ndarray


@functools.cache
def hypotheses(base: ModelParams, column: float) -> Network:
    """The buried elements of every (depth, ratio) hypothesis, depth-major
    ``(DEPTHS.size * RATIOS.size,)``, per m^2 of surface, built as the maps build them."""
    h = mixing.arrays(base.network())
    inclusions = [mixing.arrays(base.scaled(float(r)).network()) for r in RATIOS]
    return Network.concat(
        [
            Network(
                **mixing.series(
                    h, i, Disc(stiffness_scale=2.0, depth=float(z)).healthy_fraction(column)
                )
            )
            for z in DEPTHS
            for i in inclusions
        ]
    )


def collapse(shape, at, depth: float, sphere: float) -> tuple:
    """The contact disc of a press to ``depth`` [m] at ``at`` [m]
    (:func:`~tissuesim.active.footprint.contact_disc`) on touch offsets: ``s`` [m]
    ``(S_NODES,)`` and the surface areas [m^2] inside ``shape`` (``a``; None: no shape)
    and outside it (``b``) that each offset stands for (linear shares)."""
    off, touch = contact_disc(sphere, depth)
    w = np.zeros(len(touch))
    if shape is not None:
        w = np.clip(shape.weight(off + np.asarray(at), None), 0.0, 1.0)
    s = np.linspace(0.0, depth, S_NODES)
    pos = touch / s[1]
    j = np.minimum(pos.astype(int), S_NODES - 2)
    frac = pos - j
    a, b = np.zeros(S_NODES), np.zeros(S_NODES)
    for out, share in ((a, w), (b, 1.0 - w)):
        np.add.at(out, j, share * (1 - frac))
        np.add.at(out, j + 1, share * frac)
    return s, a * QUADRATURE**2, b * QUADRATURE**2


def element_forces(net: Network, t: np.ndarray, x: np.ndarray, s: np.ndarray) -> np.ndarray:
    """[N/m^2] ``(T, net.n, s.size)``: every element of ``net`` touched at each offset
    ``s`` [m] by a probe at depths ``x`` [m] at times ``t`` [s]."""
    X = np.maximum(x[:, None] - s[None, :], 0.0)
    X = np.tile(X, (1, net.n))  # element-major: element i's offsets together
    f = simulate_batch(Network(**mixing.tile(mixing.arrays(net), s.size)), t, X)
    return f.reshape(t.size, net.n, s.size)


def press_forces(base: ModelParams, column: float, t, x, s) -> tuple[np.ndarray, np.ndarray]:
    """[N/m^2] every hypothesis's buried element ``(T, hypotheses, s.size)`` and the
    healthy one ``(T, s.size)`` at each touch offset ``s`` [m] of a press at depths ``x``
    [m] at times ``t`` [s]: the same for every press of a kinematic probe to one depth,
    so the last few are kept (the shape enters only through the offsets' areas)."""
    key = (base, float(column), t.tobytes(), x.tobytes(), s.tobytes())
    return _press_forces(key)


@functools.lru_cache(maxsize=4)
def _press_forces(key) -> tuple[np.ndarray, np.ndarray]:
    base, column, t, x, s = key
    t, x, s = (np.frombuffer(v) for v in (t, x, s))
    inside = element_forces(hypotheses(base, column), t, x, s)
    outside = element_forces(base.network(), t, x, s)[:, 0, :]
    return inside, outside


def curve_samples(curve) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A press's ramp and hold: time [s], depth [m], force reading [N] up to the hold's
    last sample (the retraction is left out: the sensor's lift-off is not modelled)."""
    end = int(np.flatnonzero(curve.x >= curve.x.max() - 1e-9)[-1])
    return curve.t[: end + 1], curve.x[: end + 1], curve.f[: end + 1]


def estimate_depth(
    curves: list,
    shape,
    base: ModelParams,
    setup: PressSetup,
    background: float,
    column: float,
    background_sd: float | None = None,
) -> DepthEstimate:
    """The depth of the inclusion ``shape`` (a fitted outline, module doc).

    Args:
        curves: the presses, each ``(at, t, x, f)``: where [m] ``(2,)``, and its ramp and
            hold (:func:`curve_samples`): time [s], probe depth [m], force reading [N].
        shape: the region (its ``weight``) the buried element fills.
        base: the healthy tissue's specific (per m^2) element.
        setup: the presses' setup (sphere, sensor, and the map's press for ``background``).
        background: the healthy secant stiffness [N/m] the setup's press reads at the
            presses (the map's background plane).
        column: the tissue's depth under the surface [m].
        background_sd: the standard deviation of ``ln background`` (None:
            :data:`BACKGROUND_SD`); the grid's :data:`RIPPLE` is added to it.
    """
    curves = [c for c in curves if c[3].max() > 0]  # a press below the sensor's step tells nothing
    if not curves:
        raise ProtocolError("a depth estimate needs at least one press that read a force")
    sensor = setup.sensor
    var_s = sensor.noise**2 + sensor.resolution**2 / 12.0
    nz, nr = DEPTHS.size, RATIOS.size
    mm = np.zeros(nz * nr)  # sum m^2 / var
    mf = np.zeros(nz * nr)  # sum m f / var
    ff = 0.0
    for at, t, x, f in curves:
        s, a, b = collapse(shape, at, float(x.max()), setup.sphere)
        inside, outside = press_forces(base, column, t, x, s)
        m = inside @ a + (outside @ b)[:, None]  # (T, hypotheses) [N]
        # the model's error relative to the force, floored at 1 % of the peak so that an
        # ideal sensor's untouched samples do not weigh infinitely
        var = var_s + (RIPPLE * np.maximum(f, 0.01 * f.max())) ** 2
        mm += np.sum(m * m / var[:, None], axis=0)
        mf += np.sum(m * f[:, None] / var[:, None], axis=0)
        ff += float(np.sum(f * f / var))
    A0 = background / healthy_secant(base, setup)
    # A profiled: the quadratic in A with its Gaussian prior (linearised in A about A0)
    sd_A = math.hypot(BACKGROUND_SD if background_sd is None else background_sd, RIPPLE)
    wA = 1.0 / (A0 * sd_A) ** 2
    A = (mf + wA * A0) / (mm + wA)
    chi2 = ff - 2 * A * mf + A * A * mm + wA * (A - A0) ** 2
    logl = -0.5 * chi2.reshape(nz, nr)
    logl -= logl.max()
    post = np.exp(logl)
    pz = post.sum(axis=1)
    pz /= pz.sum()
    mean = float(pz @ DEPTHS)
    sd = float(math.sqrt(max(pz @ (DEPTHS - mean) ** 2, 0.0)))
    cdf = np.cumsum(pz)
    low = float(np.interp(0.025, cdf, DEPTHS))
    high = float(np.interp(0.975, cdf, DEPTHS))
    iz, ir = np.unravel_index(int(np.argmax(post)), post.shape)
    return DepthEstimate(mean, sd, low, high, float(DEPTHS[iz]), float(RATIOS[ir]), pz)


@functools.cache
def healthy_secant(base: ModelParams, setup: PressSetup) -> float:
    """[N/m] the secant stiffness the setup's press reads on healthy tissue of unit
    scale, by the same forward model (the hold's mean force over its mean depth)."""
    dt = 1e-3
    ramp = setup.depth / setup.rate
    t = np.arange(0.0, ramp + setup.hold + dt / 2, dt)
    x = np.minimum(setup.rate * t, setup.depth)
    s, _, b = collapse(None, (0.0, 0.0), setup.depth, setup.sphere)
    f = element_forces(base.network(), t, x, s)[:, 0, :] @ b
    hold = t > ramp + 1e-12
    return float(f[hold].mean() / x[hold].mean())
