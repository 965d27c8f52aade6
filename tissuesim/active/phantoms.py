"""The palpation benchmark's phantoms (tissuesim/data/phantoms/, written by
scripts/make_phantoms.py): tissue maps with their ground truth.

The truth is the regions named ``inclusion *``; other regions (the gradient) are
stiffness variations that are not inclusions.
"""

import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from tissuesim.errors import OptionError
from tissuesim.tissue import map_file, maps

SETS = ("all", "none", "single", "multi")
"""Phantom sets: every phantom, those without an inclusion (uniform, gradient), those with
one, and those with two or three."""


def folder() -> Path:
    return Path(str(resources.files("tissuesim") / "data" / "phantoms"))


@dataclass(frozen=True)
class Phantom:
    """One phantom: ``name``, ``set`` (none, single, multi), ``seed`` (what drew its
    centres), and its tissue map."""

    name: str
    set: str
    seed: int
    map: maps.TissueMap

    def truth_regions(self) -> list:
        return [r for r in self.map.regions if r.name.startswith("inclusion")]

    def truth_mask(self, xy: np.ndarray, patch) -> np.ndarray:
        """Per point ``xy`` [m] ``(n, 2)``: inside an inclusion (its weight >= 0.5)."""
        mask = np.zeros(xy.shape[0], dtype=bool)
        for r in self.truth_regions():
            mask |= r.weight(xy, patch) >= 0.5
        return mask

    def truth(self, patch) -> list[dict]:
        """Per inclusion: nominal centroid [m] and area [m^2]."""
        out = []
        for r in self.truth_regions():
            centre, area = r.geometry(patch)
            out.append(
                {
                    "name": r.name,
                    "centre_m": np.asarray(centre),
                    "area_m2": float(area),
                    "region": r,
                }
            )
        return out


def phantoms(which: str = "all") -> list[Phantom]:
    """The phantoms of a set (:data:`SETS`), or a comma-separated list of names."""
    root = folder()
    manifest = tomllib.loads((root / "manifest.toml").read_text())["phantom"]
    names = [p["name"] for p in manifest]
    if which in SETS:
        chosen = [p for p in manifest if which == "all" or p["set"] == which]
    else:
        wanted = [w.strip() for w in which.split(",") if w.strip()]
        unknown = [w for w in wanted if w not in names]
        if unknown or not wanted:
            raise OptionError(
                f"unknown phantom set or name {(unknown or [which])[0]!r} (sets: "
                f"{', '.join(SETS)}; phantoms: {', '.join(names)})"
            )
        chosen = [p for w in wanted for p in manifest if p["name"] == w]
    return [
        Phantom(p["name"], p["set"], int(p["seed"]), map_file.load(root / f"{p['name']}.toml"))
        for p in chosen
    ]
