"""Command-line pieces shared by the subcommands: protocol options, the measured range of a
tissue, and the output options (declared once here, checked before any work)."""

import contextlib
import math
import os
import re
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from tissuesim import protocols, rerun_log
from tissuesim.errors import OptionError, OutputError, ProtocolError, UnitError, ValidityError
from tissuesim.io import (
    Transaction,
    check_folder,
    check_output,
    check_stop,
    is_stream,
    read_curve,
)
from tissuesim.library import Entry, Violation
from tissuesim.units import parameter_dimension, parse_quantity, si_unit

DEFAULT_DIR = Path("tissuesim-out")
"""Folder of the default outputs, created only when a default path is used."""

MAX_SAMPLES = 2_000_000
"""Largest recorded history [samples] (33 min at 1 ms; a 3-column CSV of about 150 MB)."""

PLOT_SUFFIXES = (".png",)

# --------------------------------------------------------------- protocol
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


@dataclass(frozen=True)
class Protocol:
    """A protocol as the options give it, SI, checked but not yet sampled.

    Attributes:
        kind: step, ramp, ramp-hold, cycle or file.
        depth: [m]; rate: [m/s]; hold: [s]; cycles: count (None where not used).
        file: history file (file protocol).
    """

    kind: str
    depth: float | None = None
    rate: float | None = None
    hold: float | None = None
    cycles: int | None = None
    file: str | None = None

    @property
    def duration(self) -> float:
        """[s], known before sampling (a file: 0 until it is read)."""
        if self.kind == "file":
            return 0.0
        ramp = self.depth / self.rate if self.rate else 0.0  # a step has no ramp
        hold = self.hold or 0.0
        return self.cycles * (2 * ramp + hold) + hold if self.kind == "cycle" else ramp + hold

    @property
    def corners(self) -> int:
        """Corner points of the depth path, a bound on its samples whatever the period."""
        return 4 * (self.cycles or 0) + 4

    def history(self, dt: float | None = None) -> protocols.History:
        """The protocol sampled every ``dt`` [s] (a file keeps its own samples)."""
        if self.kind == "file":
            return read_history(self.file)
        if self.kind == "step":
            return protocols.ideal_step(self.depth, self.hold, dt)
        if self.kind == "cycle":
            return protocols.cycles(self.depth, self.rate, self.cycles, dt, self.hold)
        return protocols.ramp_hold(self.depth, self.rate, self.hold or 0.0, dt)


def read_history(path: str) -> protocols.History:
    """The depth history of a file in either format :func:`tissuesim.io.read_curve` reads
    (an SI CSV or a testing-machine export, its force column ignored), times from its
    first sample [s], depths [m]."""
    curve = read_curve(path, require_force=False)
    return protocols.from_samples(
        curve.t - curve.t[0], curve.x, {"protocol": "file", "file": str(path),
                                        "rows": int(curve.t.size)}
    )  # fmt: skip


def protocol(args) -> Protocol:
    """The protocol the options describe; an option the protocol does not read is an error."""
    kind = args.protocol or DEFAULTS["protocol"]
    given = [n for n in ("depth", "rate", "hold", "cycles", "dt", "file")
             if getattr(args, n, None) is not None]  # fmt: skip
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


def check_samples(duration: float, dt: float, corners: int, hint: str) -> None:
    """Refuse, before anything is allocated, a history of more than ``MAX_SAMPLES``.

    Args:
        duration: [s]; dt: sample period [s]; corners: of the depth path (samples
            whatever ``dt``); hint: what the user can change.
    """
    samples = duration / dt + corners
    if not (math.isfinite(samples) and samples <= MAX_SAMPLES):
        raise ValidityError(
            f"the protocol lasts {duration:.4g} s, {samples:.3g} samples at {_g(dt, 1e3)} ms: "
            f"more than the {MAX_SAMPLES:.3g} tissuesim records in one run ({hint})"
        )


# ---------------------------------------------------------- measured range
def check_range(
    command: str, entry: Entry | None, p: Protocol, depth: float, force: bool,
    thickness: float | None,
) -> str:  # fmt: skip
    """Refuse a job beyond the tissue's thickness, and one outside the range ``entry`` was
    measured over unless ``force``.

    Args:
        depth: deepest indentation of the job [m]; thickness: of the tissue [m] (None:
            unknown).

    Returns:
        The warning line to print when the forced run starts ("" when inside the range).
    """
    if thickness is not None and depth >= thickness:
        raise ValidityError(
            f"depth {_g(depth, 1e3)} mm is at or beyond the tissue's {_g(thickness, 1e3)} mm "
            "thickness: no tissue is left to compress (--force does not override this)"
        )
    if entry is None or entry.validity is None:
        return ""
    v = entry.validity
    found = v.violations(p.kind, depth, p.rate, p.hold)  # a cycle's dwell is a hold too
    if not found:
        return ""
    what = "; ".join(_violation(x) for x in found)
    if not force:
        where = v.source.split(":")[0].split(" (")[0]
        raise ValidityError(
            f"{what}: tissue {entry.name!r} was measured over {describe_range(v)} ({where}); "
            "use --force to run it anyway"
        )
    return (
        f"tissuesim {command}: warning: {what}: outside the range {entry.name!r} was measured "
        f"over ({describe_range(v)}), run anyway (--force)"
    )


def streamer(log: rerun_log.Recorder):
    """The ``stream`` callback of a run that logs to ``log``: it checks for a stop signal
    first, because one swallowed inside native code (MuJoCo, numba) only surfaces here,
    then, for a live viewer (spawn, serve), logs what the growing recording holds beyond
    the last call. A saved recording is logged once, from the finished run, by the caller
    (``log.palpation(rec)``): every call costs milliseconds (0.7 s of the main job's 4.5 s
    when it streamed into its file)."""
    live = log.target.mode in ("spawn", "serve")

    def stream(partial) -> None:
        check_stop()
        if live:
            log.palpation(partial)

    return stream


def warn(line: str) -> None:
    """Print a warning line on stderr (nothing for "")."""
    if line:
        print(line, file=sys.stderr)


def range_violations(entry: Entry | None, p: Protocol, depth: float) -> list[str]:
    """The violations :func:`check_range` reports, as text (for a JSON summary)."""
    if entry is None or entry.validity is None:
        return []
    return [_violation(x) for x in entry.validity.violations(p.kind, depth, p.rate, p.hold)]


def _violation(x: Violation) -> str:
    if x.quantity == "depth":
        return f"depth {_g(x.value, 1e3)} mm is beyond the {_g(x.high, 1e3)} mm measured"
    if x.quantity == "hold":
        return f"hold {x.value:g} s is longer than the {x.high:g} s measured"
    if x.quantity == "step":
        return "an ideal step was not measured (the set comes from finite-rate loadings)"
    unit, factor = _rate_unit(x.low, x.high)
    return f"rate {_g(x.value, factor)} {unit} is outside the measured {_rates(x.low, x.high)}"


def describe_range(v) -> str:
    """A measured range in words, e.g. "depths up to 4 mm, rates 20 to 750 mm/min"."""
    parts = [f"depths up to {_g(v.depth_m, 1e3)} mm", f"rates {_rates(*v.rate_m_s)}"]
    if v.hold_s is not None:
        parts.append(f"holds up to {v.hold_s:g} s" if v.hold_s > 0 else "no hold")
    if v.ideal_step:
        parts.append("ideal steps")
    return ", ".join(parts)


def _rate_unit(lo: float | None, hi: float | None) -> tuple[str, float]:
    """mm/min for ranges that start below 1 mm/s and stay within 1000 mm/min, else mm/s:
    (unit, factor from m/s)."""
    known = [v for v in (lo, hi) if v is not None] or [0.0]
    slow = min(known) < 1e-3 and max(known) * 6e4 <= 1000
    return ("mm/min", 6e4) if slow else ("mm/s", 1e3)


def _rates(lo: float | None, hi: float | None) -> str:
    unit, f = _rate_unit(lo, hi)
    if lo is None and hi is None:
        return "of any value"
    if lo is None:
        return f"up to {_g(hi, f)} {unit}"
    if hi is None:
        return f"from {_g(lo, f)} {unit}"
    return f"{_g(lo, f)} to {_g(hi, f)} {unit}"


def _g(value: float, factor: float) -> str:
    return f"{value * factor:.4g}"


# --------------------------------------------------------------- parameters
_OTHER_UNITS = {r"A": "N", r"B": "1/m", r"g[0-9]+": "", r"tau[0-9]+": "s"}
"""SI units of the parameters outside units.parameter_dimension's naming (QLV's elastic
force scale and exponent, Prony fractions and time constants)."""


def param_unit(name: str, per_area: bool = False) -> str:
    """SI unit of a model parameter for people to read, e.g. ``N/m``, ``Ns/m``, ``1/m``;
    ``per_area``: of its specific value (Eq. 4.10), e.g. ``N/m/m^2`` (as 'tissuesim
    tissues' writes it)."""
    try:
        unit = si_unit(parameter_dimension(name))
    except UnitError:
        unit = next((u for pattern, u in _OTHER_UNITS.items() if re.fullmatch(pattern, name)),
                    "")  # fmt: skip
    return unit + "/m^2" if per_area else unit


# ------------------------------------------------------------------ outputs
def add_json_arg(p, what: str = "the summary") -> None:
    p.add_argument(
        "--json", action="store_true", help=f"print {what} as JSON on stdout (default: text)"
    )


def add_output_args(
    p, stem: str, csv: str | None = None, plot: str = "optional", rerun: str = "off",
    json_what: str = "the summary", csv_flag: str = "--out", csv_default: bool = True,
):  # fmt: skip
    """The output options, one declaration for every command; returns their group.

    Args:
        stem: default file name stem in ``tissuesim-out/``.
        csv: what ``--out`` holds (None: no ``--out``).
        csv_flag: the CSV option's name (``--out``, or e.g. ``--csv``).
        csv_default: the CSV is written to ``tissuesim-out/STEM.csv`` when the option is
            not given (False: only when it is).
        plot: ``default`` (written to ``tissuesim-out/STEM.png`` unless ``--no-plot``)
            or ``optional`` (only with ``--plot``).
        rerun: default ``--rerun`` target (``off`` or ``save``: ``tissuesim-out/STEM.rrd``).
    """
    out = p.add_argument_group("output (a character device or FIFO is written in place)")
    if csv is not None:
        where = f"{DEFAULT_DIR}/{stem}.csv" if csv_default else "none"
        out.add_argument(
            csv_flag, dest="out", metavar="FILE.csv", help=f"CSV {csv} (default {where})"
        )
    if plot == "default":
        out.add_argument(
            "--plot", metavar="FILE.png", help=f"PNG plot (default {DEFAULT_DIR}/{stem}.png)"
        )
        out.add_argument("--no-plot", action="store_true", help="write no plot (default: plot)")
    else:
        out.add_argument("--plot", metavar="FILE.png", help="PNG plot (default: none)")
    add_json_arg(out, json_what)
    default = f"save:{DEFAULT_DIR / stem}.rrd" if rerun == "save" else "off"
    out.add_argument(
        "--rerun",
        metavar="TARGET",
        help=f"rerun recording: {rerun_log.TARGETS}; spawn without a display saves to "
        f"{DEFAULT_DIR}/{stem}.rrd (default {default})",
    )
    p.set_defaults(output_stem=stem, rerun_default=default, csv_flag=csv_flag,
                   csv_default=csv_default)  # fmt: skip
    return out


@dataclass(frozen=True)
class Outputs:
    """Checked destinations of a run (None: not written) and the run's output session."""

    csv: Path | None
    plot: Path | None
    rerun: rerun_log.Target
    default_dir: bool  # a default path is used: create DEFAULT_DIR when the run starts

    @contextlib.contextmanager
    def session(self) -> Iterator[Transaction]:
        """A transaction for the outputs; the default folder exists inside it, and is
        removed again (if this run made it and it is empty) when the run fails."""
        made = False
        if self.default_dir and not DEFAULT_DIR.is_dir():
            DEFAULT_DIR.mkdir()
            made = True
        try:
            with Transaction() as tx:
                yield tx
        except BaseException:
            if made:
                with contextlib.suppress(OSError):
                    DEFAULT_DIR.rmdir()  # only if empty
            raise


def outputs(args, inputs: tuple[str | None, ...] = ()) -> Outputs:
    """The outputs the options ask for, every one checked before any work.

    Refused: ``--no-plot`` with ``--plot``; a target that cannot be written (see
    :func:`tissuesim.io.check_output`); two outputs naming one file; an output
    naming one of ``inputs``. ``tissuesim-out/`` is created later, and only when a
    default path is used.
    """
    stem = args.output_stem
    csv_flag = getattr(args, "csv_flag", "--out")
    csv = None
    if hasattr(args, "out"):
        if args.out is not None:
            csv = Path(args.out)
        elif getattr(args, "csv_default", True):
            csv = DEFAULT_DIR / f"{stem}.csv"
    if getattr(args, "no_plot", False) and args.plot is not None:
        raise OptionError("--no-plot and --plot contradict each other")
    for option, value in ((csv_flag, getattr(args, "out", None)), ("--plot", args.plot)):
        if value == "":
            raise OutputError(f"{option}: the file name must not be empty")
    plot = Path(args.plot) if args.plot is not None else None
    if plot is None and hasattr(args, "no_plot") and not args.no_plot:
        plot = DEFAULT_DIR / f"{stem}.png"
    target = rerun_log.parse_target(args.rerun or args.rerun_default, DEFAULT_DIR / f"{stem}.rrd")

    named = [(csv, (), csv_flag), (plot, PLOT_SUFFIXES, "--plot"), (target.path, (), "--rerun")]
    uses_default = False
    checked = []
    for path, suffixes, option in named:
        if path is None:
            continue
        if path.parent == DEFAULT_DIR and not DEFAULT_DIR.is_dir() and _is_default(path, args):
            uses_default = True
            _check_default_dir()
            if suffixes and path.suffix not in suffixes:
                raise OutputError(f"{path}: the file name must end in {' or '.join(suffixes)}")
            checked.append((option, path))
            continue
        checked.append((option, check_output(path, suffixes)))
    for i, (option, path) in enumerate(checked):
        if is_stream(path):
            continue
        for other, other_path in checked[i + 1 :]:
            if _same(path, other_path):
                raise OutputError(f"{option} and {other} both name {path}")
        for source in inputs:
            if source is not None and _same(path, Path(source)):
                raise OutputError(f"{option} {path} is also an input: it would be overwritten")
        if path.parent == DEFAULT_DIR:
            uses_default = True
    return Outputs(
        csv=dict(checked).get(csv_flag),
        plot=dict(checked).get("--plot"),
        rerun=rerun_log.Target(target.mode, dict(checked).get("--rerun"), target.notice),
        default_dir=uses_default,
    )


def _is_default(path: Path, args) -> bool:
    """Whether ``path`` came from a default (not from an option the user wrote)."""
    written = [getattr(args, "out", None), args.plot]
    if args.rerun and args.rerun.startswith("save:"):
        written.append(args.rerun[5:])
    return all(w is None or Path(w) != path for w in written)


def _check_default_dir() -> None:
    if DEFAULT_DIR.exists() and not DEFAULT_DIR.is_dir():
        raise OutputError(
            f"{DEFAULT_DIR} exists and is not a folder (it holds the default outputs)"
        )
    check_folder(Path("."))


def _same(a: Path, b: Path) -> bool:
    return os.path.realpath(a) == os.path.realpath(b)
