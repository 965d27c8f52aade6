"""``tissuesim control``: design the TP/LMI force controller and run grasp-hold-release cases."""

from tissuesim import rerun_log
from tissuesim.cli import common
from tissuesim.control import closed_loop
from tissuesim.io import dumps_json
from tissuesim.jobs.control import DELAY_SEARCH_MS


def add_parser(sub) -> None:
    p = sub.add_parser(
        "control",
        help="TP model + LMI-designed PDC force control of a tissue (thesis chapter 5)",
        description="Polytopic (TP) model of the force-error dynamics, PDC gains from LMIs "
        "(cvxpy + Clarabel), closed-loop grasp-hold-release with the robustness cases of "
        "section 5.3.2. c0 domain: Table 5.1 for the Table 4.4 set, else the tissue's own. "
        "JSON: delay_margin_ms is {lower_bound, upper_bound, searched_up_to} in ms: the largest "
        "delay found stable and the smallest found unstable; upper_bound is absent when every "
        f"delay up to {DELAY_SEARCH_MS} ms is stable.",
    )
    p.add_argument(
        "--tissue",
        default="beef-liver-nonlinear",
        help="nonlinear-wiechert library entry (default beef-liver-nonlinear)",
    )
    p.add_argument(
        "--case",
        default="all",
        choices=[*closed_loop.CASES, "all"],
        help="robustness case of section 5.3.2 (default all)",
    )
    p.add_argument(
        "--design",
        default="lq",
        choices=["lq", "stability"],
        help="LQ-optimal gains or stability only (default lq)",
    )
    p.add_argument(
        "--scene",
        action="store_true",
        help="also drive the MuJoCo scene (PSM and kinematic indenter, flat punch, "
        "8 x 8 grid of the specific set; default off)",
    )
    common.add_output_args(p, "control", json_what="the report")
    p.set_defaults(run=run)


def run(args) -> int:
    from tissuesim.jobs.control import ForceControlJob

    outs = common.outputs(args)
    job = ForceControlJob(args.tissue, args.case, args.design, args.scene)
    with outs.session() as tx:
        result = job.run()
        runs = result.runs + result.scene_runs
        with rerun_log.Recorder(outs.rerun, "control", result.metadata(), tx) as log:
            for r in runs:
                log.scalars(
                    r.t,
                    {
                        f"control/{r.case}/desired": r.f_desired,
                        f"control/{r.case}/force": r.force,
                        f"control/{r.case}/error": r.force - r.f_desired,
                    },
                )
        if outs.plot is not None:
            from tissuesim.plotting import plot_force_control

            plot_force_control(tx.reserve(outs.plot), runs)
    report, margin = result.summary(), result.margin
    if args.json:
        print(dumps_json(report))
    else:
        rho = report["max_closed_loop_spectral_radius_on_grid"]
        print(f"gains {report['gains']}, largest closed-loop spectral radius {rho:.4f}")
        for r in runs:
            m = r.metrics
            if m["stable"]:
                print(
                    f"  {r.case}: max error {1e3 * m['max_error_N']:.3g} mN "
                    f"({1e3 * m['max_error_without_spikes_N']:.3g} mN without spikes), "
                    f"{100 * m['within_5mN']:.1f} % within 5 mN" + _steady(m)
                )
            else:
                print(f"  {r.case}: unstable")
        print(
            f"  delay margin: {margin} ms (unstable at {margin + 1} ms)"
            if margin is not None
            else f"  delay margin: above {DELAY_SEARCH_MS} ms (the largest searched)"
        )
    return 0


def _steady(m: dict) -> str:
    if "steady_error_at_hold_fraction" not in m:
        return ""
    return f", steady error at hold {100 * m['steady_error_at_hold_fraction']:.2f} % of desired"
