"""One teleoperated palpation, configured: the tissue, the architecture, scaling, channel,
device and operator, run on the lumped slave or on the MuJoCo PSM.

The study's palpation (thesis sections 6.3.2, 6.4): the tool starts just
above the sample and presses 4 mm (scaled up at the master by the depth
scale), holds, releases. A sample of the study is one lumped element
(thesis section 6.3.2); on the MuJoCo tissue it becomes the grid's specific
parameters ``lumped / patch area`` under a flat punch larger than the patch,
which compresses the patch uniformly, so the grid's total force is the
lumped element's whatever area is assumed (the Table 6.1/6.3 entries have
none: A13 in docs/thesis.md).
"""

from dataclasses import dataclass, field, replace

from tissuesim.errors import ParameterError
from tissuesim.rheology import ModelParams
from tissuesim.teleop.architectures import make
from tissuesim.teleop.channel import ChannelSpec, channel_pair
from tissuesim.teleop.device import DeviceSpec
from tissuesim.teleop.limits import SlaveLimits
from tissuesim.teleop.loop import Teleoperation, Trace, run_lumped
from tissuesim.teleop.operator import Hand, Intent, Operator
from tissuesim.teleop.scaling import STUDY_DEPTH, Scaling

CLEARANCE = 5e-4
"""[m] the slave's contact point above the surface at the start."""

HAND_SPEED = 0.12
"""[m/s] advance of the operator's intent while pressing (a press of 4 mm x 30 in about a
second: our choice; the thesis does not report the participants' speeds)."""

PATCH = 0.02
"""[m] side of the MuJoCo tissue patch: the study's 20 mm samples (thesis section 6.4.2)."""


@dataclass(frozen=True)
class Setup:
    """A teleoperated palpation.

    Attributes:
        tissue: lumped parameters of the tissue at the slave (SI).
        architecture: ``direct``, ``model`` or ``passive``.
        scaling: depth and force scales.
        channel: master-to-slave channel; ``back``: slave-to-master (None: the same).
        device: the master device.
        intent: the operator's palpation (None: press the study's 4 mm, scaled).
        hand: the operator's hand.
        clearance: start height of the slave's contact point above the surface [m].
        model: the model-mediated architecture's local model (None: ``tissue``).
        renderer: how it is rendered, ``lumped`` or ``polytopic``.
        update: whether the slave updates the local model.
        seed: the channels' random streams.
        dt: the tick [s] (1 ms, the thesis's control period).
        duration: ticks to run [s] (None: until the operator is done).
        limits: where the slave's target may go, whatever the master asks (default: the
            workspace box; ``tissuesim teleop`` adds the tissue's measured depth and the
            device's felt-force limit).
    """

    tissue: ModelParams
    architecture: str = "direct"
    scaling: Scaling = field(default_factory=Scaling)
    channel: ChannelSpec = field(default_factory=ChannelSpec)
    back: ChannelSpec | None = None
    device: DeviceSpec = field(default_factory=DeviceSpec)
    intent: Intent | None = None
    hand: Hand = field(default_factory=Hand)
    clearance: float = CLEARANCE
    model: ModelParams | None = None
    renderer: str = "lumped"
    update: bool = True
    seed: int = 0
    dt: float = 1e-3
    duration: float | None = None
    limits: SlaveLimits = field(default_factory=SlaveLimits)

    def __post_init__(self) -> None:
        if not 0.0 <= self.clearance <= 0.01:
            raise ParameterError("clearance", f"must be 0..10 mm, got {self.clearance} m")

    def with_delay(self, delay: float) -> "Setup":
        """The same with a one-way delay [s] in both directions (jitter and loss kept)."""
        back = self.back or self.channel
        return replace(
            self, channel=replace(self.channel, delay=delay), back=replace(back, delay=delay)
        )

    @property
    def palpation(self) -> Intent:
        """The operator's intent: the given one, or the study's 4 mm press at the depth
        scale (travel ``(clearance + 4 mm) x depth_scale``), held 2 s."""
        if self.intent is not None:
            return self.intent
        travel = (self.clearance + STUDY_DEPTH) * self.scaling.depth_scale
        return Intent("depth", target=travel, speed=HAND_SPEED, hold=2.0)

    @property
    def steps(self) -> int:
        seconds = (
            self.duration
            if self.duration is not None
            else (self.palpation.duration_bound(self.device.travel))
        )
        return max(1, int(round(seconds / self.dt)))

    def loop(self, master=None, timing: bool = False) -> Teleoperation:
        """The configured loop; ``master``: an external master (default: the operator
        model following :attr:`palpation`)."""
        if master is None:
            master = Operator(self.palpation, self.device, self.dt, self.hand)
        arch_options = {}
        if self.architecture == "model":
            arch_options = {"renderer": self.renderer, "update": self.update}
        arch = make(self.architecture, self.model or self.tissue, **arch_options)
        forward, backward = channel_pair(
            self.channel, self.back or self.channel, self.dt, self.seed
        )
        start = (-self.clearance, 0.0, 0.0)
        return Teleoperation(
            arch,
            master,
            self.device,
            self.scaling,
            forward,
            backward,
            self.dt,
            self.steps,
            start=start,
            timing=timing,
            limits=self.limits,
        )

    def run(self) -> tuple[Teleoperation, Trace]:
        """Run on the lumped slave (the PSM's shaft axis on one element)."""
        loop = self.loop()
        return loop, run_lumped(loop, self.tissue, stop_when_done=self.duration is None)


def scene_spec(setup: Setup, nodes: int = 16, lateral: float = 0.0):
    """The MuJoCo scene of ``setup``: the PSM with a 30 mm flat punch over a 20 x 20 mm patch
    of ``nodes`` x ``nodes``; and the grid's specific parameters (``tissue / patch area``).
    ``lateral``: surface tension of the membrane [N/m] (0: off)."""
    from tissuesim.indenters import Indenter
    from tissuesim.scene import SceneSpec
    from tissuesim.tissue import GridSpec

    grid = GridSpec(nodes, nodes, PATCH / nodes, lateral=lateral)
    spec = SceneSpec(
        arm="psm", indenter=Indenter("flat", 0.03), grid=grid, clearance=setup.clearance
    )
    return spec, setup.tissue.scaled(1.0 / (PATCH * PATCH))


def run_scene(
    setup: Setup,
    nodes: int = 16,
    master=None,
    timing: bool = False,
    stream=None,
    progress=None,
    frames_every: int = 0,
):
    """Run on the MuJoCo PSM and distributed tissue; returns ``(loop, recording)`` (the
    recording holds the session's read-outs and the loop's trace columns; the node depths
    every ``frames_every`` samples, 0: none)."""
    from tissuesim.drivers.teleop import TeleopDriver
    from tissuesim.session import Session

    spec, specific = scene_spec(setup, nodes)
    session = Session(spec, specific)
    if abs(session.timestep - setup.dt) > 1e-12:
        raise ParameterError("dt", f"the scene steps {session.timestep} s, the loop {setup.dt} s")
    loop = setup.loop(master, timing=timing)
    rec = session.run(
        TeleopDriver(loop), frames_every=frames_every, stream=stream, progress=progress
    )
    return loop, rec
