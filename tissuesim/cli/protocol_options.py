"""The depth-protocol options of ``simulate`` and ``palpate`` (``--protocol --depth --rate
--hold --cycles --dt --file``): declared once here and read into a
:class:`tissuesim.jobs.protocol.Protocol`; an option the chosen protocol does not read is
refused. Quantities carry units (:func:`tissuesim.units.parse_quantity`), read in SI."""

from tissuesim.errors import OptionError, ProtocolError
from tissuesim.jobs.protocol import Protocol
from tissuesim.units import parse_quantity

DEFAULTS = {"protocol": "ramp-hold", "depth": "4mm", "rate": "100mm/min", "cycles": 3, "dt": "1ms"}
APPLIES = {
    "step": ("depth", "hold", "dt"),
    "ramp": ("depth", "rate", "dt"),
    "ramp-hold": ("depth", "rate", "hold", "dt"),
    "cycle": ("depth", "rate", "hold", "cycles", "dt"),
    "file": ("file",),
}
"""The protocol options each protocol reads; any other one given is an error."""


def add_protocol_args(p, hold: str, kinds: tuple[str, ...], dt: bool = True) -> None:
    """``--protocol --depth --rate --hold --cycles [--dt] --file``; ``hold`` is the default
    hold of this command. Defaults are applied in :func:`protocol`, so that an option given
    where it has no effect can be refused."""
    pr = p.add_argument_group("protocol")
    pr.add_argument(
        "--protocol",
        choices=list(kinds),
        help=f"indentation protocol (default {DEFAULTS['protocol']})",
    )
    pr.add_argument("--depth", help=f"indentation depth, > 0 (default {DEFAULTS['depth']})")
    pr.add_argument(
        "--rate", help=f"loading (and unloading) rate, > 0 (default {DEFAULTS['rate']})"
    )
    pr.add_argument(
        "--hold",
        help=f"time held at depth (default {hold}; cycle: dwell at full depth and after the "
        "last cycle, default 0s)",
    )
    if "cycle" in kinds:
        pr.add_argument(
            "--cycles",
            type=int,
            help=f"loading-unloading cycles (cycle; default {DEFAULTS['cycles']})",
        )
    if dt:
        pr.add_argument("--dt", help=f"sample period, > 0 (default {DEFAULTS['dt']})")
    pr.add_argument(
        "--file",
        help="depth history (--protocol file; default none): SI CSV time_s,depth_m or a "
        "testing-machine export (Time (s), Compression (mm)), the files 'fit --curve' reads",
    )
    p.set_defaults(default_hold=hold)


def protocol(args) -> Protocol:
    """The protocol the options describe; an option the protocol does not read is an error."""
    kind = args.protocol or DEFAULTS["protocol"]
    given = [
        n
        for n in ("depth", "rate", "hold", "cycles", "dt", "file")
        if getattr(args, n, None) is not None
    ]
    for name in given:
        if name not in APPLIES[kind]:
            if name == "file":
                raise OptionError("--file is read only with --protocol file")
            raise OptionError(f"--{name} has no effect with --protocol {kind}")
    if kind == "file":
        if not args.file:
            raise OptionError("--protocol file needs --file PATH")
        return Protocol("file", file=args.file)

    def quantity(name: str, dimension: str, default: str, strict: bool = True) -> float:
        text = getattr(args, name)
        text = default if text is None else text
        value = parse_quantity(text, dimension, f"--{name}")
        if not (value > 0 if strict else value >= 0):
            raise ProtocolError(f"--{name} must be {'>' if strict else '>='} 0, got {text!r}")
        return value

    depth = quantity("depth", "length", DEFAULTS["depth"])
    rate = quantity("rate", "rate", DEFAULTS["rate"]) if "rate" in APPLIES[kind] else None
    hold = None
    if "hold" in APPLIES[kind]:
        default_hold = "0s" if kind == "cycle" else args.default_hold
        hold = quantity("hold", "time", default_hold, strict=kind == "step")
    cycles = None
    if kind == "cycle":
        cycles = DEFAULTS["cycles"] if args.cycles is None else args.cycles
        if cycles < 1:
            raise ProtocolError(f"--cycles must be >= 1, got {cycles}")
    return Protocol(kind, depth, rate, hold, cycles)


def sample_period(args) -> float:
    """``--dt`` [s] (default 1 ms)."""
    dt = parse_quantity(args.dt or DEFAULTS["dt"], "time", "--dt")
    if not dt > 0:
        raise ProtocolError(f"--dt must be > 0, got {args.dt!r}")
    return dt
