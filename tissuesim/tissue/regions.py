"""The regions of a tissue map: where another tissue replaces the base, and what it is.

A disc, an ellipse, a polygon or a greyscale image, each with its own library
entry or a stiffness scale of the base, a smooth transition width centred on
its boundary, and an optional burial depth and thickness
(:mod:`tissuesim.tissue.maps` combines them; :mod:`tissuesim.tissue.mixing` says
how a node's element is formed).
"""

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tissuesim.errors import TissueMapError
from tissuesim.rheology import ModelParams


@dataclass(frozen=True)
class Region(ABC):
    """Where another tissue replaces the base, and what it is.

    Attributes:
        tissue: specific (per m^2) parameters of the region's tissue (a library
            entry), or None to use the base times ``stiffness_scale``.
        stiffness_scale: factor on the base's springs and dampers (its
            relaxation times are kept: the force response scales exactly), or
            None when ``tissue`` is given.
        transition: width of the smooth edge [m], centred on the boundary (0:
            sharp, decided at the node).
        depth: depth of the region's top below the surface [m] (0: at the surface).
        thickness: the region's extent in depth [m] (None: to the bottom of the
            tissue).
        name: label (reports); source: where its stiffness comes from; tissue_name:
            the library entry of ``tissue``.
    """

    tissue: ModelParams | None = None
    stiffness_scale: float | None = None
    transition: float = 0.0
    depth: float = 0.0
    thickness: float | None = None
    name: str = ""
    source: str = ""
    tissue_name: str = ""

    def __post_init__(self) -> None:
        if (self.tissue is None) == (self.stiffness_scale is None):
            raise TissueMapError(f"region {self.label}: give either a tissue or a stiffness_scale")
        s = self.stiffness_scale
        if s is not None and not (math.isfinite(s) and s > 0):
            raise TissueMapError(f"region {self.label}: stiffness_scale must be > 0, got {s}")
        if not (math.isfinite(self.transition) and self.transition >= 0):
            raise TissueMapError(f"region {self.label}: transition must be >= 0 m")
        if not (math.isfinite(self.depth) and self.depth >= 0):
            raise TissueMapError(f"region {self.label}: depth must be >= 0 m, got {self.depth}")
        t = self.thickness
        if t is not None and not (math.isfinite(t) and t > 0):
            raise TissueMapError(f"region {self.label}: thickness must be > 0 m, got {t}")

    @property
    def label(self) -> str:
        return repr(self.name) if self.name else type(self).__name__.lower()

    @abstractmethod
    def weight(self, xy: np.ndarray, patch: tuple[float, float]) -> np.ndarray:
        """Fraction [0, 1] of the region at points ``xy`` [m] ``(n, 2)`` relative to the
        patch centre; ``patch``: the patch's side lengths [m]."""

    @abstractmethod
    def geometry(self, patch: tuple[float, float]) -> tuple[np.ndarray, float]:
        """Nominal centroid [m] ``(2,)`` and area [m^2] of the region (ground truth)."""

    def healthy_fraction(self, column: float) -> float:
        """``beta``: the fraction of a column ``column`` [m] deep left healthy."""
        room = max(column - self.depth, 0.0)
        extent = room if self.thickness is None else min(self.thickness, room)
        return 1.0 - extent / column


def _smooth(sd: np.ndarray, transition: float) -> np.ndarray:
    """Weight from a signed distance [m] (negative inside): a smoothstep across
    ``transition`` [m] centred on the boundary, a step when it is 0."""
    if transition == 0:
        return (sd <= 0).astype(float)
    s = np.clip(0.5 - sd / transition, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


@dataclass(frozen=True)
class Disc(Region):
    """A disc: ``center`` (x, y) [m] relative to the patch centre, ``radius`` [m]."""

    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.002

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise TissueMapError(f"region {self.label}: radius must be > 0 m, got {self.radius}")

    def weight(self, xy, patch):
        sd = np.hypot(xy[:, 0] - self.center[0], xy[:, 1] - self.center[1]) - self.radius
        return _smooth(sd, self.transition)

    def geometry(self, patch):
        return np.asarray(self.center, dtype=float), math.pi * self.radius**2


@dataclass(frozen=True)
class Ellipse(Region):
    """An ellipse: ``center`` [m], ``semi_axes`` (a, b) [m], ``angle`` [rad] of ``a``
    from the x axis."""

    center: tuple[float, float] = (0.0, 0.0)
    semi_axes: tuple[float, float] = (0.002, 0.001)
    angle: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not all(math.isfinite(a) and a > 0 for a in self.semi_axes):
            raise TissueMapError(f"region {self.label}: semi_axes must be > 0 m")

    def weight(self, xy, patch):
        c, s = math.cos(self.angle), math.sin(self.angle)
        dx, dy = xy[:, 0] - self.center[0], xy[:, 1] - self.center[1]
        u, v = c * dx + s * dy, -s * dx + c * dy
        a, b = self.semi_axes
        rho = np.hypot(u / a, v / b)
        grad = np.hypot(u / a**2, v / b**2)
        with np.errstate(divide="ignore", invalid="ignore"):
            # first-order distance (rho - 1) / |grad rho|: exact on the boundary, where
            # the transition is; the centre is simply deep inside
            sd = np.where(grad > 0, (rho - 1.0) * rho / grad, -min(a, b))
        return _smooth(sd, self.transition)

    def geometry(self, patch):
        return np.asarray(self.center, dtype=float), math.pi * self.semi_axes[0] * self.semi_axes[1]


@dataclass(frozen=True)
class Polygon(Region):
    """A simple polygon: ``vertices`` ((x, y), ...) [m], at least 3, in either order."""

    vertices: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.vertices) < 3:
            raise TissueMapError(f"region {self.label}: a polygon needs at least 3 vertices")
        if self._signed_area() == 0:
            raise TissueMapError(f"region {self.label}: the polygon has no area")

    def _signed_area(self) -> float:
        p = np.asarray(self.vertices, dtype=float)
        x, y = p[:, 0], p[:, 1]
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))

    def weight(self, xy, patch):
        p = np.asarray(self.vertices, dtype=float)
        a, b = p, np.roll(p, -1, axis=0)
        e = b - a  # edges (m, 2)
        rel = xy[:, None, :] - a[None, :, :]  # (n, m, 2)
        t = np.clip((rel * e).sum(axis=2) / (e * e).sum(axis=1), 0.0, 1.0)
        dist = np.linalg.norm(rel - t[:, :, None] * e[None], axis=2).min(axis=1)
        # even-odd rule: a ray towards +x crosses the edges that straddle the point's y
        y = xy[:, 1:2]
        straddle = (a[None, :, 1] > y) != (b[None, :, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = a[None, :, 0] + (y - a[None, :, 1]) * e[None, :, 0] / e[None, :, 1]
        inside = (straddle & (xy[:, 0:1] < x_cross)).sum(axis=1) % 2 == 1
        return _smooth(np.where(inside, -dist, dist), self.transition)

    def geometry(self, patch):
        p = np.asarray(self.vertices, dtype=float)
        x, y = p[:, 0], p[:, 1]
        x1, y1 = np.roll(x, -1), np.roll(y, -1)
        cross = x * y1 - x1 * y
        area = 0.5 * cross.sum()
        cx = ((x + x1) * cross).sum() / (6 * area)
        cy = ((y + y1) * cross).sum() / (6 * area)
        return np.array([cx, cy]), abs(area)


@dataclass(frozen=True)
class Image(Region):
    """A greyscale image: its grey level (0 black .. 1 white) is the region's weight,
    sampled bilinearly. ``values`` ``(rows, cols)``, row 0 at the top (+y), column 0 at
    the left (-x); ``extent`` (x0, x1, y0, y1) [m] relative to the patch centre (None:
    the whole patch); ``file``: where the values came from. The grey levels are the
    transition: ``transition`` must be 0."""

    values: np.ndarray = field(default_factory=lambda: np.zeros((1, 1)))
    extent: tuple[float, float, float, float] | None = None
    file: str = ""

    def __post_init__(self) -> None:
        super().__post_init__()
        v = np.asarray(self.values, dtype=float)
        if v.ndim != 2 or min(v.shape) < 1:
            raise TissueMapError(f"region {self.label}: an image must be 2-D, got {v.shape}")
        if not (np.all(np.isfinite(v)) and v.min() >= 0 and v.max() <= 1):
            raise TissueMapError(f"region {self.label}: grey levels must be within 0..1")
        if self.transition != 0:
            raise TissueMapError(
                f"region {self.label}: an image's grey levels are its transition "
                "(transition must be 0)"
            )
        if self.extent is not None:
            x0, x1, y0, y1 = self.extent
            if not (x1 > x0 and y1 > y0):
                raise TissueMapError(f"region {self.label}: extent needs x0 < x1 and y0 < y1")
        object.__setattr__(self, "values", v)

    def _extent(self, patch) -> tuple[float, float, float, float]:
        if self.extent is not None:
            return self.extent
        return (-patch[0] / 2, patch[0] / 2, -patch[1] / 2, patch[1] / 2)

    def weight(self, xy, patch):
        x0, x1, y0, y1 = self._extent(patch)
        v = self.values
        rows, cols = v.shape
        # pixel centres span the extent; outside it the weight is 0
        u = (xy[:, 0] - x0) / (x1 - x0) * cols - 0.5
        r = (y1 - xy[:, 1]) / (y1 - y0) * rows - 0.5
        inside = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
        u, r = np.clip(u, 0, cols - 1), np.clip(r, 0, rows - 1)
        c0, r0 = np.floor(u).astype(int), np.floor(r).astype(int)
        c1, r1 = np.minimum(c0 + 1, cols - 1), np.minimum(r0 + 1, rows - 1)
        fu, fr = u - c0, r - r0
        top = v[r0, c0] * (1 - fu) + v[r0, c1] * fu
        bottom = v[r1, c0] * (1 - fu) + v[r1, c1] * fu
        return np.where(inside, top * (1 - fr) + bottom * fr, 0.0)

    def geometry(self, patch):
        x0, x1, y0, y1 = self._extent(patch)
        rows, cols = self.values.shape
        xs = x0 + (np.arange(cols) + 0.5) * (x1 - x0) / cols
        ys = y1 - (np.arange(rows) + 0.5) * (y1 - y0) / rows
        w = self.values
        total = w.sum()
        area = total * (x1 - x0) * (y1 - y0) / (rows * cols)
        if total == 0:
            return np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)]), 0.0
        return np.array(
            [(w.sum(axis=0) * xs).sum() / total, (w.sum(axis=1) * ys).sum() / total]
        ), float(area)


def read_image(path: Path) -> np.ndarray:
    """Grey levels 0..1 ``(rows, cols)`` of a PNG (luminance, ITU-R BT.601 weights; alpha
    ignored) or a 2-D ``.npy`` array of values within 0..1."""
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            values = np.load(path, allow_pickle=False)
        elif suffix == ".png":
            import matplotlib.image as image

            values = image.imread(path)
        else:
            raise TissueMapError(f"{path}: an image region reads .png or .npy files")
    except FileNotFoundError:
        raise TissueMapError(f"{path}: no such file") from None
    except (OSError, ValueError, SyntaxError) as exc:
        raise TissueMapError(f"{path}: cannot read the image ({exc})") from None
    values = np.asarray(values, dtype=float)
    if values.ndim == 3 and suffix == ".png":
        values = (
            values[..., :3] @ np.array([0.299, 0.587, 0.114])
            if values.shape[2] >= 3
            else values[..., 0]
        )
    if values.ndim != 2:
        raise TissueMapError(f"{path}: the image must be 2-D (greyscale), got {values.shape}")
    if not (np.all(np.isfinite(values)) and values.min() >= 0 and values.max() <= 1):
        raise TissueMapError(f"{path}: grey levels must be within 0..1")
    return values
