"""``tissuesim serve`` and ``tissuesim teleop --operator udp --format dvrk-json`` on the
command line: a client in the dVRK streamer's JSON (plain ``json`` and ``socket``) drives
them; bad input is one line and exit 2, with nothing written."""

import threading
import time

import numpy as np
import pytest
from test_teleop_cli import Published, strict
from test_teleop_streamer import StreamerClient

from tissuesim.cli import main
from tissuesim.teleop import bridge as bridge_module

JOIN = 30.0  # [s] longest wait for a client thread (generous: a loaded machine)


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DISPLAY", raising=False)
    Published.made = []
    monkeypatch.setattr(bridge_module, "Bridge", Published)
    return tmp_path


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ("--format xml", "argument --format: invalid choice"),
        ("--grid 1", "--grid must be 2..128"),
        ("--duration -1s", "--duration must be > 0"),
        ("--duration 11min", "--duration must be at most 600 s"),
        ("--duration 3kg", "--duration"),
        ("--watchdog 0ms", "--watchdog must be > 0"),
        ("--watchdog 20s", "watchdog"),
        ("--port 70000", "port"),
        ("--bind 256.1.1.1", "cannot bind"),
        ("--tissue no-such-tissue", "no-such-tissue"),
        ("--out missing/dir/s.csv", "missing"),
        ("--plot s.txt", ".png"),
        ("--rerun nowhere:x", "--rerun"),
    ],
)
def test_bad_input_is_one_line_and_exit_2_with_nothing_written(work, capsys, argv, message):
    code = main(["serve", "--grid", "2", "--duration", "0.05s", *argv.split()])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("tissuesim") and message in err, err
    assert "Traceback" not in err
    assert list(work.iterdir()) == []


def test_without_a_client_the_service_says_so_and_the_arm_stays(work, capsys):
    argv = "serve --format dvrk-json --grid 2 --duration 0.1s --out s.csv --plot s.png --json"
    assert main(argv.split()) == 0
    out, err = capsys.readouterr()
    summary = strict(out)
    assert summary["outcome"] == "no client connected" and summary["counts"] == {}
    assert "udp://127.0.0.1:" in err and "dvrk-json" in err and err.count("\n") == 1
    data = np.loadtxt(work / "s.csv", delimiter=",", skiprows=1)
    header = (work / "s.csv").read_text().splitlines()[0].split(",")
    assert np.ptp(data[:, header.index("depth_m")]) <= 1e-6  # [m] the arm never moved
    assert (work / "s.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _client(script, errors):
    def run():
        try:
            deadline = time.monotonic() + JOIN
            while not Published.made and time.monotonic() < deadline:
                time.sleep(0.005)
            c = StreamerClient(Published.made[0])
            try:
                script(c)
            finally:
                c.close()
        except Exception as exc:  # noqa: BLE001 - reported by the test
            errors.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def _stream(c, seconds: float, message) -> int:
    """Send ``message(t)`` every millisecond for ``seconds``, reading what comes; how many
    were sent."""
    t0, sent = time.perf_counter(), 0
    while (t := time.perf_counter() - t0) < seconds:
        c.send(message(t))
        sent += 1
        c.read()
        time.sleep(1e-3)
    return sent


def test_serve_takes_the_measured_depth_as_the_floor_of_its_box(work, capsys):
    """The chicken breast was measured to 4 mm: a servo_cp 6 mm deep (inside the 8 mm box of
    old) is refused; one 2 mm deep is followed, and its force comes back."""
    seen, errors = {}, []

    def script(c):
        deadline = time.monotonic() + JOIN
        while "measured_cp" not in c.latest and time.monotonic() < deadline:
            c.send({"hold": ""})
            c.read()
            time.sleep(1e-3)
        p0 = np.array(c.latest["measured_cp"]["Position"]["Translation"])
        seen["p0"] = p0

        def at(depth):  # [m] below the surface (the tool starts 0.5 mm above it)
            p = p0 - [0.0, 0.0, 5e-4 + depth]
            return {"servo_cp": {"Goal": {"Translation": list(p)}}}

        seen["deep"] = _stream(c, 0.4, lambda t: at(6e-3))
        _stream(c, 0.6, lambda t: at(2e-3 * min(t / 0.3, 1.0)))
        seen["force"] = c.latest["measured_cf"]["Force"][2]
        seen["rejected"] = c.latest["operating_state"]["tissuesim"]["Rejected"]

    thread = _client(script, errors)
    # a 200 ms watchdog: a client thread on a busy machine may miss 50 ms
    argv = "serve --format dvrk-json --grid 4 --duration 2s --watchdog 200ms --out s.csv --json"
    argv = argv.split()
    assert main(argv) == 0
    thread.join(JOIN)
    assert not thread.is_alive() and not errors
    summary = strict(capsys.readouterr().out)
    assert summary["workspace_box_m"]["depth"] == 4e-3 and summary["outcome"] == "served"
    assert summary["counts"]["out_of_range"] == seen["deep"] == summary["rejected"]
    assert seen["rejected"] == seen["deep"]  # the client is told
    assert seen["force"] > 0.05  # [N] at 2 mm (achieved 0.09)
    # [m] the servo runs on past a set-point stopped from 50 mm/s by up to 0.23 mm (section 4
    # of docs/teleop.md): achieved 2.02e-3 (a smooth ramp) .. 2.23e-3 (a busy machine's jump)
    assert 1.5e-3 < summary["deepest_m"] < 2e-3 + 2.5e-4
    # refused commands do not feed the watchdog: it halts in the 0.4 s of them, the first
    # valid one resumes, and it halts again when the client stops before the service (a
    # client thread starved on a busy machine may add a halt, resumed too)
    c = summary["counts"]
    assert c["watchdog_halts"] == c["resumed"] + 1 >= 2


def test_teleop_takes_an_external_master_in_dvrk_json(work, capsys):
    """``--operator udp --format dvrk-json``: the handle's position as servo_cp, the force to
    render back as body/servo_cf."""
    felt, errors = [], []

    def script(c):
        def press(t):  # 3 mm x 30 at the slave after the 0.5 mm clearance, held
            z = -0.105 * min(t / 0.4, 1.0)
            return {"servo_cp": {"Goal": {"Translation": [0.0, 0.0, z]}}}

        _stream(c, 0.8, press)
        felt.append(c.latest["body/servo_cf"]["Force"][2])
        felt.append(c.latest["operating_state"]["State"])

    thread = _client(script, errors)
    argv = (
        "teleop --operator udp --format dvrk-json --slave lumped --duration 1.2s "
        "--out u.csv --no-plot --json"
    ).split()
    assert main(argv) == 0
    thread.join(JOIN)
    assert not thread.is_alive() and not errors
    summary = strict(capsys.readouterr().out)
    assert summary["bridge"]["format"] == "dvrk-json" and summary["bridge"]["connected"]
    assert felt[0] > 1.0 and felt[1] == "ENABLED"  # [N] x10 the slave's (achieved 2.2)
    assert summary["bridge"]["rejected"] == 0


def test_teleop_format_needs_the_udp_operator(work, capsys):
    assert main("teleop --format dvrk-json --slave lumped".split()) == 2
    err = capsys.readouterr().err
    assert err == "tissuesim teleop: error: --format is read only with --operator udp\n"
