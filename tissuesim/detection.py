"""Stiffness maps from a scan, and the inclusion they reveal (centre, extent, confidence).

A :class:`StiffnessMap` holds one stiffness estimate per scan point: the mean
force reading over the point's hold over its mean depth [N/m] (a secant
stiffness of the probe's contact). :func:`detect` finds the stiffest
significant blob and measures it by moments, which undo the probe's blur
exactly for a linear superposition:

- the contrast ``C = S / S_bg - 1`` (``S_bg`` the median: the background is
  taken to cover more than half of the scan) is, under a probe on a
  surface-element tissue (each node its own element), the inclusion's
  excess stiffness field convolved with the probe's footprint (the share of
  the force each node under the probe carries, normalised). This is exact
  for a ``stiffness_scale`` inclusion at the surface (each node's force
  scales exactly) and approximate for another tissue or a buried one
  (their exponents differ, so the share changes a little);
- moments of a convolution add: the map's contrast-weighted covariance is
  the inclusion's plus the footprint's, ``Sigma_C = Sigma_inc + s_fp I``, and
  its centroid is the inclusion's;
- a uniform ellipse of semi-axes ``a, b`` has covariance ``diag(a^2, b^2)/4``,
  so its area is ``4 pi sqrt(det Sigma_inc)``; the zeroth moment over that
  area is its mean excess stiffness.

The footprint's per-axis second moment ``s_fp`` comes from the data
(:func:`footprint_variance_sphere`: a sphere's background force-depth ramp
gives it exactly, for any element law) or the geometry (a flat punch of side
``a``: ``a^2 / 12``, on a grid fine enough that the punch always covers the
same nodes).

Significance: ``z = C / sigma`` with ``sigma`` the larger of the robust
spread of the contrast (1.4826 x its median absolute deviation), the median
measurement noise of the points, and :data:`SIGMA_FLOOR` (a noise-free map's
own ripple). A detection
needs ``z >= threshold`` and ``C >= min_contrast``; its confidence is the
probability that no point of a noise-only map reaches its peak z
(``Phi(z)^n``, independent Gaussian noise).
"""

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from scipy.integrate import cumulative_trapezoid
from scipy.special import ndtr

from tissuesim.errors import ParameterError

THRESHOLD = 6.0
"""Peak significance [noise standard deviations] a detection needs (false alarms at
Gaussian noise: 1e-9 per point)."""

MIN_CONTRAST = 0.05
"""Smallest relative stiffness excess a detection needs (5 %)."""

SIGMA_FLOOR = 0.005
"""Least relative noise assumed for the contrast: a noise-free map has its own ripple (the
default scan of the uniform liver, a 3 mm sphere 3 mm deep on 32 x 32 nodes, spans 1.05 %
peak to peak: the probe over the discrete grid, 0.2 %, and the neighbours' faint dents)."""

WINDOW_Z = 2.0
"""Significance down to which points join the moment window (then one ring more)."""


@dataclass(frozen=True, eq=False)
class StiffnessMap:
    """Stiffness estimates on a raster of scan points.

    Attributes:
        x, y: point positions relative to the patch centre [m], ``(n,)``, row-major
            (``shape[0]`` rows along y, ``shape[1]`` columns along x).
        stiffness: secant stiffness [N/m] (mean force / mean depth), ``(n,)``.
        noise: standard error of each stiffness [N/m] (0: unknown).
        depth: mean depth of each estimate [m]; force: mean force reading [N].
        shape: (rows, cols) of the raster.
        spacing: (dx, dy) [m] between neighbouring points.
        footprint_var: per-axis second moment of the probe's footprint [m^2] (None:
            unknown; the area is then not estimated).
        params: local parameters per point (name -> ``(n,)``, SI), e.g. fitted ones.
    """

    x: np.ndarray
    y: np.ndarray
    stiffness: np.ndarray
    noise: np.ndarray
    depth: np.ndarray
    force: np.ndarray
    shape: tuple[int, int]
    spacing: tuple[float, float]
    footprint_var: float | None = None
    params: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = self.shape[0] * self.shape[1]
        for name in ("x", "y", "stiffness", "noise", "depth", "force"):
            if np.shape(getattr(self, name)) != (n,):
                raise ParameterError(name, f"needs {n} values for a {self.shape} raster")
        if not all(s > 0 for s in self.spacing):
            raise ParameterError("spacing", f"must be > 0 m, got {self.spacing}")

    @property
    def n(self) -> int:
        return self.x.size

    def grid(self, values: np.ndarray) -> np.ndarray:
        """``values`` ``(n,)`` as the raster image ``shape`` (row 0 at the lowest y)."""
        return np.asarray(values).reshape(self.shape)


@dataclass(frozen=True)
class Detection:
    """What :func:`detect` found (SI).

    Attributes:
        found: a significant stiff region exists.
        centre: its contrast-weighted centroid [m] (NaN when not found).
        covariance: its covariance with the footprint removed [m^2] ``(2, 2)``.
        area: ``4 pi sqrt(det covariance)`` [m^2] (NaN: no footprint, or smaller than
            the probe resolves).
        semi_axes: of the equivalent uniform ellipse [m]; angle: of the first from x [rad].
        contrast: mean relative stiffness excess over that area (ratio - 1).
        peak_contrast: largest contrast in the map; z_peak: its significance.
        sigma: the contrast noise used.
        confidence: 1 - chance that noise alone reaches ``z_peak`` somewhere in the map.
        points: indices of the points above threshold; window: of the moment window.
        touches_edge: the moment window reaches the raster's edge (the blob may be cut).
    """

    found: bool
    centre: tuple[float, float]
    covariance: tuple[tuple[float, float], tuple[float, float]]
    area: float
    semi_axes: tuple[float, float]
    angle: float
    contrast: float
    peak_contrast: float
    z_peak: float
    sigma: float
    confidence: float
    points: tuple[int, ...] = ()
    window: tuple[int, ...] = ()
    touches_edge: bool = False

    def summary(self) -> dict:
        """JSON-ready (SI; NaN as None)."""

        def clean(v):
            if isinstance(v, tuple | list):
                return [clean(a) for a in v]
            return None if isinstance(v, float) and not math.isfinite(v) else v

        d = {
            k: clean(getattr(self, k))
            for k in (
                "found",
                "centre",
                "area",
                "semi_axes",
                "angle",
                "contrast",
                "peak_contrast",
                "z_peak",
                "sigma",
                "confidence",
                "touches_edge",
            )
        }
        d["covariance"] = clean(self.covariance)
        d["points"] = list(self.points)
        return {
            "centre_m": d.pop("centre"),
            "area_m2": d.pop("area"),
            "semi_axes_m": d.pop("semi_axes"),
            "angle_rad": d.pop("angle"),
            "covariance_m2": d.pop("covariance"),
            **d,
        }


def footprint_variance_sphere(
    depth: np.ndarray, force: np.ndarray, radius: float, force_end: float | None = None
) -> float:
    """Per-axis second moment [m^2] of a sphere's footprint at the end of a ramp, from the
    background force-depth ramp ``force`` [N] at ``depth`` [m] (from 0, increasing), and
    optionally a better estimate of the force at its end [N] (e.g. the mean of readings at
    the start of the hold; default: a fit of the ramp's last fifth).

    Each node under a sphere of radius ``R`` pressed at a constant rate is the same
    element pressed from rest, later the further out it is: its force is ``f(u)``
    of its own depth ``u = d - h(r)``, ``h = R - sqrt(R^2 - r^2)``. With
    ``r dr = (R - h) dh`` the ramp force is ``F(d) = 2 pi int_0^d f(u) (R - d + u) du``,
    so ``G = int f`` solves ``R G' - G = F' / (2 pi)``:
    ``2 pi R G(d) = F(d) + (e^{d/R}/R) int_0^d e^{-s/R} F(s) ds``; the second moment
    ``int r^2 f 2 pi r dr`` then follows from ``G`` by parts. Exact in the continuum
    for any element law (nodes start at rest, no lateral coupling); on a 32 x 32 grid
    of 20 mm it matches the nodes' own moment to 0.2 % (3 mm sphere, 3 mm deep).
    """
    d = np.asarray(depth, dtype=float)
    F = np.asarray(force, dtype=float)
    R = float(radius)
    if d.size < 3 or np.any(np.diff(d) <= 0) or d[0] < 0:
        raise ParameterError("depth", "a footprint needs a ramp of increasing depths from 0")
    if d[0] > 0:  # the ramp starts at the surface, where the force is 0
        d, F = np.concatenate([[0.0], d]), np.concatenate([[0.0], F])
    d0 = d[-1]
    F_end = _end_value(d, F) if force_end is None else float(force_end)
    if not (0 < d0 <= R * (1 + 1e-6)) or not F_end > 0:
        raise ParameterError("depth", "the ramp must end within the sphere, pressing")
    J = cumulative_trapezoid(np.exp(-d / R) * F, d, initial=0.0)
    G = (F + np.exp(d / R) / R * J) / (2 * math.pi * R)
    h = d0 - d
    dP_dh = 2 * (R - h) ** 2 - 2 * R * h + h * h  # d/dh of h (2R - h)(R - h)
    M2 = 2 * math.pi * np.trapezoid(G * dP_dh, d)
    return float(M2 / (2 * F_end))


def _end_value(d: np.ndarray, F: np.ndarray) -> float:
    """``F(d[-1])`` from a quadratic fit of ``ln F`` over the last fifth of the ramp: a
    reading is noisy, and a progressive force is nearly exponential there (a fit of F
    itself was 0.3 % off for the liver); the integrals average the noise themselves."""
    tail = d >= 0.8 * d[-1]
    if tail.sum() < 6:
        return float(F[-1])
    x = d[tail] - d[-1]
    if np.all(F[tail] > 0):
        return float(np.exp(np.polyval(np.polyfit(x, np.log(F[tail]), 2), 0.0)))
    return float(np.polyval(np.polyfit(x, F[tail], 2), 0.0))


def footprint_variance_flat(side: float) -> float:
    """Per-axis second moment [m^2] of a square flat punch of side ``side`` [m]."""
    return side * side / 12.0


def detect(
    m: StiffnessMap, threshold: float = THRESHOLD, min_contrast: float = MIN_CONTRAST
) -> Detection:
    """The stiffest significant region of ``m`` (module doc), or ``found=False``."""
    S = np.asarray(m.stiffness, dtype=float)
    valid = np.isfinite(S) & (S > 0)
    if valid.sum() < 3:
        raise ParameterError("stiffness", "a map needs at least 3 valid points")
    S_bg = float(np.median(S[valid]))
    C = np.where(valid, S / S_bg - 1.0, 0.0)
    mad = 1.4826 * float(np.median(np.abs(C[valid] - np.median(C[valid]))))
    measured = float(np.median(np.asarray(m.noise)[valid] / S_bg))
    sigma = max(mad, measured, SIGMA_FLOOR)
    z = np.where(valid, C / sigma, 0.0)
    peak = int(np.argmax(z))
    z_peak = float(z[peak])
    confidence = float(ndtr(z_peak) ** valid.sum())
    nan2 = (math.nan, math.nan)
    lost = Detection(
        False,
        nan2,
        (nan2, nan2),
        math.nan,
        nan2,
        math.nan,
        math.nan,
        float(C.max()),
        z_peak,
        sigma,
        confidence,
    )
    hot = (z >= threshold) & (C >= min_contrast)
    if not hot[peak]:
        return lost
    shape = m.shape
    component = _component(m.grid(hot), peak, shape)
    window = _component(m.grid(z >= WINDOW_Z), peak, shape)
    window = ndimage.binary_dilation(window, structure=np.ones((3, 3), dtype=bool))
    w = np.where(window.ravel() & valid, np.maximum(C, 0.0), 0.0)
    cell = m.spacing[0] * m.spacing[1]
    xy = np.column_stack([m.x, m.y])
    mu = (w[:, None] * xy).sum(axis=0) / w.sum()
    r = xy - mu
    cov = (w[:, None, None] * r[:, :, None] * r[:, None, :]).sum(axis=0) / w.sum()
    area, axes, angle = math.nan, nan2, math.nan
    excess = math.nan
    if m.footprint_var is not None:
        inc = cov - m.footprint_var * np.eye(2)
        evals, evecs = np.linalg.eigh(inc)
        if evals[0] > 0:
            area = 4 * math.pi * math.sqrt(evals[0] * evals[1])
            axes = (2 * math.sqrt(evals[1]), 2 * math.sqrt(evals[0]))
            angle = float(math.atan2(evecs[1, 1], evecs[0, 1]))
            excess = float(w.sum() * cell / area)
        cov = inc
    edge = np.zeros(shape, dtype=bool)
    edge[0, :] = edge[-1, :] = edge[:, 0] = edge[:, -1] = True
    return Detection(
        True,
        (float(mu[0]), float(mu[1])),
        tuple(map(tuple, cov.tolist())),
        area,
        axes,
        angle,
        excess,
        float(C.max()),
        z_peak,
        sigma,
        confidence,
        tuple(np.flatnonzero(component.ravel()).tolist()),
        tuple(np.flatnonzero(window.ravel()).tolist()),
        bool((window & edge).any()),
    )


def _component(mask: np.ndarray, peak: int, shape) -> np.ndarray:
    """The 4-connected part of ``mask`` holding the point ``peak``."""
    labels, _ = ndimage.label(mask)
    lab = labels.ravel()[peak]
    return labels == lab if lab else np.zeros(shape, dtype=bool)


def contrast(m: StiffnessMap) -> np.ndarray:
    """``S / median(S) - 1`` of every point, ``(n,)``."""
    S = np.asarray(m.stiffness, dtype=float)
    return S / float(np.median(S[np.isfinite(S)])) - 1.0


# ------------------------------------------------------------ ground truth
def compare(det: Detection, m: StiffnessMap, truth, grid) -> dict:
    """Against a known :class:`~tissuesim.tissue.maps.TissueMap` ``truth`` on ``grid``: the nearest
    stiff region's localisation error [m], area error (fraction of its area), and the
    map's contrast-to-noise ratio ``(mean S_in - mean S_out) / std S_out`` (in: points
    inside the region; out: points whose probe footprint, of radius two footprint
    standard deviations, misses every region)."""
    patch = grid.size
    incl = truth.inclusions(patch)
    out = {
        "true_centre_m": None,
        "true_area_m2": None,
        "localisation_error_m": None,
        "area_error_fraction": None,
        "cnr": None,
        "region": None,
    }
    if not incl:
        return out
    if det.found:
        c = np.asarray(det.centre)
        best = min(incl, key=lambda r: float(np.linalg.norm(r["centre_m"] - c)))
    else:
        best = incl[0]
    out["region"] = best["name"]
    out["true_centre_m"] = [float(v) for v in best["centre_m"]]
    out["true_area_m2"] = float(best["area_m2"])
    if det.found:
        out["localisation_error_m"] = float(np.linalg.norm(best["centre_m"] - c))
        if math.isfinite(det.area):
            out["area_error_fraction"] = float(det.area / best["area_m2"] - 1.0)
    xy = np.column_stack([m.x, m.y])
    inside = best["region"].weight(xy, patch) >= 0.5
    reach = 2 * math.sqrt(m.footprint_var) if m.footprint_var else max(m.spacing)
    ring = [(0.0, 0.0)] + [
        (reach * math.cos(a), reach * math.sin(a))
        for a in np.linspace(0, 2 * math.pi, 16, endpoint=False)
    ]
    touched = np.zeros(m.n, dtype=bool)
    for r in incl:
        for off in ring:
            touched |= r["region"].weight(xy + off, patch) > 0
    S = np.asarray(m.stiffness, dtype=float)
    if inside.any() and (~touched).sum() >= 2:
        bg = S[~touched]
        out["cnr"] = float((S[inside].mean() - bg.mean()) / bg.std(ddof=1))
    return out


# ------------------------------------------------------- local parameters
def local_parameters(
    curves: list, model: str, seed: int = 0, starts: int = 2, screen: int = 16
) -> dict[str, np.ndarray]:
    """Fit ``model`` to every point's press (:func:`tissuesim.fit.prepare` and
    :func:`tissuesim.fit.fit`: the curve's own depth history, every sample): the
    lumped parameters of the probe's contact [SI] per point, ``name -> (n,)``, plus
    ``rmse_fraction`` (of each curve's peak). A parameter the data leave undetermined
    (the fit's flag: relative standard error above 50 %, or a flat direction: e.g. a
    damper during a hold too short to relax) is NaN; so is every parameter of a point
    without a curve. Costs one fit per point (0.05 s for kelvin-voigt, 0.4 s for
    wiechert, several seconds for kelvin on a 1.4 s press, measured)."""
    from tissuesim import fit

    out: dict[str, np.ndarray] = {}
    rmse = np.full(len(curves), np.nan)
    for j, curve in enumerate(curves):
        if curve is None or curve.t.size < 4:
            continue
        result = fit.fit(model, [fit.prepare(curve)], starts=starts, screen=screen, seed=seed)
        for name, value in result.model.as_dict().items():
            out.setdefault(name, np.full(len(curves), np.nan))[j] = (
                np.nan if name in result.undetermined else value
            )
        rmse[j] = result.curves[0].rmse_fraction_of_peak
    out["rmse_fraction"] = rmse
    return out


# ------------------------------------------------------------------ outputs
def map_table(m: StiffnessMap, det: Detection, truth=None, grid=None) -> dict[str, np.ndarray]:
    """The map's CSV columns (SI units in the names): position, depth, force, stiffness
    and its standard error, contrast, significance, membership of the detection, the
    ground-truth stiffness ratio at each point (with ``truth``), local parameters."""
    C = contrast(m)
    inside = np.zeros(m.n)
    inside[list(det.points)] = 1.0
    cols = {
        "x_m": m.x,
        "y_m": m.y,
        "depth_m": m.depth,
        "force_N": m.force,
        "stiffness_N_per_m": m.stiffness,
        "stiffness_se_N_per_m": m.noise,
        "contrast": C,
        "z": C / det.sigma,
        "detected": inside,
    }
    if truth is not None:
        xy = np.column_stack([m.x, m.y])
        cols["true_ratio"] = truth.stiffness_ratio(xy, grid.size, grid.thickness)
    for name, values in m.params.items():
        cols[f"fit_{name}"] = values
    return cols
