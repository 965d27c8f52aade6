"""Contact mechanics of the distributed tissue against closed forms and a finite-element code.

For each coupling the issue asks about (``columns``, the thesis's independent
columns, and ``layer``, the surface of a bonded layer of the tissue's
material), through the MuJoCo scene with a kinematic indenter:

- the half-space limit (a 1 m thick layer) for a linear viscoelastic tissue
  (beef-liver-A, Table 4.3 per m^2) under one depth history: the force ratio of
  spheres of radius 8 and 2 mm (Lee-Radok: ``sqrt(R)``, 2) and of square punches
  of side 8 and 2 mm (their size, 4), and magnitudes against Lee and Radok's
  hereditary integral of Hertz and against King's square punch;
- thin layers: an elastic paraboloid against Dimitriadis et al. (2002);
- the identification plate (larger than the patch): layer over columns;
- the thesis's wedge (30 mm, 30 deg, 6 mm into 20 mm): the half-width of the
  affected surface that emerges, against the 16 mm the thesis read from video;
- grid convergence in 2-D: a sphere's force against its offset by fractions
  of a cell, and a 2 mm punch moved by 0.16 mm;
- the finite-element reference of the tests (``tests/fem_layer.py``, scikit-fem,
  axisymmetric, when it is importable): sphere and circular punch on a 20 mm
  bonded layer at three rates.

Prints and saves JSON (``scripts/results/bench_contact_mechanics.json``).
"""

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from tissuesim import library, protocols, scene
from tissuesim.indenters import Indenter
from tissuesim.machine import describe as describe_machine
from tissuesim.outputs import write_json
from tissuesim.palpation import Palpation, palpate
from tissuesim.rheology import KelvinVoigt
from tissuesim.tissue import GridSpec
from tissuesim.tissue.layer import Layer

OUT = Path(__file__).resolve().parent / "results" / "bench_contact_mechanics.json"
H = 0.02  # [m] the specimens' height
LINEAR = library.get("beef-liver-A").specific_params()


def press(indenter, history, tissue, n, side, coupling, thickness=H, at=(0.0, 0.0)):
    grid = GridSpec(n, n, side / n, thickness=thickness, coupling=coupling)
    spec = scene.SceneSpec(arm="mocap", indenter=indenter, grid=grid)
    return palpate(Palpation(spec, tissue, history, frames_every=100, at=at))


def modulus(age):
    """Uniaxial relaxation modulus [Pa] of beef-liver-A (Wiechert, per m^2, times H)."""
    p = LINEAR
    return H * (p.k0 + p.k1 * np.exp(-age * p.k1 / p.b1) + p.k2 * np.exp(-age * p.k2 / p.b2))


def hereditary(t, load):
    """int E(t - s) d load(s), by increments at mid-steps."""
    inc = np.diff(load, prepend=0.0)
    mid = t - np.diff(t, prepend=t[0]) / 2
    return np.array([(modulus(tk - mid[: k + 1]) * inc[: k + 1]).sum() for k, tk in enumerate(t)])


def half_space(n: int) -> dict:
    history = protocols.ramp_hold(0.3e-3, 1e-3, 0.5, 1e-3)
    out = {}
    for coupling in ("columns", "layer"):
        spheres, punches = {}, {}
        for R in (2e-3, 8e-3):
            rec = press(Indenter("sphere", R), history, LINEAR, n, 0.016, coupling, thickness=1.0)
            lee_radok = 4 * math.sqrt(R) / (3 * 0.75) * hereditary(rec.t, rec["depth_m"] ** 1.5)
            spheres[R] = (rec["force_N"], lee_radok)
        for side in (2e-3, 8e-3):
            rec = press(Indenter("flat", side), history, LINEAR, n, 0.016, coupling, thickness=1.0)
            king = 1.012 * 2 / 0.75 * side / math.sqrt(math.pi) * hereditary(rec.t, rec["depth_m"])
            punches[side] = (rec["force_N"], king)
        out[coupling] = {
            "sphere_force_ratio_R8_over_R2": float(spheres[8e-3][0][-1] / spheres[2e-3][0][-1]),
            "sphere_vs_lee_radok_hertz": {
                f"R{R * 1e3:g}mm": float(f[-1] / ref[-1] - 1) for R, (f, ref) in spheres.items()
            },
            "punch_force_ratio_8_over_2mm": float(punches[8e-3][0][-1] / punches[2e-3][0][-1]),
            "punch_vs_king": {
                f"{s * 1e3:g}mm": float(f[-1] / ref[-1] - 1) for s, (f, ref) in punches.items()
            },
        }
    out["reference"] = {"sphere_ratio": 2.0, "punch_ratio": 4.0, "grid": n, "patch_m": 0.016}
    return out


def thin_layers() -> dict:
    spring = KelvinVoigt(k=5e5, b=1e-6)  # E = 10 kPa, elastic
    R, d, n = 5e-3, 0.1e-3, 48
    a = math.sqrt(R * d)
    rows = []
    for chi in (0.1, 0.2, 0.3, 0.45):
        rec = press(
            Indenter("sphere", R),
            protocols.ramp_hold(d, 1e-4, 0.05, 1e-3),
            spring,
            n,
            5 * a,
            "layer",
            thickness=a / chi,
        )
        series = 1 + 1.133 * chi + 1.283 * chi**2 + 0.769 * chi**3 + 0.0975 * chi**4
        dimitriadis = 16 * spring.k * H / 9 * math.sqrt(R) * d**1.5 * series
        rows.append({"chi": chi, "vs_dimitriadis": float(rec["force_N"][-1] / dimitriadis - 1)})
    return {"sphere_R_m": R, "depth_m": d, "rows": rows}


def identification() -> dict:
    """The plate larger than the patch, which the layer refuses: what it would give, by the
    operator alone (a square punch of the patch's size on the layer) over the columns'."""
    n, side, d = 16, 0.02, 1e-3
    layer = Layer(n, n, side / n, H, 0.5, H)
    x, lower = np.zeros(n * n), np.zeros(n * n)
    layer.contact(
        np.full(n * n, d), x, np.ones(n * n, bool), lower, lambda m: None, lambda x, a: None
    )
    # a linear node law k: the layer's force k sum(x) cell^2 over the columns' k side^2 d
    return {
        "layer_over_columns": float(x.sum()) * layer.cell**2 / (side * side * d),
        "note": "refused by the scene: the layer continues beyond the patch unloaded",
    }


def wedge(n: int) -> dict:
    history = protocols.ramp_hold(6e-3, 100e-3 / 60, 0.05, 1e-3)
    rec = press(Indenter("wedge", 0.03), history, LINEAR, n, 0.048, "layer")
    u = rec.frames[-1].reshape(n, n)
    y = GridSpec(n, n, 0.048 / n).node_xy()[:, 1].reshape(n, n)[:, 0]
    across = u[:, n // 2]
    right = y > 0
    crossing = float(y[right][np.argmax(across[right] < 0)])
    return {
        "grid": n,
        "patch_m": 0.048,
        "zero_crossing_m": crossing,
        "thesis_rho_m": 0.016,
        "max_rise_m": float(-across.min()),
    }


def offsets(n: int) -> dict:
    history = protocols.ramp_hold(0.5e-3, 1e-3, 0.05, 1e-3)
    out = {}
    for coupling in ("columns", "layer"):
        cell = 0.02 / n
        sphere = [
            press(Indenter("sphere", 3e-3), history, LINEAR, n, 0.02, coupling, at=(f * cell, 0.0))[
                "force_N"
            ][-1]
            for f in (0, 0.25, 0.5)
        ]
        punch = [
            press(Indenter("flat", 2e-3), history, LINEAR, n, 0.02, coupling, at=(dx, 0.0))[
                "force_N"
            ][-1]
            for dx in (0.0, 0.16e-3)
        ]
        out[coupling] = {
            "sphere_force_spread_over_quarter_cells": float(np.ptp(sphere) / np.mean(sphere)),
            "punch_2mm_moved_0.16mm_change": float(punch[1] / punch[0] - 1),
        }
    return {"grid": n, **out}


def fem() -> dict | None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    try:
        import fem_layer  # noqa: F401 - the tests' reference
    except ImportError as exc:
        return {"skipped": f"tests/fem_layer.py not importable: {exc}"}
    from test_layer_fem import compare_with_fem  # the test's comparison, at benchmark size

    return compare_with_fem(fine=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--grid", type=int, default=64, help="nodes a side for the half-space")
    args = parser.parse_args()
    result = {"benchmark": "bench_contact_mechanics", "machine": describe_machine()}
    for name, job in (
        ("half_space", lambda: half_space(args.grid)),
        ("thin_layers", thin_layers),
        ("identification_plate", identification),
        ("wedge", lambda: wedge(64)),
        ("offsets", lambda: offsets(32)),
        ("fem", fem),
    ):
        result[name] = job()
        print(json.dumps({name: result[name]}), flush=True)
    write_json(args.out, result)


if __name__ == "__main__":
    main()
