"""``tissuesim compare``: a tissue model against a measured force curve, for CI.

Exit codes: 0 within every bound given, 1 when one is exceeded, 2 on bad input.
"""

import math
import sys

from tissuesim import library, rerun_log
from tissuesim.cli import output_options
from tissuesim.curves import read_curve
from tissuesim.errors import ParameterError
from tissuesim.jobs.protocol import Protocol
from tissuesim.jobs.validity import check_range
from tissuesim.outputs import dumps_json, write_csv
from tissuesim.units import parse_quantity

EXCEEDED = 1
"""Exit code of a comparison that exceeds a bound (2 is bad input, as everywhere)."""


def add_parser(sub) -> None:
    p = sub.add_parser(
        "compare",
        help="simulate a measured curve's depth history with a tissue and compare the forces "
        "(exit 1 beyond a bound)",
        description="Simulate the depth history of a measured curve with one lumped element "
        "of a library tissue and compare its force with the measured one: RMSE and largest "
        "error in N and in % of the peak measured force. Exit code 0 within every bound "
        "given, 1 when one is exceeded, 2 on bad input. Curves: SI CSV time_s,depth_m,force_N "
        "or a testing-machine export (Time (s), Compression (mm), Load (N)). A tissue runs "
        "only within the range it was measured over unless --force.",
    )
    p.add_argument(
        "--tissue", required=True, help="library entry (see 'tissuesim tissues'; required)"
    )
    p.add_argument(
        "--curve", required=True, metavar="FILE", help="measured curve with forces (required)"
    )
    p.add_argument(
        "--area",
        help="face of the measured specimen, e.g. 1963.5mm2: required for a specific entry "
        "(per m^2), and must be its own for a lumped one (default: the lumped values as "
        "stored)",
    )
    p.add_argument(
        "--rmse",
        help="bound on the RMSE: a percentage of the peak measured force (1%%) or a "
        "force (50mN) (default: not checked)",
    )
    p.add_argument(
        "--max", help="bound on the largest absolute error, as --rmse (default: not checked)"
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="compare a tissue marked unusable, or on a curve outside its measured range (a "
        "warning says so; default off)",
    )
    output_options.add_output_args(
        p,
        "compare",
        csv="time_s,depth_m,measured_N,simulated_N,residual_N",
        plot="optional",
        csv_flag="--csv",
        csv_default=False,
    )
    p.set_defaults(run=run)


def bound(text: str | None, option: str) -> tuple[float | None, float | None]:
    """(fraction of peak [-], force [N]) of a bound: ``1%`` or a force such as ``50mN``;
    (None, None) when not given."""
    if text is None:
        return None, None
    if text.strip().endswith("%"):
        number = text.strip()[:-1]
        try:
            value = float(number) / 100
        except ValueError:
            raise ParameterError(option, f"{text!r} is not a percentage (e.g. 1%)") from None
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(option, f"must be finite and > 0, got {text!r}")
        return value, None
    value = parse_quantity(text, "force", option)
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(option, f"must be finite and > 0, got {text!r}")
    return None, value


def run(args) -> int:
    from tissuesim import testing  # scipy.optimize: imported when used

    rmse, rmse_n = bound(args.rmse, "--rmse")
    worst, worst_n = bound(args.max, "--max")
    area = parse_quantity(args.area, "area", "--area") if args.area else None
    if area is not None and not area > 0:
        raise ParameterError("area", f"must be > 0, got {args.area}")
    entry = library.get(args.tissue, force=args.force)
    testing.lumped_params(entry, area)  # an area that does not fit fails before any work
    outs = output_options.outputs(args, inputs=(args.curve,))
    curve = read_curve(args.curve)
    proto = Protocol("file", file=args.curve)
    thickness = entry.validity.thickness_m if entry.validity else None
    depth = float(curve.x.max())
    warning = check_range("compare", entry, proto, depth, args.force, thickness)

    with outs.session() as tx:
        output_options.warn(warning)
        cmp = testing.compare_curve(entry, curve, area)
        columns = {
            "time_s": cmp.t,
            "depth_m": cmp.x,
            "measured_N": cmp.measured,
            "simulated_N": cmp.simulated,
            "residual_N": cmp.residual,
        }
        if outs.csv is not None:
            write_csv(tx.reserve(outs.csv), columns)
        meta = {"tissue": entry.name, "curve": args.curve, "params (SI)": cmp.params.as_dict()}
        with rerun_log.Recorder(outs.rerun, "compare", meta, tx) as log:
            log.scalars(
                cmp.t,
                {
                    "compare/measured": cmp.measured,
                    "compare/simulated": cmp.simulated,
                    "compare/residual": cmp.residual,
                },
            )
        if outs.plot is not None:
            from tissuesim.plotting import plot_fit

            plot_fit(tx.reserve(outs.plot), [cmp.curve], {entry.name: [cmp.simulated]})
    failed = cmp.exceeded(rmse, worst, rmse_n, worst_n)
    summary = {
        **cmp.summary(),
        "file": args.curve,
        "bounds": {
            "rmse_fraction_of_peak": rmse,
            "rmse_N": rmse_n,
            "max_error_fraction_of_peak": worst,
            "max_error_N": worst_n,
        },
        "passed": not failed,
        "exceeded": failed,
        "csv": None if outs.csv is None else str(outs.csv),
        "plot": None if outs.plot is None else str(outs.plot),
        "rerun": str(outs.rerun.path) if outs.rerun.path else outs.rerun.mode,
    }
    if args.json:
        print(dumps_json(summary))
    else:
        verdict = "" if not (args.rmse or args.max) else (" FAILED" if failed else " passed")
        print(f"{entry.name} on {cmp.name}{verdict}: {cmp.describe()}")
    if failed:
        print(
            f"tissuesim compare: {entry.name} on {cmp.name}: {'; '.join(failed)}", file=sys.stderr
        )
        return EXCEEDED
    return 0
