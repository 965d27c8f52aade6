"""Sweep specs: the design (grid, cases, seeded draws), task ids and seeds, and the command
lines built from a command's own parser. Nothing runs here."""

import contextlib
import io
import math
from pathlib import Path

import numpy as np
import pytest

from tissuesim.cli import build_parser, main
from tissuesim.sweep import Design, SpecError, cli_task, load
from tissuesim.sweep.design import parse_random
from tissuesim.sweep.task import Task, derive_seed

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "sweeps"


def spec(tmp_path: Path, text: str, name: str = "s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return load(path)


# ------------------------------------------------------------------ design
def test_a_grid_is_every_combination_last_axis_fastest():
    d = Design.from_spec({"grid": {"a": [1, 2], "b": ["x", "y", "z"]}}, seed=0)
    points = d.points()
    assert len(points) == 6
    assert points[:3] == [{"a": 1, "b": "x"}, {"a": 1, "b": "y"}, {"a": 1, "b": "z"}]
    assert {(p["a"], p["b"]) for p in points} == {(a, b) for a in (1, 2) for b in "xyz"}


def test_cases_and_draws_multiply_the_grid():
    raw = {
        "grid": {"a": [1, 2]},
        "case": [{"m": "p", "q": 1}, {"m": "r"}],
        "random": {"samples": 3, "x": {"low": 0.0, "high": 1.0}},
    }
    points = Design.from_spec(raw, seed=5).points()
    assert len(points) == 2 * 2 * 3
    # the same three draws are combined with every grid point and case
    draws = [tuple(p["x"] for p in points[i : i + 3]) for i in range(0, 12, 3)]
    assert len(set(draws)) == 1


def test_random_draws_are_seeded_bounded_and_keep_the_unit():
    samples, axes = parse_random(
        {
            "samples": 2000,
            "rate": {"low": "20mm/min", "high": "750mm/min", "log": True},
            "grid": {"low": 2, "high": 5, "integer": True},
            "kind": {"choices": ["flat", "sphere"]},
        }
    )
    d = Design(samples=samples, random=tuple(axes.items()), seed=11)
    a, b = d.points(), d.points()
    assert a == b  # the same seed, the same draws
    assert a != Design(samples=samples, random=tuple(axes.items()), seed=12).points()
    rates = np.array([float(p["rate"].removesuffix("mm/min")) for p in a])
    assert all(p["rate"].endswith("mm/min") for p in a)
    assert rates.min() >= 20 and rates.max() <= 750
    # log-uniform: ln(rate) is uniform, mean at the middle of the log bounds, sd width/sqrt(12)
    lo, hi = math.log(20), math.log(750)
    # achieved -0.030 (1.3 sigma of the mean, 0.023); bound 4 sigma
    assert abs(np.log(rates).mean() - (lo + hi) / 2) < 0.1
    # achieved -0.9 %; bound 5 % (3 sigma of a sample sd of 2000)
    assert np.log(rates).std() == pytest.approx((hi - lo) / math.sqrt(12), rel=0.05)
    assert {p["grid"] for p in a} == {2, 3, 4, 5}
    assert {p["kind"] for p in a} == {"flat", "sphere"}


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        ({"grid": {"a": []}}, "non-empty list"),
        ({"grid": {"a": 1}}, "non-empty list"),
        ({"random": {"x": {"low": 0, "high": 1}}}, "samples"),
        ({"random": {"samples": 0, "x": {"low": 0, "high": 1}}}, "samples"),
        ({"random": {"samples": 2, "x": {"low": "1mm", "high": "4"}}}, "same unit"),
        ({"random": {"samples": 2, "x": {"low": 2, "high": 1}}}, "low < high"),
        ({"random": {"samples": 2, "x": {"low": 0, "high": 1, "log": True}}}, "low > 0"),
        ({"random": {"samples": 2, "x": {"choices": []}}}, "must not be empty"),
        ({"random": {"samples": 2, "x": {"low": 0, "hi": 1}}}, "unknown key"),
        ({"random": {"samples": 2}}, "at least one option"),
        ({"grid": {"a": [1]}, "random": {"samples": 1, "a": {"low": 0, "high": 1}}}, "two factors"),
        ({"grid": {"a": [1]}, "case": [{"a": 2}]}, "two factors"),
    ],
)
def test_a_malformed_design_is_refused(raw, message):
    with pytest.raises(SpecError, match=message):
        Design.from_spec(raw, seed=0)


# -------------------------------------------------------------- ids, seeds
def test_ids_and_seeds_depend_on_the_inputs_only():
    a = Task("m:f", {"command": "simulate", "rate": "1mm/s"}, 7, 0, "/a")
    b = Task("m:f", {"rate": "1mm/s", "command": "simulate"}, 7, 5, "/elsewhere", "label")
    assert a.id == b.id  # key order, position, folder and label do not count
    assert a.id != Task("m:f", {"command": "simulate", "rate": "2mm/s"}, 7, 0, "/a").id
    assert a.id != Task("m:f", a.inputs, 8, 0, "/a").id
    s = derive_seed(0, a.inputs)
    assert 0 <= s < 2**31 and s == derive_seed(0, dict(reversed(a.inputs.items())))
    assert s != derive_seed(1, a.inputs)


def test_adding_a_value_to_an_axis_keeps_the_existing_runs(tmp_path):
    head = 'command = "simulate"\n[options]\nhold = "1s"\n[grid]\n'
    small = spec(tmp_path, head + 'rate = ["20mm/min", "100mm/min"]\n', "a.toml")
    large = spec(tmp_path, head + 'rate = ["20mm/min", "50mm/min", "100mm/min"]\n', "b.toml")
    ids = {t.id: t.seed for t in large.tasks}
    assert all(ids[t.id] == t.seed for t in small.tasks)  # found again: resumed, not rerun


def test_a_palpate_run_keeps_the_id_it_had_before_it_ran_as_its_job(tmp_path):
    """A folder swept when palpate ran as a command line resumes: the runner, hence the
    run's id and seed, are those of then (the values of that version)."""
    (t,) = spec(tmp_path, 'command = "palpate"\nseed = 1\n[options]\ngrid = 2\n').tasks
    assert (t.runner, t.id, t.seed) == (
        "tissuesim.sweep.cli_task:run",
        "0e000b9a169a5de8",
        1855558160,
    )


# ----------------------------------------------------------- command lines
def test_options_become_the_command_line_the_user_would_type(tmp_path):
    s = spec(
        tmp_path,
        """
command = "simulate"
outputs = ["csv", "plot"]
[options]
model = "kelvin"
param = ["k0=1N/m", "k1=1N/m", "b1=1Ns/m"]
hold = "2.5s"
[grid]
rate = ["1mm/s"]
""",
    )
    (t,) = s.tasks
    assert t.payload["argv"] == [
        "simulate",
        "--model",
        "kelvin",
        "--param",
        "k0=1N/m",
        "--param",
        "k1=1N/m",
        "--param",
        "b1=1Ns/m",
        "--hold",
        "2.5s",
        "--rate",
        "1mm/s",
    ]
    out = t.payload["out"]
    assert out[:2] == ["--out", "{folder}/simulate.csv"] and "--json" in out
    assert out[out.index("--plot") + 1] == "{folder}/simulate.png"
    assert t.cwd == str(tmp_path.resolve())  # relative paths are the spec's
    assert t.inputs == {
        "command": "simulate",
        "model": "kelvin",
        "param": ["k0=1N/m", "k1=1N/m", "b1=1Ns/m"],
        "hold": "2.5s",
        "rate": "1mm/s",
    }


def test_flags_are_written_only_when_true_and_unkept_outputs_are_off(tmp_path):
    s = spec(tmp_path, 'command = "palpate"\n[grid]\nforce = [true, false]\n')
    argvs = [t.payload["argv"] for t in s.tasks]
    assert argvs == [["palpate", "--force"], ["palpate"]]
    out = s.tasks[0].payload["out"]
    assert "--no-plot" in out and out[out.index("--rerun") + 1] == "off"


def test_a_scan_s_trace_is_an_output_the_sweep_names_per_run(tmp_path):
    kept = spec(tmp_path, 'command = "scan"\noutputs = ["trace"]\n[grid]\npoints = ["2", "3"]\n')
    traces = [t.payload["out"][t.payload["out"].index("--trace") + 1] for t in kept.tasks]
    assert traces == ["{folder}/scan-trace.csv"] * 2  # {folder}: each run's own
    unkept = spec(tmp_path, 'command = "scan"\noutputs = []\n', "u.toml")
    assert "--trace" not in unkept.tasks[0].payload["out"]


def test_a_command_with_a_seed_option_gets_each_runs_seed(tmp_path):
    s = spec(
        tmp_path,
        'command = "fit"\noutputs = []\n[options]\ncurve = "c.csv"\n'
        '[grid]\nmodel = ["kelvin", "maxwell"]\n',
    )
    for t in s.tasks:
        argv = t.payload["argv"]
        assert argv[argv.index("--seed") + 1] == str(t.seed)
    assert len({t.seed for t in s.tasks}) == 2
    chosen = spec(
        tmp_path,
        'command = "fit"\noutputs = []\n[options]\ncurve = "c.csv"\n[grid]\nseed = [3, 4]\n',
        "c.toml",
    )
    assert [t.seed for t in chosen.tasks] == [3, 4]
    assert [t.payload["argv"].count("--seed") for t in chosen.tasks] == [1, 1]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "name the command"),
        ('command = "bogus"', "unknown command 'bogus'"),
        ('command = "scene"', "no --json summary"),
        ('command = "sweep"', "cannot run sweeps"),
        ('command = "simulate"\n[options]\nbogus = 1', "has no option --bogus"),
        ('command = "simulate"\n[options]\nout = "x.csv"', "set by the sweep"),
        ('command = "simulate"\n[options]\nforce = "yes"', "is a flag"),
        ('command = "simulate"\n[options]\nrate = ["1mm/s"]', "put the list under [grid]"),
        ('command = "simulate"\n[grid]\nprotocol = ["zigzag"]', "invalid choice: 'zigzag'"),
        ('command = "simulate"\n[grid]\ncycles = ["two"]', "invalid int value"),
        ('command = "simulate"\n[options]\nrate = "1mm/s"\n[grid]\nrate = ["2mm/s"]', "both fixed"),
        ('command = "simulate"\n[grid]\nrate = ["1mm/s", "1mm/s"]', "same inputs"),
        ('command = "simulate"\ngrids = 1', "unknown key 'grids'"),
        ('command = "simulate"\noutputs = ["video"]', "unknown output 'video'"),
        ('command = "fit"\n[options]\ncurve = "c.csv"', "writes no CSV"),
        ('command = "scan"\n[options]\ntrace = "t.csv"', "set by the sweep"),
        ('command = "palpate"\noutputs = ["trace"]', "writes no trace"),
        ('command = "teleop"\n[options]\nstudy = "phase1"', "one row per simulated trial"),
        ('command = "simulate"\nseed = -1', "seed"),
        ("command = [", "not valid TOML"),
    ],
)
def test_a_malformed_spec_is_one_clear_error(tmp_path, text, message):
    with pytest.raises(SpecError, match=message.replace("[", r"\[")) as err:
        spec(tmp_path, text)
    assert "\n" not in str(err.value) and str(err.value).startswith(str(tmp_path))


# ------------------------------------------------- values read before any run
@pytest.mark.parametrize(
    ("text", "message"),
    [
        # the issue's case: bare numbers, once rows failed with exit 0
        (
            'command = "simulate"\n[grid]\ndepth = [2, 3]',
            "option 'depth' = 2: --depth: '2' has no unit; write e.g. 2m",
        ),
        ('command = "simulate"\n[grid]\ndepth = ["3mm", "2"]', "option 'depth' = '2': "),
        ('command = "simulate"\n[options]\nhold = 2.5', "option 'hold' = 2.5: --hold: '2.5' has"),
        ('command = "palpate"\n[[case]]\nrate = "fast"', "cannot read 'fast' as a number"),
        ('command = "simulate"\n[grid]\ndepth = ["4mmm"]', "unit 'mmm' is not a length unit"),
        ('command = "simulate"\n[grid]\ndepth = ["4s"]', "unit 's' is not a length unit"),
        ('command = "palpate"\n[options]\nlateral = "20N"', "unit 'N' is not a stiffness unit"),
        (
            'command = "simulate"\n[random]\nsamples = 3\ndepth = { low = 1, high = 3 }',
            "option 'depth' = 2.27392: ",
        ),  # a range without its unit draws bare numbers
        (
            'command = "simulate"\n[random]\nsamples = 40\nhold = { choices = ["1s", "2"] }',
            "option 'hold' = '2'",
        ),  # found in every draw, not only the first
        (
            'command = "simulate"\n[options]\nmodel = "kelvin"\nparam = ["k0=1N/m", "k1=1"]',
            "option 'param' = 'k1=1': --param k1: '1' has no unit",
        ),
        ('command = "simulate"\n[options]\nmodel = "kelvin"\nparam = ["k0"]', "NAME=VALUE"),
        (
            'command = "simulate"\n[options]\nmodel = "kelvin"\nparam = ["q=1N/m"]',
            "unknown quantity",
        ),
        (
            'command = "teleop"\n[grid]\ntarget = ["2mm", "3N", "4s"]',
            "cannot read '4s' as a length or force",
        ),
        ('command = "scan"\n[grid]\ntarget-force = ["4mN", "4mm"]', "not a force unit"),
    ],
)
def test_a_value_the_command_cannot_read_is_one_spec_error(tmp_path, text, message):
    """Every value of every factor is read up front with the units parser the command runs,
    so a malformed one is the spec's error, not a failed row per run."""
    with pytest.raises(SpecError) as err:
        spec(tmp_path, text)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_values_the_commands_read_pass_as_they_are(tmp_path):
    s = spec(
        tmp_path,
        """
command = "teleop"
[options]
delay = "20ms"
[grid]
target = ["2mm", "5N"]
hold = ["1s", "1.5s"]
[random]
samples = 2
speed = { low = "60mm/s", high = "120mm/s" }
""",
    )
    assert len(s.tasks) == 8
    assert s.tasks[1].payload["argv"][:5] == ["teleop", "--delay", "20ms", "--target", "2mm"]


def test_a_bare_number_in_a_spec_exits_2_before_any_run(tmp_path, capsys):
    """The command line: one error line, exit 2, no folder, nothing run."""
    path = tmp_path / "s.toml"
    path.write_text('command = "simulate"\n[grid]\ndepth = [2, 3]\n')
    code = main(["sweep", str(path), "--out-dir", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"tissuesim sweep: error: {path}: option 'depth' = 2: ")
    assert not (tmp_path / "out").exists()


SWEEPABLE = ("palpate", "scan", "simulate", "fit", "control", "teleop", "tissues")
CURVE = str(ROOT / "tests" / "data" / "ecoflex-compression-ramp" / "EF30_0T_A1.csv")
CONTEXT = {
    ("fit", "area"): ["--curve", CURVE],
    ("fit", "height"): ["--curve", CURVE],
    ("scan", "max-depth"): ["--target-force", "4mN"],
    ("scan", "speed"): ["--mode", "sliding"],
}
"""Options a command reads only beside another one."""


def _text_options(command: str) -> dict:
    parser = cli_task.command_parser(build_parser(), command)
    return {
        name: a
        for name, a in cli_task._options(parser).items()
        if a.nargs != 0 and a.type is None and not a.choices
    }


def test_every_text_option_of_every_sweepable_command_is_classified():
    """A new text option must say whether the sweep reads it as a quantity (and in which
    dimension), or leaves it to the command: otherwise a bare number for it would again
    become a failed row per run."""
    for command in SWEEPABLE:
        for name in _text_options(command):
            known = any(
                name in group
                for group in (cli_task.QUANTITIES, cli_task.NOT_QUANTITIES, cli_task.QUANTITY_LISTS)
            )
            assert known or name in cli_task.OWNED or name == "param", (
                f"{command} --{name}: add it to cli_task.QUANTITIES or NOT_QUANTITIES"
            )


def test_the_sweep_reads_each_quantity_as_its_command_does():
    """For every quantity option of every command, a bare number and an unknown unit: the
    sweep's message is the command's own line (the command, run with that value, stops at
    once with it), so the table of dimensions cannot drift from the commands."""
    seen = set()
    for command in SWEEPABLE:
        options = _text_options(command)
        for name in (n for n in cli_task.QUANTITIES if n in options):
            for value in ("2", "2furlong"):
                argv = [command, f"--{name}", value, *CONTEXT.get((command, name), [])]
                err = io.StringIO()
                with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                    code = main([*argv, "--json"])
                said = err.getvalue().strip().split(": error: ", 1)[-1]
                if "--watchdog is read only with --operator udp" in said:
                    continue  # the UDP bridge: not started for a test
                with pytest.raises(SpecError) as ours:
                    cli_task.check_value(name, value)
                assert (
                    code == 2
                    and said.startswith(f"--{name}: '{value}'")
                    or (f"--{name}: unit 'furlong'" in said)
                ), said
                if len(cli_task.QUANTITIES[name]) == 1 or value == "2":
                    assert str(ours.value) == said
                seen.add(name)
    assert seen == set(cli_task.QUANTITIES) - {"patch", "watchdog"}  # patch: scene only
    for command in SWEEPABLE:  # lists: X,Y
        options = _text_options(command)
        for name in (n for n in cli_task.QUANTITY_LISTS if n in options):
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                code = main([command, f"--{name}", "2mm,2", "--json"])
            said = err.getvalue().strip().split(": error: ", 1)[-1]
            with pytest.raises(SpecError) as ours:
                cli_task.check_value(name, "2mm,2")
            assert code == 2 and str(ours.value) == said
            with pytest.raises(SpecError, match="takes 2 values"):
                cli_task.check_value(name, "2mm")
            seen.add(name)
    assert seen >= set(cli_task.QUANTITY_LISTS)


# ---------------------------------------------------------------- examples
def test_the_example_specs_load():
    big = load(EXAMPLES / "palpate-tissues.toml")
    assert len(big.tasks) == 25 * 3 * 4 * 3  # tissues x indenters x rates x grid sizes
    assert set(big.swept) == {"tissue", "indenter", "rate", "grid"}
    small = load(EXAMPLES / "small.toml")
    assert 4 <= len(small.tasks) <= 20
    pop = load(EXAMPLES / "population-ecoflex.toml")
    kinds = [t.inputs["fit"] for t in pop.tasks]
    assert kinds.count("specimen") == 5 * len({t.inputs["model"] for t in pop.tasks})
