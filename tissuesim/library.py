"""The tissue library: every published parameter set, with its provenance.

Entries live in JSON files, one per thesis table, under ``tissuesim/data/tissues``
(shipped with the package), plus any files in the folder named by the
environment variable ``TISSUESIM_LIBRARY`` (user entries, e.g. from ``fit``).

An entry is ``lumped`` (parameters of one specimen or of its reference surface
``area_m2``) or ``specific`` (per unit area: N/m^3, N s/m^3). Eqs. 4.9-4.10:
specific = lumped / area, lumped = specific * area.

Each entry carries a plausibility status: its own source protocols are run at
dt = 1 ms, and an entry whose force is non-finite or whose peak nominal stress
(force over the entry's face) is outside ``PLAUSIBLE_STRESS_PA`` is kept but
marked unusable, with the reason. ``scripts/check_library.py`` recomputes the
statuses; a test keeps the stored ones equal to what the check gives.

Each entry also carries the range it was measured over (:class:`Validity`:
depth, loading rates, hold, specimen thickness, from its source), so that a job
outside it can be refused or flagged.
"""

import json
import math
import os
import re
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from tissuesim.errors import LibraryError, TissueSimError
from tissuesim.outputs import atomic_path, check_folder
from tissuesim.protocols import History, cycles, from_samples, ideal_step, ramp_hold
from tissuesim.rheology import ModelParams, Network, model_class
from tissuesim.simulate import simulate_batch_or_nan
from tissuesim.units import parameter_dimension, si_unit

REFERENCE_AREA_M2 = 4e-4
"""[m^2] the thesis's 20 x 20 mm reference surface (Eqs. 4.9-4.10, Tables 4.3-4.6); the face
assumed by the plausibility check when an entry's area is unknown."""

PLAUSIBLE_STRESS_PA = (1e-4 / REFERENCE_AREA_M2, 1e3 / REFERENCE_AREA_M2)
"""Peak nominal stress range [Pa] (peak force / face area) an entry must produce under its own
protocol: 1e-4..1e3 N on the 20 x 20 mm reference surface, scaled with the specimen's face
(a 1963 mm^2 Ecoflex cylinder may carry 4.9 times the force of a 400 mm^2 liver slab)."""

CHECK_DT = 1e-3
"""Time step [s] of the plausibility check (the haptic rate)."""

RATE_TOLERANCE = 0.05
"""Relative slack on a measured range's rates: machine speeds are nominal and a fitted
entry's rate is a mean over its loading."""

RANGE_TOLERANCE = 1e-3
"""Relative slack on a measured range's depth and hold. Range messages print 4 significant
digits, and two numbers printed alike at 4 digits differ by less than one unit of the
fourth, 1e-3 of either: with this slack a refused depth always prints beyond its bound
(never "depth 3.797 mm is beyond the 3.797 mm measured"), and a depth typed as printed is
accepted. It is small against what a range means: 1e-3 of a 4 mm depth is 4 um, a force
change of a few 1e-3 on a stiffening curve, below the 1 % spread between specimens of one
material (tests/data/ecoflex-specimens)."""

USER_LIBRARY_ENV = "TISSUESIM_LIBRARY"

EXTRA_FIELDS = (
    "fit",
    "provenance",
    "specimen_area_m2",
    "control_c0_domain_N_per_m",
    "control_c0_domain_source",
    "credible_intervals",
)
"""Optional fields an entry may carry beyond the parameters (kept in ``Entry.extra``)."""


@dataclass(frozen=True)
class Status:
    usable: bool
    reason: str


@dataclass(frozen=True)
class Violation:
    """A protocol quantity outside the measured range: ``value`` and the bounds, SI
    (``low``/``high`` None: unbounded). ``quantity`` is depth [m], rate [m/s], hold [s]
    or step (an ideal step, ``value`` inf [m/s])."""

    quantity: str
    value: float
    low: float | None
    high: float | None


@dataclass(frozen=True)
class Validity:
    """The range an entry's source measured (SI); None where the source does not say.

    Attributes:
        depth_m: deepest indentation measured [m].
        rate_m_s: slowest and fastest loading rate [m/s].
        hold_s: longest hold at depth observed [s] (0: none was measured).
        ideal_step: the set was identified with the fast loading taken as an ideal
            step, so an ideal-step protocol is within its range.
        thickness_m: specimen thickness [m]: a depth at or beyond it is impossible.
        source: where the range comes from (thesis section or table, measured files).
    """

    depth_m: float
    rate_m_s: tuple[float | None, float | None] = (None, None)
    hold_s: float | None = None
    ideal_step: bool = False
    thickness_m: float | None = None
    source: str = ""

    def __post_init__(self) -> None:
        values = [self.depth_m, *self.rate_m_s, self.thickness_m]
        if not all(v is None or (math.isfinite(v) and v > 0) for v in values) or not (
            self.hold_s is None or (math.isfinite(self.hold_s) and self.hold_s >= 0)
        ):
            raise LibraryError(f"validity range: values must be finite and > 0, got {self}")

    @staticmethod
    def from_dict(raw: dict) -> "Validity":
        lo, hi = raw.get("rate_m_s", (None, None))
        return Validity(
            depth_m=float(raw["depth_m"]),
            rate_m_s=(_opt(lo), _opt(hi)),
            hold_s=_opt(raw.get("hold_s")),
            ideal_step=bool(raw.get("ideal_step", False)),
            thickness_m=_opt(raw.get("thickness_m")),
            source=str(raw.get("source", "")),
        )

    def as_dict(self) -> dict:
        return {
            "depth_m": self.depth_m,
            "rate_m_s": list(self.rate_m_s),
            "hold_s": self.hold_s,
            "ideal_step": self.ideal_step,
            "thickness_m": self.thickness_m,
            "source": self.source,
        }

    def violations(
        self, kind: str, depth: float, rate: float | None = None, hold: float | None = None
    ) -> list[Violation]:
        """What of a protocol lies outside the range.

        Args:
            kind: ``step``, ``ramp``, ``ramp-hold``, ``cycle`` or ``file`` (a file
                history is checked for its depth only). Depth and hold are compared with
                :data:`RANGE_TOLERANCE`, rates with :data:`RATE_TOLERANCE`.
            depth: deepest indentation [m]; rate: loading rate [m/s]; hold: time
                held at depth [s] (None or 0: no hold).
        """
        out = []
        if depth > self.depth_m * (1 + RANGE_TOLERANCE):
            out.append(Violation("depth", depth, None, self.depth_m))
        lo, hi = self.rate_m_s
        if kind == "step" and not self.ideal_step:
            out.append(Violation("step", math.inf, lo, hi))
        slow = lo is not None and rate is not None and rate < lo * (1 - RATE_TOLERANCE)
        fast = hi is not None and rate is not None and rate > hi * (1 + RATE_TOLERANCE)
        if (slow or fast) and kind != "file":
            out.append(Violation("rate", rate, lo, hi))
        long = self.hold_s is not None and hold and hold > self.hold_s * (1 + RANGE_TOLERANCE)
        if long and kind != "file":
            out.append(Violation("hold", hold, None, self.hold_s))
        return out


def _opt(value) -> float | None:
    return None if value is None else float(value)


@dataclass(frozen=True)
class Entry:
    """One parameter set with its provenance.

    Attributes:
        name: unique key, e.g. ``beef-liver-nonlinear``.
        model: registered model name.
        kind: ``lumped`` or ``specific``.
        params: SI values (per m^2 for ``specific``).
        area_m2: reference surface [m^2] of lumped values, or the surface a
            specific set was derived for; None when unknown.
        specimen, source: what was measured and where the numbers come from.
        protocols: the source's indentation protocols (SI dicts).
        ambiguities: doubts about the source values.
        status: plausibility check result.
        validity: the range the source measured (None: unknown, e.g. an old fit).
        file: the JSON file the entry came from.
    """

    name: str
    model: str
    kind: str
    params: dict
    area_m2: float | None
    specimen: str
    source: str
    protocols: tuple[dict, ...]
    ambiguities: tuple[str, ...]
    status: Status
    validity: Validity | None = None
    file: str = ""
    extra: dict = field(default_factory=dict)

    def model_params(self, area_m2: float | None = None) -> ModelParams:
        """Lumped parameters (SI) ready to simulate.

        Args:
            area_m2: for a ``specific`` entry the surface [m^2] to scale by
                (default: its ``area_m2``); for a lumped entry, a surface to
                rescale to (``k * area / area_m2``, Eq. 4.9), or None to keep.
        """
        params = model_class(self.model).from_dict(self.params)
        if self.kind == "specific":
            area = area_m2 if area_m2 is not None else self.area_m2
            if area is None:
                raise LibraryError(
                    f"tissue {self.name!r} is specific: give the surface area to use"
                )
            return params.scaled(area)
        if area_m2 is None:
            return params
        if self.area_m2 is None:
            raise LibraryError(f"tissue {self.name!r} has no reference area to rescale from")
        return params.scaled(area_m2 / self.area_m2)

    def specific_params(self) -> ModelParams:
        """Per-unit-area parameters (Eq. 4.10: lumped / area) [N/m^3, N s/m^3, ...]."""
        params = model_class(self.model).from_dict(self.params)
        if self.kind == "specific":
            return params
        if self.area_m2 is None:
            raise LibraryError(
                f"tissue {self.name!r} has no reference area: specific values unknown"
            )
        return params.scaled(1.0 / self.area_m2)

    def credible_intervals(self) -> dict[str, tuple[float, float]]:
        """95 % credible interval of every parameter (SI, lumped like ``params``) from a
        posterior fit (``tissuesim fit --posterior --save-tissue``); empty otherwise."""
        ci = self.extra.get("credible_intervals", {}).get("intervals_95", {})
        return {k: (float(v[0]), float(v[1])) for k, v in ci.items()}

    def provenance_files(self) -> list[str]:
        """Measured files a fitted entry came from (empty for published sets)."""
        return list(self.extra.get("provenance", {}).get("files", []))

    @property
    def face_m2(self) -> tuple[float, bool]:
        """The face [m^2] its forces act on, and whether it is known (else the 400 mm^2
        reference surface is assumed)."""
        return (self.area_m2, True) if self.area_m2 is not None else (REFERENCE_AREA_M2, False)

    def param_units(self) -> dict[str, str]:
        """SI unit of each parameter (per m^2 of surface for a ``specific`` entry)."""
        units = {}
        for name in self.params:
            dim = parameter_dimension(name)
            per_area = self.kind == "specific" and dim in ("stiffness", "damping")  # Eq. 4.10
            units[name] = si_unit(dim) + ("/m^2" if per_area else "")
        return units

    def histories(self, dt: float = CHECK_DT) -> list[History]:
        """The source protocols as histories."""
        return [protocol_history(p, dt) for p in self.protocols]

    def summary(self) -> dict:
        """JSON-ready description; ``param_units`` names each parameter's unit, other
        keys carry theirs in the name (``_m``, ``_m2``, ``_m_s``, ``_s``)."""
        return {
            "name": self.name,
            "model": self.model,
            "kind": self.kind,
            "params": self.params,
            "param_units": self.param_units(),
            "area_m2": self.area_m2,
            "specimen": self.specimen,
            "source": self.source,
            "ambiguities": list(self.ambiguities),
            "validity": None if self.validity is None else self.validity.as_dict(),
            "usable": self.status.usable,
            "status": self.status.reason,
        }


def protocol_history(p: dict, dt: float) -> History:
    """A history from a protocol dict of the library (SI keys)."""
    kind = p["protocol"]
    if kind == "step":
        return ideal_step(p["depth_m"], p["hold_s"], dt)
    if kind in ("ramp", "ramp-hold"):
        return ramp_hold(p["depth_m"], p["rate_m_s"], p.get("hold_s", 0.0), dt)
    if kind == "cycle":
        return cycles(p["depth_m"], p["rate_m_s"], int(p["cycles"]), dt, p.get("hold_s", 0.0))
    raise LibraryError(f"unknown protocol {kind!r} in the library")


# ------------------------------------------------------------------ loading
def user_library() -> Path:
    """Folder of the user's entries: ``$TISSUESIM_LIBRARY``, else the XDG data folder."""
    user = os.environ.get(USER_LIBRARY_ENV)
    if user:
        return Path(user)
    base = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
    return Path(base) / "tissuesim" / "tissues"


def _library_files() -> list[Path]:
    root = resources.files("tissuesim") / "data" / "tissues"
    return sorted(Path(str(root)).glob("*.json")) + sorted(user_library().glob("*.json"))


def user_entry_path(name: str) -> Path:
    """Where a new user entry ``name`` goes, checked before any work (nothing is created).

    Raises:
        LibraryError: bad or empty name, name taken, or the folder cannot be created.
    """
    if not re.fullmatch(r"[a-z0-9][a-z0-9._-]*", name):
        raise LibraryError(
            f"tissue name {name!r}: use lower-case letters, digits, '.', '_' and '-', "
            "starting with a letter or digit"
        )
    if name in entries():
        raise LibraryError(f"tissue {name!r} already exists in {entries()[name].file}")
    folder = user_library()
    existing = next(p for p in (folder, *folder.parents) if p.exists())
    try:
        check_folder(existing)
    except TissueSimError as exc:
        raise LibraryError(f"cannot create the user library {folder}: {exc}") from None
    return folder / f"{name}.json"


def plausibility(raw: dict) -> Status:
    """The plausibility status an entry (a JSON-ready dict) would get."""
    entry = _parse(raw, Path("<new entry>"))
    return check([entry])[entry.name]


def save_user_entry(raw: dict) -> tuple[Path, Status]:
    """Check an entry, give it its plausibility status and write it to the user library.

    Returns:
        The file written and the status stored in it (an implausible entry is saved,
        marked unusable, like a published one).

    Raises:
        LibraryError: bad name, name taken, or the folder cannot be written.
    """
    path = user_entry_path(raw["name"])
    status = plausibility(raw)
    raw = {**raw, "status": {"usable": status.usable, "reason": status.reason}}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LibraryError(f"cannot create the user library {path.parent} ({exc})") from None
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(raw, indent=1) + "\n")
    return path, status


def _parse(raw: dict, path: Path) -> Entry:
    try:
        status = raw.get("status", {"usable": True, "reason": "not checked"})
        area = raw.get("area_m2")
        validity = raw.get("validity")
        return Entry(
            name=raw["name"],
            model=raw["model"],
            kind=raw.get("kind", "lumped"),
            params={k: float(v) for k, v in raw["params"].items()},
            area_m2=None if area is None else float(area),
            specimen=raw.get("specimen", ""),
            source=raw.get("source", ""),
            protocols=tuple(raw.get("protocols", ())),
            ambiguities=tuple(raw.get("ambiguities", ())),
            status=Status(bool(status["usable"]), str(status["reason"])),
            validity=None if validity is None else Validity.from_dict(validity),
            file=str(path),
            extra={k: v for k, v in raw.items() if k in EXTRA_FIELDS},
        )
    except (KeyError, TypeError, ValueError, LibraryError) as exc:
        raise LibraryError(f"{path}: malformed entry {raw.get('name', '?')!r} ({exc})") from None


@cache
def _load(files: tuple[Path, ...]) -> dict[str, Entry]:
    entries: dict[str, Entry] = {}
    for path in files:
        try:
            doc = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise LibraryError(f"{path}: cannot read library file ({exc})") from None
        for raw in doc.get("entries", [doc] if "name" in doc else []):
            entry = _parse(raw, path)
            if entry.name in entries:
                raise LibraryError(
                    f"{path}: tissue {entry.name!r} already defined in {entries[entry.name].file}"
                )
            model_class(entry.model).from_dict(entry.params)  # validate at load
            entries[entry.name] = entry
    return entries


def entries() -> dict[str, Entry]:
    """All entries by name (package data, then the user library)."""
    return _load(tuple(_library_files()))


def get(name: str, force: bool = False) -> Entry:
    """The entry called ``name``; unusable entries raise unless ``force``."""
    lib = entries()
    if name not in lib:
        raise LibraryError(
            f"unknown tissue {name!r} (see 'tissuesim tissues'; known: {', '.join(lib)})"
        )
    entry = lib[name]
    if not entry.status.usable and not force:
        raise LibraryError(
            f"tissue {name!r} is marked unusable: {entry.status.reason} "
            "(use --force to run it anyway)"
        )
    return entry


# ------------------------------------------------------------ plausibility
@dataclass(frozen=True, eq=False)
class ProtocolRun:
    """One entry under one of its protocols: history and forces [N] (NaN if it overflowed)."""

    entry: Entry
    history: History
    force: np.ndarray


def run_protocols(entry_list: list[Entry], dt: float = CHECK_DT) -> list[ProtocolRun]:
    """Simulate every entry under each of its own protocols at ``dt`` [s].

    Entries of one model and number of branches run together (one vectorised element
    per entry and protocol) on a common grid; each element follows its own protocol and is
    held at its last depth after it ends (those samples are dropped).
    """
    groups: dict[tuple[str, int], list[tuple[Entry, History, ModelParams]]] = {}
    for e in entry_list:
        params = e.model_params()
        branches = params.network().nb  # a model's entries may differ (e.g. a spectrum's grid)
        for h in e.histories(dt):
            groups.setdefault((e.model, branches), []).append((e, h, params))
    runs = []
    for group in groups.values():
        t_end = max(h.t[-1] for _, h, _ in group)
        t = np.arange(0.0, t_end + 0.5 * dt, dt)
        x = np.column_stack([np.interp(t, h.t, h.x) for _, h, _ in group])
        net = Network.concat([p.network() for _, _, p in group])
        forces = simulate_batch_or_nan(net, t, x)
        for j, (e, h, _) in enumerate(group):
            keep = t <= h.t[-1] + 0.5 * dt
            runs.append(
                ProtocolRun(e, from_samples(t[keep], x[keep, j], h.description), forces[keep, j])
            )
    return runs


def check(entry_list: list[Entry], dt: float = CHECK_DT) -> dict[str, Status]:
    """Plausibility status of each entry: finite, peak stress in ``PLAUSIBLE_STRESS_PA``.

    The peak force under the entry's own protocols is divided by the entry's face
    (:attr:`Entry.face_m2`); the reason states the force range that face allows.
    """
    out: dict[str, Status] = {}
    runnable = []
    for e in entry_list:
        try:
            e.model_params()
            runnable.append(e)
        except TissueSimError as exc:
            out[e.name] = Status(False, str(exc))
    peaks: dict[str, list[float]] = {}
    for run in run_protocols(runnable, dt):
        name = run.entry.name
        if not np.all(np.isfinite(run.force)):
            proto = run.history.description["protocol"]
            out[name] = Status(False, f"force not finite under its {proto} protocol")
        peaks.setdefault(name, []).append(float(np.max(np.abs(run.force))))
    for e in runnable:
        if e.name in out:
            continue
        peak = max(peaks[e.name])
        area, known = e.face_m2
        lo, hi = (s * area for s in PLAUSIBLE_STRESS_PA)
        face = (
            f"plausible on a {area:.4g} m^2 face"
            if known
            else f"plausible on the {area:.4g} m^2 reference face: its own area is unknown"
        )
        ok = lo <= peak <= hi
        where = "within" if ok else "is outside"
        out[e.name] = Status(
            ok,
            f"peak force {peak:.4g} N under its own protocol {where} {lo:.4g}..{hi:.4g} N ({face})",
        )
    return {e.name: out[e.name] for e in entry_list}
