"""Matplotlib figures at the edge (never imported by the core)."""

from pathlib import Path

import numpy as np

from tissuesim.io import atomic_path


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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_t, ax_x) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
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
            ax.legend()
    if title:
        fig.suptitle(title)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
