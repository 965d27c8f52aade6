"""The two contact paths side by side: the quasi-static tissue against MuJoCo's contact.

Same job for both (kinematic indenter, Table 4.6 liver, 100 mm/min to
``--depth`` and held): the flat punch (30 mm, larger than the patch), the
30 mm wedge (30 deg) and a 5 mm sphere, each without and with lateral
coupling. MuJoCo's nodes are spheres of radius 0.1 cell whose tops are the
surface; the quasi-static nodes are points. Reported per case: peak force,
the largest difference at hold and over the whole run (fraction of peak),
and the cost per step of each path. Prints and saves JSON and a PNG of the
curves.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from tissuesim import library, protocols
from tissuesim.indenters import Indenter
from tissuesim.outputs import write_json
from tissuesim.palpation import Palpation, palpate
from tissuesim.scene import SceneSpec
from tissuesim.tissue import GridSpec

OUT = Path(__file__).resolve().parent / "results" / "compare_contact.json"
INDENTERS = {
    "flat": Indenter("flat", 0.03),
    "wedge": Indenter("wedge", 0.03),
    "sphere": Indenter("sphere", 0.005),
}


def case(kind: str, lateral: float, n: int, depth: float, hold: float) -> dict:
    specific = library.get("beef-liver-nonlinear-specific").specific_params()
    history = protocols.ramp_hold(depth, 100e-3 / 60, hold, 1e-3)
    grid = GridSpec(n, n, 0.02 / n, lateral=lateral)
    runs = {}
    for contact in ("tissue", "mujoco"):
        spec = SceneSpec(arm="mocap", indenter=INDENTERS[kind], grid=grid, contact=contact)
        runs[contact] = palpate(Palpation(spec, specific, history))
    a, b = runs["tissue"], runs["mujoco"]
    peak = float(a["force_N"].max())
    on = a.t >= history.knots_t[1] + 0.1
    diff = np.abs(a["force_N"] - np.interp(a.t, b.t, b["force_N"]))
    return {
        "indenter": kind,
        "lateral_N_per_m": lateral,
        "grid": n,
        "peak_force_N": peak,
        "hold_difference_of_peak": float(diff[on].max() / peak),
        "run_difference_of_peak": float(diff.max() / peak),
        "us_per_step": {c: 1e6 * float(np.median(r.step_seconds)) for c, r in runs.items()},
        "curves": {c: (r.t, r["force_N"]) for c, r in runs.items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--grid", type=int, default=24, help="nodes per side")
    parser.add_argument("--depth", type=float, default=3e-3, help="depth [m]")
    parser.add_argument("--hold", type=float, default=1.0, help="hold [s]")
    parser.add_argument("--lateral", type=float, default=0.5, help="coupled cases' tension [N/m]")
    args = parser.parse_args()
    rows = []
    for kind in INDENTERS:
        for lateral in (0.0, args.lateral):
            rows.append(case(kind, lateral, args.grid, args.depth, args.hold))
            print(json.dumps({k: v for k, v in rows[-1].items() if k != "curves"}))
    _plot(args.out.with_suffix(".png"), rows)
    write_json(
        args.out,
        {
            "script": "compare_contact",
            "cases": [{k: v for k, v in r.items() if k != "curves"} for r in rows],
        },
    )


def _plot(path: Path, rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
    for ax, r in zip(axes.T.ravel(), rows, strict=True):
        for contact, style in (("tissue", "-"), ("mujoco", "--")):
            t, f = r["curves"][contact]
            ax.plot(t, f, style, label=f"{contact} contact")
        ax.set_title(f"{r['indenter']}, T = {r['lateral_N_per_m']:g} N/m", fontsize=9)
        ax.set_ylabel("force [N]")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)


if __name__ == "__main__":
    main()
