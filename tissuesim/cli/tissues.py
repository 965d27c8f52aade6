"""``tissuesim tissues``: list the tissue library."""

import json

from tissuesim import library
from tissuesim.cli.output_options import add_json_arg
from tissuesim.jobs.validity import describe_range


def add_parser(sub) -> None:
    p = sub.add_parser(
        "tissues",
        help="list every tissue parameter set with its source",
        description="Every library entry: model, SI parameters (JSON: param_units names each "
        "unit, other keys carry theirs in the name), source, doubts, the range it was measured "
        "over and its plausibility status.",
    )
    add_json_arg(p, "the list")
    p.set_defaults(run=run)


def run(args) -> int:
    lib = library.entries()
    if args.json:
        print(json.dumps([e.summary() for e in lib.values()], indent=2))
        return 0
    print(f"{'name':34s} {'model':19s} {'kind':8s} {'usable':6s} source")
    for e in lib.values():
        usable = "yes" if e.status.usable else "NO"
        print(f"{e.name:34s} {e.model:19s} {e.kind:8s} {usable:6s} {e.source}")
        units = e.param_units()
        params = ", ".join(f"{k}={v:.6g} {units[k]}" for k, v in e.params.items())
        print(f"{'':34s} {params}")
        if e.validity is not None:
            print(f"{'':34s} measured: {describe_range(e.validity)}")
        if not e.status.usable:
            print(f"{'':34s} unusable: {e.status.reason}")
    return 0
