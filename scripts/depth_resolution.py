"""How well the depth presses resolve a buried inclusion, against the force sensor.

For single-inclusion phantoms, one ideal press pair at the true centre
(tissuesim.active.depth.PRESS_DEPTHS), read again through a sensor of the thesis's
resolution (2.5 mN steps, one step of white noise) scaled by each factor, ``--draws``
times; the depth estimated on the true outline each time. Prints and saves (JSON) the
RMSE and the mean posterior sd per phantom and sensor: what the sensor, not the outline,
allows (docs/palpation-benchmark.md, section 4.1).

    python scripts/depth_resolution.py [--draws 12] [--scales 1,0.1] [--out depth.json]
"""

import argparse
import json
from datetime import UTC, datetime

import numpy as np

from tissuesim.active import depth as D
from tissuesim.active.phantoms import phantoms
from tissuesim.active.press import Presser, PressSetup
from tissuesim.machine import describe
from tissuesim.scan import IDEAL_SENSOR, ForceSensorModel
from tissuesim.scan.sensor import OPTOFORCE_CAPACITY, OPTOFORCE_RESOLUTION

PHANTOMS = ("single-d6-r8.2-z3", "single-d6-r8.2-z6", "single-d4-r8.2", "single-d6-r4.5")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--draws", type=int, default=12)
    ap.add_argument("--scales", default="1,0.1", help="sensor resolution and noise factors")
    ap.add_argument("--out", default="depth_resolution.json")
    args = ap.parse_args()
    by = {p.name: p for p in phantoms("single")}
    column = PressSetup().scene().grid.thickness
    rows = []
    for scale in (float(v) for v in args.scales.split(",")):
        step = OPTOFORCE_RESOLUTION * scale
        sensor = ForceSensorModel(step, step, OPTOFORCE_CAPACITY)
        setup = PressSetup(sensor=sensor)
        for name in PHANTOMS:
            ph = by[name]
            inc = ph.map.inclusions((20e-3, 20e-3))[0]
            c, region = np.asarray(inc["centre_m"]), inc["region"]
            presser = Presser(ph.map, PressSetup(sensor=IDEAL_SENSOR), np.random.default_rng(0))
            ideal = [D.curve_samples(presser.press(*c, depth=d).curve) for d in D.PRESS_DEPTHS]
            secant = D.healthy_secant(ph.map.base, setup)
            rng = np.random.default_rng(5)
            err, sd = [], []
            for _ in range(args.draws):
                curves = [(c, t, x, sensor.measure(f, rng)) for t, x, f in ideal]
                e = D.estimate_depth(curves, region, ph.map.base, setup, secant, column)
                err.append(e.mean - region.depth)
                sd.append(e.sd)
            row = {
                "phantom": name,
                "sensor_step_N": step,
                "true_depth_m": region.depth,
                "rmse_m": float(np.sqrt(np.mean(np.square(err)))),
                "mean_sd_m": float(np.mean(sd)),
                "draws": args.draws,
            }
            rows.append(row)
            print(
                f"{name:20s} sensor {step * 1e3:5.2f} mN: depth {region.depth * 1e3:.0f} mm, "
                f"RMSE {row['rmse_m'] * 1e3:.2f} mm, mean sd {row['mean_sd_m'] * 1e3:.2f} mm",
                flush=True,
            )
    meta = {
        "when": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": describe(),
        "press_depths_m": list(D.PRESS_DEPTHS),
    }
    with open(args.out, "w") as fh:
        json.dump({"meta": meta, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
