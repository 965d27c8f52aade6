"""The main job, ``tissuesim palpate``, as an object: built from a library tissue, checked
against the range that tissue was measured over, run, and summarised.

The command only parses its options into a :class:`PalpationJob` and prints what the job
returns; a Python user gets the same checks, warnings and summary::

    job = PalpationJob("beef-liver-nonlinear-specific", Protocol("ramp-hold", 3e-3, 1e-3, 1.0))
    warnings = job.check()          # refusals raise, warnings are returned
    result = job.run()
    result.summary()["peak_force_N"]
"""

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tissuesim.errors import OptionError, ParameterError, ProtocolError, ValidityError
from tissuesim.indenters import Indenter
from tissuesim.jobs.protocol import Protocol, check_samples
from tissuesim.jobs.tissue import DEFAULT_TISSUE, Tissue
from tissuesim.jobs.validity import check_range, range_violations
from tissuesim.library import Entry
from tissuesim.protocols import History
from tissuesim.tissue import DEFAULT_CONTACT, PATCH_SIDE
from tissuesim.tissue.grid import COUPLINGS, SPECIMEN_HEIGHT, TISSUE_POISSON, GridSpec
from tissuesim.tissue.maps import TissueMap

DEFAULT_PROTOCOL = Protocol("ramp-hold", 4e-3, 100e-3 / 60, 10.0)
"""100 mm/min to 4 mm, held 10 s (the command's default)."""

MAX_SURFACE_VALUES = 30_000_000
"""Largest number of node depths [frames x nodes] a recording keeps (240 MB in memory,
about 1 GB of recording)."""


@dataclass(frozen=True)
class PalpationJob:
    """One palpation, as ``tissuesim palpate`` runs it (SI).

    Attributes:
        tissue: a library entry or its name, a tissue map, or a :class:`Tissue`
            (bare parameters are refused: say whether they are specific).
        protocol: the indentation protocol, sampled once at the world's physics step.
        arm: ``psm``, ``ur5``, ``panda`` or ``mocap`` (a kinematic indenter).
        indenter: an :class:`Indenter` or a kind (its default size).
        nodes: grid nodes per side, 1..256; cell: node spacing [m] (None: 20 mm / nodes).
        coupling: ``columns``, ``membrane`` or ``layer`` (None: columns, or membrane with
            a ``lateral`` tension); lateral: the membrane's tension [N/m]; edges: the
            membrane's edges, ``free`` (a cut specimen) or ``fixed`` (a patch of a larger
            organ: the surface beyond stays put).
        thickness: the tissue's thickness on its rigid base [m] (None: the height of the
            specimen the tissue was measured on; another needs the layer).
        poisson: the layer's Poisson's ratio (None: 0.5).
        contact: ``tissue`` or ``mujoco`` (:data:`tissuesim.tissue.CONTACT_MODES`).
        at: the surface point pressed, from the patch centre [m].
        frames_every: keep the node depths every this many samples (0: never).
    """

    tissue: Tissue | Entry | str | TissueMap = DEFAULT_TISSUE
    protocol: Protocol = DEFAULT_PROTOCOL
    arm: str = "psm"
    indenter: Indenter | str = "flat"
    nodes: int = 32
    cell: float | None = None
    coupling: str | None = None
    lateral: float = 0.0
    edges: str = "free"
    thickness: float | None = None
    poisson: float | None = None
    contact: str = DEFAULT_CONTACT
    at: tuple[float, float] = (0.0, 0.0)
    frames_every: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "tissue", Tissue.of(self.tissue))
        if isinstance(self.indenter, str):
            object.__setattr__(self, "indenter", Indenter.default(self.indenter))
        if not isinstance(self.protocol, Protocol):
            raise ProtocolError(f"expected a jobs.Protocol, got {type(self.protocol).__name__}")
        if not 1 <= self.nodes <= 256:
            raise ParameterError("grid", f"must be 1..256 nodes a side, got {self.nodes}")
        lateral = self.lateral
        if self.coupling is not None and self.coupling not in COUPLINGS:
            raise OptionError(f"unknown coupling {self.coupling!r} (known: {', '.join(COUPLINGS)})")
        coupling = self.coupling or ("membrane" if lateral > 0 else "columns")
        if coupling == "membrane" and not lateral > 0:
            raise OptionError("--coupling membrane needs --lateral, a tension > 0 (e.g. 20N/m)")
        if coupling != "membrane" and lateral > 0:
            raise OptionError(
                f"--lateral is the membrane's tension: it has no effect on {coupling}"
            )
        if self.edges not in ("free", "fixed"):
            raise OptionError(f"edges are free or fixed, got {self.edges!r}")
        if self.edges != "free" and coupling != "membrane":
            raise OptionError(f"--edges is the membrane's: it has no effect on {coupling}")
        if self.poisson is not None and coupling != "layer":
            raise OptionError(f"--poisson is the layer's: it has no effect on {coupling}")
        if self.poisson is not None and not 0.0 <= self.poisson <= 0.5:
            raise ParameterError("poisson", f"must be in [0, 0.5], got {self.poisson}")
        object.__setattr__(self, "coupling", coupling)
        height = self.specimen_height
        if self.thickness is not None:
            if not self.thickness > 0:
                raise ParameterError("thickness", f"must be > 0, got {self.thickness * 1e3:g}mm")
            if coupling != "layer" and abs(self.thickness - height) > 1e-9 * height:
                raise OptionError(
                    f"--thickness {self.thickness * 1e3:g}mm: {coupling} carry the law of the "
                    f"{height * 1e3:g} mm specimen {self.tissue.name} was measured on; another "
                    "thickness needs --coupling layer"
                )
        if self.frames_every < 0:
            raise ParameterError("frames_every", f"must be >= 0, got {self.frames_every}")
        half = self.grid.size[0] / 2
        if max(abs(self.at[0]), abs(self.at[1])) > half:
            at = ",".join(f"{v * 1e3:g}mm" for v in self.at)
            raise ParameterError("at", f"{at} is off the {2 * half * 1e3:g} mm patch")
        self.scene  # noqa: B018  (the arm and the contact mode checked now)

    @cached_property
    def scene(self):
        """The :class:`~tissuesim.scene.SceneSpec` the job builds."""
        from tissuesim.scene import SceneSpec

        return SceneSpec(arm=self.arm, indenter=self.indenter, grid=self.grid, contact=self.contact)

    @property
    def specimen_height(self) -> float:
        """[m] the height of the specimen the tissue's law was measured on (it turns a
        depth into a strain)."""
        entry = self.tissue.entry
        return (entry.validity.thickness_m if entry and entry.validity else None) or SPECIMEN_HEIGHT

    @cached_property
    def grid(self) -> GridSpec:
        """The surface grid."""
        cell = self.cell if self.cell is not None else PATCH_SIDE / self.nodes
        height = self.specimen_height
        return GridSpec(
            self.nodes,
            self.nodes,
            cell,
            thickness=height if self.thickness is None else self.thickness,
            lateral=self.lateral,
            fixed_edges=self.edges == "fixed",
            coupling=self.coupling,
            specimen_height=height,
            poisson=TISSUE_POISSON if self.poisson is None else self.poisson,
        )

    @cached_property
    def timestep(self) -> float:
        """[s] the world's physics step: the protocol is sampled at it."""
        from tissuesim.scene import world_timestep

        return world_timestep()

    @cached_property
    def history(self) -> History:
        """The protocol sampled at :attr:`timestep` (a file: its own samples), once."""
        history = self.protocol.history(self.timestep)
        if self.protocol.kind == "file" and history.x[0] != 0.0:
            raise ProtocolError("a palpation starts at the surface: the first depth must be 0")
        return history

    @property
    def depth(self) -> float:
        """[m] the deepest indentation of the protocol."""
        if self.protocol.kind == "file":
            return float(self.history.x.max())
        return self.protocol.depth

    @property
    def inputs(self) -> tuple[str, ...]:
        """Files the job reads (outputs must not overwrite them)."""
        return tuple(f for f in (self.protocol.file, *self.tissue.files) if f)

    def check(self, force: bool = False) -> list[str]:
        """Refuse what cannot or should not run; return the warnings of a forced run.

        Refused (:class:`~tissuesim.errors.ValidityError`, ``ProtocolError``): a depth at
        or beyond the tissue's thickness; outside the range the base or a map's region
        tissue was measured over, unless ``force``; more than
        :data:`~tissuesim.jobs.protocol.MAX_SAMPLES` samples; more than
        :data:`MAX_SURFACE_VALUES` node depths kept (``frames_every``).
        """
        depth = self.depth
        entries = self.tissue.entries or (None,)  # the thickness applies to any tissue
        warnings = [
            check_range("palpate", e, self.protocol, depth, force, self.grid.thickness)
            for e in entries
        ]
        dt = self.timestep
        duration = self.history.duration if self.protocol.kind == "file" else self.protocol.duration
        check_samples(duration, dt, self.protocol.corners, "shorten the protocol")
        if self.frames_every:
            frames = duration / dt / self.frames_every + 1
            if frames * self.grid.n > MAX_SURFACE_VALUES:
                raise ValidityError(
                    f"the recording would keep {frames:.3g} surface frames of {self.grid.n} "
                    f"nodes, more than {MAX_SURFACE_VALUES:.3g} values: raise --rerun-every or "
                    "use --rerun off"
                )
        return [w for w in warnings if w]

    def run(
        self,
        progress: Callable[[float], None] | None = None,
        stream: Callable | None = None,
        force: bool = False,
    ) -> "PalpationResult":
        """:meth:`check` (``force`` as there) and run; see
        :meth:`tissuesim.session.Session.run` for ``progress`` and ``stream``."""
        from tissuesim.palpation import Palpation, palpate

        self.check(force)
        job = Palpation(
            self.scene,
            self.tissue.network(self.grid),
            self.history,
            frames_every=self.frames_every,
            at=self.at,
        )
        rec = palpate(job, progress, stream=stream)
        return PalpationResult(self, rec, rec.notes + self._strain_notes(rec))

    def _strain_notes(self, rec) -> list[str]:
        """The layer's local strain against the strain its tissue was measured to."""
        entry = self.tissue.entry
        v = entry.validity if entry else None
        if "max_strain" not in rec or v is None or not v.thickness_m:
            return []
        measured, reached = v.depth_m / v.thickness_m, float(rec["max_strain"].max())
        if reached <= measured * (1 + 1e-9):
            return []
        return [
            f"the layer's local strain reached {reached:.3g}, beyond the {measured:.3g} "
            f"{entry.name} was measured to: its law is extrapolated there"
        ]

    def describe_grid(self) -> str:
        """The grid in words, e.g. ``32 x 32 nodes, cell 0.625 mm, columns``."""
        g = self.grid
        coupling = {
            "membrane": f"membrane {g.lateral:g} N/m",
            "layer": f"layer {g.thickness * 1e3:g} mm, Poisson {g.poisson:g}",
        }
        return (
            f"{g.nx} x {g.ny} nodes, cell {g.cell * 1e3:g} mm, "
            f"{coupling.get(g.coupling, 'columns')}"
        )

    def metadata(self) -> dict:
        """What the rerun recording's metadata shows."""
        entry, ind = self.tissue.entry, self.indenter
        meta = {
            "tissue": self.tissue.name,
            "source": entry.source if entry else None,
            "params (specific, SI)": self.tissue.params.as_dict(),
            "protocol": self.history.description,
            "arm": self.arm,
            "indenter": f"{ind.kind} {ind.size * 1e3:g} mm",
            "grid": self.describe_grid(),
            "contact": self.contact,
        }
        if self.tissue.map is not None:
            meta["tissue map"] = self.tissue.describe()
        return meta


@dataclass(eq=False)
class PalpationResult:
    """A palpation's recording and what it reports.

    Attributes:
        job: the job.
        recording: every sample, named SI columns (``force_N``, ``depth_m``...).
        warnings: what the tissue met that the user should know (after the run).
    """

    job: PalpationJob
    recording: object
    warnings: list[str]

    def metadata(self) -> dict:
        """What the rerun recording's metadata shows (:meth:`PalpationJob.metadata`)."""
        return self.job.metadata()

    def summary(self, outputs: dict | None = None) -> dict:
        """Exactly what ``tissuesim palpate --json`` prints, JSON-ready (SI; ``outputs``:
        the ``csv``, ``plot`` and ``rerun`` it wrote, None or ``off`` by default).
        Strict JSON: write it with :func:`tissuesim.outputs.dumps_json`."""
        from tissuesim.outputs import json_ready

        job, rec, entry = self.job, self.recording, self.job.tissue.entry
        grid, ind = job.grid, job.indenter
        force = rec["force_N"]
        steps = rec.step_seconds
        layer, membrane = grid.coupling == "layer", grid.coupling == "membrane"
        where = {"csv": None, "rerun": "off", "plot": None, **(outputs or {})}
        return json_ready(
            {
                "tissue": job.tissue.name,
                "source": entry.source if entry else None,
                "specific_params": job.tissue.params.as_dict(),
                "tissue_map": job.tissue.describe(),
                "measured_range": entry.validity.as_dict() if entry and entry.validity else None,
                "outside_measured_range": range_violations(entry, job.protocol, job.depth),
                "arm": job.arm,
                "contact": job.contact,
                "indenter": {"kind": ind.kind, "size_m": ind.size},
                "grid": {
                    "nodes": [grid.nx, grid.ny],
                    "cell_m": grid.cell,
                    "patch_m": list(grid.size),
                    "coupling": grid.coupling,
                    "lateral_N_per_m": grid.lateral,
                    "edges": ("fixed" if grid.fixed_edges else "free") if membrane else None,
                    "thickness_m": grid.thickness,
                    "poisson": grid.poisson if layer else None,
                    "specimen_height_m": grid.specimen_height if layer else None,
                },
                "at_m": list(job.at),
                "warnings": self.warnings,
                "protocol": job.history.description,
                "samples": int(rec.t.size),
                "peak_force_N": float(force.max()),
                "peak_depth_m": float(rec["depth_m"].max()),
                "final_force_N": float(force[-1]),
                "final_contact_force_N": float(rec["contact_force_N"][-1]),
                "final_arm_force_N": float(rec["arm_force_N"][-1]),
                "columns": {c.name: f"{c.doc} [{c.unit}]" for c in rec.columns},
                "csv": where["csv"],
                "rerun": where["rerun"],
                "plot": where["plot"],
                "wall_time_s": rec.wall_time_s,
                "us_per_step": {
                    "median": 1e6 * float(np.median(steps)),
                    "p99": 1e6 * float(np.percentile(steps, 99)),
                },
                "real_time_factor": rec.real_time_factor,
            }
        )
