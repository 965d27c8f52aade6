"""The MuJoCo-contact tissue (``--contact mujoco``): surface nodes as bodies touched by MuJoCo.

The independent second code path beside :mod:`tissuesim.tissue.quasistatic`.
Each node is a small body on a vertical slide joint carrying a sphere that the
indenter touches through MuJoCo's soft contact; its element acts on it in the
passive callback, vectorised over nodes.

- The tangent stiffness is implicit: each step the node's damping is set to
  ``k_t h`` (consistent tangent ``k_t``, time step ``h``), which the
  ``implicitfast`` integrator solves implicitly: the applied force is
  ``F(x_n) + k_t (x_{n+1} - x_n)``, a linearised backward-Euler step of the
  element spring, stable for any ``k_t h^2 / m`` (stiff elements on light nodes).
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

import xml.etree.ElementTree as ET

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


def insert_nodes(
    root: ET.Element, grid: GridSpec, face: str, solref, solimp, timestep: float
) -> None:
    """Put the node bodies into the ``tissue`` body of a composed scene's XML tree.

    Each node: a slide joint along z, a point mass of the cell's tissue, and a
    contact sphere whose top is the surface point. The nodes collide with
    nothing by default; an explicit pair list joins them to the indenter's
    geom ``face`` (with its ``solref``/``solimp``): MuJoCo's broadphase over
    thousands of nodes costs more than their contacts.
    """
    tissue = root.find(".//body[@name='tissue']")
    r = node_radius(grid)
    m = node_mass(grid, timestep)
    mass = repr(float(m))
    inertia = repr(float(max(0.4 * m * r**2, 1e-14)))  # MuJoCo refuses < 1e-15
    contact = root.find("contact")
    if contact is None:
        contact = ET.SubElement(root, "contact")
    pair = {"geom1": face, "condim": "1", "solref": _txt(solref), "solimp": _txt(solimp)}
    for i, (x, y) in enumerate(grid.node_xy()):
        body = ET.SubElement(tissue, "body", name=f"node{i}", pos=f"{float(x)!r} {float(y)!r} 0")
        ET.SubElement(body, "joint", name=f"node{i}", type="slide", axis="0 0 1")
        ET.SubElement(body, "inertial", pos="0 0 0", mass=mass, diaginertia=f"{inertia} " * 3)
        ET.SubElement(
            body,
            "geom",
            name=f"node{i}",
            type="sphere",
            size=repr(float(r)),
            pos=f"0 0 {-float(r)!r}",
            contype="0",
            conaffinity="0",
            condim="1",
            rgba="0.75 0.35 0.35 1",
        )
        ET.SubElement(contact, "pair", geom2=f"node{i}", **pair)


def _txt(values) -> str:
    return " ".join(repr(float(v)) for v in values)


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
        pass  # its nodes go in as text (finish_xml)

    @staticmethod
    def finish_xml(text: str, scene) -> str:
        # the nodes go in as text: dm_control took 17 s to write 32 x 32 nodes' contact
        # pairs (1.7 s for the bodies alone); ElementTree takes 0.06 s
        tree = ET.fromstring(text)
        insert_nodes(
            tree,
            scene.spec.grid,
            scene.face_geom,
            *scene.contact,
            timestep=float(scene.root.option.timestep),
        )
        return ET.tostring(tree, encoding="unicode")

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
        self.weight = node_mass(grid, model.opt.timestep) * -model.opt.gravity[2]  # [N] up
        self._base_damping = model.dof_damping[self.dadr].copy()
        self._reaction = 0.0
        self._force = np.zeros(grid.n)  # upward force on each node [N] (elements + lateral)
        self._damping = self._base_damping.copy()
        self._old_damping = self._base_damping.copy()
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
        force = force + self.weight
        if not np.all(np.isfinite(force)):
            raise SimulationError(f"non-finite node force at t = {d.time:.6f} s")
        self._force = force
        step = h if h > 0 else m.opt.timestep
        new = self._base_damping + np.maximum(kt, 0.0) * step
        self._old_damping = m.dof_damping[self.dadr].copy()
        m.dof_damping[self.dadr] = new
        self._damping = new

    def _apply(self, m: mujoco.MjModel, d: mujoco.MjData, new_step: bool) -> None:
        if new_step:
            # MuJoCo applied last step's damping in this call; the implicit solve
            # will use the new one: make the explicit part match
            corr = (self._damping - self._old_damping) * d.qvel[self.dadr]
            d.qfrc_passive[self.dadr] += self._force - corr
        else:  # a repeated evaluation within the step: damping already current
            d.qfrc_passive[self.dadr] += self._force
