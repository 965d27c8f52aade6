"""The wedge ("line") indenter of thesis section 4.3.3: MuJoCo grid against the prescribed shape.

The thesis pressed a 30 mm, 30 deg wedge into beef-liver slabs at constant
rate to 6 mm (Table 4.7: 5-40 mm/min), cells of 0.1 mm, and modelled the
surface as a quadratic of affected radius rho (Eqs. 4.18-4.20; the raw text
suggests rho = 16 mm, uncertain). Here, at 40 mm/min to 6 mm with the Table
4.6 liver set:

- reference A: the thesis's quadratic profile, rho = 16 mm;
- reference B: the surface the wedge itself imposes when nothing couples the
  nodes (no lateral forces: the thesis's own assumption, taken literally);
- MuJoCo: the distributed grid under the wedge (quasi-static tissue contact by
  default, ``--contact mujoco`` for MuJoCo's), lateral coupling off and on
  (surface tensions T, N/m).
Reported: force per metre of wedge at 2, 4 and 6 mm and the affected width
(nodes deeper than 1 % of the wedge's depth). A strip of 4 cells along the
wedge stands for its length (uniform along it, as the thesis assumes).
Prints and saves JSON.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from tissuesim import library, prescribed_shape, protocols
from tissuesim.indenters import Indenter
from tissuesim.outputs import write_json
from tissuesim.palpation import Palpation, palpate
from tissuesim.scene import SceneSpec
from tissuesim.tissue import GridSpec

OUT = Path(__file__).resolve().parent / "results" / "compare_wedge.json"
RATE = 40e-3 / 60
DEPTH = 6e-3
RHO = 0.016
NX = 4


def at_depths(depth, force, length):
    return {
        f"{d * 1e3:g}mm": float(np.interp(d, depth, force) / length) for d in (2e-3, 4e-3, 6e-3)
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--cell", type=float, default=1e-4, help="node spacing [m]")
    parser.add_argument("--half-width", type=float, default=0.02, help="patch half-width [m]")
    parser.add_argument("--tensions", type=float, nargs="+", default=[0.0, 0.5, 2.0])
    parser.add_argument("--contact", default="tissue", choices=["tissue", "mujoco"])
    args = parser.parse_args()
    specific = library.get("beef-liver-nonlinear-specific").specific_params()
    history = protocols.ramp(DEPTH, RATE, 1e-3)
    cell, ny = args.cell, 2 * int(round(args.half_width / args.cell))
    length = NX * cell
    wedge = Indenter("wedge", 0.03)

    result = {
        "script": "compare_wedge",
        "rate_m_s": RATE,
        "cell_m": cell,
        "nodes_across": ny,
        "contact": args.contact,
    }
    f_quad, d_quad = prescribed_shape.line_force(
        specific, history, prescribed_shape.quadratic_profile(RHO), cell, ny, length
    )
    f_v, d_v = prescribed_shape.line_force(
        specific,
        history,
        prescribed_shape.wedge_profile(wedge.angle),
        cell,
        ny,
        length,
    )
    width = lambda d: float(cell * np.sum(d > 0.01 * DEPTH))  # noqa: E731
    result["reference_quadratic_rho_16mm"] = {
        "force_per_m": at_depths(history.x, f_quad, length),
        "affected_width_m": width(d_quad[-1]),
    }
    result["reference_no_coupling"] = {
        "force_per_m": at_depths(history.x, f_v, length),
        "affected_width_m": width(d_v[-1]),
    }
    result["scene"] = []
    for T in args.tensions:
        grid = GridSpec(NX, ny, cell, lateral=T)
        rec = palpate(
            Palpation(
                SceneSpec(arm="mocap", indenter=wedge, grid=grid, contact=args.contact),
                specific,
                history,
                frames_every=max(1, len(history.t) // 20),
            )
        )
        across = rec.frames[-1].reshape(ny, NX)[:, NX // 2]
        row = {
            "lateral_N_per_m": T,
            "force_per_m": at_depths(rec["depth_m"], rec["force_N"], length),
            "affected_width_m": width(across),
            "us_per_step": 1e6 * float(np.median(rec.step_seconds)),
        }
        result["scene"].append(row)
        print(json.dumps(row))
    write_json(args.out, result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
