"""Benchmark the nonlinear Wiechert engine against scipy's LSODA.

A 60 s ramp-and-hold (750 mm/min to 4 mm, Table 4.4 nonlinear set) at 1 kHz:
- one element: tissuesim's step loop versus ``solve_ivp(method="LSODA")`` at
  the loosest tolerance that reaches the same accuracy (<= 1e-4 of the peak
  force against a tight Radau reference), in the same run;
- 16 384 elements at once (a 128 x 128 grid): microseconds per 1 ms step.
Goals (issue 2): one element at least as fast as LSODA at equal accuracy;
16 384 elements <= 200 us per step. Prints and saves JSON.
"""

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from tissuesim import library, protocols
from tissuesim.machine import describe as describe_machine
from tissuesim.outputs import write_json
from tissuesim.rheology import Elements
from tissuesim.rheology.reference import reference_force
from tissuesim.simulate import simulate

OUT = Path(__file__).resolve().parent / "results" / "bench_rheology.json"


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--elements", type=int, default=16384)
    parser.add_argument("--grid-steps", type=int, default=3000, help="steps timed for the grid")
    args = parser.parse_args()

    params = library.get("beef-liver-nonlinear").model_params()
    history = protocols.ramp_hold(4e-3, 750e-3 / 60, 60.0, 1e-3)
    peak_ref = reference_force(params, history, method="Radau", rtol=1e-11, atol=1e-15)
    scale = np.max(np.abs(peak_ref))

    ours_time = _best(lambda: simulate(params, history), 3)
    ours_err = np.max(np.abs(simulate(params, history).force - peak_ref)) / scale

    lsoda = None
    for rtol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
        f = reference_force(params, history, method="LSODA", rtol=rtol, atol=rtol * 1e-3)
        err = np.max(np.abs(f - peak_ref)) / scale
        if err <= 1e-4:
            t = _best(
                lambda r=rtol: reference_force(params, history, "LSODA", rtol=r, atol=r * 1e-3), 3
            )
            lsoda = {"rtol": rtol, "time_s": t, "max_rel_deviation": float(err)}
            break

    n = args.elements
    net = params.network().tile(n)
    elements = Elements(net)
    x = np.empty(n)
    steps = min(args.grid_steps, history.t.size - 1)
    for i in range(50):  # warm-up
        x.fill(history.x[i])
        elements.step(x, 1e-3)
    elements.reset()
    t0 = time.perf_counter()
    for i in range(1, steps + 1):
        x.fill(history.x[i])
        elements.step(x, 1e-3)
    per_step = (time.perf_counter() - t0) / steps

    result = {
        "benchmark": "bench_rheology",
        "machine": describe_machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "history": {
            "protocol": "ramp-hold 750 mm/min to 4 mm, 60 s hold",
            "samples": int(history.t.size),
        },
        "one_element": {
            "tissuesim_time_s": ours_time,
            "tissuesim_max_rel_deviation": float(ours_err),
            "lsoda_at_equal_accuracy": lsoda,
            "speed_ratio_vs_lsoda": None if lsoda is None else lsoda["time_s"] / ours_time,
            "goal": "at least as fast as LSODA at <= 1e-4 relative",
        },
        "many_elements": {
            "elements": n,
            "us_per_step": per_step * 1e6,
            "steps_timed": steps,
            "goal_us_per_step": 200.0,
            "meets_goal": per_step * 1e6 <= 200.0,
        },
    }
    print(json.dumps(result, indent=2))
    write_json(args.out, result)


if __name__ == "__main__":
    main()
