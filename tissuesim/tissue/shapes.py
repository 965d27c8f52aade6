"""The indenter's surface above every tissue node, from its MuJoCo geom (any pose).

Nodes move vertically, so what matters is, for each node, the lowest point
of the indenter on the vertical line through it: the node cannot be above
it. Two analytic shapes cover the indenters (:mod:`tissuesim.indenters`):

- a convex polytope, the intersection of half-spaces ``n . q <= o`` in the
  geom's frame: a box (the flat punch) or the convex hull of a mesh (the
  wedge; MuJoCo stores mesh vertices in float32, 0.5 nm at these sizes);
- a sphere;
- a cylinder (the indenters' stem), as the prism of :data:`CYLINDER_FACETS` side
  planes that circumscribes it (its radius is 0.2 % too large between facets).

The vertical line ``p(t) = (x, y, t)`` meets a half-space for ``t`` above or
below one bound; the polytope is the intersection of those intervals, and
its lower end is the indenter's lowest point there. Everything is computed
from the geom's world pose each step, so tilt and lateral motion come free.
"""

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numba import njit

from tissuesim.errors import SceneError

POLYTOPE, SPHERE = 0, 1

_GRID = (np.arange(7) - 3) / 6.0
SAMPLES = np.array(
    sorted(((a, b) for a in _GRID for b in _GRID), key=lambda q: (q[0] ** 2 + q[1] ** 2, q))
)
"""The 7 x 7 points of a cell, side to side, in cells from its centre, nearest first
(:func:`outline_coverage` looks for the pressed point nearest the centre)."""

CYLINDER_FACETS = 48
"""Side planes of a cylinder's prism: ``r (1 / cos(pi / 48) - 1)`` = 0.2 % of its radius."""


@dataclass(frozen=True, eq=False)
class Shape:
    """An indenter geom's analytic shape.

    Attributes:
        kind: :data:`POLYTOPE` or :data:`SPHERE`.
        planes: ``(m, 4)`` half-spaces ``n . q <= o`` in the geom frame, rows
            ``(nx, ny, nz, o)`` [-, -, -, m] (polytope).
        radius: [m] (sphere).
    """

    kind: int
    planes: np.ndarray
    radius: float = 0.0


def shape_of(model: mujoco.MjModel, geom: int) -> Shape:
    """The analytic shape of geom ``geom`` (box, sphere or convex mesh)."""
    gtype = int(model.geom_type[geom])
    size = model.geom_size[geom]
    if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
        return Shape(SPHERE, np.zeros((0, 4)), float(size[0]))
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        eye = np.eye(3)
        planes = np.vstack([np.column_stack([eye, size]), np.column_stack([-eye, size])])
        return Shape(POLYTOPE, planes)
    if gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
        radius, half = float(size[0]), float(size[1])
        angle = 2 * math.pi * np.arange(CYLINDER_FACETS) / CYLINDER_FACETS
        sides = np.column_stack(
            [np.cos(angle), np.sin(angle), np.zeros_like(angle), np.full_like(angle, radius)]
        )
        caps = np.array([[0.0, 0.0, 1.0, half], [0.0, 0.0, -1.0, half]])
        return Shape(POLYTOPE, np.vstack([caps, sides]))
    if gtype == mujoco.mjtGeom.mjGEOM_MESH:
        from scipy.spatial import ConvexHull

        mesh = int(model.geom_dataid[geom])
        adr, num = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        hull = ConvexHull(np.asarray(model.mesh_vert[adr : adr + num], dtype=float))
        eq = np.unique(np.round(hull.equations, 12), axis=0)  # coplanar facets share a plane
        return Shape(POLYTOPE, np.column_stack([eq[:, :3], -eq[:, 3]]))
    name = mujoco.mjtGeom(gtype).name
    raise SceneError(
        f"indenter geom type {name} has no analytic shape (box, sphere, cylinder, mesh)"
    )


def lowest_points(
    shape: Shape,
    pos: np.ndarray,
    mat: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    out: np.ndarray,
    work: np.ndarray | None = None,
) -> None:
    """Height [m] of the indenter's lowest point above each node ``(x, y)`` [m] (world;
    two contiguous ``(n,)`` arrays, so that the loops over nodes vectorise), ``+inf``
    where the vertical line misses it; geom at ``pos`` [m] with rotation ``mat`` (9,)
    (MuJoCo's ``geom_xpos``, ``geom_xmat``). ``work``: an ``(n,)`` work array for a
    polytope (allocated if not given)."""
    if shape.kind == SPHERE:
        _sphere(pos, shape.radius, x, y, out)
    else:
        _polytope(pos, mat, shape.planes, x, y, out, np.empty(len(out)) if work is None else work)


@njit(inline="always", cache=True)
def _world_plane(planes, k, c, mat):
    """Half-space ``k`` of the geom frame in the world: ``N . p <= off``, ``N = R n``,
    ``off = o + N . c`` (geom at ``c`` [m] with rotation ``mat`` (9,))."""
    nx = mat[0] * planes[k, 0] + mat[1] * planes[k, 1] + mat[2] * planes[k, 2]
    ny = mat[3] * planes[k, 0] + mat[4] * planes[k, 1] + mat[5] * planes[k, 2]
    nz = mat[6] * planes[k, 0] + mat[7] * planes[k, 1] + mat[8] * planes[k, 2]
    return nx, ny, nz, planes[k, 3] + nx * c[0] + ny * c[1] + nz * c[2]


@njit(cache=True)
def _sphere(c, radius, x, y, out):
    for i in range(x.shape[0]):
        rho2 = (x[i] - c[0]) ** 2 + (y[i] - c[1]) ** 2
        out[i] = c[2] - math.sqrt(radius * radius - rho2) if rho2 < radius * radius else math.inf


@njit(cache=True)
def _polytope(c, mat, planes, x, y, out, hi):
    """Plane by plane, over all nodes (loops without branches, so that they vectorise):
    ``out`` gathers the interval's lower end, ``hi`` its upper end (4 ns a node for a
    box, against 9 ns node by node with its branches and divisions)."""
    m, n = planes.shape[0], x.shape[0]
    for i in range(n):
        out[i] = -math.inf
        hi[i] = math.inf
    for k in range(m):
        # the world plane N . p <= off, N = R n, off = o + N . c
        nx, ny, nz, off = _world_plane(planes, k, c, mat)
        if abs(nz) > 1e-12:  # N_z t <= rest: t = (off - nx x - ny y) / nz bounds t
            ax, ay, a0 = -nx / nz, -ny / nz, off / nz  # (a product per node, not a division)
            if nz > 0.0:  # an upper bound
                for i in range(n):
                    hi[i] = min(hi[i], a0 + ax * x[i] + ay * y[i])
            else:  # a lower bound
                for i in range(n):
                    out[i] = max(out[i], a0 + ax * x[i] + ay * y[i])
        else:  # a vertical face: the line lies inside it or misses the polytope
            for i in range(n):
                inside = off - nx * x[i] - ny * y[i] >= 0.0
                out[i] = out[i] if inside else math.inf  # an empty interval: (inf, -inf)
                hi[i] = hi[i] if inside else -math.inf
    for i in range(n):
        out[i] = out[i] if out[i] <= hi[i] else math.inf


def outline_coverage(
    geoms: tuple,
    x: np.ndarray,
    y: np.ndarray,
    cells: np.ndarray,
    cell: float,
    fraction: np.ndarray,
    depth: np.ndarray,
    points: np.ndarray,
) -> None:
    """For the grid cells ``cells`` the indenter's outline crosses (centres ``x, y`` [m],
    side ``cell`` [m]): the fraction of each cell the indenter presses (below the
    undeformed surface z = 0) into ``fraction``, and its depth [m] at the pressed point
    nearest the centre into ``depth`` (-inf where it presses none of the cell), that
    point's (x, y) [m] into ``points`` (``(2, len(cells))``).
    ``geoms``: the indenter's geoms in the world (:meth:`Geoms.at`), its
    face and, when it is near the surface, its stem.

    The fraction is ``f_x f_y``: the pressed parts of the two lines through that point
    along x and y (a convex indenter, or coaxial ones, presses one interval of a line;
    its ends found exactly, :func:`_pressed_interval`). That is exact for an outline along the grid,
    corners included, and continuous in the indenter's position for any outline.
    """
    _coverage(*geoms, x, y, cells, cell, fraction, depth, points)


def outline_depths(
    geoms: tuple,
    surface: np.ndarray,
    cells: np.ndarray,
    points: np.ndarray,
    over: np.ndarray,
    pressed: np.ndarray,
    depth: np.ndarray,
) -> bool:
    """The indenter's depth [m] at the outline's cells ``cells`` into ``depth``: over the
    cell's centre (``surface``, where finite) or at the pressed point nearest it that
    :func:`outline_coverage` found (``points``); ``geoms`` as for that function. Returns
    whether each cell still has the indenter over its centre (finite ``surface``) where
    ``over`` says it had, and is still pressed (depth > 0) where ``pressed`` says it was.
    """
    return _outline_depths(*geoms, surface, cells, points, over, pressed, depth)


class Geoms:
    """Geoms ``ids`` of a model with their shapes, packed once for the compiled functions;
    :meth:`at` (or :meth:`place`) puts them in the world: kinds, radii, their half-spaces
    in the world (``N . p <= off`` rows), where each geom's ends, centres [m]. The arrays
    are reused by the next call (the tissue asks every step)."""

    def __init__(self, shapes: tuple[Shape, ...], ids: tuple[int, ...]):
        self.kinds, self.radii, self.planes, self.ends = _packed_shapes(shapes)
        self.ids = np.asarray(ids, dtype=np.int64)
        self._pos, self._mats = np.full((len(ids), 3), np.nan), np.full((len(ids), 9), np.nan)
        self._world = np.empty_like(self.planes)

    def at(self, d: mujoco.MjData) -> tuple:
        """The packed geoms at ``d``'s poses."""
        np.take(d.geom_xpos, self.ids, axis=0, out=self._pos)
        np.take(d.geom_xmat, self.ids, axis=0, out=self._mats)
        return self._placed()

    def place(self, pos, mats) -> tuple:
        """The packed geoms at positions ``pos`` [m] ``(n, 3)`` and rotations ``mats``
        ``(n, 9)``, in the order of ``ids``."""
        self._pos[:] = np.reshape(pos, self._pos.shape)
        self._mats[:] = np.reshape(mats, self._mats.shape)
        return self._placed()

    def _placed(self) -> tuple:
        _world_planes(self.planes, self.ends, self._pos, self._mats, self._world)
        return self.kinds, self.radii, self._world, self.ends, self._pos


@functools.lru_cache(maxsize=16)
def _packed_shapes(shapes: tuple) -> tuple:
    """``(kinds, radii, planes, ends)`` of the shapes (each indenter has a few sets:
    its face, with its stem when near the surface)."""
    kinds = np.array([sh.kind for sh in shapes], dtype=np.int64)
    radii = np.array([sh.radius for sh in shapes])
    planes = np.vstack([sh.planes for sh in shapes] + [np.zeros((0, 4))])
    ends = np.cumsum([0] + [len(sh.planes) for sh in shapes]).astype(np.int64)
    return kinds, radii, planes, ends


@njit(cache=True)
def _world_planes(planes, ends, pos, mats, out):
    for g in range(pos.shape[0]):
        for k in range(ends[g], ends[g + 1]):
            out[k, 0], out[k, 1], out[k, 2], out[k, 3] = _world_plane(planes, k, pos[g], mats[g])


@njit(cache=True)
def _outline_depths(kinds, radii, planes, ends, pos, surface, cells, points, over, pressed, depth):
    same = True
    for m in range(cells.shape[0]):
        d = surface[cells[m]]
        here = math.isfinite(d)
        if not here:
            d = _depth_at(kinds, radii, planes, ends, pos, points[0, m], points[1, m])
        depth[m] = d
        same = same and here == over[m] and (d > 0.0) == pressed[m]
    return same


@njit(cache=True)
def _depth_at(kinds, radii, planes, ends, pos, px, py):
    """The indenter's depth [m] below z = 0 over the point (px, py) [m] (-inf: not over):
    the deepest of its geoms there (``planes`` in the world, :meth:`Geoms.at`)."""
    best = -math.inf
    for g in range(kinds.shape[0]):
        c = pos[g]
        if kinds[g] == SPHERE:
            r = radii[g]
            rho2 = (px - c[0]) ** 2 + (py - c[1]) ** 2
            if rho2 < r * r:
                best = max(best, -(c[2] - math.sqrt(r * r - rho2)))
            continue
        lo, hi, missed = -math.inf, math.inf, False
        for k in range(ends[g], ends[g + 1]):
            nx, ny, nz, off = planes[k, 0], planes[k, 1], planes[k, 2], planes[k, 3]
            rest = off - nx * px - ny * py
            if abs(nz) > 1e-12:
                if nz > 0.0:
                    hi = min(hi, rest / nz)
                else:
                    lo = max(lo, rest / nz)
            elif rest < 0.0:
                missed = True
        if not missed and lo <= hi:
            best = max(best, -lo)
    return best


@njit(cache=True)
def _clip(c0, c1, lo, hi):
    """``[lo, hi]`` cut to where ``c0 + c1 t >= 0`` (an empty one has ``lo > hi``)."""
    if abs(c1) < 1e-300:
        return (lo, hi) if c0 >= 0.0 else (math.inf, -math.inf)
    t = -c0 / c1
    return (max(lo, t), hi) if c1 > 0.0 else (lo, min(hi, t))


@njit(cache=True)
def _pressed_on_line(kinds, radii, planes, ends, pos, g, px, py, dx, dy):
    """Where geom ``g`` presses (is below z = 0 over) the line (px, py) + t (dx, dy) [m],
    ``|(dx, dy)| = 1``: the interval ``(lo, hi)`` of t [m] (``lo > hi``: nowhere), exactly
    (:func:`_depth_at`'s conditions are each linear in t for a polytope, a circle for a
    sphere)."""
    lo, hi = -math.inf, math.inf
    c = pos[g]
    if kinds[g] == SPHERE:  # pressed where rho^2 < r^2 - max(c_z, 0)^2
        r2 = radii[g] ** 2 - max(c[2], 0.0) ** 2
        ex, ey = px - c[0], py - c[1]
        b = ex * dx + ey * dy
        disc = b * b - (ex * ex + ey * ey - r2)
        if r2 <= 0.0 or disc <= 0.0:
            return math.inf, -math.inf
        root = math.sqrt(disc)
        return -b - root, -b + root
    for k in range(ends[g], ends[g + 1]):  # rest(t) = a + b t for each half-space
        nx, ny, nz, off = planes[k, 0], planes[k, 1], planes[k, 2], planes[k, 3]
        a, b = off - nx * px - ny * py, -(nx * dx + ny * dy)
        if abs(nz) <= 1e-12:  # a vertical face: inside it
            lo, hi = _clip(a, b, lo, hi)
        elif nz < 0.0:  # a lower bound on the height: below z = 0 (rest > 0), and not
            lo, hi = _clip(a, b, lo, hi)  # above any upper bound
            for m in range(ends[g], ends[g + 1]):
                mz = planes[m, 2]
                if mz > 1e-12:  # rest_k / nz <= rest_m / mz
                    am = planes[m, 3] - planes[m, 0] * px - planes[m, 1] * py
                    bm = -(planes[m, 0] * dx + planes[m, 1] * dy)
                    lo, hi = _clip(am / mz - a / nz, bm / mz - b / nz, lo, hi)
    return lo, hi


@njit(cache=True)
def _pressed_interval(kinds, radii, planes, ends, pos, px, py, dx, dy):
    """The pressed interval of the line through the pressed point (px, py) (t = 0) along
    (dx, dy), all geoms together: the union of their intervals that chain to t = 0 (the
    face and its coaxial stem)."""
    lo, hi = 0.0, 0.0
    for _ in range(kinds.shape[0]):  # each pass may join one more geom's interval
        grown = False
        for g in range(kinds.shape[0]):
            a, b = _pressed_on_line(kinds, radii, planes, ends, pos, g, px, py, dx, dy)
            if a <= hi and b >= lo and (a < lo or b > hi):
                lo, hi, grown = min(lo, a), max(hi, b), True
        if not grown:
            break
    return lo, hi


@njit(cache=True)
def _nearest_on_centre_lines(kinds, radii, planes, ends, pos, cx, cy, half):
    """The point of the lines through (cx, cy) along x and y, within ``half`` [m] of it,
    nearest to it that a geom presses, and True; (cx, cy) and False if none does."""
    best, bx, by = math.inf, cx, cy
    for dx, dy in ((1.0, 0.0), (0.0, 1.0)):
        for g in range(kinds.shape[0]):
            lo, hi = _pressed_on_line(kinds, radii, planes, ends, pos, g, cx, cy, dx, dy)
            lo, hi = max(lo, -half), min(hi, half)
            if lo <= hi + 1e-9 * half:  # touching the cell's side counts (rounding aside)
                # the nearest end, set in by up to 1/32 of the cell: a point on the
                # outline itself would change sides under the arm's jitter
                inset = max(min(0.5 * (hi - lo), half / 16), 0.0)
                t = 0.0 if lo <= 0.0 <= hi else (lo + inset if lo > 0.0 else hi - inset)
                if abs(t) < best:
                    best, bx, by = abs(t), cx + t * dx, cy + t * dy
    return bx, by, best < math.inf


@njit(cache=True)
def _coverage(kinds, radii, planes, ends, pos, x, y, cells, cell, fraction, depth, points):
    half = 0.5 * cell
    for m in range(cells.shape[0]):
        i = cells[m]
        # the pressed point nearest the centre: the centre; else the nearest on the cell's
        # two centre lines (in closed form); else the nearest of 7 x 7 samples from side
        # to side (a corner: a sliver along a side is seen on it)
        ax, ay = x[i], y[i]
        d = _depth_at(kinds, radii, planes, ends, pos, ax, ay)
        search = False
        if not d > 0.0:
            bx, by, on = _nearest_on_centre_lines(kinds, radii, planes, ends, pos, ax, ay, half)
            d = _depth_at(kinds, radii, planes, ends, pos, bx, by)
            if d > 0.0:
                ax, ay = bx, by
            search = not on  # a line touched only at the cell's side: nothing pressed
        if search:
            for k in range(SAMPLES.shape[0]):  # nearest first: the first pressed is it
                sx = x[i] + SAMPLES[k, 0] * cell
                sy = y[i] + SAMPLES[k, 1] * cell
                ds = _depth_at(kinds, radii, planes, ends, pos, sx, sy)
                if ds > 0.0:
                    ax, ay, d = sx, sy, ds
                    break
        points[0, m], points[1, m] = ax, ay
        if not d > 0.0:
            fraction[m], depth[m] = 0.0, -math.inf
            continue
        # the pressed parts of the lines through it, within the cell (offsets in [m])
        args = (kinds, radii, planes, ends, pos, ax, ay)
        lo, hi = _pressed_interval(*args, 1.0, 0.0)
        right, left = min(hi, x[i] + half - ax), max(lo, x[i] - half - ax)
        lo, hi = _pressed_interval(*args, 0.0, 1.0)
        up, down = min(hi, y[i] + half - ay), max(lo, y[i] - half - ay)
        fraction[m] = ((right - left) / cell) * ((up - down) / cell)
        depth[m] = d
