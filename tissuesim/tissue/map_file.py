"""Tissue maps as TOML files (docs/tissue-maps.md): reading, checking, the shipped examples."""

import tomllib
from importlib import resources
from pathlib import Path

from tissuesim.errors import TissueMapError, TissueSimError
from tissuesim.rheology import ModelParams
from tissuesim.tissue.maps import TissueMap
from tissuesim.tissue.regions import Disc, Ellipse, Image, Polygon, Region, read_image
from tissuesim.units import parse_quantity

MAPS_FOLDER = "maps"
"""Folder of the example maps shipped in ``tissuesim/data``."""

_SHAPES = {"disc": Disc, "ellipse": Ellipse, "polygon": Polygon, "image": Image}
_COMMON = {
    "shape",
    "name",
    "source",
    "tissue",
    "stiffness_scale",
    "transition",
    "depth",
    "thickness",
}
_OWN = {
    "disc": {"center", "radius"},
    "ellipse": {"center", "semi_axes", "angle"},
    "polygon": {"vertices"},
    "image": {"file", "extent"},
}


def example_maps() -> dict[str, Path]:
    """The example maps shipped with tissuesim, by name (file stem)."""
    root = Path(str(resources.files("tissuesim") / "data" / MAPS_FOLDER))
    return {p.stem: p for p in sorted(root.glob("*.toml"))}


def resolve(name_or_path: str) -> Path:
    """A map file: a path, or the name of a shipped example (``liver-metastasis``)."""
    path = Path(name_or_path)
    if path.suffix.lower() != ".toml" and name_or_path in example_maps():
        return example_maps()[name_or_path]
    return path


def load(name_or_path: str | Path, tissue=None) -> TissueMap:
    """Read a TOML map (docs/tissue-maps.md): a path or a shipped example's name.

    ``tissue(name) -> ModelParams`` resolves library names to specific parameters
    (default: :func:`tissuesim.library.get` with no ``--force``).

    Raises:
        TissueMapError: the file is missing, not TOML, or malformed (one line naming
            the key).
    """
    path = resolve(str(name_or_path))
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise TissueMapError(f"{path}: no such file (a tissue map, docs/tissue-maps.md)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TissueMapError(f"{path}: cannot read the tissue map ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise TissueMapError(f"{path}: not a valid TOML file ({exc})") from None
    try:
        return parse(raw, path.parent, tissue, str(path))
    except TissueMapError as exc:
        raise TissueMapError(f"{path}: {exc}") from None


def _specific(name: str) -> ModelParams:
    from tissuesim import library

    entry = library.get(name)
    if entry.kind != "specific" and entry.area_m2 is None:
        raise TissueMapError(f"tissue {name!r} has no reference area, so no specific values")
    return entry.specific_params()


def parse(raw: dict, folder: Path, tissue=None, source: str = "") -> TissueMap:
    """A map from its parsed TOML table (``folder``: where image files are looked up)."""
    tissue = tissue or _specific
    unknown = sorted(set(raw) - {"base", "region"})
    if unknown:
        raise TissueMapError(f"unknown key {unknown[0]!r} (known: base, region)")
    if not isinstance(raw.get("base"), str):
        raise TissueMapError(
            "'base' must name a library tissue (e.g. 'beef-liver-nonlinear-specific')"
        )
    regions = raw.get("region", [])
    if not isinstance(regions, list):
        raise TissueMapError("'region' must be an array of tables ([[region]])")
    try:
        base = tissue(raw["base"])
        parsed = tuple(_region(r, j, folder, tissue) for j, r in enumerate(regions))
    except TissueMapError:
        raise
    except TissueSimError as exc:
        raise TissueMapError(str(exc)) from None
    return TissueMap(base, parsed, raw["base"], source)


def _region(raw, j: int, folder: Path, tissue) -> Region:
    where = f"region {j + 1}"
    if not isinstance(raw, dict):
        raise TissueMapError(f"{where}: must be a table")
    shape = raw.get("shape")
    if shape not in _SHAPES:
        raise TissueMapError(f"{where}: 'shape' must be one of {', '.join(_SHAPES)}, got {shape!r}")
    unknown = sorted(set(raw) - _COMMON - _OWN[shape])
    if unknown:
        raise TissueMapError(f"{where}: unknown key {unknown[0]!r} for a {shape}")
    if "name" in raw:
        where = f"region {j + 1} ({raw['name']!r})"

    def length(key, default=None):
        if key not in raw:
            if default is None:
                raise TissueMapError(f"{where}: missing {key!r}")
            return default
        return _quantity(raw[key], "length", f"{where}: {key}")

    def point(value, key):
        if not (isinstance(value, list) and len(value) == 2):
            raise TissueMapError(f"{where}: {key} must be [x, y] with units, e.g. ['2mm', '0mm']")
        return tuple(_quantity(v, "length", f"{where}: {key}") for v in value)

    kw = {
        "name": str(raw.get("name", "")),
        "source": str(raw.get("source", "")),
        "transition": length("transition", 0.0),
        "depth": length("depth", 0.0),
    }
    if "thickness" in raw:
        kw["thickness"] = length("thickness")
    if "tissue" in raw:
        if not isinstance(raw["tissue"], str):
            raise TissueMapError(f"{where}: 'tissue' must name a library tissue")
        kw["tissue"], kw["tissue_name"] = tissue(raw["tissue"]), raw["tissue"]
    if "stiffness_scale" in raw:
        s = raw["stiffness_scale"]
        if isinstance(s, bool) or not isinstance(s, int | float):
            raise TissueMapError(f"{where}: stiffness_scale must be a number (a ratio)")
        kw["stiffness_scale"] = float(s)
    if "center" in raw:
        kw["center"] = point(raw["center"], "center")
    elif shape in ("disc", "ellipse"):
        raise TissueMapError(f"{where}: missing 'center'")
    try:
        if shape == "disc":
            return Disc(radius=length("radius"), **kw)
        if shape == "ellipse":
            axes = raw.get("semi_axes")
            if not (isinstance(axes, list) and len(axes) == 2):
                raise TissueMapError(f"{where}: semi_axes must be [a, b] with units")
            angle = _quantity(raw.get("angle", "0deg"), "angle", f"{where}: angle")
            return Ellipse(semi_axes=point(axes, "semi_axes"), angle=angle, **kw)
        if shape == "polygon":
            verts = raw.get("vertices")
            if not isinstance(verts, list):
                raise TissueMapError(f"{where}: vertices must be [[x, y], ...] with units")
            return Polygon(vertices=tuple(point(v, "vertices") for v in verts), **kw)
        if "file" not in raw:
            raise TissueMapError(f"{where}: an image needs 'file' (PNG or .npy)")
        extent = None
        if "extent" in raw:
            e = raw["extent"]
            if not (isinstance(e, list) and len(e) == 4):
                raise TissueMapError(f"{where}: extent must be [x0, x1, y0, y1] with units")
            extent = tuple(_quantity(v, "length", f"{where}: extent") for v in e)
        file = folder / str(raw["file"])
        return Image(values=read_image(file), extent=extent, file=str(file), **kw)
    except TissueMapError as exc:
        msg = str(exc)
        raise TissueMapError(msg if msg.startswith("region") else f"{where}: {msg}") from None


def _quantity(value, dimension: str, name: str) -> float:
    if not isinstance(value, str):
        raise TissueMapError(f"{name}: write a number with its unit as a string, e.g. '2mm'")
    try:
        return parse_quantity(value, dimension, name)
    except TissueSimError as exc:
        raise TissueMapError(str(exc)) from None
