"""The tissue of a job: specific (per m^2) parameters that say so, with the library entries
whose measured ranges apply.

A grid's nodes carry the tissue's *specific* parameters times their cell area (Eqs. 4.9,
4.10); lumped parameters (one specimen's, [N/m]) given where specific ones are expected
would run silently with forces wrong by the specimen's area. So a job never takes bare
:class:`~tissuesim.rheology.ModelParams`: it takes a library entry (or its name), a tissue
map, or a :class:`Tissue` built by :meth:`Tissue.specific` or :meth:`Tissue.lumped`, which
name what the numbers are.
"""

from dataclasses import dataclass
from pathlib import Path

from tissuesim import library
from tissuesim.errors import ParameterError
from tissuesim.library import Entry
from tissuesim.rheology import ModelParams, Network
from tissuesim.tissue.maps import TissueMap

DEFAULT_TISSUE = "beef-liver-nonlinear-specific"  # Table 4.6 (Table 4.4 nonlinear / 4e-4 m^2)


def specific_params(entry: Entry) -> ModelParams:
    """An entry's specific (per m^2) parameters: its own, or lumped over its reference area
    (Eq. 4.10); a lumped entry without one is refused (its specific values are unknown)."""
    if entry.kind != "specific" and entry.area_m2 is None:
        raise ParameterError(
            "tissue", f"{entry.name!r} has no reference area, so no specific values for a grid"
        )
    return entry.specific_params()


@dataclass(frozen=True)
class Tissue:
    """What a job presses.

    Attributes:
        params: specific (per m^2) parameters of the tissue (a map's base)
            [N/m^3, N s/m^3, ...].
        entries: the library entries whose measured ranges apply (the base first, then
            every tissue a map's regions name); empty for parameters given in code.
        map: the tissue map, or None for a uniform tissue.
        name: what reports call it.
    """

    params: ModelParams
    entries: tuple[Entry, ...] = ()
    map: TissueMap | None = None
    name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.params, ModelParams):
            raise ParameterError(
                "tissue", f"expected specific ModelParams, got {type(self.params).__name__}"
            )
        if self.map is not None and self.map.base is not self.params:
            raise ParameterError("tissue", "a map's tissue parameters are its base's")

    @staticmethod
    def specific(params: ModelParams, name: str = "") -> "Tissue":
        """A tissue of specific (per m^2) parameters given in code (no measured range)."""
        return Tissue(params, name=name or params.name)

    @staticmethod
    def lumped(params: ModelParams, area_m2: float, name: str = "") -> "Tissue":
        """A tissue of lumped parameters measured over a face of ``area_m2`` [m^2]:
        turned into specific ones (Eq. 4.10: lumped / area)."""
        if not area_m2 > 0:
            raise ParameterError("area_m2", f"must be > 0, got {area_m2}")
        return Tissue(params.scaled(1.0 / area_m2), name=name or params.name)

    @staticmethod
    def from_entry(entry: Entry | str, force: bool = False) -> "Tissue":
        """A library entry (or its name); an entry marked unusable is refused unless
        ``force``, a lumped one without a reference area always."""
        name = entry if isinstance(entry, str) else entry.name
        entry = library.get(name, force=force)
        return Tissue(specific_params(entry), (entry,), name=entry.name)

    @staticmethod
    def from_map(tissue_map: TissueMap | str | Path, force: bool = False) -> "Tissue":
        """A tissue map: a :class:`TissueMap`, a TOML file or a shipped example's name
        (docs/tissue-maps.md); the library tissues it names are resolved as
        :meth:`from_entry` resolves them."""
        from tissuesim.tissue import map_file

        names: list[str] = []
        if isinstance(tissue_map, TissueMap):
            names = [tissue_map.base_name, *(r.tissue_name for r in tissue_map.regions)]
            names = [n for n in names if n in library.entries()]
        else:

            def resolve(name: str) -> ModelParams:
                names.append(name)
                return Tissue.from_entry(name, force).params

            tissue_map = map_file.load(tissue_map, resolve)
        entries = tuple(library.get(n, force=True) for n in dict.fromkeys(names))
        return Tissue(tissue_map.base, entries, tissue_map, tissue_map.base_name)

    @staticmethod
    def of(value: "Tissue | Entry | str | TissueMap") -> "Tissue":
        """``value`` as a :class:`Tissue`: a library entry or its name (usable entries
        only), a tissue map; bare parameters are refused (say what they are)."""
        if isinstance(value, Tissue):
            return value
        if isinstance(value, Entry | str):
            return Tissue.from_entry(value)
        if isinstance(value, TissueMap):
            return Tissue.from_map(value)
        if isinstance(value, ModelParams | Network):
            raise ParameterError(
                "tissue",
                "bare parameters do not say whether they are specific (per m^2) or lumped: "
                "give Tissue.specific(params) or Tissue.lumped(params, area_m2)",
            )
        raise ParameterError(
            "tissue", f"expected a library entry, its name, a tissue map or a Tissue, got {value!r}"
        )

    @property
    def entry(self) -> Entry | None:
        """The base's library entry (None for parameters given in code)."""
        return self.entries[0] if self.entries else None

    @property
    def files(self) -> tuple[str, ...]:
        """The files the tissue was read from (inputs a run must not overwrite)."""
        if self.map is None:
            return ()
        return tuple(f for f in (self.map.source, *self.map.files()) if f)

    def network(self, grid) -> ModelParams | Network:
        """What a session takes on ``grid``: the specific parameters, or the map's
        per-node network."""
        return self.map.network(grid) if self.map is not None else self.params

    def describe(self) -> dict | None:
        """The map's JSON-ready summary (None for a uniform tissue)."""
        return self.map.describe() if self.map is not None else None
