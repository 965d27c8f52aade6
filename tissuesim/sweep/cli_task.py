"""A sweep task that runs one tissuesim command, as a user would type it, with ``--json``.

The command line is built from the spec's options by reading the command's own parser,
so a new command (``scan``, ``teleop``...) is swept without any change here: every
option it declares can be set or swept, and the sweep decides only where the outputs go.

In the worker, a command of :data:`JOBS` runs as its job: the options are parsed by the
command's parser, the job is built and checked (every refusal before any work), run, and
its summary is taken as it is, with no command run and no output read back. Any other
command runs as :func:`tissuesim.cli.main` and its JSON summary is read from stdout.
"""

import argparse
import contextlib
import importlib
import io
import json
import os
from pathlib import Path

from tissuesim.errors import TissueSimError
from tissuesim.sweep.task import RunResult, SpecError, Task
from tissuesim.units import parameter_dimension, parse_quantity

RUNNER = "tissuesim.sweep.cli_task:run"

OWNED = ("out", "plot", "no-plot", "rerun", "trace", "json")
"""Options the sweep sets itself: every run writes into its own folder."""

KEEP = ("csv", "plot", "rerun", "trace")
"""Outputs a spec may keep (``outputs = [...]``); the JSON summary is always kept."""

JOBS = {
    "palpate": "tissuesim.cli.palpate",
    "scan": "tissuesim.cli.scan",
    "control": "tissuesim.cli.control",
    "teleop": "tissuesim.cli.teleop",
}
"""Commands whose runs are jobs, by the module that turns their options into one: its
``prepare(args)`` builds the job and its outputs and checks them (refusals raise, the
warnings are kept for the run), ``execute(prepared, progress=None, warn=...)`` runs it
inside its output transaction, writes its outputs and returns its summary (what
``--json`` prints). ``control`` is one job with or without ``--scene``; ``teleop``'s
``--study`` is refused in a spec (its summary is one row per trial, not a run's).
``simulate``, ``fit`` and ``tissues`` have none: these run as commands."""

FOLDER = "{folder}"
"""Placeholder of the run's folder in the output options, filled in by the worker."""

QUANTITIES: dict[str, tuple[str, ...]] = {
    "area": ("area",),
    "cell": ("length",),
    "delay": ("time",),
    "depth": ("length",),
    "dt": ("time",),
    "duration": ("time",),
    "height": ("length",),
    "hold": ("time",),
    "indenter-size": ("length",),
    "jitter": ("time",),
    "lateral": ("stiffness",),
    "max-depth": ("length",),
    "patch": ("length",),
    "rate": ("rate",),
    "spacing": ("length",),
    "speed": ("rate",),
    "target": ("length", "force"),
    "target-force": ("force",),
    "thickness": ("length",),
    "watchdog": ("time",),
}
"""Text options that are quantities, by name (the same in every command), and the
dimensions :func:`tissuesim.units.parse_quantity` reads them in: the commands parse these
only when they run, so the sweep reads every value of a spec with the same parser first,
and a bare number (``depth = [2, 3]``) or an unknown unit is one error line, not a sweep of
failed rows. ``param`` (``NAME=VALUE``) is read as ``tissuesim simulate`` reads it."""

QUANTITY_LISTS: dict[str, tuple[str, int]] = {"at": ("length", 2)}
"""Text options that are a fixed number of quantities of one dimension, separated by
commas (``--at X,Y``: ``2mm,-1mm``)."""

NOT_QUANTITIES = (
    "bind",
    "corner",
    "curve",
    "file",
    "fit",
    "model",
    "points",
    "save-tissue",
    "tissue",
    "tissue-map",
    "trace",
)
"""Text options that are names, files or counts (``points``: ``N`` or ``COLSxROWS``): left
to the command. ``tests/test_sweep_spec.py`` checks that every text option of every
sweepable command is in one of these lists."""


def check_value(name: str, text: str) -> None:
    """Read ``text``, the value of option ``--name``, as the command will (a quantity in
    its unit, a ``param`` as ``NAME=VALUE``); a :class:`SpecError` if it cannot be read."""
    try:
        if name == "param":
            pname, sep, value = text.partition("=")
            if not sep:
                raise SpecError(f"--param: write NAME=VALUE with a unit, got {text!r}")
            parse_quantity(value, parameter_dimension(pname.strip()), f"--param {pname}")
            return
        if name in QUANTITY_LISTS:
            dim, n = QUANTITY_LISTS[name]
            parts = text.split(",")
            if len(parts) != n:
                raise SpecError(f"--{name} takes {n} values separated by commas, got {text!r}")
            for part in parts:
                parse_quantity(part.strip(), dim, f"--{name}")
            return
        dims = QUANTITIES.get(name, ())
        errors = []
        for dim in dims:
            try:
                parse_quantity(text, dim, f"--{name}")
                return
            except TissueSimError as exc:
                errors.append(str(exc))
        if len(errors) == 1 or (errors and "has no unit" in errors[0]):
            raise SpecError(errors[0])  # the command's own line
        if errors:
            kinds = " or ".join(d.replace("_", " ") for d in dims)
            raise SpecError(f"--{name}: cannot read {text!r} as a {kinds} (e.g. 4mm or 5N)")
    except TissueSimError as exc:  # a UnitError: the same line the command would print
        raise SpecError(str(exc)) from None


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def command_parser(parser: argparse.ArgumentParser, command: str) -> argparse.ArgumentParser:
    """The parser of ``command`` (``"palpate"``, ``"arm fk"``...) under tissuesim's
    ``parser``, or a :class:`SpecError`."""
    words = command.split()
    if not words:
        raise SpecError('command: give the tissuesim command to sweep, e.g. command = "palpate"')
    for word in words:
        subs = _subcommands(parser)
        if word not in subs:
            known = ", ".join(sorted(subs)) or "none"
            raise SpecError(f"command: unknown command {command!r} (known here: {known})")
        parser = subs[word]
    return parser


def _options(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    """Long options of ``parser`` by name without dashes."""
    return {s[2:]: a for a in parser._actions for s in a.option_strings if s.startswith("--")}


def _text(name: str, value) -> str:
    if isinstance(value, bool) or not isinstance(value, str | int | float):
        raise SpecError(f"option {name!r}: expected a text or a number, got {value!r}")
    return value if isinstance(value, str) else repr(value)


class Command:
    """One command's options as the sweep uses them (built once per spec, in the driver)."""

    def __init__(self, command: str, keep: tuple[str, ...] = ("csv",)):
        self.command = command
        self.words = command.split()
        if self.words[:1] == ["sweep"]:
            raise SpecError("command: a sweep cannot run sweeps (its workers start no processes)")
        from tissuesim.cli import build_parser

        self._parser = build_parser()  # built once: a spec may hold thousands of runs
        self.options = _options(command_parser(self._parser, command))
        if "json" not in self.options:
            raise SpecError(f"command: {command!r} has no --json summary, so it cannot be swept")
        for item in keep:
            if item not in KEEP:
                raise SpecError(f"outputs: unknown output {item!r} (known: {', '.join(KEEP)})")
        stem = "-".join(self.words)
        out: list[str] = []
        if "out" in self.options:
            out += ["--out", f"{FOLDER}/{stem}.csv" if "csv" in keep else os.devnull]
        elif "csv" in keep:
            raise SpecError(f"outputs: {command!r} writes no CSV")
        if "plot" in keep:
            if "plot" not in self.options:
                raise SpecError(f"outputs: {command!r} draws no plot")
            out += ["--plot", f"{FOLDER}/{stem}.png"]
        elif "no-plot" in self.options:
            out.append("--no-plot")
        if "rerun" in self.options:
            out += ["--rerun", f"save:{FOLDER}/{stem}.rrd" if "rerun" in keep else "off"]
        elif "rerun" in keep:
            raise SpecError(f"outputs: {command!r} has no rerun recording")
        if "trace" in keep:  # else none: every run would write the same file
            if "trace" not in self.options:
                raise SpecError(f"outputs: {command!r} writes no trace")
            out += ["--trace", f"{FOLDER}/{stem}-trace.csv"]
        self.output_argv = [*out, "--json"]
        self.takes_seed = "seed" in self.options
        self._checked: set[tuple[str, str]] = set()

    def argv(self, options: dict) -> list[str]:
        """The command line of a run with ``options`` (name without dashes -> value: text,
        number, true for a flag, a list for a repeatable option), outputs left out."""
        argv = list(self.words)
        for name, value in options.items():
            action = self.options.get(name)
            if action is None:
                raise SpecError(f"option {name!r}: {self.command} has no option --{name}")
            if self.command == "teleop" and name == "study":
                raise SpecError(
                    "option 'study': a study's summary is one row per simulated trial, not "
                    "a run; sweep the teleoperation's options instead"
                )
            if name in OWNED:
                raise SpecError(
                    f"option {name!r} is set by the sweep (each run writes into its own "
                    "folder); choose what to keep with outputs = [...]"
                )
            if action.nargs == 0:  # a flag
                if not isinstance(value, bool):
                    raise SpecError(f"option {name!r} is a flag: write true or false")
                argv += [f"--{name}"] if value else []
            elif isinstance(action, argparse._AppendAction):
                for v in value if isinstance(value, list) else [value]:
                    argv += [f"--{name}", self._value(name, action, v)]
            elif isinstance(value, list):
                raise SpecError(
                    f"option {name!r} takes one value; to sweep it, put the list under [grid]"
                )
            else:
                argv += [f"--{name}", self._value(name, action, value)]
        return argv

    def _value(self, name: str, action: argparse.Action, value) -> str:
        """``value`` as the command line's text, read once as the command will read it
        (typed options are argparse's: :meth:`check`)."""
        text = _text(name, value)
        key = (name, text)
        if action.type is None and key not in self._checked:
            try:
                check_value(name, text)
            except SpecError as exc:
                raise SpecError(f"option {name!r} = {value!r}: {exc}") from None
            self._checked.add(key)  # a spec of thousands of runs repeats few values
        return text

    def check(self, argv: list[str]) -> None:
        """Parse a full command line as the worker will: an invalid choice or a malformed
        number is a spec error before any run starts, not hundreds of failed rows."""
        err = io.StringIO()
        try:
            with contextlib.redirect_stderr(err):
                self._parser.parse_args([*argv, *self.output_argv])
        except SystemExit:
            message = err.getvalue().strip().splitlines() or ["invalid command line"]
            raise SpecError(f"{' '.join(argv)}: {message[-1].split('error: ', 1)[-1]}") from None


def run(task: Task, folder: Path) -> RunResult:
    """Run the command of ``task`` with its outputs in ``folder`` (worker side): as its job
    when it has one (:data:`JOBS`), else as the command line."""
    argv = [*task.payload["argv"], *(a.replace(FOLDER, str(folder)) for a in task.payload["out"])]
    here = os.getcwd()
    try:
        os.chdir(task.cwd)  # relative input paths are relative to the spec's folder
        status, text, err = (_job if argv[0] in JOBS else _command)(argv)
    finally:
        os.chdir(here)
    if err:
        (folder / "stderr.txt").write_text(err)
    if status != "ok":
        return RunResult(status, text)
    try:  # the row is read from the summary file's text: both paths give the same values
        summary = json.loads(text)
    except json.JSONDecodeError:
        return RunResult("failed", "the command printed no JSON summary")
    (folder / "summary.json").write_text(text)
    return RunResult("ok", outputs=flatten(_relative(summary, f"{folder}{os.sep}")))


def _job(argv: list[str]) -> tuple[str, str | None, str]:
    """Build, check and run the job of ``argv`` in this process: (status, the summary's
    JSON text as ``--json`` prints it or a failed run's error line, stderr's text)."""
    from tissuesim.cli import _signals_stop_the_run, build_parser
    from tissuesim.outputs import dumps_json
    from tissuesim.stopping import Interrupted, clear_stop, remove_temporaries

    err: list[str] = []

    def warn(line: str) -> None:  # as output_options.warn, into the run's stderr.txt
        if line:
            err.append(f"{line}\n")

    command = importlib.import_module(JOBS[argv[0]])
    args = build_parser(argv[0]).parse_args(argv)  # parsed in the driver too (Command.check)
    try:
        with _signals_stop_the_run():  # SIGTERM discards the run's outputs, as a command's
            prepared = command.prepare(args)  # every refusal before any work
            summary = command.execute(prepared, warn=warn)
    except TissueSimError as exc:
        err.append(f"tissuesim {argv[0]}: error: {exc}\n")
        return "failed", str(exc), "".join(err)
    except (KeyboardInterrupt, Interrupted):  # a signal stopped it: not a result
        return "interrupted", None, "".join(err)
    finally:
        remove_temporaries()
        clear_stop()
    return "ok", dumps_json(summary) + "\n", "".join(err)


def _command(argv: list[str]) -> tuple[str, str | None, str]:
    """Run ``tissuesim ARGV`` in this process: (status, its stdout or a failed run's
    error line, its stderr)."""
    from tissuesim.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    if code in (130, 143):  # a signal stopped it: not a result
        return "interrupted", None, err.getvalue()
    if code != 0:
        lines = err.getvalue().strip().splitlines() or [f"exit code {code}"]
        return "failed", lines[-1].split(": error: ", 1)[-1], err.getvalue()
    return "ok", out.getvalue(), err.getvalue()


def _relative(obj, prefix: str):
    """``obj`` with paths into the run's temporary folder made relative to it (the same
    run gives the same row on every worker)."""
    if isinstance(obj, dict):
        return {k: _relative(v, prefix) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_relative(v, prefix) for v in obj]
    if isinstance(obj, str):
        return obj.replace(prefix, "")
    return obj


def flatten(obj: dict, prefix: str = "") -> dict:
    """Nested summary -> flat ``{"a.b": value}``; lists of objects are numbered
    (``results.0.bic``), other lists stay values."""
    flat = {}
    for key, value in obj.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, f"{name}."))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            flat.update(flatten({str(i): v for i, v in enumerate(value)}, f"{name}."))
        else:
            flat[name] = value
    return flat
