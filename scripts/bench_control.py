"""Benchmark the force controller: cost per 1 ms control step and the LMI solve time.

Per step (microseconds): the TP weights, the PDC gain blend, c0 and u_eq from
the reference model (the controller's own arithmetic), measured over a
grasp-hold-release run; beside it the plant and reference-model element steps
of the same run (the peer cost of simulating the tissue). LMI design: the
stability and the LQ variants (cvxpy + Clarabel). Prints and saves JSON.
"""

import argparse
import time
from pathlib import Path

import numpy as np

from tissuesim import library
from tissuesim.control import closed_loop, pdc, qlpv, tp
from tissuesim.machine import describe as describe_machine
from tissuesim.outputs import write_json

OUT = Path(__file__).resolve().parent / "results" / "bench_control.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    plant = library.get("beef-liver-nonlinear").model_params()
    model = tp.transform(qlpv.force_error_system, [qlpv.TABLE_5_1_C0])
    vertices = [(S[:, :1], S[:, 1:]) for S in model.vertices()]
    designs = {}
    for name, lq in (("stability", False), ("lq", True)):
        t0 = time.perf_counter()
        gains = pdc.design(vertices, lq=lq)
        designs[name] = {
            "wall_s": time.perf_counter() - t0,
            "solver_s": gains.solve_time_s,
            "gains": gains.gains.ravel().tolist(),
        }
    gains = pdc.design(vertices)
    run = closed_loop.simulate(plant, model, gains, "nominal")
    x0, n = run.depth, run.t.size - 1
    x1 = x0 * 0.5  # representative virtual points for timing the controller arithmetic
    t0 = time.perf_counter()
    for k in range(n):
        c0, c1, c2 = qlpv.tangents(plant, x0[k], x1[k], x1[k])
        c0 = float(np.clip(c0, *qlpv.TABLE_5_1_C0))
        r1, r2 = qlpv.branch_rates(plant, x0[k], x1[k], x1[k])
        u_eq = -(r1 * c1 + r2 * c2) / c0
        gains.gain(model.vertex_weights([c0])) @ np.array([1e-3]) + u_eq
    controller_us = 1e6 * (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    closed_loop.simulate(plant, model, gains, "nominal")
    loop_us = 1e6 * (time.perf_counter() - t0) / n
    result = {
        "benchmark": "bench_control",
        "machine": describe_machine(),
        "controller_us_per_step": controller_us,
        "closed_loop_us_per_step": loop_us,
        "lmi_design": designs,
        "steps": n,
    }
    write_json(args.out, result)
    print(result)


if __name__ == "__main__":
    main()
