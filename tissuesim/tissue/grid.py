"""Geometry of the tissue's surface grid (thesis Fig. 4.3: one element under every cell)."""

import math
from dataclasses import dataclass

import numpy as np

from tissuesim.errors import SceneError

PATCH_SIDE = 0.02
"""[m] side of the default square patch: the thesis's beef-liver specimens were cubes of
about 20 mm edge, normalised to a 20 x 20 mm reference surface (Table 4.3, Eqs. 4.9-4.10)."""

COUPLINGS = ("columns", "membrane", "layer")
"""How the surface nodes act on each other: not at all (the thesis's columns, section
4.3.3), through a membrane of tension ``lateral`` (:mod:`.membrane`), or as the surface of
a layer of the tissue's material (:mod:`.layer`)."""

SPECIMEN_HEIGHT = 0.02
"""[m] height of the specimens the thesis's parameters were identified on (cubes of about
20 mm edge, section 4.1.3): the length that turns a depth into a strain."""

TISSUE_POISSON = 0.5
"""Poisson's ratio of the layer by default: soft tissue is nearly incompressible (liver
0.43-0.5 in the literature; 0.5 makes the correspondence principle exact, since only the
shear modulus then relaxes)."""

LIVER_DENSITY = 1060.0
"""[kg/m^3] soft-tissue density (liver about 1050-1070 kg/m^3; a rough handbook value)."""


@dataclass(frozen=True)
class GridSpec:
    """The surface grid, SI.

    Attributes:
        nx, ny: nodes along x and y.
        cell: node spacing [m] (square cells).
        thickness: tissue thickness under the surface [m]: depths beyond it
            are outside the model (and it sets the MuJoCo nodes' mass).
        density: tissue density [kg/m^3] (the MuJoCo nodes' mass).
        lateral: surface tension of the lateral coupling [N/m] (0: off).
        fixed_edges: with the membrane, the surface beyond the patch edge stays at
            z = 0 (a patch of a larger organ); default False: free edges (a cut
            specimen, or a strip standing for a long indenter).
        coupling: one of :data:`COUPLINGS`; a tension ``lateral > 0`` given with
            the default ``columns`` means ``membrane`` (the earlier interface).
        poisson: the layer's Poisson's ratio, 0 to 1/2 (``layer`` only).
        specimen_height: height [m] of the specimen the tissue's uniaxial law was
            identified on (``layer`` only: strain = equivalent depth / height).
    """

    nx: int = 32
    ny: int = 32
    cell: float = PATCH_SIDE / 32
    thickness: float = 0.02  # [m] the specimens' height (section 4.1.3)
    density: float = LIVER_DENSITY
    lateral: float = 0.0
    fixed_edges: bool = False
    coupling: str = "columns"
    poisson: float = TISSUE_POISSON
    specimen_height: float = SPECIMEN_HEIGHT

    def __post_init__(self) -> None:
        if not (1 <= self.nx <= 512 and 1 <= self.ny <= 512):
            raise SceneError(f"grid must be 1..512 nodes a side, got {self.nx} x {self.ny}")
        if not (1e-5 <= self.cell <= 0.05):
            raise SceneError(f"cell size must be between 0.01 mm and 50 mm, got {self.cell} m")
        if not (self.thickness > 0 and self.density > 0 and self.lateral >= 0):
            raise SceneError("thickness and density must be > 0 and lateral tension >= 0")
        if self.coupling not in COUPLINGS:
            raise SceneError(f"unknown coupling {self.coupling!r} (known: {', '.join(COUPLINGS)})")
        if self.coupling == "columns" and self.lateral > 0:
            object.__setattr__(self, "coupling", "membrane")
        if (self.coupling == "membrane") != (self.lateral > 0):
            raise SceneError("the membrane needs a lateral tension > 0, and only it takes one")
        if not (0.0 <= self.poisson <= 0.5):
            raise SceneError(f"Poisson's ratio must be in [0, 0.5], got {self.poisson}")
        if not (math.isfinite(self.specimen_height) and self.specimen_height > 0):
            raise SceneError(f"specimen height must be > 0, got {self.specimen_height} m")

    @property
    def n(self) -> int:
        return self.nx * self.ny

    @property
    def size(self) -> tuple[float, float]:
        """Patch side lengths [m]."""
        return (self.nx * self.cell, self.ny * self.cell)

    @property
    def cell_area(self) -> float:
        """[m^2]"""
        return self.cell**2

    def node_xy(self) -> np.ndarray:
        """Node positions (x, y) relative to the patch centre [m], ``(n, 2)``, x fastest."""
        xs = (np.arange(self.nx) - (self.nx - 1) / 2) * self.cell
        ys = (np.arange(self.ny) - (self.ny - 1) / 2) * self.cell
        gx, gy = np.meshgrid(xs, ys)
        return np.column_stack([gx.ravel(), gy.ravel()])

    def centre_node(self) -> int:
        """Index of the node nearest the patch centre."""
        return int(np.argmin(np.linalg.norm(self.node_xy(), axis=1)))
