"""``tissuesim teleop`` as objects: a teleoperated palpation of a library tissue (thesis
chapter 6), and the simulated Phase I / II matching study (``--study``).

:class:`TeleopJob` is built from a library entry and the run's options (SI), refuses what
cannot run when built, :meth:`~TeleopJob.check` refuses a depth target beyond the tissue
(or beyond its measured depth, unless forced), and :meth:`~TeleopJob.run` runs the master,
the channel, the architecture and the slave; the result judges the run and says what the
slave's guard cut::

    job = TeleopJob("phase2-15-chicken-breast", architecture="passive", delay=0.02,
                    slave="lumped", hold=0.5)
    warnings = job.check()          # refusals raise, warnings are returned
    result = job.run()
    result.summary()["outcome"]     # "stable"

The teleoperation modules (:mod:`tissuesim.teleop`) are imported on first use: the
command line's start does not pay for them.
"""

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

from tissuesim import library
from tissuesim.errors import OptionError, ParameterError, ValidityError
from tissuesim.library import Entry

DEFAULT_TISSUE = "phase2-15-chicken-breast"
"""Table 6.3's sample 15, the Phase II real sample."""

DEFAULT_TARGETS = {"depth": 4e-3, "force": 5.0}
"""The operator's default target: a depth at the slave [m] (the study's 4 mm) or a felt
force at the master [N]."""

UDP_DURATION = 30.0
"""[s] length of a run with an external master, unless given."""

MAX_DURATION = 600.0
"""[s] longest run (a real-time UDP session of 10 min)."""

MAX_PARTICIPANTS = 100_000
"""Most simulated participants of a study."""

OPERATORS = ("model", "udp")
SLAVES = ("psm", "lumped")
RENDERERS = ("lumped", "polytopic")
STUDIES = ("phase1", "phase2", "both")


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def check_scale(name: str, value: float) -> None:
    """Refuse a depth or force scale (``depth_scale``, ``force_scale``) outside 0.01..1000."""
    if not (math.isfinite(value) and 0.01 <= value <= 1000.0):
        raise ParameterError(name, f"{_flag(name)} must be between 0.01 and 1000, got {value:g}")


def check_delay(name: str, value: float) -> None:
    """Refuse a channel's delay or jitter [s] below 0 or beyond
    :data:`~tissuesim.teleop.channel.MAX_DELAY`."""
    from tissuesim.teleop.channel import MAX_DELAY

    _check_sign(name, value, "s")
    if value > MAX_DELAY:
        raise ParameterError(name, f"--{name} must be at most {MAX_DELAY:g} s, got {value:g} s")


def _check_sign(name: str, value: float, unit: str, strict: bool = False) -> None:
    if not (value > 0 if strict else value >= 0):
        raise ParameterError(
            name, f"{_flag(name)} must be {'>' if strict else '>='} 0, got {value:g} {unit}"
        )


@dataclass(frozen=True)
class TeleopJob:
    """One teleoperated palpation, as ``tissuesim teleop`` runs it (SI).

    Attributes:
        tissue: a library entry or its name (a name: usable entries only; for one marked
            unusable give ``library.get(name, force=True)``). Its lumped parameters are
            the slave's tissue.
        architecture: ``direct``, ``model`` or ``passive``
            (:data:`tissuesim.teleop.architectures.ARCHITECTURES`).
        delay: one-way delay of each direction [s], 0..2; jitter: extra delay per packet,
            uniform 0..jitter [s]; loss: share of packets lost, 0..0.99.
        force_scale: master force per slave force; depth_scale: master travel per slave
            travel (each 0.01..1000).
        operator: ``model`` (the hand model) or ``udp`` (an external master over the
            bridge).
        intent: the hand model's ``depth`` (at the slave) or ``force`` (felt) target;
            target: that depth [m] or force [N] (None: :data:`DEFAULT_TARGETS`); hold:
            held [s]; cycles: press-hold-release cycles; speed: the hand's speed while
            pressing [m/s] (None: :data:`tissuesim.teleop.experiment.HAND_SPEED`).
        mode: the device, ``shaft`` (1-DoF) or ``cartesian`` (3-DoF).
        slave: ``psm`` (the MuJoCo PSM on the tissue grid) or ``lumped`` (its shaft axis
            on one element).
        nodes: tissue nodes per side, 2..128 (``psm`` only).
        renderer: the model-mediated architecture's ``lumped`` or ``polytopic`` model.
        duration: length of the run [s] (None: the operator's palpation; ``udp``:
            :data:`UDP_DURATION`), at most :data:`MAX_DURATION`.
        seed: the channels' random stream.
        bind, port, watchdog, wire: the bridge's address, port (0: any free one), the
            silence [s] after which the arm holds, and its wire format (``binary`` or
            ``dvrk-json``); ``udp`` only.
        frames_every: keep the node depths every this many samples (0: never; ``psm``).
    """

    tissue: Entry | str = DEFAULT_TISSUE
    architecture: str = "direct"
    delay: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    force_scale: float = 10.0
    depth_scale: float = 30.0
    operator: str = "model"
    intent: str = "depth"
    target: float | None = None
    hold: float = 2.0
    cycles: int = 1
    speed: float | None = None
    mode: str = "shaft"
    slave: str = "psm"
    nodes: int = 16
    renderer: str = "lumped"
    duration: float | None = None
    seed: int = 0
    bind: str = "127.0.0.1"
    port: int = 0
    watchdog: float = 0.05
    wire: str = "binary"
    frames_every: int = 0
    entry: Entry = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        from tissuesim.teleop.architectures import ARCHITECTURES

        entry = self.tissue if isinstance(self.tissue, Entry) else library.get(self.tissue)
        object.__setattr__(self, "entry", entry)
        for name, value, known in (
            ("architecture", self.architecture, tuple(ARCHITECTURES)),
            ("operator", self.operator, OPERATORS),
            ("intent", self.intent, tuple(DEFAULT_TARGETS)),
            ("slave", self.slave, SLAVES),
            ("renderer", self.renderer, RENDERERS),
        ):
            if value not in known:
                raise OptionError(f"unknown {name} {value!r} (known: {', '.join(known)})")
        check_scale("depth_scale", self.depth_scale)
        check_scale("force_scale", self.force_scale)
        if not (math.isfinite(self.loss) and 0.0 <= self.loss <= 0.99):
            raise ParameterError("loss", f"--loss must be 0..0.99, got {self.loss}")
        check_delay("delay", self.delay)
        check_delay("jitter", self.jitter)
        if self.operator == "model":
            _check_sign("hold", self.hold, "s")
            _check_sign("speed", self.hand_speed, "m/s", strict=True)
            _check_sign("target", self.target_value, "m" if self.intent == "depth" else "N", True)
        if self.duration is not None:
            _check_sign("duration", self.duration, "s", strict=True)
        if self.run_duration is not None and self.run_duration > MAX_DURATION:
            raise ValidityError(
                f"--duration must be at most {MAX_DURATION:g} s, got {self.run_duration:g} s"
            )
        setup = self._setup  # the device, the intent and the channel checked now
        if setup.architecture == "model" and setup.renderer == "polytopic":
            from tissuesim.teleop.polytopic import PolytopicModel

            PolytopicModel(setup.tissue)  # refuses a set that is not nonlinear-wiechert
        if self.seconds > MAX_DURATION + 1.0:
            raise ValidityError(
                f"the palpation would last {self.seconds:.4g} s, more than "
                f"{MAX_DURATION:g} s (fewer --cycles, shorter --hold)"
            )
        if self.slave == "psm" and not 2 <= self.nodes <= 128:
            raise ParameterError("grid", f"must be 2..128 nodes a side, got {self.nodes}")
        if self.operator == "udp":
            from tissuesim.teleop.streamer import wire_format

            _check_sign("watchdog", self.watchdog, "s", strict=True)
            self.bridge_limits  # noqa: B018  (the port and the watchdog checked now)
            wire_format(self.wire, master=True)
        if self.frames_every < 0:
            raise ParameterError("frames_every", f"must be >= 0, got {self.frames_every}")

    @property
    def hand_speed(self) -> float:
        """[m/s] the hand's speed while pressing."""
        from tissuesim.teleop.experiment import HAND_SPEED

        return HAND_SPEED if self.speed is None else self.speed

    @property
    def target_value(self) -> float:
        """The operator's target: a depth at the slave [m] or a felt force [N]."""
        return DEFAULT_TARGETS[self.intent] if self.target is None else self.target

    @property
    def run_duration(self) -> float | None:
        """[s] the run's given length (None: the operator's palpation)."""
        return UDP_DURATION if self.duration is None and self.operator == "udp" else self.duration

    @cached_property
    def _setup(self):
        from tissuesim.teleop.channel import ChannelSpec
        from tissuesim.teleop.device import DeviceSpec
        from tissuesim.teleop.experiment import CLEARANCE, Setup
        from tissuesim.teleop.operator import Intent
        from tissuesim.teleop.scaling import Scaling

        scaling = Scaling(self.depth_scale, self.force_scale)
        intent = None
        if self.operator == "model":
            target = self.target_value
            if self.intent == "depth":  # the hand's travel to that depth from the start
                target = (CLEARANCE + target) * scaling.depth_scale
            speed = self.hand_speed
            intent = Intent(
                self.intent, target, speed, self.hold, release_speed=2 * speed, cycles=self.cycles
            )
        return Setup(
            self.entry.model_params(),
            self.architecture,
            scaling,
            ChannelSpec(self.delay, self.jitter, self.loss),
            device=DeviceSpec(mode=self.mode),
            intent=intent,
            renderer=self.renderer,
            seed=self.seed,
            duration=self.run_duration,
        )

    @property
    def seconds(self) -> float:
        """[s] how long the run lasts at most (its ticks times the tick)."""
        return self._setup.steps * self._setup.dt

    @property
    def dt(self) -> float:
        """[s] the loop's tick (the scene's physics step)."""
        return self._setup.dt

    def slave_limits(self, force: bool = False):
        """Where the slave may go whatever the master asks
        (:class:`~tissuesim.teleop.limits.SlaveLimits`): the workspace box, never through
        the tissue, not beyond its measured depth and not harder than the device can render
        (both lifted by ``force``)."""
        from tissuesim.teleop.limits import SlaveLimits, depth_limit

        depth = depth_limit(self.entry.validity, force)
        most = math.inf
        if not force:  # beyond the device's saturation the operator feels nothing more
            s = self._setup
            most = s.device.force_limit / s.scaling.force_scale
        return SlaveLimits(depth=depth, force=most)

    def setup(self, force: bool = False):
        """The :class:`~tissuesim.teleop.experiment.Setup` that runs (``force`` as in
        :meth:`check`, for its slave limits)."""
        return replace(self._setup, limits=self.slave_limits(force))

    @cached_property
    def bridge_limits(self):
        """What the bridge lets the external master do
        (:class:`~tissuesim.teleop.bridge.BridgeLimits`)."""
        from tissuesim.teleop.bridge import BridgeLimits

        return BridgeLimits(host=self.bind, port=self.port, watchdog=self.watchdog)

    def open_bridge(self):
        """The bridge, bound (``udp`` only); close it after the run. Raises
        :class:`~tissuesim.errors.ParameterError` when the address cannot be bound."""
        from tissuesim.teleop import bridge  # looked up now: a caller may replace Bridge
        from tissuesim.teleop.streamer import wire_format

        if self.operator != "udp":
            raise OptionError("a bridge is for --operator udp")
        return bridge.Bridge(self.bridge_limits, wire=wire_format(self.wire, master=True))

    def check(self, force: bool = False) -> list[str]:
        """Refuse a depth target at or beyond the tissue's thickness, or beyond the depth
        it was measured to unless ``force`` (:class:`~tissuesim.errors.ValidityError`);
        return the warning of a forced run."""
        if self.operator != "model" or self.intent != "depth":
            return []
        depth, v = self.target_value, self.entry.validity
        if v is not None and v.thickness_m is not None and depth >= v.thickness_m:
            raise ValidityError(
                f"--target {depth * 1e3:.4g} mm is at or beyond the tissue's "
                f"{v.thickness_m * 1e3:.4g} mm thickness"
            )
        if v is None or depth <= v.depth_m * (1 + 1e-9):
            return []
        what = f"depth {depth * 1e3:.4g} mm is beyond the {v.depth_m * 1e3:.4g} mm measured"
        if not force:
            raise ValidityError(
                f"{what} for tissue {self.entry.name!r}; use --force to run it anyway"
            )
        return [f"tissuesim teleop: warning: {what}, run anyway (--force)"]

    def metadata(self) -> dict:
        """What the rerun recording's metadata shows."""
        return {
            "tissue": self.entry.name,
            "source": self.entry.source,
            "architecture": self.architecture,
            "scaling": f"depth x{self.depth_scale:g}, force x{self.force_scale:g}",
            "channel": f"delay {self.delay * 1e3:g} ms, jitter {self.jitter * 1e3:g} ms, "
            f"loss {self.loss:g}",
            "slave": self.slave,
            "operator": self.operator,
        }

    def run(self, progress=None, stream=None, force: bool = False, bridge=None) -> "TeleopResult":
        """:meth:`check` (``force`` as there) and run. ``progress`` and ``stream`` as
        :meth:`tissuesim.session.Session.run` (the ``psm`` slave); ``bridge``: an open
        bridge for ``udp`` (None: one is opened by :meth:`open_bridge`, closed after)."""
        self.check(force)
        setup = self.setup(force)
        own = bridge is None and self.operator == "udp"
        if bridge is not None and self.operator != "udp":
            raise OptionError("a bridge is for --operator udp")
        if own:
            bridge = self.open_bridge()
        try:
            master = None
            if bridge is not None:
                from tissuesim.teleop.udp_master import UDPMaster

                master = UDPMaster(bridge, setup.device, setup.dt)
            if self.slave == "psm":
                from tissuesim.teleop.experiment import run_scene

                loop, rec = run_scene(
                    setup,
                    self.nodes,
                    master=master,
                    stream=stream,
                    progress=progress,
                    frames_every=self.frames_every,
                )
            else:
                from tissuesim.teleop.loop import run_lumped

                loop = setup.loop(master)
                rec = run_lumped(loop, setup.tissue, stop_when_done=setup.duration is None)
        finally:
            if own:
                bridge.close()
        return TeleopResult(self, setup, loop, rec, force, bridge, master)


@dataclass(eq=False)
class TeleopResult:
    """A teleoperated palpation's record and what it reports.

    Attributes:
        job: the job; setup: what ran (its slave limits as ``force`` made them).
        loop: the finished :class:`~tissuesim.teleop.loop.Teleoperation`.
        recording: the session's recording (``psm``: read-outs and the loop's columns)
            or the loop's :class:`~tissuesim.teleop.loop.Trace` (``lumped``).
        force: whether the run was forced.
        bridge, master: the UDP bridge and the external master (``udp``; else None).
    """

    job: TeleopJob
    setup: object
    loop: object
    recording: object
    force: bool = False
    bridge: object = None
    master: object = None

    @cached_property
    def assessment(self):
        """Stable, passive, transparent (:class:`~tissuesim.teleop.stability.Assessment`)."""
        from tissuesim.teleop.stability import assess

        return assess(self.loop)

    @property
    def no_client(self) -> bool:
        """An external master was awaited and none was ever accepted."""
        return self.bridge is not None and not self.bridge.connected

    @property
    def outcome(self) -> str:
        """One phrase for what happened: no client, not judged, stable or UNSTABLE."""
        if self.no_client:
            return "no client connected"
        stable = self.assessment.stable
        if stable is None:
            return "not judged (no hold in contact)"
        return "stable" if stable else "UNSTABLE"

    @cached_property
    def warnings(self) -> list[str]:
        """What the slave's guard and the device cut during the run, one line each."""
        lim, loop, dev = self.setup.limits, self.loop, self.setup.device
        v = self.job.entry.validity
        measured = v is not None and not self.force and lim.depth == v.depth_m
        counts = loop.guard.counts
        out = []
        slowed = counts["speed_limited"]
        speed = f"{lim.speed * 1e3:.4g} mm/s"
        if n := counts["depth_limited"]:
            what = "measured depth" if measured else "workspace depth"
            asked = loop.guard.deepest_asked * 1e3
            also = f"; slowed (at most {speed}, less near the limit) in {slowed}" if slowed else ""
            out.append(
                f"the slave's target was cut to the {lim.depth * 1e3:.4g} mm {what} in {n} "
                f"ticks (the master asked for up to {asked:.4g} mm{also})"
            )
        elif slowed:
            out.append(f"the slave's target was slowed to at most {speed} deeper in {slowed} ticks")
        if n := counts["force_limited"]:
            scale = self.setup.scaling.force_scale
            out.append(
                f"the slave was kept from pressing deeper at {lim.force:.4g} N (the force the "
                f"device saturates at, {dev.force_limit:g} N / x{scale:g}) in {n} ticks"
            )
        if n := counts["workspace_limited"]:
            out.append(f"the slave's target was kept inside the workspace box in {n} ticks")
        if n := loop.device.saturated:
            out.append(
                f"the master's force was saturated at {dev.force_limit:g} N in {n} ticks "
                "(the operator felt no more)"
            )
        return out

    def table(self) -> dict:
        """The CSV's columns by name, ``time_s`` first."""
        return self.recording.table()

    def metadata(self) -> dict:
        """What the rerun recording's metadata shows (:meth:`TeleopJob.metadata`)."""
        return self.job.metadata()

    def summary(self, outputs: dict | None = None) -> dict:
        """Exactly what ``tissuesim teleop --json`` prints, JSON-ready (SI; ``outputs``: the
        ``csv``, ``plot`` and ``rerun`` it wrote, None or ``off`` by default)."""
        from tissuesim.outputs import json_ready
        from tissuesim.teleop.loop import TRACE

        job, setup, loop = self.job, self.setup, self.loop
        where = {"csv": None, "rerun": "off", "plot": None, **(outputs or {})}
        summary = {
            "tissue": job.entry.name,
            "source": job.entry.source,
            "outcome": self.outcome,
            "architecture": setup.architecture,
            "renderer": setup.renderer if setup.architecture == "model" else None,
            "slave": job.slave,
            "grid_nodes": job.nodes if job.slave == "psm" else None,
            "operator": job.operator,
            "device_mode": setup.device.mode,
            "force_scale": setup.scaling.force_scale,
            "depth_scale": setup.scaling.depth_scale,
            "channel": {
                "delay_s": setup.channel.delay,
                "jitter_s": setup.channel.jitter,
                "loss": setup.channel.loss,
                "forward": _counts(loop.forward),
                "backward": _counts(loop.backward),
            },
            "samples": int(loop.trace.t.size),
            "assessment": self.assessment.as_dict(),
            "limits": {**setup.limits.as_dict(), "counts": dict(loop.guard.counts)},
            "device_saturated_ticks": loop.device.saturated,
            "warnings": self.warnings,
            "columns": {c.name: f"{c.doc} [{c.unit}]" for c in TRACE},
            "csv": where["csv"],
            "plot": where["plot"],
            "rerun": where["rerun"],
        }
        if self.bridge is not None:
            b = self.bridge
            summary["bridge"] = {
                "address": list(b.address),
                "format": b.wire.name,
                "connected": b.connected,
                "counts": dict(b.counts),
                "rejected": b.rejected,
                "watchdog_halts_s": self.master.halts,
            }
        return json_ready(summary)


def _counts(channel) -> dict:
    return {
        "sent": channel.sent,
        "lost": channel.lost,
        "delivered": channel.delivered,
        "stale": channel.stale,
    }


@dataclass(frozen=True)
class TeleopStudyJob:
    """The thesis's haptic matching study, simulated (``tissuesim teleop --study``; see
    :mod:`tissuesim.teleop.study`).

    Attributes:
        study: ``phase1``, ``phase2`` or ``both``.
        depth_scale: every participant's depth scale (None: each draws one of 20, 30, 40,
            50); force_scale: None: the phase's (x10, x20).
        delay: one-way delay of the real sample's teleoperation [s]; hold: held [s] (> 0).
        participants: simulated participants, 1..:data:`MAX_PARTICIPANTS`.
        seed: the observers' random stream.
        slave: ``lumped`` or ``psm`` (the MuJoCo PSM and tissue, 8 x 8).
    """

    study: str = "both"
    depth_scale: float | None = None
    force_scale: float | None = None
    delay: float = 0.0
    hold: float = 2.0
    participants: int = 1000
    seed: int = 0
    slave: str = "lumped"

    def __post_init__(self) -> None:
        if self.study not in STUDIES:
            raise OptionError(f"unknown study {self.study!r} (known: {', '.join(STUDIES)})")
        if not 1 <= self.participants <= MAX_PARTICIPANTS:
            raise ParameterError(
                "participants", f"must be 1..{MAX_PARTICIPANTS}, got {self.participants}"
            )
        for name in ("depth_scale", "force_scale"):
            if getattr(self, name) is not None:
                check_scale(name, getattr(self, name))
        check_delay("delay", self.delay)
        _check_sign("hold", self.hold, "s", strict=True)
        if self.slave not in SLAVES:
            raise OptionError(f"unknown slave {self.slave!r} (known: {', '.join(SLAVES)})")

    @cached_property
    def config(self):
        """The :class:`~tissuesim.teleop.study.StudyConfig` simulated."""
        from tissuesim.teleop.study import StudyConfig

        scales = (20.0, 30.0, 40.0, 50.0) if self.depth_scale is None else (self.depth_scale,)
        return StudyConfig(
            depth_scales=scales,
            force_scale=self.force_scale,
            delay=self.delay,
            hold=self.hold,
            participants=self.participants,
            seed=self.seed,
            slave="scene" if self.slave == "psm" else "lumped",
        )

    @property
    def phases(self) -> tuple[str, ...]:
        return ("phase1", "phase2") if self.study == "both" else (self.study,)

    def check(self, force: bool = False) -> list[str]:
        """Nothing to refuse beyond construction (the study's samples are its own)."""
        return []

    def run(self) -> "TeleopStudyResult":
        from tissuesim.teleop.study import run_phase

        return TeleopStudyResult(self, [run_phase(name, self.config) for name in self.phases])


@dataclass(eq=False)
class TeleopStudyResult:
    """The simulated phases (:class:`~tissuesim.teleop.study.PhaseResult`, in order)."""

    job: TeleopStudyJob
    phases: list

    def summary(self) -> list:
        """Exactly what ``tissuesim teleop --study ... --json`` prints, JSON-ready."""
        from tissuesim.outputs import json_ready

        return json_ready([r.summary() for r in self.phases])
