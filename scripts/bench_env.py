"""Benchmark tissuesim/Palpate-v0: environment steps per second at the physics rate, and what
a tissue map costs over the uniform grid.

Environment: ``gymnasium.make("tissuesim/Palpate-v0", grid=N, arm=ARM, control_period=1)``
(Gymnasium's wrappers included, as a training loop sees it) and the unwrapped environment,
stepped with a fixed sequence of random actions after a warm-up; N = 32 and 64, the
kinematic indenter and the PSM. One step = one 1 ms physics step. The in-run peer: the
same kind of physics through :meth:`Session.run` (the kinematic driver along a recorded
path with the default read-outs), the loop the environment does not use.

Map cost: microseconds per physics step of the kinematic indenter pressing and sliding a
3 mm sphere over the N x N liver with (a) the uniform specific parameters, (b) the
``liver-metastasis`` map (a disc with a smooth edge: a few dozen distinct parameter sets),
(c) a worst case: a greyscale image of random grey levels over the whole patch (every node
its own parameter set).

Goal (issue 13): >= 5000 environment steps per second at 32 x 32 on one core. One process
at a time: run it on a quiet machine. Prints and saves JSON.
"""

import argparse
import json
import time
from pathlib import Path

import gymnasium
import numpy as np

import tissuesim.envs  # noqa: F401  (registers tissuesim/Palpate-v0)
from tissuesim import library
from tissuesim.drivers.kinematic import KinematicDriver
from tissuesim.drivers.path import ContactPath
from tissuesim.indenters import Indenter
from tissuesim.machine import describe as describe_machine
from tissuesim.outputs import write_json
from tissuesim.rheology.elements import kernel_params
from tissuesim.scene import SceneSpec
from tissuesim.session import Session
from tissuesim.tissue import GridSpec, map_file
from tissuesim.tissue.maps import TissueMap
from tissuesim.tissue.regions import Image

OUT = Path(__file__).resolve().parent / "results" / "bench_env.json"
PATCH = 0.02
GOAL_STEPS_PER_S_32 = 5000.0


def env_rate(n: int, arm: str, steps: int, repeats: int, wrapped: bool) -> dict:
    """Steps per second of the environment (median of ``repeats`` runs of ``steps``)."""
    env = gymnasium.make("tissuesim/Palpate-v0", grid=n, arm=arm, control_period=1, time_budget=1e6)
    target = env if wrapped else env.unwrapped
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 5)).astype(np.float32)
    actions[:, 0] = np.abs(actions[:, 0])  # mostly pressing: the tissue is in contact
    rates = []
    for r in range(repeats):
        target.reset(seed=r)
        for a in actions[:200]:  # warm-up (compiled kernels are cached on disk)
            target.step(a)
        t0 = time.perf_counter()
        for a in actions:
            target.step(a)
        rates.append(steps / (time.perf_counter() - t0))
    contact = env.unwrapped.tissue.in_contact.sum()
    env.close()
    return {
        "grid": n,
        "arm": arm,
        "wrapped": wrapped,
        "steps": steps,
        "repeats": repeats,
        "steps_per_s_median": float(np.median(rates)),
        "steps_per_s": rates,
        "nodes_in_contact_at_end": int(contact),
    }


def press_and_slide(spec: SceneSpec, duration: float) -> ContactPath:
    """The probe pressed 3 mm at 750 mm/min then slid 6 mm at 5 mm/s, every 1 ms."""
    t = np.arange(0.0, duration + 5e-4, 1e-3)
    depth = np.minimum(t * 750e-3 / 60, 3e-3)
    x = np.clip((t - 0.3) * 5e-3, 0.0, 6e-3) - 3e-3
    p = np.column_stack([x, np.zeros_like(t), -depth]) + [*spec.patch_center, 0.0]
    p[0, 2] = 0.0
    return ContactPath(t, p)


def map_cost(n: int, duration: float, repeats: int) -> list[dict]:
    """Microseconds per physics step [us] of one session per tissue (median of repeats)."""
    liver = library.get("beef-liver-nonlinear-specific").specific_params()
    grid = GridSpec(n, n, PATCH / n)
    spec = SceneSpec(arm="mocap", indenter=Indenter("sphere", 0.003), grid=grid, clearance=0.0)
    noise = np.random.default_rng(1).uniform(0.0, 1.0, (n, n))
    tissues = {
        "uniform": liver,
        "liver-metastasis map": map_file.load("liver-metastasis").network(grid),
        "random image map (every node distinct)": TissueMap(
            liver, (Image(stiffness_scale=4.0, values=noise),)
        ).network(grid),
    }
    Session(spec, liver).run(KinematicDriver(press_and_slide(spec, duration)))  # warm-up
    medians: dict[str, list[float]] = {name: [] for name in tissues}
    for _ in range(repeats):  # round robin: a tissue measured first runs slower (measured)
        for name, tissue in tissues.items():
            rec = Session(spec, tissue).run(KinematicDriver(press_and_slide(spec, duration)))
            medians[name].append(1e6 * float(np.median(rec.step_seconds)))
    rows = []
    for name, tissue in tissues.items():
        sets = 1 if name == "uniform" else kernel_params(tissue)[0].shape[1]
        rows.append(
            {
                "grid": n,
                "tissue": name,
                "distinct_parameter_sets": sets,
                "us_per_step_median": float(np.median(medians[name])),
                "us_per_step_runs": medians[name],
            }
        )
    base = rows[0]["us_per_step_median"]
    for r in rows:
        r["cost_over_uniform"] = r["us_per_step_median"] / base - 1.0
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--grids", type=int, nargs="+", default=[32, 64])
    parser.add_argument("--steps", type=int, default=20000, help="environment steps per run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--duration", type=float, default=1.5, help="simulated seconds of each map-cost session"
    )
    args = parser.parse_args()
    envs, costs = [], []
    for n in args.grids:
        for arm in ("mocap", "psm"):
            for wrapped in (True, False):
                envs.append(env_rate(n, arm, args.steps, args.repeats, wrapped))
                print(json.dumps(envs[-1]), flush=True)
        rows = map_cost(n, args.duration, args.repeats)
        costs += rows
        for r in rows:
            print(json.dumps(r), flush=True)
    sessions = {
        str(r["grid"]): 1e6 / r["us_per_step_median"] for r in costs if r["tissue"] == "uniform"
    }
    best = {f"{r['grid']}/{r['arm']}": r["steps_per_s_median"] for r in envs if r["wrapped"]}
    met = {}
    if 32 in args.grids:
        met["32x32_mocap_steps_per_s"] = best["32/mocap"] >= GOAL_STEPS_PER_S_32
    goals = {"env_steps_per_s_32x32": GOAL_STEPS_PER_S_32}
    result = {
        "benchmark": "bench_env",
        "machine": describe_machine(),
        "environment": envs,
        "session_steps_per_s_peer": sessions,
        "map_cost": costs,
        "goals": goals,
        "goals_met": met,
    }
    write_json(args.out, result)
    print(
        json.dumps({"env_steps_per_s": best, "session_peer": sessions, "goals_met": met}, indent=2)
    )


if __name__ == "__main__":
    main()
