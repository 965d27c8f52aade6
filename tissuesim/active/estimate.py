"""The stiffness map a set of presses gives, and the inclusions it shows.

The observation of a press is its secant stiffness ``S`` [N/m]. The map models
``y = ln S`` as a smooth background plane (the tissue may stiffen gradually, which is
not an inclusion) plus a Gaussian-process excess:

- the background: a plane through the 25 % quantile of ``y`` (scikit-learn's
  ``QuantileRegressor``), so that up to three quarters of the presses may sit on
  inclusions without lifting it;
- the excess ``r = y - plane``: scikit-learn's ``GaussianProcessRegressor`` with a
  squared-exponential kernel (length scale 0.75-6 mm, the probe's blur is about its
  3 mm contact radius; hyperparameters by maximum likelihood) and each press's own
  noise (its standard error, known, plus :data:`RIPPLE`); its posterior mean ``mu``
  and standard deviation ``sd`` on a 0.5 mm grid of the scan area;
- the contrast ``exp(mu) - 1``; an inclusion is where it exceeds the level ``h``: half
  the peak contrast (the half maximum of a blurred blob), at least :data:`MIN_CONTRAST`;
- a detection ("found") needs the peak's lower bound ``mu - 2 sd`` above
  ``ln(1 + MIN_CONTRAST)``; with none, the map shows no inclusion;
- the boundary uncertainty: the area where the classification is ambiguous,
  ``|mu - h| < BETA sd`` [m^2] (the stopping rule's quantity);
- with the press's footprint, the inclusions found are then fitted through the forward
  model of a press (:mod:`tissuesim.active.fit`) and their outlines are the fitted
  shapes: the half maximum of a map blurred by a 3 mm contact disc sits inside a 6-10 mm
  inclusion and outside a 2 mm one (:meth:`tissuesim.active.footprint.Footprint.edge_fraction`);
- the margin region: the points whose probability of lying inside a fitted inclusion,
  ``P(inside)``, is at least :data:`MARGIN_PROBABILITY`, from :data:`MARGIN_DRAWS` draws of
  the fitted shapes from their parameters' distribution (:meth:`tissuesim.active.fit.Fit.sample`),
  and the best estimate (the fitted outlines) itself; without a fit (no footprint,
  nothing found) it is the best estimate.
"""

import functools
import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from tissuesim.errors import ParameterError

MIN_CONTRAST = 0.10
"""Smallest relative stiffness excess called an inclusion (10 %)."""

LEVEL = 0.5
"""The inclusion's boundary: this fraction of the peak contrast (the half maximum)."""

BETA = 1.96
"""Posterior standard deviations of the ambiguity band (95 %)."""

Z_FOUND = 2.0
"""The peak's lower bound ``mu - Z_FOUND sd`` must clear the least contrast."""

EVAL_SPACING = 0.5e-3
"""[m] spacing of the grid the map is evaluated on."""

BACKGROUND_QUANTILE = 0.25
"""Quantile of ``ln S`` the background plane goes through."""

MARGIN_PROBABILITY = 0.05
"""The margin region leaves a point out only where the fit is at least 95 % sure that it
is healthy: ``P(inside) < 0.05``, the one-sided 95 % of a confidence bound (the margin
guards against one error, an inclusion left out). Chosen on that principle, not on the
phantoms; a true boundary point is then left out in about 5 % of runs."""

MARGIN_DRAWS = 1000
"""Draws of the fitted shapes behind ``P(inside)``: its Monte-Carlo error at
:data:`MARGIN_PROBABILITY` is ``sqrt(0.05 0.95 / 1000)``, 0.007."""

MARGIN_SEED = 0
"""Seed of the draws' own generator, made afresh each estimate: the same draws every time,
so that the margin is a function of the presses (a rescore reproduces it) and the map's
generator, which the strategies share, is not touched."""


def eval_grid(half_width: float, spacing: float = EVAL_SPACING) -> tuple[np.ndarray, tuple]:
    """Points [m] ``(n, 2)`` covering +-``half_width`` [m], row-major, and the grid shape."""
    n = int(round(2 * half_width / spacing)) + 1
    v = np.linspace(-half_width, half_width, n)
    gx, gy = np.meshgrid(v, v)
    return np.column_stack([gx.ravel(), gy.ravel()]), (n, n)


def background(xy: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Coefficients ``(c, a_x, a_y)`` of the background plane of ``y`` at ``xy`` [m]
    (module doc); a constant at the quantile with fewer than 6 points."""
    if y.size < 6:
        return np.array([float(np.quantile(y, BACKGROUND_QUANTILE)), 0.0, 0.0])
    from sklearn.linear_model import QuantileRegressor

    q = QuantileRegressor(quantile=BACKGROUND_QUANTILE, alpha=0.0, solver="highs")
    q.fit(xy * 1e3, y)  # [mm]: a well-scaled problem
    return np.array([float(q.intercept_), *(q.coef_ * 1e3)])


@dataclass(eq=False)
class GPMap:
    """A fitted map: :meth:`predict` the excess ``mu, sd`` (of ``ln S``) at points."""

    plane: np.ndarray
    gp: object
    noise_sd: float

    def predict(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(1):
            mu, sd = self.gp.predict(xy * 1e3, return_std=True)
        return np.asarray(mu), np.asarray(sd)


KERNEL_BOUNDS = {"amplitude": (1e-4, 10.0), "length_mm": (0.75, 6.0)}
"""Hyperparameter bounds: excess variance (of ln S), length scale [mm]."""

RIPPLE = 0.005
"""Relative stiffness noise every press has besides its sensor's: the probe over the
discrete grid (tissuesim.detection.SIGMA_FLOOR, 0.5 %)."""


def noise_variance(presses) -> np.ndarray:
    """Each press's noise variance of ``ln S``: its own standard error and :data:`RIPPLE`."""
    S = np.array([p.stiffness for p in presses])
    return (np.array([p.stiffness_se for p in presses]) / S) ** 2 + RIPPLE**2


def fit_map(presses, rng: np.random.Generator, start: GPMap | None = None) -> GPMap:
    """The map of ``presses`` (at least 2): hyperparameters by maximum likelihood, from two
    restarts drawn from ``rng``, or (``start``) from a previous map's without restarts (a
    strategy refitting after every press)."""
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel
    from threadpoolctl import threadpool_limits

    if len(presses) < 2:
        raise ParameterError("presses", "a map needs at least 2 presses")
    xy = np.array([(p.x, p.y) for p in presses])
    S = np.array([p.stiffness for p in presses])
    if not np.all(np.isfinite(S) & (S > 0)):
        raise ParameterError("stiffness", "every press must measure a stiffness > 0")
    y = np.log(S)
    plane = background(xy, y)
    r = y - (plane[0] + xy @ plane[1:])
    # the noise is known, not fitted: fitted, sparse presses on a small inclusion are
    # explained away as noise
    var = noise_variance(presses)
    b = KERNEL_BOUNDS
    kernel = ConstantKernel(0.1, b["amplitude"]) * RBF(1.5, b["length_mm"])
    if start is not None:
        kernel = start.gp.kernel_
    gp = GaussianProcessRegressor(
        kernel,
        alpha=var,
        n_restarts_optimizer=0 if start else 2,
        random_state=int(rng.integers(2**31)),
    )
    with warnings.catch_warnings(), threadpool_limits(1):  # 30 points: threads only cost
        warnings.simplefilter("ignore", ConvergenceWarning)
        gp.fit(xy * 1e3, r)
    return GPMap(plane, gp, float(np.sqrt(np.median(var))))


def detected(mu: np.ndarray, sd: np.ndarray) -> bool:
    """The map shows an inclusion (module doc): at the peak of the excess ``mu`` its lower
    bound ``mu - Z_FOUND sd`` clears the least contrast."""
    peak = int(np.argmax(mu))
    return bool(mu[peak] - Z_FOUND * sd[peak] >= math.log1p(MIN_CONTRAST))


def level(mu: np.ndarray) -> float:
    """The implicit level ``h`` of ``ln S`` excess (module doc)."""
    peak = math.expm1(float(mu.max()))
    return math.log1p(max(LEVEL * peak, MIN_CONTRAST))


@dataclass(frozen=True, eq=False)
class MapEstimate:
    """What the map shows on its evaluation grid.

    Attributes:
        xy: the evaluation points [m] ``(n, 2)``; shape: their grid's.
        mu, sd: posterior excess of ``ln S`` and its standard deviation ``(n,)``.
        h: the level; found: a significant inclusion exists.
        mask: points called inclusion ``(n,)`` (all False when not found).
        components: per estimated inclusion, its centroid [m], area [m^2] and points
            (``mask``).
        boundary_uncertainty: the ambiguous area [m^2].
        peak_contrast: ``exp(max mu) - 1``.
        fitted: the outlines fitted through the press's footprint
            (:class:`tissuesim.active.fit.Fit`), or None (no footprint, nothing found).
    """

    xy: np.ndarray
    shape: tuple
    mu: np.ndarray
    sd: np.ndarray
    h: float
    found: bool
    mask: np.ndarray
    components: list
    boundary_uncertainty: float
    peak_contrast: float
    fitted: object = None

    @functools.cached_property  # on demand: a strategy's estimate never needs it
    def p_inside(self) -> np.ndarray | None:
        """Per point, the probability that it lies inside a fitted inclusion ``(n,)``
        (:func:`inside_probability`), or None without a fit (or its covariance)."""
        if self.fitted is None or self.fitted.cov is None:
            return None
        return inside_probability(self.fitted, self.xy)

    @property
    def margin(self) -> np.ndarray:
        """Points in the margin region ``(n,)``: ``P(inside) >=`` :data:`MARGIN_PROBABILITY`
        or in ``mask`` (module doc); ``mask`` itself without a fit."""
        if self.p_inside is None:
            return self.mask
        return self.mask | (self.p_inside >= MARGIN_PROBABILITY)


def estimate(
    presses,
    half_width: float,
    rng: np.random.Generator,
    gp_map: GPMap | None = None,
    footprint=None,
    radius_starts: tuple | None = None,
) -> MapEstimate:
    """The map of ``presses`` on the scan area +-``half_width`` [m] (module doc); with the
    press's ``footprint`` (:class:`tissuesim.active.footprint.Footprint`), the outlines of
    the inclusions it detects are fitted through it (:mod:`tissuesim.active.fit`;
    ``radius_starts``: its starts, default :data:`~tissuesim.active.fit.RADIUS_STARTS`)."""
    gp_map = gp_map or fit_map(presses, rng)
    xy, shape = eval_grid(half_width)
    mu, sd = gp_map.predict(xy)
    h = level(mu)
    cell = EVAL_SPACING**2
    floor = math.log1p(MIN_CONTRAST)
    ambiguous = np.abs(mu - h) < BETA * sd
    found = detected(mu, sd)
    mask = np.zeros(mu.size, dtype=bool)
    components = []
    if found:
        labels, n = ndimage.label((mu >= h).reshape(shape))
        labels = labels.ravel()
        for k in range(1, n + 1):
            part = labels == k
            if not np.any(mu[part] - Z_FOUND * sd[part] >= floor):
                continue  # not significant on its own
            mask |= part
            w = np.expm1(mu[part])
            components.append(
                {
                    "centre_m": (w[:, None] * xy[part]).sum(axis=0) / w.sum(),
                    "area_m2": float(part.sum() * cell),
                    "mask": part,
                }
            )
    fitted = None
    if components and footprint is not None:
        fitted, mask, components = fitted_outlines(
            presses, footprint, gp_map, xy, mu, components, radius_starts
        )
    return MapEstimate(
        xy,
        shape,
        mu,
        sd,
        h,
        found and bool(components),
        mask,
        components,
        float(ambiguous.sum() * cell),
        float(math.expm1(mu.max())),
        fitted,
    )


def inside(shapes: list, xy: np.ndarray) -> np.ndarray:
    """Per point ``xy`` [m] ``(n, 2)``: inside one of ``shapes`` (its weight >= 0.5, as the
    truth's)."""
    out = np.zeros(xy.shape[0], dtype=bool)
    for s in shapes:
        out |= s.weight(xy, None) >= 0.5
    return out


def inside_probability(
    f, xy: np.ndarray, draws: int = MARGIN_DRAWS, rng: np.random.Generator | None = None
) -> np.ndarray:
    """Per point ``xy`` [m] ``(n, 2)``, the probability that it lies inside one of the
    inclusions of fit ``f`` (:class:`tissuesim.active.fit.Fit`): the fraction of ``draws``
    of its shapes (:meth:`~tissuesim.active.fit.Fit.sample`, from ``rng``, default one
    seeded with :data:`MARGIN_SEED`) that contain it. Monte Carlo rather than a
    linearisation: ``P`` is wanted where it is small, in the tail, where a boundary linear
    in the parameters (the radius is ``exp`` of one) and the union of overlapping shapes
    are poor approximations; 1000 draws on the 25 x 25 grid take about 70 ms, paid only
    when the margin is asked for (:attr:`MapEstimate.p_inside`)."""
    rng = np.random.default_rng(MARGIN_SEED) if rng is None else rng
    count = np.zeros(xy.shape[0])
    for shapes in f.sample(draws, rng):
        count += inside(shapes, xy)
    return count / draws


def fitted_outlines(presses, footprint, gp_map: GPMap, xy, mu, components, radius_starts=None):
    """The fit, mask and components of the inclusions fitted to ``presses``
    (:func:`tissuesim.active.fit.fit`), started from the map's ``components``."""
    from tissuesim.active.fit import fit

    starts = [
        (c["centre_m"], math.sqrt(c["area_m2"] / math.pi), float(np.expm1(mu[c["mask"]].max())))
        for c in components
    ]
    kw = {} if radius_starts is None else {"radius_starts": radius_starts}
    f = fit(presses, footprint, starts, gp_map.plane, np.sqrt(noise_variance(presses)), **kw)
    mask = np.zeros(xy.shape[0], dtype=bool)
    out = []
    for s in f.shapes:
        part = inside([s], xy)
        mask |= part
        out.append(
            {
                "centre_m": np.asarray(s.center),
                "area_m2": math.pi * s.semi_axes[0] * s.semi_axes[1],
                "mask": part,
                "contrast": s.stiffness_scale - 1.0,
            }
        )
    return f, mask, out
