"""Recordings for the rerun viewer, at the edge: nothing in the core imports rerun.

One flag for every command, ``--rerun TARGET``:

- ``save:FILE.rrd`` writes a recording (to a temporary file, moved into place when
  complete; deleted on an error, Ctrl-C or SIGTERM); a character device or FIFO
  (e.g. ``save:/dev/null``) is written in place;
- ``spawn`` opens the native viewer; with no display it says so (one line on
  stderr) and saves to the command's default file instead;
- ``serve`` serves it over gRPC on 127.0.0.1 (the URL is printed) until Enter
  or Ctrl-C when run from a terminal;
- ``off`` logs nothing.

Content is on a ``sim_time`` timeline (and a ``step`` sequence): every recorded
series (forces, depths, tip, joints, the centre node's Maxwell branches, the
driver's own) as whole columns (``send_columns``), and, every ``k``-th step (30
frames per simulated second by default), the scene in the z-up world: the
tissue surface as a ``Mesh3D`` coloured by depth plus its nodes as points, the
indenter's geoms (from the scene's MuJoCo model, logged once) posed by one
transform per frame, the arm as links between its joints, and the tool force as
an arrow at the contact point. Force against depth is a 2-D plot with y up.
The blueprint is built from what was logged, so every entity is in a view; it is
sent when the recording closes if the command did not send one. The entity tree
is in ``docs/recordings.md``. ``palpate`` streams while it runs (every 100
recorded samples), so a spawned or served viewer shows the run as it goes. A
saved recording can be written by a child process (``Recorder(writer=...)``, a
:class:`~tissuesim.outputs.WriterProcess`) that imports rerun while the caller runs;
what MuJoCo computes for it (the poses) is computed here, so that the child needs
rerun alone.
"""

import contextlib
import functools
import os
import platform
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tissuesim.errors import DataFileError
from tissuesim.outputs import Transaction, WriterProcess, is_stream
from tissuesim.stopping import Interrupted, clear_stop

FRAMES_PER_SECOND = 30.0
TARGETS = "save:FILE.rrd, spawn, serve or off"
FORCE_ARROW_SCALE = 0.01
"""Drawn length of the tool-force arrow [m/N]: the main job's 1 N is half its 20 mm patch."""


@dataclass(frozen=True)
class Target:
    """Where a recording goes: ``mode`` is save, spawn, serve or off; ``path`` for save.

    ``notice``: a line to print on stderr when the recording starts (e.g. the
    viewer cannot be spawned and the recording is saved instead).
    """

    mode: str
    path: Path | None = None
    notice: str = ""


_FRAMES_PER_SEND = 100
"""Surface frames logged per rerun call (whole columns: per-frame calls cost ~7 ms each)."""


def parse_target(text: str | None, default_path: Path) -> Target:
    """``--rerun`` value -> :class:`Target`; nothing is printed or checked on disk here
    (the caller checks ``path`` with the command's other outputs before any work)."""
    if text is None or text == "off":
        return Target("off")
    if text == "spawn" and not _has_display():
        return Target(
            "save", default_path, f"rerun: no display for the viewer; saving to {default_path}"
        )
    if text in ("spawn", "serve"):
        return Target(text)
    if text.startswith("save:") and len(text) > 5:
        path = Path(text[5:])
        if path.suffix.lower() != ".rrd" and not is_stream(path):
            raise DataFileError(f"{path}: a rerun recording must end in .rrd")
        return Target("save", path)
    raise DataFileError(f"--rerun: expected {TARGETS}, got {text!r}")


def _has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


@dataclass(frozen=True)
class _Geom:
    """One geom of the indenter as a recording draws it, in its body's frame: position
    [m], orientation (MuJoCo wxyz), colour (RGBA, 0..255) and shape: MuJoCo's type and
    sizes [m], and a mesh's vertices [m] and triangles."""

    name: str
    pos: np.ndarray
    quat: np.ndarray
    color: np.ndarray
    kind: str  # box, sphere, ellipsoid, cylinder or mesh
    size: np.ndarray
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None


@dataclass(frozen=True)
class SceneView:
    """What a recording shows of a :class:`tissuesim.scene.Scene` that does not change
    over a run, in plain values (it pickles for a child process).

    Attributes:
        nx, ny: nodes per side; cell: node spacing [m].
        node_xy: the nodes' world x, y [m] ``(n, 2)``, x fastest.
        patch_size, patch_center: the patch's sides and centre [m].
        geoms: the indenter's geoms; arm: whether an arm carries it (else the kinematic
            indenter).
    """

    nx: int
    ny: int
    cell: float
    node_xy: np.ndarray
    patch_size: tuple[float, float]
    patch_center: tuple[float, float]
    geoms: tuple[_Geom, ...]
    arm: bool

    @classmethod
    def of(cls, scene, poser: "_Poser") -> "SceneView":
        spec = scene.spec
        grid = spec.grid
        return cls(
            grid.nx,
            grid.ny,
            grid.cell,
            grid.node_xy() + np.asarray(spec.patch_center),
            tuple(spec.patch_size),
            tuple(spec.patch_center),
            tuple(poser.geoms()),
            poser.arm,
        )


def _forwarded(method):
    """A logging call that a :class:`Recorder` with a writer process sends to it (its
    arguments pickled) rather than running here; nothing with ``--rerun off``."""

    @functools.wraps(method)
    def call(self, *args, **kwargs):
        if self._writer is not None:
            self._writer.send(__name__, method.__name__, *args, **kwargs)
        elif self.rec is not None:
            method(self, *args, **kwargs)

    return call


@dataclass(frozen=True)
class _Plot2D:
    """A static x-y curve's extent and axis names, for its view."""

    x: tuple[float, float]
    y: tuple[float, float]
    x_name: str
    y_name: str


class Recorder:
    """One rerun recording; use as a context manager around the logging calls.

    A saved recording goes to a temporary file: with ``outputs`` (an
    :class:`Transaction`) it is committed with the command's other outputs,
    else it is moved into place when the context exits without an error. On
    any error (or interrupt) the temporary file is deleted. With ``writer`` (a
    :class:`~tissuesim.outputs.WriterProcess` serving this module), a recording saved
    into ``outputs`` is written by that child process: rerun's import and logging (one
    second of the main job) leave this process, which never imports rerun; the caller
    closes the writer before committing ``outputs``.
    """

    def __init__(
        self,
        target: Target,
        name: str,
        metadata: dict,
        outputs: Transaction | None = None,
        writer: WriterProcess | None = None,
    ):
        self.target, self.name, self.metadata = target, name, metadata
        self.rec = None
        self._outputs = outputs
        self._own: Transaction | None = None
        if writer is not None and outputs is None:
            raise ValueError("a recording written by a writer process needs its outputs")
        self._writer = writer if target.mode == "save" else None
        self._in_place = False  # a writer's: the target is its caller's reserved file
        self._mujoco = ""  # a writer's: the caller's MuJoCo version (no import for it)
        self._logged = (0, 0)  # palpation samples and surface frames already sent
        self._depth_scale = 0.0
        self._poser: _Poser | None = None  # where the run's poses are computed
        self._view: SceneView | None = None  # where they are logged
        # what the blueprint shows, in logging order: series paths (with their unit when
        # known), 2-D plots, and the roots of the other views
        self._series: dict[str, str] = {}
        self._plots: dict[str, _Plot2D] = {}
        self._views: dict[str, str] = {}  # entity root -> view kind
        self._eye: tuple[np.ndarray, np.ndarray] | None = None  # 3-D view target, position [m]
        self._sent: tuple | None = None  # the content the last blueprint was built for

    def __enter__(self) -> "Recorder":
        if self.target.mode == "off":
            return self
        if self.target.notice:
            print(self.target.notice, file=sys.stderr)
        if self.target.mode == "save" and not self._in_place:
            if self._outputs is None:
                self._own = Transaction()
            path = (self._outputs or self._own).reserve(self.target.path)
            if self._writer is not None:
                meta = (self.name, self.metadata, _mujoco_version())
                self._writer.send(__name__, "open", path, *meta)
                return self
        import rerun as rr

        self.rec = rr.RecordingStream(f"tissuesim-{self.name}")
        if self.target.mode == "save":
            self.rec.save(self.target.path if self._in_place else path)
        elif self.target.mode == "spawn":
            try:
                self.rec.spawn()
            except Exception as exc:  # rerun raises plain exceptions (no viewer binary...)
                raise DataFileError(f"rerun: cannot spawn the viewer ({exc})") from None
        else:
            url = rr.serve_grpc(recording=self.rec)
            print(f"rerun: serving on {url} (open it with: rerun --connect {url})", file=sys.stderr)
        self._metadata()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.rec is None:  # off, or the writer's (it closes the recording when it ends)
            return
        try:
            if exc is None and self._sent != self._content():
                self.blueprint()  # e.g. teleop, fit: commands that never ask for one
            self.rec.flush()
            if self.target.mode == "serve" and exc is None and sys.stdin.isatty():
                try:
                    input("rerun: press Enter to stop serving ")
                except (EOFError, KeyboardInterrupt, Interrupted):
                    clear_stop()  # Ctrl-C here only ends serving
        finally:
            self.rec.disconnect()  # closes the file before it is moved or deleted
            if self._own is not None:
                if exc is None:
                    self._own.commit()
                else:
                    self._own.discard()

    # ------------------------------------------------------------- content
    def _metadata(self) -> None:
        import rerun as rr

        import tissuesim

        meta = {
            **self.metadata,
            "software": {
                "tissuesim": tissuesim.__version__,
                "mujoco": self._mujoco or _mujoco_version(),
                "rerun": rr.__version__,
                "python": platform.python_version(),
            },
        }
        lines = [f"# tissuesim {self.name}", ""]
        lines += [f"- **{k}**: {v}" for k, v in meta.items()]
        self.rec.log(
            "metadata", rr.TextDocument("\n".join(lines), media_type="text/markdown"), static=True
        )
        self._views["metadata"] = "text"

    @_forwarded
    def scalars(
        self,
        t: np.ndarray,
        series: dict[str, np.ndarray],
        step0: int = 0,
        units: dict[str, str] | None = None,
    ) -> None:
        """Time series [SI] under their entity paths, as whole columns (``step0``: the
        ``step`` index of the first sample; ``units``: path -> SI unit, named in the
        plot's title)."""
        import rerun as rr

        index = [
            rr.TimeColumn("sim_time", duration=np.asarray(t, dtype=float)),
            rr.TimeColumn("step", sequence=step0 + np.arange(len(t))),
        ]
        for path, values in series.items():
            rr.send_columns(
                path,
                indexes=index,
                columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
                recording=self.rec,
            )
            self._series.setdefault(path, (units or {}).get(path, ""))

    @_forwarded
    def curve_2d(
        self,
        path: str,
        x: np.ndarray,
        y: np.ndarray,
        x_name: str = "depth [mm]",
        y_name: str = "force [N]",
    ) -> None:
        """A static x-y line in a 2-D view with +y up, like a plot (the defaults name the
        force [N] against depth [mm] curve every caller logs)."""
        import rerun as rr

        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        self.rec.log(path, rr.LineStrips2D([np.column_stack([x, y])]), static=True)
        # 2-D views are image-like (y down) unless the entity says otherwise
        self.rec.log(path, rr.ViewCoordinates.for_2d(x="right", y="up"), static=True)
        self._plots[path] = _Plot2D(_extent(x), _extent(y), x_name, y_name)

    def palpation(self, rec) -> None:
        """What the :class:`~tissuesim.session.Recording` ``rec`` holds beyond the last
        call: every column as a scalar series under its rerun path, and the scene's
        frames (surface, nodes, indenter, arm, contact point and tool force). Call it
        with growing recordings of one run (live streaming), or once with the finished
        one."""
        if self.rec is None and self._writer is None:
            return
        j0, s0 = self._logged
        j1, s1 = rec.t.size, rec.frames.shape[0]
        self._logged = (j1, s1)
        if j1 > j0:
            series = {c.path: rec[c.name][j0:j1] for c in rec.columns}
            units = {c.path: c.unit for c in rec.columns}
            self.scalars(rec.t[j0:j1], series, step0=j0, units=units)
        if s0 == 0 and s1 > 0:
            self._poser = _Poser(rec.scene, rec.model)
            self._scene(SceneView.of(rec.scene, self._poser))
        for a in range(s0, s1, _FRAMES_PER_SEND):  # bounded memory for a long run's frames
            b = min(a + _FRAMES_PER_SEND, s1)
            snaps_t = rec.frames_t[a:b]
            k = np.searchsorted(rec.t, snaps_t).clip(0, rec.t.size - 1)  # their samples
            tip = np.column_stack([rec[f"tip_{x}_m"][k] for x in "xyz"])
            arm = self._poser.arm
            q = np.column_stack([rec[c][k] for c in rec.joint_columns]) if arm else None
            poses = self._poser.poses(q, tip)
            self._frames(rec.frames[a:b], snaps_t, tip, *poses, rec["arm_force_N"][k])
        if self.target.mode in ("spawn", "serve") and self._sent != self._content():
            self.blueprint()  # a live viewer lays the run out while it goes

    @_forwarded
    def _scene(self, view: SceneView) -> None:
        """What does not change over a run, logged once: the z-up world, the surface's
        triangles, the indenter's geoms in its frame, and the styles of the moving parts."""
        import rerun as rr

        self._view = view
        log = self.rec.log
        log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        triangles = _grid_triangles(view.nx, view.ny)
        log("world/tissue/surface", rr.Mesh3D.from_fields(triangle_indices=triangles), static=True)
        log("world/tissue/nodes", rr.Points3D.from_fields(radii=0.1 * view.cell), static=True)
        log("world/contact/point", rr.Points3D.from_fields(radii=1e-3), static=True)
        for g in view.geoms:
            for archetype in _geom_archetypes(g):
                log(f"world/indenter/{g.name}", archetype, static=True)
        if view.arm:
            log("world/arm/links", rr.LineStrips3D.from_fields(radii=2e-3), static=True)
            log("world/arm/joints", rr.Points3D.from_fields(radii=3e-3), static=True)
        arrow = rr.Arrows3D.from_fields(radii=5e-4, colors=[40, 110, 220])
        log("world/contact/force", arrow, static=True)
        self._views["world"] = "3d"
        # a close-up of the patch: the whole arm (half a metre) would make it a speck
        side = max(view.patch_size)
        target = np.array([*view.patch_center, 0.0])
        self._eye = (target, target + side * np.array([1.2, -2.0, 1.4]))

    @_forwarded
    def _frames(self, snaps, snaps_t, tip, chain, p_world_ind, q_world_ind, force) -> None:
        """Frames of the node depths ``snaps`` [m] ``(F, n)`` at ``snaps_t`` [s], one call
        per entity: surface mesh and nodes, the contact point ``tip`` [m] ``(F, 3)``, the
        indenter's pose and the arm's links and joints (:meth:`_Poser.poses`), and the
        tool force ``force`` [N] ``(F,)`` (the F/T sensor's)."""
        import rerun as rr

        F, n = snaps.shape
        self._depth_scale = max(self._depth_scale, float(np.max(snaps)), 1e-9)
        pts = np.empty((F, n, 3))
        pts[:, :, :2], pts[:, :, 2] = self._view.node_xy, -snaps
        pts = pts.reshape(F * n, 3)
        colors = _depth_colors(snaps.ravel() / self._depth_scale)
        index = [rr.TimeColumn("sim_time", duration=snaps_t)]

        def send(path, columns) -> None:
            rr.send_columns(path, indexes=index, columns=columns, recording=self.rec)

        mesh = rr.Mesh3D.columns(vertex_positions=pts, vertex_colors=colors)
        send("world/tissue/surface", mesh.partition([n] * F))
        send(
            "world/tissue/nodes",
            rr.Points3D.columns(positions=pts, colors=colors).partition([n] * F),
        )
        send("world/contact/point", rr.Points3D.columns(positions=tip))
        send(
            "world/indenter",
            rr.Transform3D.columns(translation=p_world_ind, quaternion=_xyzw(q_world_ind)),
        )
        if chain is not None:
            m = chain.shape[1]
            strips = rr.LineStrips3D.columns(strips=chain)  # one strip per frame
            send("world/arm/links", strips)
            send(
                "world/arm/joints",
                rr.Points3D.columns(positions=chain.reshape(F * m, 3)).partition([m] * F),
            )
        vectors = np.zeros((F, 3))  # the F/T force, positive pressing: the tissue pushes up
        vectors[:, 2] = FORCE_ARROW_SCALE * force
        labels = [f"{f:.3g} N" for f in force]
        send(
            "world/contact/force", rr.Arrows3D.columns(origins=tip, vectors=vectors, labels=labels)
        )

    @_forwarded
    def stiffness_map(self, m, det) -> None:
        """A :class:`tissuesim.detection.StiffnessMap` ``m`` and its detection ``det``:
        ``map/stiffness`` (an RGB image, pale to dark with stiffness, row 0 at the highest
        y), ``map/stiffness_N_per_m`` (the values as a tensor) and the detection (centre,
        equivalent ellipse) in image pixels under ``map/detection``."""
        rec = self.rec
        import math

        import rerun as rr

        S = np.flipud(m.grid(m.stiffness))  # image rows top-down
        lo, hi = np.nanmin(S), np.nanmax(S)
        frac = np.nan_to_num((S - lo) / (hi - lo) if hi > lo else np.zeros_like(S))
        light, dark = np.array([250, 235, 200]), np.array([120, 10, 40])
        rgb = (light + frac[..., None] * (dark - light)).astype(np.uint8)
        rec.log("map/stiffness", rr.Image(rgb), static=True)
        rec.log("map/stiffness_N_per_m", rr.Tensor(S), static=True)
        self._views["map"] = "image"  # and its tensor
        if not det.found:
            return
        rows, cols = m.shape
        x0, y_top = m.x.min(), m.y.max()

        def pixel(x, y):  # pixel centres at integer + 0.5
            return ((x - x0) / m.spacing[0] + 0.5, (y_top - y) / m.spacing[1] + 0.5)

        rec.log("map/detection/centre", rr.Points2D([pixel(*det.centre)], radii=0.3), static=True)
        if math.isfinite(det.area):
            a = np.linspace(0, 2 * math.pi, 64)
            u, v = det.semi_axes[0] * np.cos(a), det.semi_axes[1] * np.sin(a)
            c, s = math.cos(det.angle), math.sin(det.angle)
            px = [
                pixel(det.centre[0] + c * p - s * q, det.centre[1] + s * p + c * q)
                for p, q in zip(u, v, strict=True)
            ]
            rec.log("map/detection/outline", rr.LineStrips2D([px]), static=True)

    def force_depth(self, rec) -> None:
        """The finished run's force [N] against depth [mm], a static 2-D plot (y up)."""
        self.curve_2d("force_vs_depth", rec["depth_m"] * 1e3, rec["force_N"])

    @_forwarded
    def blueprint(self) -> None:
        """Send the layout of what has been logged: the 3-D scene (a close-up of the patch
        and the whole arm), the stiffness map, one plot per series group (``forces``,
        ``depth``, ``joints``...), the 2-D plots and the metadata, so every entity is in a
        view. Called again after more was logged, it sends the layout anew."""
        self.rec.send_blueprint(self._blueprint())
        self._sent = self._content()

    def _content(self) -> tuple:
        return tuple(self._series), tuple(self._plots), tuple(self._views)

    def _blueprint(self):
        import rerun as rr
        import rerun.blueprint as rrb

        spatial, plots, tabs = [], [], []
        if "world" in self._views:
            target, position = self._eye
            eye = rrb.EyeControls3D(position=position, look_target=target, eye_up=[0, 0, 1])
            spatial.append(rrb.Spatial3DView(origin="/world", name="contact", eye_controls=eye))
            spatial.append(rrb.Spatial3DView(origin="/world", name="arm"))
        if "map" in self._views:
            spatial.append(rrb.Spatial2DView(origin="/map", name="stiffness map"))
            tabs.append(rrb.TensorView(origin="/map/stiffness_N_per_m", name="stiffness [N/m]"))
        groups: dict[str, list[str]] = {}
        for path in self._series:
            groups.setdefault(path.rsplit("/", 1)[0] if "/" in path else path, []).append(path)
        for group, paths in groups.items():
            units = sorted({self._series[p] for p in paths} - {""})
            name = f"{group} [{', '.join(units)}]" if units else group
            # exactly these series: a group's parent may hold other groups (teleop/...)
            view = rrb.TimeSeriesView(
                origin=f"/{group}", contents=[f"+ /{p}" for p in paths], name=name
            )
            (plots if group == "forces" and not plots else tabs).append(view)
        for path, p in self._plots.items():
            view = rrb.Spatial2DView(
                origin=f"/{path}",
                name=f"{p.y_name} / {p.x_name}",
                visual_bounds=rrb.VisualBounds2D(x_range=p.x, y_range=p.y, fit="stretch"),
                spatial_information=rrb.SpatialInformation.from_fields(
                    axes=rr.ViewCoordinates.for_2d(x="right", y="up")
                ),
                rulers=rrb.archetypes.Rulers(True, name_x=p.x_name, name_y=p.y_name),
            )
            plots.append(view)
        if not plots and tabs:
            plots.append(tabs.pop(0))
        if "metadata" in self._views:
            tabs.append(rrb.TextDocumentView(origin="/metadata", name="metadata"))
        side = []
        if plots:
            side.append(rrb.Horizontal(*plots) if len(plots) > 1 else plots[0])
        if tabs:
            side.append(rrb.Tabs(*tabs))
        columns = []
        if spatial:
            columns.append(rrb.Vertical(*spatial, row_shares=[2] + [1] * (len(spatial) - 1)))
        if side:
            columns.append(rrb.Vertical(*side))
        return rrb.Blueprint(rrb.Horizontal(*columns))


class _Poser:
    """The arm's and indenter's poses in the world from recorded samples, through the
    MuJoCo model the run stepped (its tissue moves nothing posed here) or, without it, the
    scene's compiled anew without its tissue (0.15 s, most of it dm_control writing the
    MJCF text).

    Args:
        scene: a :class:`tissuesim.scene.Scene`; model: the compiled model (None: compile
            the scene's).
    """

    def __init__(self, scene, model=None):
        import mujoco

        self._mj = mujoco
        if model is None:
            # a live stream calls this mid-run: compiling evaluates the new model, and the
            # running tissue's passive callback raises on a model it cannot yet tell apart
            callback = mujoco.get_mjcb_passive()
            mujoco.set_mjcb_passive(None)
            try:
                model = mujoco.MjModel.from_xml_string(
                    scene.root.to_xml_string(), scene.root.get_assets()
                )
            finally:
                mujoco.set_mjcb_passive(callback)
        self.model = model
        m = self.model
        self.data = mujoco.MjData(m)
        mujoco.mj_kinematics(m, self.data)
        self.tcp = m.site(scene.tcp_site).id
        self.body = int(m.site_bodyid[self.tcp])  # the indenter's body
        names = scene.joint_names()
        self.arm = bool(names)
        self.joints = np.array([m.joint(n).id for n in names], dtype=int)
        self.qpos = m.jnt_qposadr[self.joints]
        if self.arm:
            self.base = int(m.body_parentid[m.jnt_bodyid[self.joints[0]]])
        else:  # the kinematic indenter: a mocap body carries it, rigidly
            b = self.body
            while m.body_mocapid[b] < 0:
                b = int(m.body_parentid[b])
            self.mocap = int(m.body_mocapid[b])
            self.p_tcp_mocap = self.data.mocap_pos[self.mocap] - self.data.site_xpos[self.tcp]

    def geoms(self) -> list[_Geom]:
        """Every geom of the indenter, in its body's frame."""
        m, types = self.model, self._mj.mjtGeom
        kinds = {  # by value: MuJoCo's enums do not hash as the ints of m.geom_type
            int(types.mjGEOM_BOX): "box",
            int(types.mjGEOM_SPHERE): "sphere",
            int(types.mjGEOM_ELLIPSOID): "ellipsoid",
            int(types.mjGEOM_CYLINDER): "cylinder",
            int(types.mjGEOM_MESH): "mesh",
        }
        out = []
        for g in np.flatnonzero(m.geom_bodyid == self.body):
            kind = kinds.get(int(m.geom_type[g]))
            if kind is None:
                continue  # no indenter has other geoms
            mesh = {}
            if kind == "mesh":
                i = m.geom_dataid[g]
                v0, f0 = m.mesh_vertadr[i], m.mesh_faceadr[i]
                mesh = {
                    "vertices": m.mesh_vert[v0 : v0 + m.mesh_vertnum[i]].copy(),
                    "triangles": m.mesh_face[f0 : f0 + m.mesh_facenum[i]].copy(),
                }
            name = m.geom(g).name.rsplit("/", 1)[-1] or f"geom_{g}"
            color = (255 * m.geom_rgba[g]).astype(np.uint8)
            out.append(
                _Geom(
                    name,
                    m.geom_pos[g].copy(),
                    m.geom_quat[g].copy(),
                    color,
                    kind,
                    m.geom_size[g].copy(),
                    **mesh,
                )
            )
        return out

    def poses(self, q: np.ndarray | None, p_tcp_world: np.ndarray):
        """Per frame: the arm's chain (base, every joint, contact point) ``(F, m, 3)`` [m]
        (None without an arm), the indenter body's position ``(F, 3)`` [m] and orientation
        ``(F, 4)`` (MuJoCo wxyz), from joints ``q`` ``(F, nq)`` or, for the kinematic
        indenter, the recorded contact points ``p_tcp_world`` ``(F, 3)``."""
        m, d = self.model, self.data
        F = p_tcp_world.shape[0]
        chain = np.empty((F, self.joints.size + 2, 3)) if self.arm else None
        p, quat = np.empty((F, 3)), np.empty((F, 4))
        for f in range(F):
            if self.arm:
                d.qpos[self.qpos] = q[f]
            else:
                d.mocap_pos[self.mocap] = p_tcp_world[f] + self.p_tcp_mocap
            self._mj.mj_kinematics(m, d)
            if self.arm:
                chain[f, 0] = d.xpos[self.base]
                chain[f, 1:-1] = d.xanchor[self.joints]
                chain[f, -1] = d.site_xpos[self.tcp]
            p[f], quat[f] = d.xpos[self.body], d.xquat[self.body]
        return chain, p, quat


def _mujoco_version() -> str:
    import mujoco

    return mujoco.__version__


def _geom_archetypes(g: _Geom) -> list:
    """A geom as rerun draws it: a static transform to its frame, then its shape
    (transparent with edges, so the surface under it stays visible; a mesh is solid)."""
    import rerun as rr

    pose = rr.Transform3D(translation=g.pos, quaternion=_xyzw(g.quat))
    size, color, fill = g.size, g.color, "TransparentFillMajorWireframe"
    if g.kind == "box":
        shape = rr.Boxes3D(half_sizes=[size], colors=[color], fill_mode=fill)
    elif g.kind == "sphere":
        shape = rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[color], fill_mode=fill)
    elif g.kind == "ellipsoid":
        shape = rr.Ellipsoids3D(half_sizes=[size], colors=[color], fill_mode=fill)
    elif g.kind == "cylinder":  # MuJoCo: radius, half-length along z
        shape = rr.Cylinders3D(
            lengths=[2 * size[1]], radii=[size[0]], colors=[color], fill_mode=fill
        )
    else:
        shape = rr.Mesh3D(
            vertex_positions=g.vertices, triangle_indices=g.triangles, albedo_factor=color
        )
    return [pose, shape]


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """rerun's quaternion order (x, y, z, w) from MuJoCo's (w, x, y, z) (tissuesim.frames)."""
    return np.roll(np.asarray(q_wxyz, dtype=float), -1, axis=-1)


def _extent(v: np.ndarray) -> tuple[float, float]:
    """Range of ``v`` with a 5 % margin (a flat line gets a unit range)."""
    lo, hi = float(np.min(v)), float(np.max(v))
    pad = 0.05 * (hi - lo) if hi > lo else 0.5
    return lo - pad, hi + pad


def _grid_triangles(nx: int, ny: int) -> np.ndarray:
    """Two triangles per grid cell, vertices indexed x fastest."""
    if nx < 2 or ny < 2:
        return np.zeros((0, 3), dtype=np.uint32)
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1))
    a = (j * nx + i).ravel()
    b, c, d = a + 1, a + nx, a + nx + 1
    return np.concatenate([np.column_stack([a, b, d]), np.column_stack([a, d, c])]).astype(
        np.uint32
    )


_DEPTH_LEVELS = (
    np.array([235, 200, 190]) + np.linspace(0, 1, 256)[:, None] * np.array([-85, -180, -160])
).astype(np.uint8)
"""256 colours, pale (undeformed) to deep red (deepest): looking them up costs less than
half of blending every node of every frame (13 vs 31 ms for the main job's 0.4 M)."""


def _depth_colors(frac: np.ndarray) -> np.ndarray:
    """RGB uint8 of each depth fraction (0 undeformed, 1 deepest)."""
    return _DEPTH_LEVELS[(np.clip(frac, 0.0, 1.0) * 255).astype(np.uint8)]


@contextlib.contextmanager
def _writer():
    """This module in a :class:`~tissuesim.outputs.WriterProcess` child: rerun imported
    at once; ``open`` starts a recording in the file its caller reserved (written in
    place), and every other call is that recorder's; the recordings close (their
    blueprint sent if due) when the caller's input ends."""
    import rerun  # noqa: F401  (imported while the caller runs)

    with contextlib.ExitStack() as stack:
        logs: list[Recorder] = []

        def call(name: str, *args, **kwargs) -> None:
            if name == "open":
                path, title, metadata, mujoco_version = args
                log = Recorder(Target("save", Path(path)), title, metadata)
                log._in_place, log._mujoco = True, mujoco_version
                logs.append(stack.enter_context(log))
            else:
                getattr(logs[-1], name)(*args, **kwargs)

        yield call
