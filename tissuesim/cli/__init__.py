"""Command-line interface: ``tissuesim <command> ...``.

Every deliberate error (:class:`TissueSimError`) becomes one line on stderr
and exit code 2; every input and output is checked before any work starts, and
outputs are moved into place only after a run succeeds. Ctrl-C (exit 130) and
SIGTERM (exit 143) discard the run's outputs and delete its temporary files.
"""

import argparse
import contextlib
import re
import signal
import sys
import threading

from tissuesim.errors import TissueSimError

_NUMBER = re.compile(r"^-\.?[0-9]")


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of usage dumps, no abbreviated
    options, and negative quantities (``--depth -4mm``) read as values."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")

    def _parse_optional(self, arg_string):
        if _NUMBER.match(arg_string):  # no option starts with a digit: this is a value
            return None
        return super()._parse_optional(arg_string)


COMMANDS = (
    "palpate",
    "scan",
    "simulate",
    "fit",
    "compare",
    "control",
    "teleop",
    "serve",
    "sweep",
    "tissues",
    "arm",
    "scene",
    "bench-palpation",
)
"""The commands, in ``--help``'s order; each is the module ``tissuesim.cli.<command>``
(hyphens as underscores) with ``add_parser(sub)``."""


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The whole command line, or (``command``) only that command's parser: a run imports
    only its own command's modules (the others' imports cost 0.5 s of start-up)."""
    import importlib

    import tissuesim

    parser = _Parser(prog="tissuesim", description="Robotic palpation of viscoelastic soft tissue.")
    parser.add_argument("--version", action="version", version=f"tissuesim {tissuesim.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMANDS if command is None else (command,):
        importlib.import_module(f"tissuesim.cli.{name.replace('-', '_')}").add_parser(sub)
    return parser


@contextlib.contextmanager
def _signals_stop_the_run():
    """SIGINT and SIGTERM stop the run cleanly while a command runs (main thread only):
    they raise :class:`tissuesim.stopping.Interrupted`, which discards every output."""
    from tissuesim.stopping import Interrupted, clear_stop, stop

    clear_stop()
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        stop(signum)

    def unraisable(info, default=sys.unraisablehook):
        if not isinstance(info.exc_value, Interrupted):  # reported, then re-raised at commit
            default(info)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    hook, sys.unraisablehook = sys.unraisablehook, unraisable
    try:
        yield
    finally:
        sys.unraisablehook = hook
        for s, h in previous.items():
            signal.signal(s, h)


def main(argv: list[str] | None = None) -> int:
    from tissuesim.stopping import Interrupted, clear_stop, remove_temporaries, stop_signal

    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help/--version (0) or a one-line usage error (2)
        return int(exc.code or 0)
    try:
        with _signals_stop_the_run():
            return int(args.run(args) or 0)
    except TissueSimError as exc:
        print(f"tissuesim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. piped into `head`: not an error of ours
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (KeyboardInterrupt, Interrupted):
        if stop_signal() == signal.SIGTERM:
            print(f"tissuesim {args.command}: terminated", file=sys.stderr)
            return 128 + signal.SIGTERM
        print(f"tissuesim {args.command}: interrupted", file=sys.stderr)
        return 128 + signal.SIGINT
    finally:
        remove_temporaries()
        clear_stop()


if __name__ == "__main__":
    sys.exit(main())
