"""The standard plots of a sweep table (``tissuesim sweep SPEC --report``).

- A command sweep: for each swept input, a summary output (default ``peak_force_N``)
  against that input, one panel per tissue (when tissues are swept), one line per
  combination of the other swept inputs (their median and range when there are more than
  ``MAX_LINES``). Quantities with units (``100mm/min``) are plotted in SI; other values
  (indenter kinds) as categories.
- A population: for each model, one panel per parameter, each specimen's own value and
  the pooled value per material (log scale).

Failed rows are left out of the plots.
"""

import math
from pathlib import Path

from tissuesim.errors import TissueSimError
from tissuesim.outputs import Transaction
from tissuesim.units import parse_quantity, si_unit

MAX_LINES = 8
DIMENSIONS = (
    "length",
    "time",
    "rate",
    "force",
    "area",
    "angle",
    "frequency",
    "stiffness",
    "damping",
    "inverse_length",
)
PANEL = "tissue"


def as_number(values: list) -> tuple[list[float], str] | None:
    """Numeric x values [SI] and their axis unit, or None for categories."""
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return [float(v) for v in values], ""
    if not all(isinstance(v, str) for v in values):
        return None
    for dim in DIMENSIONS:
        try:
            return [parse_quantity(v, dim) for v in values], si_unit(dim)
        except TissueSimError:
            continue
    return None


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _panels(plt, n: int):
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(4 * cols + 1, 3 * rows + 0.5), squeeze=False, constrained_layout=True
    )
    flat = axes.ravel().tolist()
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def _key(v) -> str:
    return str(v)


def command_report(
    rows: list[dict], swept: tuple[str, ...], metric: str, folder: Path, tx: Transaction
) -> list[Path]:
    """One PNG per swept input into ``folder``; returns the files."""
    ok = [r for r in rows if r["status"] == "ok" and r.get(f"out.{metric}") is not None]
    varied = [s for s in swept if len({_key(r.get(f"in.{s}")) for r in ok}) > 1]
    panel = PANEL if PANEL in varied else None
    plt = _pyplot()
    written = []
    for x in [s for s in varied if s != panel]:
        others = [s for s in varied if s not in (x, panel)]
        groups = list(dict.fromkeys(_key(r.get(f"in.{panel}")) for r in ok)) if panel else [""]
        fig, axes = _panels(plt, len(groups))
        values = [r[f"in.{x}"] for r in ok]
        numeric = as_number(values)
        cats = list(dict.fromkeys(_key(v) for v in values))
        for ax, g in zip(axes, groups, strict=True):
            here = [r for r in ok if not panel or _key(r.get(f"in.{panel}")) == g]
            lines: dict[str, dict[float, list[float]]] = {}
            for r in here:
                label = ", ".join(f"{o}={r.get(f'in.{o}')}" for o in others)
                xv = as_number([r[f"in.{x}"]])[0][0] if numeric else cats.index(_key(r[f"in.{x}"]))
                lines.setdefault(label, {}).setdefault(xv, []).append(r[f"out.{metric}"])
            if len(lines) <= MAX_LINES:
                for label, pts in lines.items():
                    xs = sorted(pts)
                    ax.plot(xs, [sum(pts[v]) / len(pts[v]) for v in xs], "o-", label=label or None)
            else:  # many combinations: their median and range at each x
                merged: dict[float, list[float]] = {}
                for pts in lines.values():
                    for v, ys in pts.items():
                        merged.setdefault(v, []).extend(ys)
                xs = sorted(merged)
                ys = [sorted(merged[v]) for v in xs]
                ax.fill_between(
                    xs,
                    [y[0] for y in ys],
                    [y[-1] for y in ys],
                    alpha=0.3,
                    label=f"range over {len(lines)} combinations",
                )
                ax.plot(xs, [y[len(y) // 2] for y in ys], "o-", label="median")
            if numeric is None:
                ax.set_xticks(range(len(cats)), cats)
            elif min(numeric[0]) > 0 and max(numeric[0]) > 20 * min(numeric[0]):
                ax.set_xscale("log")  # rates, sizes spanning decades
            ax.set_title(g or metric, fontsize=9)
            unit = numeric[1] if numeric else ""
            ax.set_xlabel(f"{x} [{unit}]" if unit else x)
            ax.set_ylabel(metric)
            ax.grid(True, alpha=0.3)
        handles, labels = axes[0].get_legend_handles_labels()
        if labels:
            axes[0].legend(fontsize=7)
        fig.suptitle(f"{metric} against {x}" + (f", per {panel}" if panel else ""))
        path = folder / f"{metric}_vs_{x}.png"
        fig.savefig(tx.reserve(path), dpi=110, format="png")
        plt.close(fig)
        written.append(path)
    return written


def population_report(summary: dict, folder: Path, tx: Transaction) -> list[Path]:
    """One PNG per model: every parameter, specimens against the pooled fit, per material."""
    plt = _pyplot()
    written = []
    for model, materials in summary.items():
        names = list(dict.fromkeys(p for m in materials.values() for p in m["spread"]))
        if not names:
            continue
        fig, axes = _panels(plt, len(names))
        mats = list(materials)
        for ax, p in zip(axes, names, strict=True):
            for i, m in enumerate(materials.values()):
                for fixed in (True, False):  # hollow: the data left the value undetermined
                    own = [
                        s["params"][p]
                        for s in m["by_specimen"].values()
                        if (p not in s["undetermined"]) == fixed
                    ]
                    label = "specimen alone" + ("" if fixed else " (undetermined)")
                    ax.plot(
                        [i] * len(own),
                        own,
                        "o",
                        color="C0",
                        alpha=0.8,
                        mfc="C0" if fixed else "none",
                        label=label if i == 0 else None,
                    )
                if m["pooled"]:
                    ax.plot(
                        [i - 0.25, i + 0.25],
                        [m["pooled"]["params"][p]] * 2,
                        "-",
                        color="C3",
                        lw=2,
                        label="pooled" if i == 0 else None,
                    )
            ax.set_xticks(range(len(mats)), mats, fontsize=8)
            ax.set_yscale("log")
            cvs = [m["spread"][p]["cv"] for m in materials.values() if m["spread"].get(p)]
            spread = ", ".join(f"{100 * c:.2g} %" for c in cvs if c is not None)
            ax.set_title(f"{p} (specimen cv {spread})" if spread else p, fontsize=9)
            ax.grid(True, alpha=0.3)
        axes[0].legend(fontsize=7)
        fig.suptitle(f"{model}: parameters per specimen and pooled (SI)")
        path = folder / f"population_{model}.png"
        fig.savefig(tx.reserve(path), dpi=110, format="png")
        plt.close(fig)
        written.append(path)
    return written
