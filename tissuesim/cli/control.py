"""``tissuesim control``: design the TP/LMI force controller and run grasp-hold-release cases.

The rules are the job's (:class:`tissuesim.jobs.control.ForceControlJob`, with or without
``--scene``). :func:`prepare` (build and check) and :func:`execute` (run and write) are the
command without its printing: a sweep runs them too (:mod:`tissuesim.sweep.cli_task`).
"""

from dataclasses import dataclass

from tissuesim import rerun_log
from tissuesim.cli import output_options
from tissuesim.control import closed_loop
from tissuesim.jobs.control import DELAY_SEARCH_MS, ForceControlJob
from tissuesim.outputs import dumps_json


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
    output_options.add_output_args(p, "control", json_what="the report")
    p.set_defaults(run=run)


@dataclass(frozen=True)
class Prepared:
    """A controller design ready to run: the job, its checked outputs and the warnings
    of its run."""

    job: ForceControlJob
    outputs: output_options.Outputs
    warnings: list[str]


def prepare(args) -> Prepared:
    """The job the options describe, checked with its outputs before any work:
    every refusal is raised here (one :class:`~tissuesim.errors.TissueSimError`)."""
    outs = output_options.outputs(args)
    built = ForceControlJob(args.tissue, args.case, args.design, args.scene)
    return Prepared(built, outs, built.check())


def execute(prepared: Prepared, progress=None, warn=output_options.warn) -> dict:
    """Run a design from :func:`prepare` inside its output transaction and write its
    outputs (plot, recording); its report (what ``--json`` prints). ``warn`` takes each
    warning line (default: stderr); ``progress`` is taken as the other jobs' and unused
    (the design and its closed loops report none)."""
    outs = prepared.outputs
    with outs.session() as tx:
        for line in prepared.warnings:
            warn(line)
        result = prepared.job.run()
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
    return result.summary()


def run(args) -> int:
    report = execute(prepare(args))
    if args.json:
        print(dumps_json(report))
        return 0
    rho = report["max_closed_loop_spectral_radius_on_grid"]
    print(f"gains {report['gains']}, largest closed-loop spectral radius {rho:.4f}")
    for case, m in {**report["cases"], **report["scene"]}.items():  # the runs, in order
        if m["stable"]:
            print(
                f"  {case}: max error {1e3 * m['max_error_N']:.3g} mN "
                f"({1e3 * m['max_error_without_spikes_N']:.3g} mN without spikes), "
                f"{100 * m['within_5mN']:.1f} % within 5 mN" + _steady(m)
            )
        else:
            print(f"  {case}: unstable")
    margin = report["delay_margin_ms"]
    print(
        f"  delay margin: {margin['lower_bound']} ms (unstable at {margin['upper_bound']} ms)"
        if "upper_bound" in margin
        else f"  delay margin: above {margin['searched_up_to']} ms (the largest searched)"
    )
    return 0


def _steady(m: dict) -> str:
    if "steady_error_at_hold_fraction" not in m:
        return ""
    return f", steady error at hold {100 * m['steady_error_at_hold_fraction']:.2f} % of desired"
