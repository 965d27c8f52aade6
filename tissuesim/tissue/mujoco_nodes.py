"""The MuJoCo-contact tissue (``--contact mujoco``): surface nodes as bodies touched by MuJoCo.

The independent second code path beside :mod:`tissuesim.tissue.quasistatic`.
Each node is a small body on a vertical slide joint carrying a sphere that the
indenter touches through MuJoCo's soft contact; its element acts on it in the
passive callback, vectorised over nodes.

- The tangent stiffness is implicit: a node's inertia is raised by
  ``k_t h^2`` and it is pushed by ``F(z_n) - k_t h v_n`` (``z`` its height [m],
  ``F`` its element's upward force [N], ``k_t`` the consistent tangent [N/m],
  ``h`` the step [s]): ``(m + k_t h^2) (v_{n+1} - v_n) = h (F(z_n) - k_t h v_n
  + f_c)``, so it feels ``F(z_n) - k_t (z_{n+1} - z_n)``, a linearised
  backward-Euler step of its element, stable for any ``k_t h^2 / m``. As
  inertia, which MuJoCo's contact solver sees, not as a damping ``k_t h`` for
  ``implicitfast`` (the same step for a free node), which it does not: its
  contact forces, set for the bare mass, then moved a node by
  ``m / (m + k_t h^2)`` of what they meant (0.27 for 13 mg under Leong's
  liver), the node overshot the punch's face and, once apart, its element
  threw it through the punch (measured). The inertia goes into ``dof_M0`` (a
  slide-only node's mass-matrix entry, which MuJoCo copies, not recomputes)
  and the armature, with ``k_t`` one step late (MuJoCo builds the mass matrix
  before the passive callback); the force uses the same ``k_t``. An element
  that stiffens past that lag's stability limit within a step is refused.
- Lateral coupling (a membrane of tension ``T``, force ``T (z_j - z_i)`` per
  neighbour) is explicit (MuJoCo tendons with implicit damping diverged,
  measured; a diagonal implicit term drags the membrane's unstretched
  modes), made stable by mass scaling (:func:`node_mass`: ``omega h <= 1``);
  the undamped membrane rings about its equilibrium.
- Node weight is compensated in the callback (the tissue's weight rests on
  its bulk, not on the surface elements), cheaper than gravcomp on thousands
  of bodies.

Known artefacts of this path, which the quasi-static path does not have:
nodes sink into the indenter's soft contact (a fraction of a percent of
force), and the contact lags the indenter by one step while loading.
"""

import mujoco
import numpy as np

from tissuesim.errors import SceneError, SimulationError
from tissuesim.rheology import ModelParams, Network
from tissuesim.tissue.base import Tissue
from tissuesim.tissue.grid import GridSpec
from tissuesim.tissue.membrane import laplacian


def node_mass(grid: GridSpec, timestep: float) -> float:
    """Node mass [kg] used at time step ``timestep`` [s].

    The physical mass (density x thickness x cell area), raised with lateral
    coupling to ``8 T h^2`` if lighter: the membrane force is explicit, and
    its fastest mode (the grid Laplacian's largest eigenvalue, 8) then has
    ``omega h <= 1``, half the explicit limit of 2 (mass scaling; its inertia
    is small at constant indentation rates).
    """
    physical = grid.density * grid.thickness * grid.cell_area
    return max(physical, 8.0 * grid.lateral * timestep**2)


NODE_RADIUS = 0.02
"""Node contact-sphere radius [cells]. Its top is the surface point, so on a slope of
angle a the node sits ``r (1/cos a - 1)`` deeper than a point would (a wedge face at
75 deg: 2.9 r); kept small for that, while MuJoCo's contact stays robust."""


def node_radius(grid: GridSpec) -> float:
    """[m] radius of a node's contact sphere (its top is the surface point)."""
    return NODE_RADIUS * grid.cell


MAX_BODIES = 65534
"""MuJoCo's bound on a model's bodies (and flexes): its compiler refuses as many."""


def insert_nodes(spec: mujoco.MjSpec, grid: GridSpec, face: str, timestep: float) -> None:
    """Put the node bodies ``node0..`` into the ``tissue`` body of a scene's model spec.

    Each node: a slide joint along z, a point mass of the cell's tissue, and a
    contact sphere whose top is the surface point. The nodes collide with
    nothing by default; an explicit pair list joins them to the indenter's
    geom ``face`` with that geom's ``solref``/``solimp``: MuJoCo's broadphase
    over thousands of nodes costs more than their contacts. ``timestep`` [s]:
    the scene's physics step (:func:`node_mass`).
    """
    bodies = len(spec.bodies) + grid.n
    if bodies >= MAX_BODIES:
        raise SceneError(
            f"the MuJoCo-contact tissue is one body a node: {grid.nx} x {grid.ny} nodes make "
            f"{bodies} bodies, MuJoCo takes fewer than {MAX_BODIES} (use --contact tissue "
            "or a coarser grid)"
        )
    r = node_radius(grid)
    m = node_mass(grid, timestep)
    inertia = [max(0.4 * m * r**2, 1e-14)] * 3  # MuJoCo refuses < 1e-15
    # built in a spec of their own and attached at once: each body added to a spec's tree
    # ahead of a later body (the kinematic indenter's) costs time in proportion to the
    # bodies (128 x 128 nodes: 40 s, measured); the attachment's prefix names them
    nodes = mujoco.MjSpec()
    for i, (x, y) in enumerate(grid.node_xy()):
        body = nodes.worldbody.add_body(
            name=str(i),
            pos=[x, y, 0.0],
            mass=m,
            ipos=[0, 0, 0],
            inertia=inertia,
            explicitinertial=True,  # as an <inertial> element: never from the geom
        )
        body.add_joint(name=str(i), type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
        body.add_geom(
            name=str(i),
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[r, 0, 0],
            pos=[0, 0, -r],
            contype=0,
            conaffinity=0,
            condim=1,
            rgba=[0.75, 0.35, 0.35, 1],
        )
    spec.attach(nodes, frame=spec.body("tissue").add_frame(), prefix="node")
    indenter = spec.geom(face)
    for i in range(grid.n):
        spec.add_pair(
            geomname1=face,
            geomname2=f"node{i}",
            condim=1,
            solref=indenter.solref,
            solimp=indenter.solimp,
        )


class NodeTissue(Tissue):
    """The elements on MuJoCo node bodies (nodes ``node0..node{n-1}``, in order).

    Args:
        model: the compiled scene.
        grid: its geometry.
        tissue: specific (per m^2) parameters, or a per-node network.
        face_geom: MuJoCo name of the indenter's working geom.
    """

    mode = "mujoco"

    @staticmethod
    def insert_mjcf(root, scene) -> None:
        pass  # its nodes go into MuJoCo's model spec (finish_spec)

    @staticmethod
    def finish_spec(spec: mujoco.MjSpec, scene) -> None:
        # not through dm_control: it took 17 s to write 32 x 32 nodes' contact pairs
        insert_nodes(spec, scene.spec.grid, scene.face_geom, spec.option.timestep)

    @classmethod
    def from_scene(cls, scene, model, tissue) -> "NodeTissue":
        return cls(model, scene.spec.grid, tissue, scene.face_geom)

    def __init__(
        self, model: mujoco.MjModel, grid: GridSpec, tissue: ModelParams | Network, face_geom: str
    ):
        super().__init__(model, grid, tissue)
        j0 = model.joint("node0")
        jn = model.joint(f"node{grid.n - 1}")
        self.qadr = slice(int(j0.qposadr[0]), int(jn.qposadr[0]) + 1)
        self.dadr = slice(int(j0.dofadr[0]), int(jn.dofadr[0]) + 1)
        if self.qadr.stop - self.qadr.start != grid.n:
            raise SceneError("node joints are not contiguous in the compiled model")
        self.face = model.geom(face_geom).id
        self.mass = node_mass(grid, model.opt.timestep)  # [kg]
        self.weight = self.mass * -model.opt.gravity[2]  # [N] up
        self._M0 = model.dof_M0[self.dadr].copy()  # [kg] the nodes' compiled inertia
        self._armature = model.dof_armature[self.dadr].copy()
        self._kt = np.zeros(grid.n)  # [N/m] the tangent in this step's mass matrix
        self._stepped = False  # whether that tangent is of a step (h > 0)
        self._reaction = 0.0
        self._force = np.zeros(grid.n)  # upward force on each node [N] (elements + lateral)
        self._data: mujoco.MjData | None = None

    def depths(self, data: mujoco.MjData) -> np.ndarray:
        return -data.qpos[self.qadr]

    @property
    def reaction(self) -> float:
        return self._reaction

    @property
    def contact_force(self) -> float:
        """The normal MuJoCo contact forces on the indenter face [N]."""
        d = self._data
        if d is None:
            return 0.0
        c = d.contact
        mask = (c.geom1 == self.face) | (c.geom2 == self.face)
        return float(np.abs(d.efc_force[c.efc_address[mask]] * c.frame[mask, 2]).sum())

    def _advance(self, m: mujoco.MjModel, d: mujoco.MjData, h: float) -> None:
        self._data = d
        z = d.qpos[self.qadr]
        self.elements.step(-z, h)
        force = self.elements.force
        kt = self.elements.tangent_stiffness() if h > 0 else np.zeros(self.grid.n)
        T = self.grid.lateral
        if T > 0:
            lap = laplacian(z.reshape(self.grid.ny, self.grid.nx), self.grid.fixed_edges)
            force = force + T * lap.ravel()
        self._reaction = float(force.sum())
        step = m.opt.timestep  # the step about to be taken
        force = force + self.weight - self._kt * step * d.qvel[self.dadr]
        if not np.all(np.isfinite(force)):
            raise SimulationError(f"non-finite node force at t = {d.time:.6f} s")
        self._force = force
        kt = np.maximum(kt, 0.0)
        # the lagged step is stable while the stiffness its inertia missed stays below
        # twice the one it holds plus 4 m / h^2 (linear analysis); beyond, a silent launch.
        # Not on the first step: the evaluation before it, at rest, has no tangent (h = 0)
        unstable = kt * step**2 >= 2.0 * self._kt * step**2 + 4.0 * self.mass
        if self._stepped and np.any(unstable):
            i = int(np.argmax(unstable))
            raise SimulationError(
                f"node {i} stiffened from {self._kt[i]:.3g} to {kt[i]:.3g} N/m in one step at "
                f"t = {d.time:.6f} s, faster than the MuJoCo-contact tissue's implicit "
                "stiffness follows (it takes the stiffness one step late); use --contact tissue"
            )
        self._kt, self._stepped = kt, h > 0
        inertia = self._kt * step**2  # [kg] the implicit spring's, from the next step on
        m.dof_M0[self.dadr] = self._M0 + inertia
        m.dof_armature[self.dadr] = self._armature + inertia

    def _apply(self, m: mujoco.MjModel, d: mujoco.MjData, new_step: bool) -> None:
        d.qfrc_passive[self.dadr] += self._force
