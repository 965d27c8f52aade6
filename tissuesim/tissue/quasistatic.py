"""The quasi-static tissue that solves its own contact (``--contact tissue``, the default).

The surface has no mass: tissue inertia is negligible at palpation speeds and
the thesis's model has none (Eqs. 4.14-4.17). Each physics step, in compiled
code, every node goes to the deeper of

- the indenter's surface above it (:mod:`tissuesim.tissue.shapes`, from the
  indenter geom's pose in MuJoCo: any shape, tilt or lateral position), and
- its free position, where its element force is zero given its internal
  states: a released surface recovers at the tissue's own viscoelastic pace,
  and nodes the indenter slides away from relax with their own history.

So the indenter only pushes, with no penetration and no lag: the node depth
under the indenter is the indenter's surface at this step. With lateral
coupling the surface is the membrane's quasi-static equilibrium with the
indenter as a unilateral constraint (:mod:`tissuesim.tissue.membrane`).

The element forces of the touched nodes are summed into a wrench on the
indenter body, written to ``xfrc_applied`` (so that MuJoCo's force/torque
sensor at the tool sees it as it would a contact). The tissue owns the
indenter body's ``xfrc_applied``. For an arm, the wrench's stiffness is
made implicit: the contact stiffness ``K`` (vertical force and the two
tilting moments, from the node tangents) enters MuJoCo's implicit damping
through three fixed tendons on the arm's joints whose coefficients are
``L^T J`` (``K = L L^T``, ``J`` the indenter body's Jacobian rows) and whose
damping is the time step ``h``: MuJoCo's ``implicitfast`` then applies
``-h J^T K J qdot_{n+1}``, the linearised change of the tissue force over
the step (backward Euler), stable for any tissue stiffness on any arm. The
coefficients set in one step take effect in the next (MuJoCo computes the
tendon Jacobian before the passive forces), so ``K`` lags one step; the
force itself does not. With the membrane, ``K`` counts the pressed nodes'
element tangents only: the membrane's share of the stiffness (of the order of
its tension T, a few N/m) stays explicit.
"""

import math

import mujoco
import numpy as np
from numba import njit

from tissuesim.errors import ModelValidityError, SimulationError
from tissuesim.rheology import ModelParams, Network, kernel
from tissuesim.rheology.elements import overflow_message
from tissuesim.tissue.base import Tissue
from tissuesim.tissue.grid import GridSpec
from tissuesim.tissue.membrane import Membrane
from tissuesim.tissue.shapes import (
    Geoms,
    lowest_points,
    outline_coverage,
    outline_depths,
    shape_of,
)

STEM_REACH = 1e-3
"""[m] height above the undeformed surface below which the indenter's other geoms (its stem)
are part of its surface: higher, they cannot reach a node (the layer's surface rises by a
fraction of a millimetre at most beside an indenter)."""

COVER_HOLD = 1.0 / 256
"""The layer's covered fractions are held until they change by more than this, and a
sliver below it does not press: under an arm's sub-micrometre jitter the outline's
fractions would otherwise change every step, and each change costs a contact solve."""
IMPLICIT_TENDONS = ("implicit_fz", "implicit_tx", "implicit_ty")  # in the model "tissue"
HFIELD = "surface"


def insert_surface(root, grid: GridSpec, arm_joints: list[str], timestep: float) -> None:
    """Put the quasi-static tissue's MuJoCo parts into a composed scene (its dm_control
    root), as a model of its own named ``tissue`` attached to the ``tissue`` body.

    In place of the body's placeholder block, a visual-only height field of the node grid
    (the surface for MuJoCo's viewer and ``scene --export``;
    :meth:`QuasiStaticTissue.update_visual` refreshes it); for an arm, the three
    implicit-coupling tendons over ``arm_joints`` (coefficients 0 until contact,
    damping ``timestep`` [s]).
    """
    from dm_control import mjcf  # imported by tissuesim.scene, which calls this

    body = root.find("body", "tissue")
    part = mjcf.RootElement(model="tissue")  # its names: "tissue/..."
    sx, sy = (float((grid.nx - 1) * grid.cell / 2), float((grid.ny - 1) * grid.cell / 2))
    depth = float(grid.thickness)
    if grid.nx >= 2 and grid.ny >= 2:  # MuJoCo height fields need 2 x 2 samples
        size = [sx, sy, depth, depth / 10]
        field = part.asset.add(
            "hfield", name=HFIELD, nrow=grid.ny, ncol=grid.nx, size=size, elevation=np.ones(grid.n)
        )
        part.worldbody.add(
            "geom",
            name=HFIELD,
            type="hfield",
            hfield=field,
            pos=[0.0, 0.0, -depth],
            contype=0,
            conaffinity=0,
            material=root.find("material", "tissue"),
        )
    joints = [root.find("joint", name) for name in arm_joints]
    for name in IMPLICIT_TENDONS if joints else ():
        fixed = part.tendon.add("fixed", name=name, damping=float(timestep))
        for joint in joints:
            fixed.add("joint", joint=joint, coef=0.0)
    body.add("site", name="tissue_mount").attach(part)


class QuasiStaticTissue(Tissue):
    """The quasi-static surface under the indenter geom ``face_geom``.

    Args:
        model: the compiled scene (with :func:`insert_surface`'s parts).
        grid: its geometry.
        tissue: specific (per m^2) parameters, or a per-node network.
        face_geom: MuJoCo name of the indenter's working geom.
        center: patch centre (x, y) in the world [m]; the surface is z = 0.
    """

    mode = "tissue"

    @staticmethod
    def insert_mjcf(root, scene) -> None:
        insert_surface(
            root, scene.spec.grid, scene.joint_names(), float(scene.root.option.timestep)
        )

    @classmethod
    def from_scene(cls, scene, model, tissue) -> "QuasiStaticTissue":
        return cls(model, scene.spec.grid, tissue, scene.face_geom, scene.spec.patch_center)

    def __init__(
        self,
        model: mujoco.MjModel,
        grid: GridSpec,
        tissue: ModelParams | Network,
        face_geom: str,
        center: tuple[float, float] = (0.0, 0.0),
    ):
        super().__init__(model, grid, tissue)
        face = model.geom(face_geom)
        self.face, self.body = face.id, int(face.bodyid[0])
        self.shape = shape_of(model, self.face)
        # the indenter's other geoms (its stem) press too: a small sphere pressed deeper
        # than its radius meets the tissue with its stem
        self._others = [
            (g, shape_of(model, g), _lowest_offset(model, g))
            for g in range(model.ngeom)
            if model.geom_bodyid[g] == self.body and g != self.face
        ]
        xy = grid.node_xy() + np.asarray(center, dtype=float)  # node positions, world [m]
        self._x, self._y = (np.ascontiguousarray(c) for c in xy.T)  # contiguous: loops vectorise
        n = grid.n
        self.surface = np.empty(n)  # the indenter's depth over each node [m] (-inf: none)
        self.in_contact = np.zeros(n, dtype=np.uint8)
        self._low, self._high = np.empty(n), np.empty(n)  # lowest_points' interval ends
        self._low_other = np.empty(n)
        self._wrench = np.zeros(3)  # Fz [N], tx, ty [N m] about the body's centre of mass
        self._K = np.zeros((3, 3))
        self._xfrc = np.zeros(6)
        e = self.elements
        self._totals = np.zeros(2)  # total element force [N], deepest node [m]
        self._kernel_args = (
            e.pe,
            e.pb,
            e.pid,
            e.gated,
            e.se,
            e.sb,
            self.in_contact,
            self._totals,
            kernel.contact_scratch(n, e.network.nb),
        )
        self._implicit = self._implicit_setup(model)
        self.membrane = self.layer = None
        if grid.coupling == "membrane":
            self.membrane = Membrane(grid.nx, grid.ny, grid.lateral, grid.fixed_edges)
            self._trial_force, self._trial_tangent = np.empty(n), np.empty(n)
        elif grid.coupling == "layer":
            # imported here: scipy.fft and the layer's kernels cost 0.25 s at every start
            from tissuesim.tissue.layer import Layer

            self.layer = Layer(
                grid.nx, grid.ny, grid.cell, grid.thickness, grid.poisson, grid.specimen_height
            )
            self._lower = np.zeros(n)  # free depths this step [m]
            self._lower_y = np.zeros(n)  # the same as the operator sees them (f x) [m]
            self._xeq = np.zeros(n)  # the elements' equivalent depths [m]
            self._yeq = np.zeros(n)  # the operator's (f x), being solved for [m]
            self._u = np.zeros(n)  # surface depths [m]
            self._pull = np.zeros(n, dtype=np.bool_)
            self._undo = np.empty((5 + 3 * e.network.nb, n))  # layer_commit's
            edge = np.zeros((grid.ny, grid.nx), dtype=bool)
            edge[[0, -1], :] = edge[:, [0, -1]] = True
            self._edge = edge.ravel()
            self.edge_contact = False  # the indenter pressed a node on the patch edge
        self.max_strain = 0.0  # the layer's largest equivalent strain this step [-]
        self.pressing = np.zeros(n)  # force the indenter presses each node with [N]
        self._k = np.zeros(n)  # each node's share of the contact stiffness [N/m]
        self._cover = np.ones(n)  # fraction of each cell the indenter presses (columns)
        self._cells = np.zeros(n, dtype=np.int64)  # the cells its outline crosses
        self._n_cells = 0
        self._fraction, self._depth = np.empty(n), np.empty(n)
        self._held = np.ones(n)  # the layer's covered fractions, held (_footprint_cells)
        self._pressed = np.zeros(n, dtype=np.bool_)  # each outline cell's, when found
        self._over = np.zeros(n, dtype=np.bool_)  # whether the indenter was over its centre
        self._points = np.empty((2, n))  # each outline cell's pressed point nearest its centre
        self._pose = np.full(12, np.nan)  # the face's pose when the fractions were found
        self._near_held: tuple = ()  # and which other geoms were near the surface
        self.outline_updates = 0  # how often the outline's coverage was found (benchmarks)
        geoms = [self.face] + [g for g, _, _ in self._others]  # how far from it they reach:
        offsets = np.linalg.norm(model.geom_pos[geoms] - model.geom_pos[self.face], axis=1)
        self._lever = float(np.max(offsets + model.geom_rbound[geoms]))
        self._near = []
        self._geoms: dict[tuple, Geoms] = {}  # the face with each set of near geoms, packed

    def _implicit_setup(self, model: mujoco.MjModel):
        """Wrap indices and dof columns of the implicit-coupling tendons, or None (mocap)."""
        try:
            ids = [model.tendon(f"tissue/{name}").id for name in IMPLICIT_TENDONS]
        except KeyError:
            return None
        adr, num = model.tendon_adr[ids[0]], model.tendon_num[ids[0]]
        joints = model.wrap_objid[adr : adr + num]
        dofs = model.jnt_dofadr[joints]
        wraps = np.concatenate([model.tendon_adr[t] + np.arange(num) for t in ids])
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        return wraps, dofs, jacp, jacr, np.zeros((3, num))

    # ---------------------------------------------------------- read-outs
    def depths(self, data: mujoco.MjData | None = None) -> np.ndarray:
        return self._u if self.layer is not None else self.elements.x0

    @property
    def deepest(self) -> float:
        return float(self._totals[1])

    @property
    def reaction(self) -> float:
        if self.membrane is None:
            return float(self._totals[0])
        x = self.elements.x0  # with the membrane's net force (its share carried to fixed edges)
        return float(self.elements.force.sum() + (self.membrane.TL @ x).sum())

    @property
    def contact_force(self) -> float:
        return float(self._wrench[0])

    # ----------------------------------------------------------- callback
    def _indenter_surface(self, d: mujoco.MjData, x, y, out, low, high, low_other) -> None:
        """The indenter's depth [m] over the points ``(x, y)`` [m] into ``out`` (-inf where
        it is not above them): its face and, near the surface, its other geoms."""
        lowest_points(self.shape, d.geom_xpos[self.face], d.geom_xmat[self.face], x, y, low, high)
        near = []
        for g, shape, reach in self._others:
            if d.geom_xpos[g, 2] - reach(d.geom_xmat[g]) > STEM_REACH:  # far above: skip
                continue
            near.append((g, shape))
            lowest_points(shape, d.geom_xpos[g], d.geom_xmat[g], x, y, low_other, high)
            np.minimum(low, low_other, out=low)
        np.negative(low, out=out)  # surface at z = 0: depth = -height
        self._near = near  # the other geoms near the surface (for the outline)

    def _footprint_cells(self, d: mujoco.MjData, hold: float = 0.0) -> int:
        """Sub-cell footprint: a cell the indenter's outline crosses presses with the
        fraction of its area the indenter covers, at the indenter's depth there
        (:func:`~tissuesim.tissue.shapes.outline_coverage`), so that the force is
        continuous in the indenter's lateral position. Returns how many such cells.

        With ``hold`` > 0 (the layer), the fractions change only by more than ``hold``
        each, a cell covered less than that presses not at all, and while no point of the
        indenter has moved by ``hold / 4`` of a cell since the fractions were found (nor
        has any cell of the outline changed whether the indenter is over its centre, or
        whether it presses it), they are kept and only the depths follow: each change of
        a fraction costs the layer a contact solve, and an arm's jitter would change them
        every step. A fraction is then within ``1.5 hold`` of the covered area (where the
        indenter's side is steep; where it is shallow, its depth at that cell is within
        the same motion of zero)."""
        count = self._n_cells
        cells = self._cells[:count]
        if not _any_pressed(self.surface):  # above the surface: no cell is pressed at all
            self._cover[cells] = self._held[cells] = 1.0
            self._n_cells = 0
            return 0
        near = tuple(g for g, _ in self._near)
        geoms = self._geoms.get(near)
        if geoms is None:
            shapes = (self.shape, *(shape for _, shape in self._near))
            geoms = self._geoms[near] = Geoms(shapes, (self.face, *near))
        geoms = geoms.at(d)
        fraction, depth = self._fraction[:count], self._depth[:count]
        if (
            hold > 0.0  # (the columns find their coverage every step)
            and count
            and near == self._near_held
            and self._moved(d) < 0.25 * hold * self.grid.cell
            and outline_depths(
                geoms,
                self.surface,
                cells,
                self._points[:, :count],
                self._over[:count],
                self._pressed[:count],
                depth,
            )
        ):
            # no cell of the outline changed sides, nor did the indenter move: its cells
            # are the same ones (only a cell whose centre is that close could change sides)
            fraction[:] = self._held[cells]
        else:
            last = cells.copy()
            self._cover[last] = 1.0  # last step's cells back to whole
            count = _outline_cells(self.surface, self.grid.nx, self.grid.ny, self._cells)
            self._n_cells = count
            if not count:
                return 0
            cells = self._cells[:count]
            fraction, depth = self._fraction[:count], self._depth[:count]
            was = self._held[cells]
            self._held[last] = 1.0  # a cell off the outline is whole (or not reached)
            np.isfinite(self.surface[cells], out=self._over[:count])
            outline_coverage(
                geoms,
                self._x,
                self._y,
                cells,
                self.grid.cell,
                fraction,
                depth,
                self._points[:, :count],
            )
            np.greater(depth, 0.0, out=self._pressed[:count])
            self.outline_updates += 1
            if hold > 0.0:
                fraction[:] = np.where(np.abs(fraction - was) <= hold, was, fraction)
                fraction[fraction < hold] = 0.0
                self._pose[:3], self._pose[3:] = d.geom_xpos[self.face], d.geom_xmat[self.face]
                self._near_held = near
            self._held[cells] = fraction
        depth[fraction == 0.0] = -np.inf
        self.surface[cells] = depth
        self._cover[cells] = fraction
        return count

    def _moved(self, d: mujoco.MjData) -> float:
        """A bound [m] on how far any point of the indenter has moved since
        :meth:`_footprint_cells` last found the fractions."""
        return _moved(d.geom_xpos[self.face], d.geom_xmat[self.face], self._pose, self._lever)

    def _advance(self, m: mujoco.MjModel, d: mujoco.MjData, h: float) -> None:
        self._indenter_surface(
            d, self._x, self._y, self.surface, self._low, self._high, self._low_other
        )
        e = self.elements
        tangent = e.se[4]
        if self.layer is not None:
            pressing, tangent = self._advance_layer(d, h)
        elif self.membrane is None:
            outline = self._footprint_cells(d)
            code = kernel.contact_advance(self.surface, h, *self._kernel_args)
            if code == 1:
                raise ModelValidityError(overflow_message(e.x0))
            if code == 2:
                raise SimulationError(f"a free surface node did not converge at t = {d.time:.6f} s")
            pressing = e.force
            if outline:  # the outline's cells press with the part the indenter covers,
                pressing = e.force * self._cover  # and stiffen the contact by that part
                tangent = np.multiply(tangent, self._cover, out=self._k)
                self._totals[0] = pressing.sum()
        else:

            def trial(x):
                kernel.trial(
                    x,
                    h,
                    e.pe,
                    e.pb,
                    e.pid,
                    e.gated,
                    e.se,
                    e.sb,
                    self._trial_force,
                    self._trial_tangent,
                )
                if not np.all(np.isfinite(self._trial_force)):
                    raise ModelValidityError(overflow_message(x))
                return self._trial_force, self._trial_tangent

            x, pressing = self.membrane.solve(self.surface, e.x0, trial)
            e.step(x, h)
            self.in_contact[:] = self.membrane.active
            self._totals[:] = e.force.sum(), x.max()
        self.pressing[:] = pressing
        ref = d.xipos[self.body]
        _contact_wrench(
            self._x, self._y, self.pressing, tangent, self.in_contact, ref, self._wrench, self._K
        )
        fz, tx, ty = self._wrench[:3]
        self._xfrc[2], self._xfrc[3], self._xfrc[4] = fz, tx, ty
        if self._implicit is not None:
            self._set_implicit(m, d)

    def _advance_layer(self, d: mujoco.MjData, h: float) -> tuple[np.ndarray, np.ndarray]:
        """One step of the layer (:meth:`Layer.contact`): its pressing forces [N] and
        each node's share of the contact stiffness [N/m]. A node's element works on its
        equivalent depth; the surface it shows is ``G y``, ``y = f x`` the depth the
        operator sees (``f`` the cell's covered fraction: 1 but on the outline)."""
        e = self.elements
        args = (h, e.pe, e.pb, e.pid, e.gated, e.se, e.sb)
        f = self._cover
        self._footprint_cells(d, COVER_HOLD)  # the outline's cells are covered in part:
        self.layer.set_series(f)  # a compliance in series with each

        def free_depth(mask):
            if not kernel.free_depths(*args, mask, self._lower):
                raise SimulationError("a free node of the layer did not converge")
            np.multiply(self._lower, f, out=self._lower_y)

        def commit(y, active):
            # an uncovered outline cell is free, at its free depth
            _equivalent(y, f, self._lower, self._xeq)
            code = kernel.layer_commit(self._xeq, *args, active, self._pull, self._undo)
            if code < 0:
                raise ModelValidityError(overflow_message(self._xeq))
            return self._pull if code else None

        y = self._yeq
        _warm_start(e.rate, e.x0, f, h, y)  # the last step's rate carried on
        u, active = self.layer.contact(
            self.surface, y, self.in_contact != 0, self._lower_y, free_depth, commit
        )
        # dF/dd of a flat indenter: each pressed node's tangent times its response (an
        # overflowing element's tangent is not finite: the step fails loudly as the
        # force's check reports it)
        deepest, at_edge = _layer_outputs(
            active,
            e.force,
            e.se[4],
            f,
            u,
            e.x0,
            self.layer.response,
            self._edge,
            self.pressing,
            self._k,
            self._u,
            self.in_contact,
        )
        self._totals[:] = self.pressing.sum(), u.max()  # free nodes carry no force
        self.max_strain = deepest / self.layer.height
        self.edge_contact = self.edge_contact or at_edge
        return self.pressing, self._k

    def notes(self) -> list[str]:
        notes = []
        if self.layer is not None and self.edge_contact:
            notes.append(
                "the indenter pressed the patch edge: the layer beyond the patch "
                "carries no load, so the edge acts as a punch's edge there (use a "
                "larger patch, --cell or --grid)"
            )
        if self.membrane is not None:
            decay, half = self.membrane_decay_length(), min(self.grid.size) / 2
            if decay > half / 3:  # the dent reaches the edges at more than e^-3 = 5 %
                edges = "fixed" if self.grid.fixed_edges else "free"
                notes.append(
                    f"the membrane's decay length sqrt(T/k) = {decay * 1e3:.3g} mm "
                    f"reaches the patch (half-width {half * 1e3:.3g} mm): its force "
                    f"depends on the patch's size and its {edges} edges"
                )
        return notes

    def membrane_decay_length(self) -> float:
        """``sqrt(T / k)`` [m]: the distance over which the membrane's dent decays by e,
        ``k`` the softest node's relaxed stiffness per area [N/m^3] (the longest)."""
        k = float(np.min(self.elements.network.k0)) / self.grid.cell_area
        return math.sqrt(self.grid.lateral / k) if k > 0 else math.inf

    def _apply(self, m: mujoco.MjModel, d: mujoco.MjData, new_step: bool) -> None:
        d.xfrc_applied[self.body] = self._xfrc

    def _set_implicit(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        wraps, dofs, jacp, jacr, coef = self._implicit
        mujoco.mj_jacBodyCom(m, d, jacp, jacr, self.body)
        _implicit_coefficients(self._K, jacp, jacr, dofs, coef)
        m.wrap_prm[wraps] = coef.ravel()

    def update_visual(self) -> None:
        """Refresh the visual height field from the node depths (MuJoCo's viewer uploads
        ``hfield_data`` with ``mjr_uploadHField``)."""
        model = self.model
        try:
            hid = model.hfield(f"tissue/{HFIELD}").id
        except KeyError:  # fewer than 2 x 2 nodes: no height field
            return
        adr = model.hfield_adr[hid]
        top = model.hfield_size[hid, 2]
        elevation = np.clip(1.0 - self.depths() / top, 0.0, 1.0)
        model.hfield_data[adr : adr + self.grid.n] = elevation


def _lowest_offset(model: mujoco.MjModel, g: int):
    """How far below its centre geom ``g`` reaches [m], given its rotation (9,): exact for a
    cylinder (``half |a_z| + r sqrt(1 - a_z^2)``, ``a`` its axis), the bounding sphere else."""
    if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER:
        r, half = float(model.geom_size[g, 0]), float(model.geom_size[g, 1])
        return lambda mat: half * abs(mat[8]) + r * math.sqrt(max(0.0, 1.0 - mat[8] ** 2))
    rbound = float(model.geom_rbound[g])
    return lambda mat: rbound


@njit(cache=True)
def _any_pressed(surface):
    """Whether the indenter is below the undeformed surface over some node."""
    for i in range(surface.shape[0]):
        if surface[i] > 0.0:
            return True
    return False


@njit(cache=True)
def _warm_start(rate, x0, f, h, y):
    """``y = (x0 + rate h) f`` [m]: the layer's start, each node's last rate carried on."""
    for i in range(y.shape[0]):
        y[i] = (rate[i] * h + x0[i]) * f[i]


@njit(cache=True)
def _layer_outputs(active, force, tangent, f, u, x0, z, edge, pressing, k, u_out, in_contact):
    """The layer's step in the tissue's arrays: ``pressing`` [N] (``f`` of the element
    force of pressed nodes, 0 on free ones), ``k`` [N/m] (its derivative with respect to
    a flat indenter's depth, ``f k_t dx/dd``: the element's depth is ``x = y / f`` and the
    operator's ``y`` moves by the unit response ``z``, so ``k = k_t z``), ``u_out`` =
    ``u`` [m], ``in_contact`` = ``active``. Returns the deepest equivalent depth [m] and
    whether a pressed node is on the patch ``edge``."""
    deepest, at_edge = -math.inf, False
    for i in range(active.shape[0]):
        a = active[i]
        pressing[i] = force[i] * f[i] if a else 0.0
        k[i] = tangent[i] * z[i] if a else 0.0
        u_out[i] = u[i]
        in_contact[i] = a
        deepest = max(deepest, x0[i])
        at_edge = at_edge or (a and edge[i])
    return deepest, at_edge


@njit(cache=True)
def _equivalent(y, f, lower, x):
    """The elements' equivalent depths ``x = y / f`` [m] from the layer's ``y``; a cell
    not covered at all (``f = 0``) is free, at its free depth ``lower``."""
    for i in range(y.shape[0]):
        x[i] = y[i] / f[i] if f[i] > 0.0 else lower[i]


@njit(cache=True)
def _moved(pos, mat, pose, lever):
    """``|dp| + |dR|_F lever`` [m] from ``pose`` (position, then rotation (9,)): a bound
    on the motion of a body's points within ``lever`` [m] of ``pos``."""
    dp = dr = 0.0
    for k in range(3):
        dp += (pos[k] - pose[k]) ** 2
    for k in range(9):
        dr += (mat[k] - pose[3 + k]) ** 2
    return math.sqrt(dp) + math.sqrt(dr) * lever


@njit(cache=True)
def _outline_cells(surface, nx, ny, out):
    """The cells the indenter's outline crosses: a node one of whose eight neighbours
    differs from it in having the indenter above it (finite ``surface``; diagonal ones
    too: a corner may cross a cell whose four neighbours agree), into ``out``; returns how
    many."""
    n = surface.shape[0]
    above = np.empty(n, dtype=np.bool_)
    finite = 0
    for k in range(n):  # all under the indenter, or none: no outline (fast)
        above[k] = math.isfinite(surface[k])
        finite += above[k]
    if finite == 0 or finite == n:
        return 0
    count = 0
    for j in range(ny):
        for i in range(nx):
            here = above[j * nx + i]
            edge = False
            for dj in range(max(j - 1, 0), min(j + 2, ny)):
                for di in range(max(i - 1, 0), min(i + 2, nx)):
                    edge = edge or above[dj * nx + di] != here
            if edge:
                out[count] = j * nx + i
                count += 1
    return count


@njit(cache=True, fastmath={"reassoc", "nsz"})  # reassociated sums: they vectorise
def _contact_wrench(x, y, force, tangent, in_contact, ref, wrench, K):
    """Wrench of the touched nodes' (vertical) forces on the indenter about ``ref`` [m]:
    ``wrench[:3] = (Fz [N], tx, ty [N m])``, and its stiffness ``K`` (3 x 3) in the same
    coordinates, ``sum k_i w_i w_i^T`` with ``w_i = (1, y_i, -x_i)`` about ``ref``."""
    fz = tx = ty = 0.0
    s0 = sx = sy = sxx = sxy = syy = 0.0
    for i in range(x.shape[0]):  # selects, not branches: the loop vectorises
        touched = in_contact[i] != 0
        f = force[i] if touched else 0.0
        k = max(tangent[i], 0.0) if touched else 0.0
        rx, ry = x[i] - ref[0], y[i] - ref[1]
        fz += f
        tx += f * ry
        ty -= f * rx
        s0 += k
        sx += k * rx
        sy += k * ry
        sxx += k * rx * rx
        sxy += k * rx * ry
        syy += k * ry * ry
    wrench[0], wrench[1], wrench[2] = fz, tx, ty
    K[0, 0], K[0, 1], K[0, 2] = s0, sy, -sx
    K[1, 0], K[1, 1], K[1, 2] = sy, syy, -sxy
    K[2, 0], K[2, 1], K[2, 2] = -sx, -sxy, sxx


@njit(cache=True)
def _implicit_coefficients(K, jacp, jacr, dofs, coef):
    """Tendon coefficients ``coef = L^T J`` over the columns ``dofs``, with ``K = L L^T``
    (Cholesky of the positive semi-definite 3 x 3 ``K``; a null pivot drops its column)
    and ``J`` the rows (z translation, x rotation, y rotation) of the body Jacobian."""
    A = K.copy()
    L = np.zeros((3, 3))
    scale = 1e-12 * (abs(K[0, 0]) + abs(K[1, 1]) + abs(K[2, 2]))
    for j in range(3):
        piv = A[j, j]
        if piv > scale and piv > 0.0:
            s = math.sqrt(piv)
            for a in range(j, 3):
                L[a, j] = A[a, j] / s
            for a in range(j, 3):
                for b in range(j, 3):
                    A[a, b] -= L[a, j] * L[b, j]
    for c in range(dofs.shape[0]):
        col = dofs[c]
        j3 = (jacp[2, col], jacr[0, col], jacr[1, col])
        for mrow in range(3):
            coef[mrow, c] = L[0, mrow] * j3[0] + L[1, mrow] * j3[1] + L[2, mrow] * j3[2]
