"""``tissuesim teleop``: valid runs write the master and slave traces and a summary."""

import json
import threading
import time

import numpy as np
import pytest

from tissuesim.cli import main
from tissuesim.teleop import bridge as bridge_module
from tissuesim.teleop.bridge_client import BridgeClient

JOIN = 30.0  # [s] longest wait for a client thread (generous: a loaded machine)
UDP_RUN = "teleop --operator udp --slave lumped --duration {seconds} --out u.csv --no-plot --json"


def strict(text: str):
    """JSON as a strict parser reads it: NaN and Infinity are errors."""

    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DISPLAY", raising=False)
    return tmp_path


def test_a_lumped_run_writes_the_traces_and_judges_the_run(work, capsys):
    argv = [
        "teleop",
        "--slave",
        "lumped",
        "--architecture",
        "passive",
        "--delay",
        "20ms",
        "--hold",
        "0.5s",
        "--out",
        "t.csv",
        "--plot",
        "t.png",
        "--json",
    ]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    summary = strict(out)
    # the operator model overshoots its 4 mm aim: the slave is held at the measured 4 mm
    assert err.splitlines() == [f"tissuesim teleop: warning: {w}" for w in summary["warnings"]]
    assert "cut to the 4 mm measured depth" in summary["warnings"][0]
    assert summary["limits"]["counts"]["depth_limited"] > 0
    assert summary["outcome"] == "stable"
    a = summary["assessment"]
    assert a["stable"] and a["passive"] and a["min_network_energy"] >= -1e-15
    assert summary["channel"]["delay_s"] == pytest.approx(0.02)
    header = (work / "t.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["time_s", "master_travel_m", "master_rate_m_s"]
    data = np.loadtxt(work / "t.csv", delimiter=",", skiprows=1)
    assert data.shape == (summary["samples"], len(header))
    assert (work / "t.png").stat().st_size > 0


def test_a_psm_run_records_the_session_and_the_teleoperation(work, capsys):
    argv = ["teleop", "--grid", "4", "--hold", "0.3s", "--out", "p.csv", "--no-plot", "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    header = (work / "p.csv").read_text().splitlines()[0].split(",")
    for name in ("depth_m", "arm_force_N", "master_force_N", "slave_force_N", "q_insertion_m"):
        assert name in header
    assert summary["slave"] == "psm" and summary["assessment"]["stable"]
    assert summary["assessment"]["peak_force"] > 0.3  # [N] the default 4 mm press (0.55)


def test_an_external_master_that_never_comes_leaves_the_arm_where_it_was(work, capsys):
    argv = [
        "teleop",
        "--operator",
        "udp",
        "--slave",
        "lumped",
        "--duration",
        "0.2s",
        "--out",
        "u.csv",
        "--no-plot",
        "--json",
    ]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    summary = strict(out)  # no NaN, no Infinity (a swing with no hold is null)
    assert "listening on udp://127.0.0.1:" in err and err.count("\n") == 1
    assert summary["outcome"] == "no client connected" and not summary["bridge"]["connected"]
    assert summary["assessment"]["stable"] is None and summary["assessment"]["swing"] is None
    assert summary["bridge"]["counts"] == {} and summary["bridge"]["rejected"] == 0
    data = np.loadtxt(work / "u.csv", delimiter=",", skiprows=1)
    header = (work / "u.csv").read_text().splitlines()[0].split(",")
    assert np.ptp(data[:, header.index("slave_depth_m")]) <= 1e-9  # the arm never moved


def test_the_study_prints_both_phases_beside_the_thesis(work, capsys):
    argv = [
        "teleop",
        "--study",
        "both",
        "--participants",
        "200",
        "--depth-scale",
        "30",
        "--hold",
        "1s",
        "--json",
    ]
    assert main(argv) == 0
    phases = json.loads(capsys.readouterr().out)
    assert [p["phase"] for p in phases] == ["phase1", "phase2"]
    assert phases[0]["reference"] == "D" and phases[0]["thesis_reference_shares"]["D"] == 0.9
    assert phases[1]["thesis_reference_shares"]["15"] == pytest.approx(7 / 23)
    for p in phases:
        counts = np.array(p["confusion_counts"])
        assert np.all(counts.sum(axis=1) == 200)
    assert list(work.iterdir()) == []  # the study writes nothing unless --plot


def test_without_a_client_the_text_summary_says_so(work, capsys):
    argv = "teleop --operator udp --slave lumped --duration 0.1s --out u.csv --no-plot".split()
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "no client connected to udp://127.0.0.1:" in out
    assert "UNSTABLE" not in out and "peak slave force" not in out


class Published(bridge_module.Bridge):
    """The CLI's bridge, its address published for the test's client."""

    made: list = []

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        Published.made.append(self.address)


def _external(monkeypatch, argv, travel, seconds: float):
    """Run ``argv`` (``--operator udp``) with a client thread streaming the handle's
    ``travel(t)`` [m] for ``seconds``; the JSON summary."""
    Published.made = []
    monkeypatch.setattr(bridge_module, "Bridge", Published)
    errors = []

    def client():
        try:
            deadline = time.monotonic() + JOIN
            while not Published.made and time.monotonic() < deadline:
                time.sleep(0.005)
            with BridgeClient(Published.made[0], timeout=2.0) as c:
                # the handle follows the session's own clock (its state packets): on a busy
                # machine a wall clock would bunch the packets into jumps the guard cuts
                t, start, deadline = 0.0, None, time.monotonic() + JOIN
                while t < seconds and time.monotonic() < deadline:
                    c.send("master", (0.0, 0.0, -travel(t), 0.0, 0.0, 0.0))
                    state = c.drain()
                    if state is not None:  # the handle's time starts at the first state
                        start = state.time if start is None else start
                        t = state.time - start
                    time.sleep(1e-3)
        except Exception as exc:  # noqa: BLE001 - reported by the test
            errors.append(exc)

    thread = threading.Thread(target=client, daemon=True)
    thread.start()
    code = main(argv)
    thread.join(JOIN)
    assert code == 0 and not thread.is_alive() and not errors
    return code


def test_a_clean_external_press_hold_release_is_judged_on_its_hold(work, capsys, monkeypatch):
    """The issue's case: a clean session from an external master was 'UNSTABLE' (it has no
    operator phases); its hold is now read from what took place."""

    def travel(t):  # 3 mm x 30 at the slave after the 0.5 mm clearance, held, released
        return 0.105 * min(t / 0.4, 1.0) if t < 1.6 else max(0.105 * (2.0 - t) / 0.4, 0.0)

    argv = UDP_RUN.format(seconds="2.5s").split()
    _external(monkeypatch, argv, travel, 2.0)
    summary = strict(capsys.readouterr().out)
    a = summary["assessment"]
    assert summary["outcome"] == "stable" and a["stable"] is True
    assert a["judged_s"] >= 0.3  # [s] the end of the hold (about 0.6)
    assert 2.5e-3 < a["hold_depth"] < 3.2e-3 and summary["bridge"]["connected"]
    # nothing cut for depth, force or workspace; on a busy machine the client's packets
    # may come late, and a late packet's step is slowed (a rate limit, counted and said)
    assert all("50 mm/s" in w for w in summary["warnings"])


def test_an_external_master_at_the_end_of_travel_is_held_at_the_measured_depth(
    work, capsys, monkeypatch
):
    """The issue's case: one packet at the end of the handle's travel took the slave to
    8.32 mm of a tissue measured to 4 mm, with no warning."""
    argv = UDP_RUN.format(seconds="1s").split()
    _external(monkeypatch, argv, lambda t: 0.25, 0.8)
    out, err = capsys.readouterr()
    summary = strict(out)
    data = np.loadtxt(work / "u.csv", delimiter=",", skiprows=1)
    header = (work / "u.csv").read_text().splitlines()[0].split(",")
    assert data[:, header.index("slave_command_m")].max() <= 4e-3
    assert data[:, header.index("slave_depth_m")].max() <= 4e-3 + 2.5e-4  # the servo's lag
    assert summary["limits"]["depth_m"] == 4e-3 and summary["limits"]["counts"]["depth_limited"]
    assert any("measured depth" in w for w in summary["warnings"])
    assert "warning: the slave's target was cut to the 4 mm measured depth" in err
