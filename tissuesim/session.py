"""One simulation session: open a scene, attach its tissue, tare, step a driver, read sensors.

Every MuJoCo run of tissuesim (palpation, force control in the scene, scans,
teleoperation) is a :class:`Session` stepped by a :class:`~tissuesim.drivers.Driver`
and read by :class:`~tissuesim.sensors.Sensor` objects. The loop does little
Python work per step: the driver's command, ``mj_step``, the error check, the
tared tool force, and the sensors writing into a preallocated row.

Sample ``k`` holds what MuJoCo evaluated in step ``k`` (kinematics, tissue,
sensors at one configuration), time-stamped with the driver's ``t[k]``.
"""

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from tissuesim import scene as scenes
from tissuesim.errors import SimulationError
from tissuesim.sensors import (
    ArmForce,
    CentreBranches,
    Column,
    ContactDepth,
    ContactForce,
    DeepestNode,
    Joints,
    LayerStrain,
    Sensor,
    TipPosition,
    TissueReaction,
)

TIME_COLUMN = Column("time_s", "s", "", "time since the surface was reached")


@dataclass(eq=False)
class Recording:
    """What a session recorded (samples with ``t >= 0``).

    Attributes:
        t: sample times [s], ``(T,)``.
        values: ``(T, C)``, one column per :class:`Column` of ``columns``.
        columns: what each column is (name with its SI unit, rerun path).
        frames_t, frames: node depths [m] ``(S, n)`` at times [s] (every few samples).
        wall_time_s, steps: cost of the run; step_seconds: wall time of every step [s].
        timestep: the physics step [s].
        scene: the composed scene (arm kinematics, placement, grid) for viewers.
        model: the compiled MuJoCo model the run stepped (viewers pose the arm and the
            indenter with it; None: they compile the scene's).
        notes: what the tissue met that the user should know (warnings).
    """

    t: np.ndarray
    values: np.ndarray
    columns: tuple[Column, ...]
    frames_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    frames: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    wall_time_s: float = 0.0
    steps: int = 0
    step_seconds: np.ndarray = field(default_factory=lambda: np.zeros(0))
    timestep: float = 0.0
    scene: object = None
    notes: list[str] = field(default_factory=list)
    model: object = None

    def __post_init__(self) -> None:
        self._index = {c.name: i for i, c in enumerate(self.columns)}

    def __getitem__(self, name: str) -> np.ndarray:
        """The column ``name`` (e.g. ``force_N``), a view."""
        return self.values[:, self._index[name]]

    def __contains__(self, name: str) -> bool:
        return name in self._index

    @property
    def real_time_factor(self) -> float:
        """Simulated time over wall time (above 1: faster than real time)."""
        return self.steps * self.timestep / self.wall_time_s if self.wall_time_s else math.inf

    def table(self) -> dict[str, np.ndarray]:
        """Columns by name, ``time_s`` first (the CSV)."""
        return {TIME_COLUMN.name: self.t, **{c.name: self[c.name] for c in self.columns}}

    def head(self, j: int) -> "Recording":
        """The first ``j`` samples (views; frames up to their time)."""
        s = int(np.searchsorted(self.frames_t, self.t[j - 1], side="right")) if j else 0
        return Recording(
            self.t[:j],
            self.values[:j],
            self.columns,
            self.frames_t[:s],
            self.frames[:s],
            scene=self.scene,
            model=self.model,
        )

    @property
    def joint_columns(self) -> list[str]:
        return [c.name for c in self.columns if c.path.startswith("joints/")]


class Session:
    """A compiled scene with its tissue attached, ready to be driven.

    Args:
        spec: what to build (``spec.grid`` must be set).
        tissue: specific (per m^2) parameters of the tissue, or a per-node network.
    """

    def __init__(self, spec: scenes.SceneSpec, tissue):
        if spec.grid is None:
            raise SimulationError("a session needs a tissue grid (SceneSpec.grid)")
        self.scene = scenes.build(spec)
        self.model = self.scene.compile()  # physics options: the world file's
        self.data = mujoco.MjData(self.model)
        self.tissue = self.scene.tissue(self.model, tissue)
        self.tcp = self.model.site(self.scene.tcp_site).id
        self._ft_site = self.model.site(self.scene.ft_site).id
        fadr = self.model.sensor("ft_force").adr[0]
        self._ft = self.data.sensordata[fadr : fadr + 3]
        self._R_ft = self.data.site_xmat[self._ft_site]
        self._tare = 0.0
        self.tool_force = 0.0  # [N] F/T sensor along world -z, tared, after the last step
        self.k = 0  # the step being recorded
        self.driver = None

    @property
    def timestep(self) -> float:
        """[s] the physics step (``model.opt.timestep``)."""
        return float(self.model.opt.timestep)

    def _ft_raw(self) -> float:
        f, R = self._ft, self._R_ft  # R row-major: world z row is R[6:9]
        return -(R[6] * f[0] + R[7] * f[1] + R[8] * f[2])

    def default_sensors(self, driver) -> list[Sensor]:
        """The read-outs of a palpation: depth and the three forces first (the CSV's
        ``time_s,depth_m,force_N`` then contact and arm-side force), the driver's own,
        then the contact point, the deepest node, the centre node's branches, the joints."""
        sensors = [ContactDepth(), TissueReaction(), ContactForce(), ArmForce()]
        sensors += driver.sensors()
        sensors += [TipPosition(), DeepestNode(), CentreBranches(self.tissue.elements.network.nb)]
        if getattr(self.tissue, "layer", None) is not None:
            sensors.append(LayerStrain())
        arm = self.scene.arm
        if arm is not None:
            sensors.append(Joints(self.scene.joint_names(), arm.joint_units()))
        return sensors

    def run(
        self,
        driver,
        sensors: list[Sensor] | None = None,
        frames_every: int = 0,
        stream: Callable[[Recording], None] | None = None,
        stream_every: int = 100,
        progress: Callable[[float], None] | None = None,
    ) -> Recording:
        """Step ``driver`` through its times; record ``sensors`` (default: the
        palpation read-outs and the driver's own) at every sample with ``t >= 0``.

        ``frames_every``: keep the node depths every this many samples (0:
        never). ``stream`` receives the recording so far every ``stream_every``
        samples (a live viewer); recorded samples never change.

        Raises:
            SimulationError: MuJoCo warned, the simulation diverged, a force
                became non-finite, or the driver failed (e.g. an arm that cannot
                follow its plan); nothing partial is returned.
        """
        model, data = self.model, self.data
        if sensors is None:
            sensors = self.default_sensors(driver)
        columns = tuple(c for s in sensors for c in s.columns)
        t = driver.t
        first = int(np.searchsorted(t, -1e-12))
        T = t.size - first
        values = np.empty((T, len(columns)))
        row = np.empty(len(columns))
        slices, i = [], 0
        for s in sensors:
            slices.append(row[i : i + len(s.columns)])
            i += len(s.columns)
        reads = list(zip(sensors, slices, strict=True))
        n_frames = (T + frames_every - 1) // frames_every if frames_every else 0
        frames = np.empty((n_frames, self.scene.spec.grid.n))
        frames_t = np.empty(n_frames)
        step_seconds = np.empty(max(t.size - 1, 0))
        self.driver = driver
        rec = Recording(
            t[first:], values, columns, frames_t[:0], frames[:0], scene=self.scene, model=model
        )

        def record(k: int) -> None:
            self.k = k
            for sensor, out in reads:
                sensor.read(self, out)
            j = k - first
            values[j] = row
            if frames_every and j % frames_every == 0:
                f = j // frames_every
                frames[f] = self.tissue.depths(data)
                frames_t[f] = t[k]
                self.tissue.update_visual()
                rec.frames_t, rec.frames = frames_t[: f + 1], frames[: f + 1]

        self.scene.reset_home(model, data)
        driver.start(self)
        start = time.perf_counter()
        with self.tissue.attached():
            mujoco.mj_forward(model, data)  # at rest, before any command: tare the F/T sensor
            self.tissue.check(data)
            self._tare = self._ft_raw()
            self.tool_force = 0.0
            for s in sensors:
                s.start(self)
            if first == 0:
                record(0)
            clock = time.perf_counter
            for k in range(1, t.size):
                t0 = clock()
                driver.command(self, k)
                mujoco.mj_step(model, data)
                self.tissue.check(data)
                self.tool_force = self._ft_raw() - self._tare
                if k >= first:
                    record(k)
                    j = k - first + 1
                    if stream is not None and j % stream_every == 0:
                        stream(rec.head(j))
                step_seconds[k - 1] = clock() - t0
                if progress is not None and k % 1000 == 0:
                    progress(k / (t.size - 1))
        wall = time.perf_counter() - start
        if not np.all(np.isfinite(values)):
            raise SimulationError("the run produced non-finite values")
        rec.wall_time_s, rec.steps, rec.step_seconds = wall, t.size - 1, step_seconds
        rec.timestep = self.timestep
        rec.notes = self.tissue.notes()
        return rec


def terminal_progress(label: str) -> Callable[[float], None] | None:
    """A one-line progress bar on stderr, or None when stderr is not a terminal."""
    if not sys.stderr.isatty():
        return None

    def show(fraction: float) -> None:
        bar = "#" * int(30 * fraction)
        end = "\n" if fraction >= 1 else ""
        print(f"\r{label} [{bar:<30}] {100 * fraction:5.1f} %", end=end, file=sys.stderr)

    return show
