"""Heterogeneous tissue: a base library tissue with regions of another tissue painted on it.

A :class:`TissueMap` is a base (specific, per m^2) parameter set plus
:class:`Region` objects (disc, ellipse, polygon, greyscale image), each with
its own library entry or a stiffness scale of the base, a smooth transition
width and an optional burial depth. :meth:`TissueMap.network` gives the
per-node :class:`~tissuesim.rheology.Network` a
:class:`~tissuesim.session.Session` accepts (the kernel stores each distinct
parameter set once, so a map costs the uniform grid's speed plus a few
distinct sets). Regions: :mod:`tissuesim.tissue.regions`; how a node's element is
formed: :mod:`tissuesim.tissue.mixing`; the file format (TOML, docs/tissue-maps.md):
:mod:`tissuesim.tissue.map_file`.
"""

from dataclasses import dataclass

import numpy as np

from tissuesim.errors import TissueMapError
from tissuesim.rheology import ModelParams, Network
from tissuesim.tissue import mixing
from tissuesim.tissue.grid import GridSpec
from tissuesim.tissue.regions import Image, Region


@dataclass(frozen=True)
class TissueMap:
    """A base tissue and regions painted over it, in order (a later region covers an
    earlier one where they overlap).

    Attributes:
        base: specific (per m^2) parameters of the base tissue.
        regions: the regions.
        base_name: the base's library entry (reports).
        source: the file the map came from ("" when built in code).
    """

    base: ModelParams
    regions: tuple[Region, ...] = ()
    base_name: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        ref = self.base.network()
        for r in self.regions:
            if r.tissue is None:
                continue
            if type(r.tissue) is not type(self.base):
                raise TissueMapError(
                    f"region {r.label}: its tissue is a {r.tissue.name} set, the base a "
                    f"{self.base.name} set (a region's tissue must be of the base's model)"
                )
            if np.any(r.tissue.network().delta != ref.delta):
                raise TissueMapError(
                    f"region {r.label}: its engagement depth (delta) differs from the base's"
                )

    @staticmethod
    def uniform(base: ModelParams, name: str = "") -> "TissueMap":
        """The base alone, everywhere."""
        return TissueMap(base, (), name)

    def region_element(self, region: Region) -> ModelParams:
        """The region's own specific (per m^2) element, before burial and blending."""
        if region.tissue is not None:
            return region.tissue
        return self.base.scaled(region.stiffness_scale)

    def network(self, grid: GridSpec) -> Network:
        """The per-node network of ``grid`` (cell-area scaled, Eq. 4.9): the uniform
        grid's network exactly (bit for bit) wherever no region reaches."""
        return self.network_at(grid.node_xy(), grid.size, grid.thickness, grid.cell_area)

    def network_at(
        self, xy: np.ndarray, patch: tuple[float, float], column: float, area: float
    ) -> Network:
        """Elements at points ``xy`` [m] ``(n, 2)`` (relative to the patch centre) of a
        patch ``patch`` [m] over a tissue ``column`` [m] deep, each for a surface ``area``
        [m^2]: the base's exactly wherever no region reaches."""
        n = xy.shape[0]
        uniform = self.base.scaled(area).network().tile(n)
        W = np.array([r.weight(xy, patch) for r in self.regions]).reshape(-1, n)
        touched = np.flatnonzero(W.max(axis=0, initial=0.0) > 0)
        if touched.size == 0:
            return uniform
        m = touched.size
        base1 = mixing.arrays(self.base.network())
        current = mixing.arrays(self.base.network().tile(m))
        for region, w in zip(self.regions, W[:, touched], strict=True):
            if not np.any(w > 0):
                continue
            buried = mixing.series(
                base1,
                mixing.arrays(self.region_element(region).network()),
                region.healthy_fraction(column),
            )
            current = mixing.parallel(current, mixing.tile(buried, m), w)
        scaled = mixing.arrays(Network(**current).scaled(area))
        if not all(np.all(np.isfinite(a)) and np.all(a >= 0) for a in scaled.values()):
            raise TissueMapError("the map produced non-finite or negative parameters")
        arrays = mixing.arrays(uniform)
        for name, value in scaled.items():
            arrays[name][..., touched] = value
        return Network(**arrays)

    def stiffness_ratio(
        self, xy: np.ndarray, patch: tuple[float, float], column: float
    ) -> np.ndarray:
        """Small-deformation instantaneous stiffness (``k0 + sum k_j``) at points ``xy``
        [m] over the base's, ``(n,)``: the ground-truth contrast field."""
        net = self.network_at(xy, patch, column, 1.0)
        ref = self.base.network()
        return (net.k0 + net.k.sum(axis=0)) / float(ref.k0[0] + ref.k[:, 0].sum())

    def inclusions(self, patch: tuple[float, float]) -> list[dict]:
        """Nominal centroid [m] and area [m^2] of every region stiffer than the base
        (ground truth for detection), in the map's order."""
        ref = self.base.network()
        k_ref = float(ref.k0[0] + ref.k[:, 0].sum())
        out = []
        for r in self.regions:
            net = self.region_element(r).network()
            if float(net.k0[0] + net.k[:, 0].sum()) <= k_ref:
                continue
            centre, area = r.geometry(patch)
            out.append({"name": r.name, "centre_m": centre, "area_m2": area, "region": r})
        return out

    def files(self) -> list[str]:
        """The image files the map reads (inputs a run must not overwrite)."""
        return [r.file for r in self.regions if isinstance(r, Image) and r.file]

    def describe(self) -> dict:
        """JSON-ready summary (SI)."""
        regions = []
        for r in self.regions:
            d = {
                "shape": type(r).__name__.lower(),
                "name": r.name,
                "source": r.source,
                "transition_m": r.transition,
                "depth_m": r.depth,
                "thickness_m": r.thickness,
            }
            if r.stiffness_scale is not None:
                d["stiffness_scale"] = r.stiffness_scale
            else:
                d["tissue"] = r.tissue_name or r.tissue.as_dict()
            regions.append(d)
        return {"base": self.base_name, "source": self.source, "regions": regions}
