"""Benchmark arm kinematics: Pinocchio versus MuJoCo's own, per call, in the same run.

For the PSM-like arm and the UR5, over seeded random joint vectors:
forward kinematics of the tool tip (``pin.framesForwardKinematics`` versus
``mj_kinematics``), the tip Jacobian (``pin.computeFrameJacobian`` versus
``mj_kinematics`` + ``mj_jacSite``), and tissuesim's damped-least-squares IK
(Pinocchio inside) to a reachable point of the working region, from home and warm-started from a
nearby solution (the palpation planner's case). Prints and saves JSON.
"""

import argparse
import json
import time
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from tissuesim import arm as arms
from tissuesim.machine import describe as describe_machine
from tissuesim.outputs import write_json

OUT = Path(__file__).resolve().parent / "results" / "bench_kinematics.json"


def per_call_us(fn, items) -> float:
    t0 = time.perf_counter()
    for it in items:
        fn(it)
    return (time.perf_counter() - t0) / len(items) * 1e6


def bench(name: str, n: int, rng) -> dict:
    a = arms.load(name)
    model, data = a.model, a.data
    fid = model.getFrameId(a.tip_frame)
    mj = mujoco.MjModel.from_xml_string(arms.mjcf_text(name))
    md = mujoco.MjData(mj)
    site = mj.site("tool_tip").id
    jac = np.zeros((3, mj.nv))
    jacr = np.zeros((3, mj.nv))
    qs = rng.uniform(a.lower, a.upper, size=(n, a.nq))

    def pin_fk(q):
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[fid]

    def pin_jac(q):
        return pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)

    def mj_fk(q):
        md.qpos[:] = q
        mujoco.mj_kinematics(mj, md)
        return md.site_xpos[site]

    def mj_jac(q):
        md.qpos[:] = q
        mujoco.mj_kinematics(mj, md)
        mujoco.mj_comPos(mj, md)  # mj_jacSite needs the com-based frames too
        mujoco.mj_jacSite(mj, md, jac, jacr, site)
        return jac

    # IK targets in the working region: within 1 rad (or 0.1 m) of home on every joint
    span = np.where(a.upper - a.lower > 1.0, 1.0, 0.1)
    q_work = np.clip(a.home + rng.uniform(-span, span, size=(n // 10, a.nq)), a.lower, a.upper)
    targets = [a.fk(q)[:3, 3] for q in q_work]
    near = [(a.fk(q)[:3, 3] + 1e-4, q) for q in q_work]
    return {
        "arm": name,
        "calls": n,
        "fk_us": {"pinocchio": per_call_us(pin_fk, qs), "mujoco": per_call_us(mj_fk, qs)},
        "jacobian_us": {"pinocchio": per_call_us(pin_jac, qs), "mujoco": per_call_us(mj_jac, qs)},
        "ik_us": {
            "from_home": per_call_us(lambda p: a.ik(p), targets),
            "warm_start_0.1mm": per_call_us(lambda pq: a.ik(pq[0], pq[1]), near),
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--calls", type=int, default=20000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    result = {
        "benchmark": "bench_kinematics",
        "machine": describe_machine(),
        "pinocchio": pin.__version__,
        "mujoco": mujoco.__version__,
        "arms": [bench(name, args.calls, rng) for name in ("psm", "ur5")],
    }
    write_json(args.out, result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
