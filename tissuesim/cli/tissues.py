"""``tissuesim tissues``: list the tissue library."""

import json

from tissuesim import library


def add_parser(sub) -> None:
    p = sub.add_parser("tissues", help="list every tissue parameter set with its source")
    p.add_argument("--json", action="store_true", help="machine-readable list on stdout")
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
        params = ", ".join(f"{k}={v:.6g}" for k, v in e.params.items())
        print(f"{'':34s} {params}")
        if not e.status.usable:
            print(f"{'':34s} unusable: {e.status.reason}")
    return 0
