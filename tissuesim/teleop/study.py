"""The thesis's haptic matching study, simulated (thesis chapter 6; docs/thesis.md section 9).

The study: participants palpated a real sample through the PSM (direct force
feedback from its sensor) and virtual models rendered at the MTM from the
Table 6.1 / 6.3 parameter sets, with the force scaled up x10 (Phase I) or
x20 (Phase II) and the 4 mm indentation scaled up x20-x50, and chose the
virtual model that felt like the real sample. Phase I: 10 participants, two
ex-vivo samples (D chicken breast, E chicken liver) against models A-E, 95 %
of the 20 trials matched (one D taken for E). Phase II: 23 participants, the
chicken breast (15) against six silicone models and its own: 7 chose its own
model (30 %), 5 chose sample 8 and 9 sample 10 (60 % together).

Simulated: each sample in turn is the "real" one, palpated through the
direct architecture on the lumped slave (or the MuJoCo PSM), and every model
is palpated through the model-mediated architecture with a fixed local model
(the study's virtual models were not updated). The operator presses the
study's 4 mm at the participant's depth scale, holds and releases
(:class:`~tissuesim.teleop.operator.Intent`). Each palpation yields the cues
the hand feels (at the master):

- ``peak``: the largest force [N];
- ``held``: the mean force over the last 0.5 s of the hold [N] (after some
  relaxation);
- ``stiffness``: the force at the end of the press over the travel since the
  force first exceeded 5 % of it [N/m] (a secant).

The observer (:class:`Observer`): every cue of every palpation is perceived
with a multiplicative noise, ``log percept = log cue + W eps`` with ``eps``
standard normal and ``W`` the cue's Weber fraction, read as the increment at
d' = 1 (the one-interval convention of both sources; another criterion scales
the noise by a constant). Force cues: 7 % (X. D. Pang, H. Z. Tan and N. I.
Durlach, "Manual discrimination of force using active finger motion",
Perception & Psychophysics, 1991: a JND of about 7 % of the reference force,
2.5-10 N). Stiffness: 22 % (H. Z. Tan, N. I. Durlach, G. L. Beauregard and
M. A. Srinivasan, "Manual discrimination of compliance using active pinch
grasp: the roles of force and work cues", Perception & Psychophysics, 1995:
compliance resolution 22 % once work and terminal-force cues were dissociated
from it). The observer picks the model nearest to the real sample's percept
in JND units (the sum of squared log differences over Weber fractions).
Simulated participants draw their depth scale from :attr:`StudyConfig.depth_scales`.

Phase I's sample E (kappa0 = 8830.2 1/m as printed) is unusable (A5 in
docs/thesis.md: about 1e13 N at 4 mm): it is neither a real sample nor a
model here, so Phase I's simulated trials are the thesis's D trials (9 of
10 matched, one taken for E).
"""

import math
from dataclasses import dataclass, field, replace
from functools import cache

import numpy as np

from tissuesim import library
from tissuesim.errors import ParameterError, require_finite
from tissuesim.teleop.channel import ChannelSpec
from tissuesim.teleop.experiment import Setup
from tissuesim.teleop.loop import PHASES as OPERATOR_PHASES
from tissuesim.teleop.loop import Trace
from tissuesim.teleop.scaling import THESIS_FORCE_SCALES, Scaling

FORCE_WEBER = 0.07
"""Weber fraction of force (Pang, Tan and Durlach, Perception & Psychophysics, 1991)."""

STIFFNESS_WEBER = 0.22
"""Weber fraction of compliance (Tan, Durlach, Beauregard and Srinivasan, Perception &
Psychophysics, 1995)."""

CUES = ("peak", "held", "stiffness")
HELD_WINDOW = 0.5  # [s] end of the hold averaged for the ``held`` cue
ONSET = 0.05  # fraction of the end-of-press force that marks the contact for the secant


@dataclass(frozen=True)
class Observer:
    """Attributes:
    force_weber: Weber fraction of the force cues (``peak``, ``held``).
    stiffness_weber: Weber fraction of the ``stiffness`` cue.
    cues: the cues used (a subset of :data:`CUES`).
    """

    force_weber: float = FORCE_WEBER
    stiffness_weber: float = STIFFNESS_WEBER
    cues: tuple[str, ...] = CUES

    def __post_init__(self) -> None:
        if not self.cues or any(c not in CUES for c in self.cues):
            raise ParameterError("cues", f"must be a subset of {CUES}, got {self.cues}")
        for name in ("force_weber", "stiffness_weber"):
            require_finite(name, getattr(self, name))

    @property
    def weber(self) -> np.ndarray:
        return np.array(
            [self.stiffness_weber if c == "stiffness" else self.force_weber for c in self.cues]
        )

    def choose(self, real: np.ndarray, models: np.ndarray, rng: np.random.Generator) -> int:
        """The model (row of ``models``, cues in columns) this observer takes for the
        sample with cues ``real``: one noisy percept of each."""
        w = self.weber
        r = np.log(real) + w * rng.standard_normal(w.size)
        m = np.log(models) + w * rng.standard_normal(models.shape)
        return int(np.argmin((((m - r) / w) ** 2).sum(axis=1)))


@dataclass(frozen=True)
class Phase:
    """One phase of the study: sample labels and library entries, the force scale, the
    thesis's participants and its results (shares of the choices for ``reference``)."""

    name: str
    samples: dict[str, str]
    force_scale: float
    participants: int
    reference: str
    thesis: dict[str, float]
    source: str


PHASES = {
    "phase1": Phase(
        "phase1",
        {
            "A": "phase1-A-silicone-0oil",
            "B": "phase1-B-silicone-15oil",
            "C": "phase1-C-silicone-30oil",
            "D": "phase1-D-chicken-breast",
        },
        THESIS_FORCE_SCALES["phase1"],
        10,
        "D",
        {"D": 0.9, "E": 0.1},
        "thesis section 6.4.1: 20 trials, 95 % matched; one participant took D for E, so "
        "D was matched in 9 of 10 (E, unusable here, is left out)",
    ),
    "phase2": Phase(
        "phase2",
        {
            "2": "phase2-2",
            "3": "phase2-3",
            "5": "phase2-5",
            "8": "phase2-8",
            "10": "phase2-10",
            "12": "phase2-12",
            "15": "phase2-15-chicken-breast",
        },
        THESIS_FORCE_SCALES["phase2"],
        23,
        "15",
        {"15": 7 / 23, "8": 5 / 23, "10": 9 / 23},
        "thesis section 6.4.2: 7 of 23 chose the chicken breast's own model, 5 sample 8, "
        "9 sample 10 (2 others, not given in the project's copy)",
    ),
}


@dataclass(frozen=True)
class StudyConfig:
    """How the study is simulated.

    Attributes:
        depth_scales: the depth scales participants choose from (uniformly; thesis:
            typically 20-50).
        force_scale: None: the phase's (x10, x20).
        delay: one-way delay of the real sample's teleoperation [s] (the models are
            rendered locally, with none).
        hold: how long the operator holds the press [s].
        participants: simulated participants (their rates estimate the probabilities).
        observer: the perceptual model.
        seed: random stream of the observers.
        slave: ``lumped`` (fast) or ``scene`` (the MuJoCo PSM and tissue, 8 x 8).
        mismatch: the real sample's stiffness scale relative to its model - 1 (0: the
            real tissue is its model; the thesis's chapter 5 tested 20 % errors).
    """

    depth_scales: tuple[float, ...] = (20.0, 30.0, 40.0, 50.0)
    force_scale: float | None = None
    delay: float = 0.0
    hold: float = 2.0
    participants: int = 1000
    observer: Observer = field(default_factory=Observer)
    seed: int = 0
    slave: str = "lumped"
    mismatch: float = 0.0

    def __post_init__(self) -> None:
        if self.slave not in ("lumped", "scene"):
            raise ParameterError("slave", f"must be lumped or scene, got {self.slave!r}")
        if self.participants < 1 or not self.depth_scales:
            raise ParameterError("participants", "need at least one participant and depth scale")
        if not -0.9 <= self.mismatch <= 10.0:
            raise ParameterError("mismatch", f"must be in [-0.9, 10], got {self.mismatch}")


def cues(trace: Trace) -> dict[str, float]:
    """The cues of one palpation [N, N, N/m] (master units), from its trace."""
    s = trace.series
    force, travel, phase = s["master_force_N"], s["master_travel_m"], s["phase"]
    hold = np.flatnonzero(phase == OPERATOR_PHASES.index("hold"))
    if hold.size == 0:
        raise ParameterError("intent", "the palpation never reached its hold")
    breaks = np.flatnonzero(np.diff(hold) > 1)
    hold = hold[: breaks[0] + 1] if breaks.size else hold
    end = hold[0] - 1
    dt = trace.t[1] - trace.t[0]
    held = float(np.mean(force[hold[-max(1, int(round(HELD_WINDOW / dt))) :]]))
    f_end = float(force[end])
    onset = int(np.argmax(force[: end + 1] > ONSET * f_end)) if f_end > 0 else end
    span = travel[end] - travel[onset]
    stiffness = f_end / span if span > 0 else math.inf
    return {"peak": float(force.max()), "held": held, "stiffness": stiffness}


def palpate(
    entry: str, config: StudyConfig, depth_scale: float, force_scale: float, real: bool
) -> dict[str, float]:
    """The cues of palpating library ``entry``: through the PSM (``real``) or as a model.
    Palpations are deterministic, so they are computed once per distinct setting (a sweep
    re-uses the models' while only the real path changes)."""
    if real:
        key = (config.delay, config.mismatch, config.slave)
    else:
        key = (0.0, 0.0, "model")
    return dict(_palpate(entry, float(depth_scale), float(force_scale), config.hold, *key))


@cache
def _palpate(
    entry: str,
    depth_scale: float,
    force_scale: float,
    hold: float,
    delay: float,
    mismatch: float,
    path: str,
) -> tuple:
    params = library.get(entry).model_params()
    scaling = Scaling(depth_scale, force_scale)
    intent = replace(Setup(params, scaling=scaling).palpation, hold=hold)
    if path == "model":
        setup = Setup(params, "model", scaling, intent=intent, update=False)
        return tuple(cues(setup.run()[1]).items())
    tissue = params.scaled(1.0 + mismatch) if mismatch else params
    setup = Setup(tissue, "direct", scaling, ChannelSpec(delay), intent=intent)
    if path == "scene":
        from tissuesim.teleop.experiment import run_scene

        loop, _ = run_scene(setup, nodes=8)
        return tuple(cues(loop.trace).items())
    return tuple(cues(setup.run()[1]).items())


@dataclass(frozen=True, eq=False)
class PhaseResult:
    """A simulated phase.

    Attributes:
        phase: what was simulated.
        labels: sample labels, the order of rows and columns.
        confusion: counts ``[real, chosen]``, ``participants`` per row.
        cues: per depth scale, per sample, real and model cues (master units).
        config: the configuration.
    """

    phase: Phase
    labels: tuple[str, ...]
    confusion: np.ndarray
    cues: dict
    config: StudyConfig

    @property
    def shares(self) -> np.ndarray:
        """Row-normalised confusion: the share of choices per real sample."""
        return self.confusion / self.confusion.sum(axis=1, keepdims=True)

    @property
    def match_rate(self) -> float:
        """Share of trials of the phase's reference sample matched to its own model."""
        i = self.labels.index(self.phase.reference)
        return float(self.shares[i, i])

    def reference_shares(self) -> dict[str, float]:
        """How the reference sample's trials were shared among the models."""
        i = self.labels.index(self.phase.reference)
        return {label: float(v) for label, v in zip(self.labels, self.shares[i], strict=True)}

    def summary(self) -> dict:
        p = self.phase
        n = p.participants
        rate = self.match_rate
        return {
            "phase": p.name,
            "labels": list(self.labels),
            "samples": p.samples,
            "force_scale": self.config.force_scale or p.force_scale,
            "depth_scales": list(self.config.depth_scales),
            "delay_s": self.config.delay,
            "hold_s": self.config.hold,
            "mismatch": self.config.mismatch,
            "observer": {
                "cues": list(self.config.observer.cues),
                "force_weber": self.config.observer.force_weber,
                "stiffness_weber": self.config.observer.stiffness_weber,
            },
            "simulated_participants": self.config.participants,
            "confusion_counts": self.confusion.tolist(),
            "confusion_shares": self.shares.round(4).tolist(),
            "reference": p.reference,
            "reference_match_rate": rate,
            "reference_shares": self.reference_shares(),
            "thesis_reference_shares": p.thesis,
            "thesis_participants": n,
            "standard_error_at_thesis_n": math.sqrt(rate * (1 - rate) / n),
            "thesis_source": p.source,
            "cues_master_units": self.cues,
        }


def run_phase(name: str, config: StudyConfig = StudyConfig()) -> PhaseResult:
    """Simulate phase ``name`` (``phase1`` or ``phase2``)."""
    if name not in PHASES:
        raise ParameterError("phase", f"unknown phase {name!r} (known: {', '.join(PHASES)})")
    phase = PHASES[name]
    fs = config.force_scale or phase.force_scale
    labels = tuple(phase.samples)
    table: dict = {}
    for ds in config.depth_scales:
        real, model = {}, {}
        for label, entry in phase.samples.items():
            real[label] = palpate(entry, config, ds, fs, real=True)
            model[label] = palpate(entry, config, ds, fs, real=False)
        table[str(ds)] = {"real": real, "model": model}
    obs = config.observer
    rng = np.random.default_rng(config.seed)
    confusion = np.zeros((len(labels), len(labels)), dtype=int)
    scales = [str(ds) for ds in config.depth_scales]
    for _ in range(config.participants):
        t = table[scales[rng.integers(len(scales))]]
        models = np.array([[t["model"][m][c] for c in obs.cues] for m in labels])
        for i, label in enumerate(labels):
            real = np.array([t["real"][label][c] for c in obs.cues])
            confusion[i, obs.choose(real, models, rng)] += 1
    return PhaseResult(phase, labels, confusion, table, config)


def sweep(name: str, config: StudyConfig, field_name: str, values) -> list[dict]:
    """The reference sample's match rate and shares as ``field_name`` of ``config``
    (``force_scale``, ``depth_scales``, ``delay``, ``hold``, ``mismatch``) takes each of
    ``values``."""
    out = []
    for v in values:
        r = run_phase(name, replace(config, **{field_name: v}))
        out.append({field_name: v, "match_rate": r.match_rate, "shares": r.reference_shares()})
    return out
