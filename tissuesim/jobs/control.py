"""``tissuesim control`` as an object: the thesis's chapter 5 force controller designed for
a library tissue, run through its robustness cases and, with ``scene``, on the MuJoCo
tissue; its report is what ``--json`` prints.
"""

from dataclasses import dataclass, field

import numpy as np

from tissuesim import library
from tissuesim.control import closed_loop
from tissuesim.errors import OptionError, ParameterError
from tissuesim.library import Entry

DELAY_SEARCH_MS = 200
"""[ms] largest delay of the reference states the delay-margin search tries."""

SCENE_TISSUE = "beef-liver-nonlinear-specific"
"""The tissue of the scene runs (Table 4.6 on a 20 x 20 mm patch, 8 x 8 nodes), whatever
the designed-for tissue: the scene checks the controller on the thesis's set."""


@dataclass(frozen=True)
class ForceControlJob:
    """Design the TP/LMI controller for a tissue and run it (SI).

    Attributes:
        tissue: a nonlinear-wiechert library entry or its name (lumped: the plant).
        case: one of :data:`tissuesim.control.closed_loop.CASES`, or ``all``.
        design: ``lq`` (LQ-optimal gains) or ``stability``.
        scene: also drive the MuJoCo scene (the PSM and a kinematic indenter).
    """

    tissue: Entry | str = "beef-liver-nonlinear"
    case: str = "all"
    design: str = "lq"
    scene: bool = False
    entry: Entry = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        name = self.tissue if isinstance(self.tissue, str) else self.tissue.name
        entry = library.get(name)
        object.__setattr__(self, "entry", entry)
        if self.plant.name != "nonlinear-wiechert":
            raise ParameterError(
                "tissue",
                f"{entry.name!r} is a {self.plant.name} set; control needs a "
                "nonlinear-wiechert one",
            )
        if self.case != "all" and self.case not in closed_loop.CASES:
            raise OptionError(
                f"unknown case {self.case!r} (known: all, {', '.join(closed_loop.CASES)})"
            )
        if self.design not in ("lq", "stability"):
            raise OptionError(f"unknown design {self.design!r} (known: lq, stability)")

    @property
    def plant(self):
        """The lumped parameters the controller is designed for."""
        return self.entry.model_params()

    def check(self, force: bool = False) -> list[str]:
        """Nothing to refuse beyond construction (the design has no measured range)."""
        return []

    def metadata(self, gains: list | None = None, domain: list | None = None) -> dict:
        """What the rerun recording's metadata shows."""
        return {"tissue": self.entry.name, "gains": gains, "c0 domain": domain}

    def run(self) -> "ForceControlResult":
        """Design, run every case (and the scene), search the delay margin."""
        from tissuesim.control import pdc, qlpv, tp

        plant, entry = self.plant, self.entry
        published = entry.extra.get("control_c0_domain_N_per_m")  # thesis Table 5.1, if any
        depth = entry.validity.depth_m if entry.validity else qlpv.DEFAULT_DOMAIN_DEPTH
        domain = tuple(published) if published else qlpv.c0_domain(plant, depth)
        model = tp.transform(qlpv.force_error_system, [domain])
        vertices = [(S[:, :1], S[:, 1:]) for S in model.vertices()]
        gains = pdc.design(vertices, lq=self.design == "lq")
        radii = [
            pdc.spectral_radius(
                *_split(qlpv.force_error_system([c])), gains.gain(model.vertex_weights([c]))
            )
            for c in np.linspace(*domain, 2001)
        ]
        cases = closed_loop.CASES if self.case == "all" else (self.case,)
        runs = [closed_loop.simulate(plant, model, gains, c) for c in cases]
        scene_runs = _scene_runs(model, gains) if self.scene else []
        margin = closed_loop.delay_margin(plant, model, gains, DELAY_SEARCH_MS)
        report = {
            "tissue": entry.name,
            "c0_domain_N_per_m": list(domain),
            "tp_exactness": tp.exactness(model, qlpv.force_error_system),
            "vertices": [v.tolist() for v in model.vertices()],
            "gains": gains.gains.ravel().tolist(),
            "design": self.design,
            "lq_bound": gains.gamma,
            "lmi_solve_time_s": gains.solve_time_s,
            "max_closed_loop_spectral_radius_on_grid": float(max(radii)),
            "cases": {r.case: r.metrics for r in runs},
            "delay_margin_ms": _margin(margin),
            "scene": {r.case: r.metrics for r in scene_runs},
        }
        return ForceControlResult(self, runs, scene_runs, margin, report)


@dataclass(eq=False)
class ForceControlResult:
    """The controller's runs and report.

    Attributes:
        job: the job; runs / scene_runs: the lumped and the MuJoCo closed loops;
        margin: the delay margin [ms] (None: stable up to :data:`DELAY_SEARCH_MS`).
    """

    job: ForceControlJob
    runs: list
    scene_runs: list
    margin: int | None
    report: dict

    def summary(self) -> dict:
        """Exactly what ``tissuesim control --json`` prints, JSON-ready (SI)."""
        from tissuesim.outputs import json_ready

        return json_ready(self.report)

    def metadata(self) -> dict:
        """What the rerun recording's metadata shows."""
        return self.job.metadata(self.report["gains"], self.report["c0_domain_N_per_m"])


def _margin(margin: int | None) -> dict:
    """The delay margin [ms] as explicit bounds (never null; see the command's help)."""
    if margin is None:
        return {"lower_bound": DELAY_SEARCH_MS, "searched_up_to": DELAY_SEARCH_MS}
    return {"lower_bound": margin, "upper_bound": margin + 1, "searched_up_to": DELAY_SEARCH_MS}


def _scene_runs(model, gains) -> list:
    """The controller on the MuJoCo tissue (:data:`SCENE_TISSUE`)."""
    from tissuesim.arm import MOCAP
    from tissuesim.control.in_scene import control_in_scene
    from tissuesim.indenters import Indenter
    from tissuesim.scene import SceneSpec
    from tissuesim.tissue import PATCH_SIDE, GridSpec

    specific = library.get(SCENE_TISSUE).specific_params()
    grid = GridSpec(8, 8, PATCH_SIDE / 8)
    return [
        control_in_scene(
            SceneSpec(arm=arm, indenter=Indenter("flat", 0.03), grid=grid), specific, model, gains
        )
        for arm in ("psm", MOCAP)
    ]


def _split(S):
    return S[:, :1], S[:, 1:]
