"""Benchmark the MuJoCo palpation: microseconds per 1 ms step, both contact paths, and peers.

tissuesim: the PSM drives a 30 mm flat punch into a 20 x 20 mm patch of
N x N distributed nonlinear Wiechert elements (Table 4.6 liver), 750 mm/min to
4 mm and held, 1 s simulated, for N = 16, 32, 64, 128; with the quasi-static
tissue (``--contact tissue``, the default) and with MuJoCo's contact pipeline
(``--contact mujoco``, shorter runs at 128: it is slow). Per step: median and
99th percentile of the wall time of each step (command, ``mj_step``, checks
and sensors), and the real-time factor of the whole run.

Peers, in the same run: the MuJoCo-contact path itself, and MuJoCo's native
``flexcomp`` soft body (a 3-D grid of N x N x 3 vertices, 5 mm layers, bottom
pinned, linear elasticity; MuJoCo 4 requires its ``discrete`` integrator for
flex elasticity at this step) under the same flat punch moved kinematically to
the same depth. The material models differ: this compares cost at equal
surface resolution.

Also: the default main job (``tissuesim palpate``, 12.4 s simulated, all its
outputs) as a subprocess, wall and CPU time including start-up, with the load average,
and rerun's and the plot's cost (``--main-job-only``: that measurement alone).

Goals (issue 11): 32 x 32 >= 10x real time, 64 x 64 >= 3x, 128 x 128 >= 1x;
tissue contact >= 10x faster than MuJoCo contact at 32 x 32; p99 <= 2x median;
the default main job <= 2.5 s of wall time (issue 22; 3 s in issue 11). The layer
(``--coupling layer``, issue 21): the PSM drives a 10 mm flat punch (inside the patch:
the layer continues beyond it) 2 mm into beef-liver-A (linear: the progressive liver
law is extrapolated far beyond its data under a punch's edge, docs/layer.md);
32 x 32 >= 5x real time with p99 < 1 ms, 64 x 64 >= 1x. One process at a time: run it
on a quiet machine. Prints and saves JSON.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from tissuesim import library, protocols
from tissuesim.indenters import Indenter
from tissuesim.machine import describe as describe_machine
from tissuesim.outputs import write_json
from tissuesim.palpation import Palpation, palpate
from tissuesim.scene import SceneSpec
from tissuesim.tissue import GridSpec

OUT = Path(__file__).resolve().parent / "results" / "bench_palpate.json"
PATCH = 0.02


def history(duration: float, depth: float = 4e-3) -> protocols.History:
    """750 mm/min to ``depth`` [m], held to ``duration`` [s]."""
    ramp = depth / (750e-3 / 60)
    return protocols.ramp_hold(depth, 750e-3 / 60, max(duration - ramp, 0.0), 1e-3)


def ours(
    n: int, contact: str, duration: float, arm: str = "psm", coupling: str = "columns"
) -> dict:
    if coupling == "layer":  # a 10 mm punch inside the patch, linear tissue (docs/layer.md)
        specific = library.get("beef-liver-A").specific_params()
        indenter, depth = Indenter("flat", 0.01), 2e-3
    else:
        specific = library.get("beef-liver-nonlinear-specific").specific_params()
        indenter, depth = Indenter("flat", 0.03), 4e-3
    grid = GridSpec(n, n, PATCH / n, coupling=coupling)
    spec = SceneSpec(arm=arm, indenter=indenter, grid=grid, contact=contact)
    job = Palpation(spec, specific, history(duration, depth))
    t0 = time.perf_counter()
    rec = palpate(job)
    total = time.perf_counter() - t0
    steps = rec.step_seconds
    median, p99 = 1e6 * float(np.median(steps)), 1e6 * float(np.percentile(steps, 99))
    return {
        "grid": n,
        "contact": contact,
        "coupling": coupling,
        "arm": arm,
        "indenter": f"{indenter.kind} {indenter.size * 1e3:g} mm",
        "depth_m": depth,
        "simulated_s": rec.steps * rec.timestep,
        "us_per_step_median": median,
        "us_per_step_p99": p99,
        "p99_over_median": p99 / median,
        "real_time_factor": rec.real_time_factor,
        "peak_force_N": float(rec["force_N"].max()),
        "build_and_run_s": total,
    }


def flexcomp(n: int, steps: int) -> dict:
    s = PATCH / (n - 1)
    radius = min(2e-4, 0.25 * s)  # MuJoCo: spacing must exceed the vertex size
    xml = f"""<mujoco><option timestep="0.001" integrator="discrete"/><worldbody>
      <body name="punch" mocap="true" pos="0 0 0.0055"><geom name="face" type="box"
        size="0.015 0.015 0.0025"/></body>
      <flexcomp name="soft" type="grid" count="{n} {n} 3" spacing="{s} {s} 0.005"
        pos="0 0 -0.005" dim="3" radius="{radius}" mass="0.008">
        <edge equality="false"/><elasticity young="2e4" poisson="0.45" damping="0.001"/>
        <contact selfcollide="none"/><pin gridrange="0 0 0 {n - 1} {n - 1} 0"/>
      </flexcomp></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    h = history(1.0)
    depth = np.interp(np.arange(steps) * 1e-3, h.t, h.x)
    times = np.empty(steps)
    for k in range(steps):
        t0 = time.perf_counter()
        data.mocap_pos[0, 2] = 0.0055 - 0.0005 - depth[k]
        mujoco.mj_step(model, data)
        times[k] = time.perf_counter() - t0
    return {
        "grid": n,
        "layers": 3,
        "steps": steps,
        "us_per_step_median": 1e6 * float(np.median(times)),
        "us_per_step_p99": 1e6 * float(np.percentile(times, 99)),
        "mujoco_warnings": data.warning.number.tolist(),
    }


def _child_cpu_s() -> float:
    """[s] user + system CPU time of the finished child processes so far."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main_job(repeats: int) -> dict:
    """``tissuesim palpate`` on its defaults in a fresh folder, with all its outputs and
    without the recording and the plot: wall and CPU (user + system, every thread, and
    the writer process that draws the plot and records) time [s] with start-up, and the
    load average (1 min) before each run. On a shared machine the wall time follows the
    load; the CPU time much less."""
    exe = Path(sys.executable).with_name("tissuesim")
    # as on a user's machine: bytecode cached (some sandboxes set PYTHONDONTWRITEBYTECODE)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    subprocess.run([str(exe), "--version"], check=True, capture_output=True, env=env)
    runs: dict[str, dict[str, list]] = {"all": {}, "off": {}}
    for _ in range(repeats):
        for argv, key in (([], "all"), (["--rerun", "off", "--no-plot"], "off")):
            with tempfile.TemporaryDirectory() as tmp:
                load, cpu, t0 = os.getloadavg()[0], _child_cpu_s(), time.perf_counter()
                subprocess.run(
                    [str(exe), "palpate", *argv], cwd=tmp, check=True, capture_output=True, env=env
                )
                wall = time.perf_counter() - t0
                for name, value in (("wall", wall), ("cpu", _child_cpu_s() - cpu), ("load", load)):
                    runs[key].setdefault(name, []).append(value)
    all_, off = runs["all"], runs["off"]
    return {
        "command": "tissuesim palpate",
        "wall_s": all_["wall"],
        "cpu_s": all_["cpu"],
        "load_1min": all_["load"],
        "wall_s_median": float(np.median(all_["wall"])),
        "cpu_s_median": float(np.median(all_["cpu"])),
        "without_rerun_and_plot_s_median": float(np.median(off["wall"])),
        "without_rerun_and_plot_cpu_s_median": float(np.median(off["cpu"])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--grids", type=int, nargs="+", default=[16, 32, 64, 128])
    parser.add_argument("--duration", type=float, default=1.0, help="simulated seconds")
    parser.add_argument("--repeats", type=int, default=3, help="runs of the main job")
    parser.add_argument(
        "--main-job-only",
        action="store_true",
        help="measure the main job only (print its JSON, save nothing)",
    )
    parser.add_argument(
        "--layer-grids",
        type=int,
        nargs="*",
        default=[32, 64],
        help="grids of the layer rows (PSM, 10 mm punch, beef-liver-A)",
    )
    args = parser.parse_args()
    if args.main_job_only:
        print(json.dumps(main_job(args.repeats), indent=2))
        return
    ours(8, "tissue", 0.05)  # warm-up: loads the compiled code (0.4 s) outside every row
    ours(8, "mujoco", 0.05)
    rows = []
    for n in args.grids:
        for contact in ("tissue", "mujoco"):
            duration = args.duration if (contact == "tissue" or n <= 64) else 0.3
            rows.append(ours(n, contact, duration))
            print(json.dumps(rows[-1]), flush=True)
        rows.append(ours(n, "tissue", args.duration, arm="mocap"))
        print(json.dumps(rows[-1]), flush=True)
    ours(8, "tissue", 0.05, coupling="layer")  # warm-up of the layer's compiled code
    for n in args.layer_grids:
        rows.append(ours(n, "tissue", args.duration, coupling="layer"))
        print(json.dumps(rows[-1]), flush=True)
    peers = []
    for n in (g for g in args.grids if g <= 64):
        peers.append(flexcomp(n, 1000 if n <= 16 else 200 if n <= 32 else 20))
        print(json.dumps(peers[-1]), flush=True)
    job = main_job(args.repeats)
    print(json.dumps(job), flush=True)

    def row(n, contact, arm="psm", coupling="columns"):
        key = (n, contact, arm, coupling)
        return next(r for r in rows if (r["grid"], r["contact"], r["arm"], r["coupling"]) == key)

    speedups = {}
    for n in args.grids:
        entry = {
            "vs_mujoco_contact": row(n, "mujoco")["us_per_step_median"]
            / row(n, "tissue")["us_per_step_median"]
        }
        peer = next((p for p in peers if p["grid"] == n), None)
        if peer:
            mine = row(n, "tissue")["us_per_step_median"]
            entry["vs_flexcomp"] = peer["us_per_step_median"] / mine
        speedups[str(n)] = entry
    goals = {
        "real_time_factor": {"32": 10.0, "64": 3.0, "128": 1.0},
        "vs_mujoco_contact_32": 10.0,
        "p99_over_median_max": 2.0,
        "main_job_wall_s": 2.5,
    }
    met = {
        f"real_time_{n}": row(int(n), "tissue")["real_time_factor"] >= g
        for n, g in goals["real_time_factor"].items()
        if int(n) in args.grids
    }
    if 32 in args.grids:
        met["vs_mujoco_contact_32"] = speedups["32"]["vs_mujoco_contact"] >= 10.0
    met["p99_over_median"] = all(
        r["p99_over_median"] <= 2.0
        for r in rows
        if r["contact"] == "tissue" and r["coupling"] == "columns"
    )
    # issue 21: the layer at 32 x 32 >= 5x real time with p99 < 1 ms, at 64 x 64 >= 1x
    for n, goal in ((32, 5.0), (64, 1.0)):
        if n in args.layer_grids:
            layer = row(n, "tissue", coupling="layer")
            met[f"layer_real_time_{n}"] = layer["real_time_factor"] >= goal
            if n == 32:
                met["layer_p99_32_below_1ms"] = layer["us_per_step_p99"] < 1000.0
    met["main_job"] = job["wall_s_median"] <= goals["main_job_wall_s"]
    result = {
        "benchmark": "bench_palpate",
        "machine": describe_machine(),
        "tissuesim": rows,
        "flexcomp": peers,
        "main_job": job,
        "speedups": speedups,
        "goals": goals,
        "goals_met": met,
    }
    write_json(args.out, result)
    print(json.dumps({"speedups": speedups, "goals_met": met}, indent=2))


if __name__ == "__main__":
    main()
