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

Content is on a ``sim_time`` timeline (and a ``step`` sequence): force and
depth scalars and the Maxwell-branch forces of the centre node as whole
columns (``send_columns``), the tissue surface as a
``Mesh3D`` coloured by depth plus nodes as points, every ``k``-th step (30
frames per simulated second by default), the indenter contact point and the
arm's joint chain, and static metadata (tissue, parameters, source, protocol,
grid, software versions). ``palpate`` streams while it runs (every 100
recorded samples), so a spawned or served viewer shows the run as it goes.
"""

import os
import platform
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tissuesim import io
from tissuesim.errors import DataFileError

FRAMES_PER_SECOND = 30.0
TARGETS = "save:FILE.rrd, spawn, serve or off"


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
        if path.suffix.lower() != ".rrd" and not io.is_stream(path):
            raise DataFileError(f"{path}: a rerun recording must end in .rrd")
        return Target("save", path)
    raise DataFileError(f"--rerun: expected {TARGETS}, got {text!r}")


def _has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class Recorder:
    """One rerun recording; use as a context manager around the logging calls.

    A saved recording goes to a temporary file: with ``outputs`` (an
    :class:`io.Transaction`) it is committed with the command's other outputs,
    else it is moved into place when the context exits without an error. On
    any error (or interrupt) the temporary file is deleted.
    """

    def __init__(
        self, target: Target, name: str, metadata: dict, outputs: io.Transaction | None = None
    ):
        self.target, self.name, self.metadata = target, name, metadata
        self.rec = None
        self._outputs = outputs
        self._own: io.Transaction | None = None
        self._logged = (0, 0)  # palpation samples and surface frames already sent
        self._depth_scale = 0.0

    def __enter__(self) -> "Recorder":
        if self.target.mode == "off":
            return self
        import rerun as rr

        if self.target.notice:
            print(self.target.notice, file=sys.stderr)
        self.rec = rr.RecordingStream(f"tissuesim-{self.name}")
        if self.target.mode == "save":
            if self._outputs is None:
                self._own = io.Transaction()
            self.rec.save((self._outputs or self._own).reserve(self.target.path))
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
        if self.rec is None:
            return
        try:
            self.rec.flush()
            if self.target.mode == "serve" and exc is None and sys.stdin.isatty():
                try:
                    input("rerun: press Enter to stop serving ")
                except (EOFError, KeyboardInterrupt, io.Interrupted):
                    io.clear_stop()  # Ctrl-C here only ends serving
        finally:
            self.rec.disconnect()  # closes the file before it is moved or deleted
            if self._own is not None:
                if exc is None:
                    self._own.commit()
                else:
                    self._own.discard()

    # ------------------------------------------------------------- content
    def _metadata(self) -> None:
        import mujoco
        import rerun as rr

        import tissuesim

        meta = {
            **self.metadata,
            "software": {
                "tissuesim": tissuesim.__version__,
                "mujoco": mujoco.__version__,
                "rerun": rr.__version__,
                "python": platform.python_version(),
            },
        }
        lines = [f"# tissuesim {self.name}", ""]
        lines += [f"- **{k}**: {v}" for k, v in meta.items()]
        self.rec.log(
            "metadata", rr.TextDocument("\n".join(lines), media_type="text/markdown"), static=True
        )

    def scalars(self, t: np.ndarray, series: dict[str, np.ndarray], step0: int = 0) -> None:
        """Time series [SI] under their entity paths, as whole columns (``step0``: the
        ``step`` index of the first sample)."""
        if self.rec is None:
            return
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

    def curve_2d(self, path: str, x: np.ndarray, y: np.ndarray) -> None:
        """A static x-y line (e.g. force [N] against depth [mm])."""
        if self.rec is None:
            return
        import rerun as rr

        self.rec.log(path, rr.LineStrips2D([np.column_stack([x, y])]), static=True)

    def palpation(self, rec) -> None:
        """What the :class:`~tissuesim.session.Recording` ``rec`` holds beyond the last
        call: every column as a scalar series under its rerun path, the surface, nodes,
        contact point and arm. Call it with growing recordings of one run (live
        streaming), or once with the finished one."""
        if self.rec is None:
            return
        import rerun as rr

        j0, s0 = self._logged
        j1, s1 = rec.t.size, rec.frames.shape[0]
        self._logged = (j1, s1)
        if j1 > j0:
            series = {c.path: rec[c.name][j0:j1] for c in rec.columns}
            self.scalars(rec.t[j0:j1], series, step0=j0)
        if s0 == 0 and s1 > 0:
            grid = rec.scene.spec.grid
            triangles = rr.Mesh3D.from_fields(triangle_indices=_grid_triangles(grid.nx, grid.ny))
            self.rec.log("world/tissue/surface", triangles, static=True)
        for a in range(s0, s1, _FRAMES_PER_SEND):  # bounded memory for a long run's frames
            self._frames(rec, a, min(a + _FRAMES_PER_SEND, s1))

    def _frames(self, rec, s0: int, s1: int) -> None:
        """Surface frames ``s0:s1`` of ``rec``: mesh, nodes, contact point and arm."""
        import rerun as rr

        sc = rec.scene
        grid = sc.spec.grid
        xy = grid.node_xy() + np.asarray(sc.spec.patch_center)
        snaps, snaps_t = rec.frames[s0:s1], rec.frames_t[s0:s1]
        F, n = snaps.shape
        self._depth_scale = max(self._depth_scale, float(np.max(snaps)), 1e-9)
        pts = np.concatenate([np.column_stack([xy, -nd]) for nd in snaps])
        colors = _depth_colors(snaps.ravel() / self._depth_scale)
        # whole columns, one call per entity: per-frame log calls cost ~7 ms each
        index = [rr.TimeColumn("sim_time", duration=snaps_t)]
        mesh = rr.Mesh3D.columns(vertex_positions=pts, vertex_colors=colors)
        rr.send_columns(
            "world/tissue/surface",
            indexes=index,
            columns=mesh.partition([n] * F),
            recording=self.rec,
        )
        nodes = rr.Points3D.columns(
            positions=pts, colors=colors, radii=np.full(F * n, 0.1 * grid.cell)
        )
        rr.send_columns(
            "world/tissue/nodes",
            indexes=index,
            columns=nodes.partition([n] * F),
            recording=self.rec,
        )
        k = np.searchsorted(rec.t, snaps_t).clip(0, rec.t.size - 1)
        tip = np.column_stack([rec[f"tip_{a}_m"] for a in "xyz"])
        rr.send_columns(
            "world/indenter/contact_point",
            indexes=index,
            recording=self.rec,
            columns=rr.Points3D.columns(positions=tip[k]),
        )
        joints = rec.joint_columns
        if sc.arm is not None and joints:
            q = np.column_stack([rec[name] for name in joints])
            chains = [_joint_chain(sc.arm, q[kk], sc.T_world_base) for kk in k]
            m = chains[0].shape[0]
            points = rr.Points3D.columns(
                positions=np.concatenate(chains), radii=np.full(F * m, 3e-3)
            )
            rr.send_columns(
                "world/arm", indexes=index, columns=points.partition([m] * F), recording=self.rec
            )

    def stiffness_map(self, m, det) -> None:
        """A :class:`tissuesim.detection.StiffnessMap` ``m`` and its detection ``det``:
        ``map/stiffness`` (an RGB image, pale to dark with stiffness, row 0 at the highest
        y), ``map/stiffness_N_per_m`` (the values as a tensor) and the detection (centre,
        equivalent ellipse) in image pixels under ``map/detection``."""
        rec = self.rec
        if rec is None:
            return
        import math

        import rerun as rr

        S = np.flipud(m.grid(m.stiffness))  # image rows top-down
        lo, hi = np.nanmin(S), np.nanmax(S)
        frac = np.nan_to_num((S - lo) / (hi - lo) if hi > lo else np.zeros_like(S))
        light, dark = np.array([250, 235, 200]), np.array([120, 10, 40])
        rgb = (light + frac[..., None] * (dark - light)).astype(np.uint8)
        rec.log("map/stiffness", rr.Image(rgb), static=True)
        rec.log("map/stiffness_N_per_m", rr.Tensor(S), static=True)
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
            px = [pixel(det.centre[0] + c * p - s * q, det.centre[1] + s * p + c * q)
                  for p, q in zip(u, v, strict=True)]  # fmt: skip
            rec.log("map/detection/outline", rr.LineStrips2D([px]), static=True)

    def force_depth(self, rec) -> None:
        """The finished run's force [N] against depth [mm], a static 2-D line."""
        self.curve_2d("force_vs_depth", rec["depth_m"] * 1e3, rec["force_N"])

    def blueprint(self) -> None:
        """3-D view, force/time and force/depth panels."""
        if self.rec is None:
            return
        import rerun.blueprint as rrb

        bp = rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial3DView(origin="/world", name="scene"),
                rrb.Vertical(
                    rrb.TimeSeriesView(origin="/forces", name="force / time"),
                    rrb.Spatial2DView(origin="/force_vs_depth", name="force / depth [mm]"),
                ),
            )
        )
        self.rec.send_blueprint(bp)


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


def _depth_colors(frac: np.ndarray) -> np.ndarray:
    """Pale (undeformed) to deep red (deepest), RGB uint8."""
    f = np.clip(frac, 0.0, 1.0)[:, None]
    light, deep = np.array([235, 200, 190]), np.array([150, 20, 30])
    return (light + f * (deep - light)).astype(np.uint8)


def _joint_chain(arm, q: np.ndarray, T_world_base: np.ndarray) -> np.ndarray:
    """World positions [m] of the arm's joint origins and its TCP (a line for the viewer)."""
    import pinocchio as pin

    pin.forwardKinematics(arm.model, arm.data, q)
    pts = [arm.data.oMi[j].translation for j in range(1, arm.model.njoints)]
    pts.append(arm.fk(q)[:3, 3])
    P = np.array(pts)
    return P @ T_world_base[:3, :3].T + T_world_base[:3, 3]
