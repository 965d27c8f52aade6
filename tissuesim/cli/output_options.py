"""The output options of every command (``--out --plot --no-plot --json --rerun``):
declared once here, and every target checked before any work starts
(:func:`tissuesim.outputs.check_output`); the checked outputs are then written in one
:class:`tissuesim.outputs.Transaction`. Also the run's stderr warnings and the rerun
``stream`` callback, which is where a stop signal swallowed in native code surfaces."""

import contextlib
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from tissuesim import rerun_log
from tissuesim.errors import OptionError, OutputError
from tissuesim.outputs import Transaction, check_folder, check_output, is_stream
from tissuesim.stopping import check_stop

DEFAULT_DIR = Path("tissuesim-out")
"""Folder of the default outputs, created only when a default path is used."""

PLOT_SUFFIXES = (".png",)


def add_json_arg(p, what: str = "the summary") -> None:
    p.add_argument(
        "--json", action="store_true", help=f"print {what} as JSON on stdout (default: text)"
    )


def add_output_args(
    p,
    stem: str,
    csv: str | None = None,
    plot: str = "optional",
    rerun: str = "off",
    json_what: str = "the summary",
    csv_flag: str = "--out",
    csv_default: bool = True,
):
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
    p.set_defaults(
        output_stem=stem, rerun_default=default, csv_flag=csv_flag, csv_default=csv_default
    )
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
    :func:`tissuesim.outputs.check_output`); two outputs naming one file; an output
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
