"""Matplotlib figures at the edge (never imported by the core).

Figures are made with ``matplotlib.figure.Figure`` and saved through the Agg
canvas, never through ``pyplot``: no GUI backend, no global figure state, and
a quarter second less start-up. :func:`draw` has a figure drawn by a child process
(:class:`~tissuesim.outputs.WriterProcess`) that imported matplotlib while the caller
ran its simulation.
"""

import contextlib
from pathlib import Path

import numpy as np

from tissuesim.errors import OutputError
from tissuesim.outputs import WriterProcess, atomic_path

_IN_PLACE = False
"""True in a :class:`~tissuesim.outputs.WriterProcess` child: its file is the temporary
its caller reserved (:meth:`tissuesim.outputs.Transaction.reserve`), written in place, so
that a child killed at any moment leaves no file of its own behind."""


def _figure(layout="constrained", **kw):
    from matplotlib.figure import Figure

    return Figure(layout=layout, **kw)


def _lay_out_once(fig) -> None:
    """Constrained layout, once, for a figure made without a layout engine: ``savefig``
    draws a figure that has one twice, laying it out each time and placing every "best"
    legend against every sample again (the main job's figure: 0.21 s -> 0.15 s)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    FigureCanvasAgg(fig)  # the renderer the layout measures text with
    ConstrainedLayoutEngine().execute(fig)


def _save(fig, path: str | Path) -> None:
    """Write ``fig`` as PNG to ``path`` atomically (in a writer child: in place, into its
    caller's temporary)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    if _IN_PLACE:
        try:
            fig.savefig(path, dpi=120, format="png")
        except OSError as exc:
            raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from None
        return
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")


def draw(writer: WriterProcess | None, figure, path: Path, *args, **kwargs) -> None:
    """``figure(path, *args, **kwargs)``, a ``plot_*`` function of this module, drawn by
    ``writer`` (a :class:`~tissuesim.outputs.WriterProcess` serving this module: ``path``
    must be a file reserved for it, written in place; what drawing raises is raised when
    the writer closes) or, with None, here."""
    if globals().get(figure.__name__) is not figure or not figure.__name__.startswith("plot_"):
        raise ValueError(f"{figure.__name__} is not a plot_* figure of {__name__}")
    if writer is None:
        figure(path, *args, **kwargs)
    else:
        writer.send(__name__, figure.__name__, path, *args, **kwargs)


@contextlib.contextmanager
def _writer():
    """This module in a :class:`~tissuesim.outputs.WriterProcess` child: matplotlib
    imported at once, then each figure sent drawn in place (:data:`_IN_PLACE`)."""
    global _IN_PLACE
    import matplotlib.figure  # noqa: F401  (imported while the caller runs)
    import matplotlib.layout_engine  # noqa: F401
    from matplotlib.backends import backend_agg  # noqa: F401

    _IN_PLACE = True
    yield lambda name, *args, **kwargs: globals()[name](*args, **kwargs)


def plot_force_curves(
    path: str | Path,
    t: np.ndarray,
    x: np.ndarray,
    curves: dict[str, np.ndarray],
    title: str = "",
) -> None:
    """Force vs time and force vs depth, side by side, written atomically.

    Args:
        t: times [s]; x: depths [m]; curves: label -> forces [N].
    """
    fig = _figure(layout=None, figsize=(10, 4))  # laid out once, below
    ax_t, ax_x = fig.subplots(1, 2)
    for label, f in curves.items():
        ax_t.plot(t, f, label=label)
        ax_x.plot(np.asarray(x) * 1e3, f, label=label)
    ax_t.set_xlabel("time [s]")
    ax_t.set_ylabel("force [N]")
    ax_x.set_xlabel("indentation depth [mm]")
    ax_x.set_ylabel("force [N]")
    for ax in (ax_t, ax_x):
        ax.grid(True, alpha=0.3)
        if len(curves) > 1:
            ax.legend().set_in_layout(False)  # inside the axes: it moves no margin
    if title:
        fig.suptitle(title)
    _lay_out_once(fig)
    _save(fig, path)


def plot_fit(path: str | Path, curves: list, fits: dict[str, list[np.ndarray]]) -> None:
    """Measured against fitted forces, one column per curve, residuals below.

    Args:
        curves: the fitted :class:`tissuesim.fit.FitCurve` objects.
        fits: label -> fitted forces [N] per curve (at the fitted samples).
    """
    n = len(curves)
    fig = _figure(figsize=(5 * n, 6))
    axes = fig.subplots(2, n, squeeze=False, sharex="col", gridspec_kw={"height_ratios": [3, 1]})
    for j, c in enumerate(curves):
        top, bottom = axes[0, j], axes[1, j]
        top.plot(c.t, c.f, ".", ms=2, color="0.4", label="measured")
        for label, forces in fits.items():
            top.plot(c.t, forces[j], label=label)
            bottom.plot(c.t, forces[j] - c.f, lw=0.8, label=label)
        top.set_title(c.name + (" (ideal step)" if c.ideal_step else ""))
        top.set_ylabel("force [N]")
        bottom.set_ylabel("residual [N]")
        bottom.set_xlabel("time [s]")
        top.legend(fontsize=8)
        for ax in (top, bottom):
            ax.grid(True, alpha=0.3)
    _save(fig, path)


def plot_force_control(path: str | Path, runs: list) -> None:
    """Desired and tracked force, and the tracking error, of force-control runs
    (:class:`tissuesim.control.closed_loop.Run`: times [s], forces [N])."""
    fig = _figure(figsize=(9, 6))
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(runs[0].t, runs[0].f_desired, "k--", label="desired")
    for r in runs:
        top.plot(r.t, r.force, label=r.case)
        bottom.plot(r.t, 1e3 * (r.force - r.f_desired), lw=0.8, label=r.case)
    top.set_ylabel("force [N]")
    bottom.set_ylabel("error [mN]")
    bottom.set_xlabel("time [s]")
    top.legend()
    _save(fig, path)


def plot_corner(
    path: str | Path,
    samples: np.ndarray,
    names: list[str],
    marks: np.ndarray | None = None,
    title: str = "",
) -> None:
    """Corner plot of posterior samples: each parameter's histogram on the diagonal, every
    pair's scatter below, in log10 of the SI value; ``marks`` (e.g. the least-squares
    optimum, SI) drawn as lines. ``samples`` ``(S, p)`` are SI values."""
    logs = np.log10(samples)
    p = logs.shape[1]
    fig = _figure(figsize=(1.8 * p + 1, 1.8 * p + 1))
    axes = fig.subplots(p, p, squeeze=False)
    lm = None if marks is None else np.log10(marks)
    for i in range(p):
        for j in range(p):
            ax = axes[i, j]
            if j > i:
                ax.set_axis_off()
                continue
            if i == j:
                ax.hist(logs[:, i], bins=40, color="0.35", histtype="stepfilled")
                ax.set_yticks([])
                if lm is not None:
                    ax.axvline(lm[i], color="C3", lw=1)
            else:
                ax.plot(logs[:, j], logs[:, i], ",", color="0.2", alpha=0.3)
                if lm is not None:
                    ax.plot(lm[j], lm[i], "+", color="C3", ms=8)
            if i == p - 1:
                ax.set_xlabel(f"log10 {names[j]}", fontsize=8)
            else:
                ax.set_xticklabels([])
            if j == 0 and i > 0:
                ax.set_ylabel(f"log10 {names[i]}", fontsize=8)
            elif j > 0:
                ax.set_yticklabels([])
            ax.tick_params(labelsize=6)
    if title:
        fig.suptitle(title)
    _save(fig, path)


def plot_stiffness_map(path, m, det, truth=None, patch=None, title: str = "") -> None:
    """A :class:`tissuesim.detection.StiffnessMap` as a heat map [N/m] with its
    :class:`~tissuesim.detection.Detection` (centre and equivalent ellipse) and, with
    ``truth`` (a tissue map) and ``patch`` (its sides [m]), the true regions' outlines;
    PNG written atomically."""
    import math

    dx, dy = m.spacing
    X, Y = m.grid(m.x) * 1e3, m.grid(m.y) * 1e3
    extent = [X.min() - dx * 500, X.max() + dx * 500, Y.min() - dy * 500, Y.max() + dy * 500]
    fig = _figure(figsize=(6, 5))
    ax = fig.subplots()
    im = ax.imshow(m.grid(m.stiffness), origin="lower", extent=extent, cmap="inferno")
    fig.colorbar(im, ax=ax, label="stiffness [N/m] (force / depth)")
    if truth is not None and patch is not None:
        _true_outlines(ax, truth, patch, extent)
    if det.found:
        cx, cy = (v * 1e3 for v in det.centre)
        ax.plot(cx, cy, "+", color="lime", ms=12, mew=2, label="detected centre")
        if math.isfinite(det.area):
            ax.plot(
                *_ellipse_mm(det.centre, det.semi_axes, det.angle),
                color="lime",
                lw=1.5,
                label=f"detected, {det.area * 1e6:.3g} mm$^2$",
            )
        ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(title or ("inclusion detected" if det.found else "no inclusion detected"))
    _save(fig, path)


def plot_active_scan(
    path, table: dict, inclusions: list, truth=None, patch=None, half_width=None, title=""
) -> None:
    """An active scan (:class:`tissuesim.jobs.scan.ActiveScanResult`): its presses from
    ``table`` (its CSV columns: ``x_m``, ``y_m``, ``stiffness_N_per_m``, ``kind``) coloured
    by stiffness [N/m], the depth presses marked, the fitted outlines ``inclusions`` (the
    summary's: ``centre_m``, ``semi_axes_m``, ``angle_rad``, ``depth_m``), the scan area
    +-``half_width`` [m] and, with ``truth`` (a tissue map) and ``patch`` (its sides [m]),
    the true regions' outlines; PNG written atomically."""
    from matplotlib.patches import Rectangle

    fig = _figure(figsize=(6, 5))
    ax = fig.subplots()
    x, y = np.asarray(table["x_m"]) * 1e3, np.asarray(table["y_m"]) * 1e3
    kind = np.asarray(table["kind"])
    on_map = kind == "map"
    pts = ax.scatter(
        x[on_map],
        y[on_map],
        c=np.asarray(table["stiffness_N_per_m"])[on_map],
        cmap="inferno",
        s=40,
        edgecolors="k",
        linewidths=0.5,
        label="presses (in order: numbered)",
        zorder=3,
    )
    fig.colorbar(pts, ax=ax, label="stiffness [N/m] (force / depth)")
    for i, (px, py) in enumerate(zip(x[on_map], y[on_map], strict=True)):
        ax.annotate(str(i + 1), (px, py), xytext=(3, 3), textcoords="offset points", fontsize=6)
    if (~on_map).any():
        ax.plot(x[~on_map], y[~on_map], "x", color="tab:blue", ms=9, mew=2, label="depth presses")
    if half_width is not None:
        w = 2e3 * half_width
        ax.add_patch(Rectangle((-w / 2, -w / 2), w, w, fill=False, ls="--", color="grey"))
    side = 1e3 * (patch[0] / 2 if patch is not None else (half_width or 6e-3) + 1e-3)
    extent = [-side, side, -side, side]
    for inc in inclusions:  # wider than the true outline drawn over it: both show
        d = inc.get("depth_m")
        ax.plot(
            *_ellipse_mm(inc["centre_m"], inc["semi_axes_m"], inc["angle_rad"]),
            color="lime",
            lw=3,
            label="fitted" + (f", {d * 1e3:.2g} mm deep" if d is not None else ""),
        )
    if truth is not None and patch is not None:
        _true_outlines(ax, truth, patch, extent)
        ax.plot([], [], color="cyan", lw=1, label="true")  # the contours' legend entry
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    found = "inclusion found" if inclusions else "no inclusion found"
    ax.set_title(title or f"{int(on_map.sum())} presses: {found}", fontsize=9)
    _save(fig, path)


def _true_outlines(ax, truth, patch, extent) -> None:
    """The outlines (weight 0.5) of ``truth``'s regions (a tissue map on ``patch``, its
    sides [m]) over ``extent`` [mm] (x0, x1, y0, y1), in cyan."""
    gx, gy = np.meshgrid(
        np.linspace(extent[0], extent[1], 200) * 1e-3,
        np.linspace(extent[2], extent[3], 200) * 1e-3,
    )
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    for r in truth.regions:
        w = r.weight(xy, patch).reshape(gx.shape)
        if w.max() > 0.5:
            ax.contour(gx * 1e3, gy * 1e3, w, levels=[0.5], colors="cyan", linewidths=1)


def _ellipse_mm(centre, semi_axes, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """x, y [mm] around an ellipse: ``centre`` and ``semi_axes`` [m], ``angle`` [rad] of
    the first axis from x."""
    import math

    a = np.linspace(0, 2 * math.pi, 100)
    u, v = semi_axes[0] * np.cos(a), semi_axes[1] * np.sin(a)
    c, s = math.cos(angle), math.sin(angle)
    return 1e3 * (centre[0] + c * u - s * v), 1e3 * (centre[1] + s * u + c * v)


def plot_service(
    path: str | Path, t: np.ndarray, depth: np.ndarray, force: np.ndarray, title: str
) -> None:
    """A served session (``tissuesim serve``): the contact point's depth and the tool force
    against time, written atomically.

    Args:
        t: times [s]; depth: contact-point depths [m]; force: tool forces [N].
    """
    fig = _figure(figsize=(9, 6))
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(t, 1e3 * np.asarray(depth))
    top.set_ylabel("contact-point depth [mm]")
    bottom.plot(t, force)
    bottom.set_ylabel("tool force [N]")
    bottom.set_xlabel("time [s]")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    _save(fig, path)


def plot_teleoperation(
    path: str | Path, trace, depth_scale: float, force_scale: float, title: str = ""
) -> None:
    """A teleoperated palpation (:class:`tissuesim.teleop.loop.Trace`: times [s], SI
    series): the slave's depth against the master's scaled-down travel [mm], the master's
    force scaled down against the slave's [N], and the network's energy [mJ]."""
    s, t = trace.series, trace.t
    fig = _figure(figsize=(9, 8))
    top, mid, bottom = fig.subplots(3, 1, sharex=True)
    top.plot(
        t,
        1e3 * s["slave_target_m"],
        "k--",
        lw=0.8,
        label=f"master travel / {depth_scale:g} (target)",
    )
    top.plot(t, 1e3 * s["slave_depth_m"], label="slave depth")
    top.set_ylabel("depth [mm]")
    mid.plot(t, s["master_force_N"] / force_scale, label=f"master force / {force_scale:g}")
    mid.plot(t, s["slave_force_N"], lw=0.8, label="slave F/T force")
    mid.set_ylabel("force [N] (slave scale)")
    bottom.plot(t, 1e3 * trace.network_energy, label="network energy")
    bottom.axhline(0.0, color="k", lw=0.5)
    bottom.set_ylabel("energy [mJ]")
    bottom.set_xlabel("time [s]")
    for ax in (top, mid, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right")
    if title:
        fig.suptitle(title)
    _save(fig, path)


def plot_study(path: str | Path, results: list) -> None:
    """The simulated matching study's confusion shares, one heat map per phase
    (:class:`tissuesim.teleop.study.PhaseResult`), each cell's share in %."""
    fig = _figure(figsize=(5 * len(results), 4.5))
    axes = fig.subplots(1, len(results), squeeze=False)
    for ax, r in zip(axes[0], results, strict=True):
        im = ax.imshow(r.shares, vmin=0, vmax=1, cmap="viridis")
        ticks = np.arange(len(r.labels))
        ax.set_xticks(ticks, r.labels)
        ax.set_yticks(ticks, r.labels)
        ax.set_xlabel("model chosen")
        ax.set_ylabel("real sample")
        ax.set_title(f"{r.phase.name}: x{r.config.force_scale or r.phase.force_scale:g} force")
        for i in ticks:
            for j in ticks:
                share = r.shares[i, j]
                color = "w" if share < 0.5 else "k"
                ax.text(
                    j, i, f"{100 * share:.0f}", ha="center", va="center", color=color, fontsize=8
                )
        fig.colorbar(im, ax=ax, shrink=0.8)
    _save(fig, path)
