"""The dVRK socket streamer's wire format (``--format dvrk-json``): UDP datagrams of JSON
keyed by CRTK command names, as the dVRK's own streamer speaks them.

The shapes follow jhu-saw/sawSocketStreamer (``components/code/mtsSocketStreamer.cpp``)
and the dVRK's configurations of it (jhu-dvrk/sawIntuitiveResearchKit,
``share/socket-streamer/``); docs/teleop.md section 7 lists every field with its unit
and frame. In short:

- in: one JSON object per datagram, each key a command, its value the command's
  payload: ``{"servo_jp": {"Goal": [6 joints]}}``, ``{"servo_cp": {"Goal": {"Rotation":
  3 x 3, "Translation": [x, y, z]}}}``, ``{"servo_cf": {"Force": [fx, fy, fz, tx, ty,
  tz]}}``, ``{"hold": ""}``; several keys in one object are applied in their order, so
  the last one stands. At most :data:`MAX_COMMAND` bytes (the streamer's receive buffer);
- out, every tick, each read command its own datagram ``{"<name>": payload}``:
  ``measured_js``, ``setpoint_js`` (``Name``, ``Position``, ``Velocity``, ``Effort``),
  ``measured_cp`` (``Position``: ``Rotation``, ``Translation``), ``measured_cf``
  (``Force``), then ``operating_state``; each payload with ``Timestamp`` (simulation
  time [s]) and ``Valid``.

Master mode (``tissuesim teleop --operator udp --format dvrk-json``): the client is the
master; ``servo_cp``'s ``Goal.Translation`` is the handle's position (master frame, from
its start, pressing along -z) and the force to render comes back as ``body/servo_cf``,
the command the dVRK's teleoperation sends its MTM.

Stricter than the streamer (which applies the known keys and logs the others): a datagram
is judged whole, and refused, counted by its reason, if it is not strict JSON
(``malformed``; ``NaN`` and ``Infinity`` are ``non_finite``), names a command this
service does not take (``unknown_command``), has a vector or matrix of the wrong size
(``shape``), a value that is not a number (``malformed``) or not finite
(``non_finite``). Fields of a payload that tissuesim does not use (``Velocity``,
``TimeLimit``, ...) are ignored. Decoding never raises.
"""

import json
import math

from tissuesim.errors import OptionError
from tissuesim.teleop.packets import FLAG_DROPPED, FLAG_LIMITED, BinaryFormat, Command, State

FORMATS = ("binary", "dvrk-json")
"""The wire formats, by their ``--format`` names."""

MAX_COMMAND = 1024
"""[bytes] the largest command datagram: the dVRK streamer's receive buffer."""

OPERATING_STATES = {"waiting": "ENABLED", "following": "ENABLED", "halted": "PAUSED"}
"""The bridge's state as CRTK's operating state (``PAUSED``: holding after a watchdog halt,
resumed by the next valid command; ``ENABLED``: powered, taking commands)."""

ZEROS = (0.0,) * 6
IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
BASE, CONTACT = "psm_base", "contact_point"
"""measured_cp's frames: the PSM's base frame (the RCM) and the indenter's contact point."""
SURFACE = "tissue_surface"
"""Master mode's frame of the slave: world axes (z up), origin on the undeformed surface."""


class _Refused(Exception):
    """A payload refused, with its reason (never leaves this module)."""

    def __init__(self, reason: str):
        self.reason = reason


def _constant(name: str):
    raise _Refused("non_finite")  # NaN, Infinity, -Infinity: not strict JSON, not a value


def _number(x) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise _Refused("malformed")
    try:
        v = float(x)
    except OverflowError:  # an integer too large for a float
        raise _Refused("non_finite") from None
    if not math.isfinite(v):  # e.g. 1e999
        raise _Refused("non_finite")
    return v


def _vector(x, n: int) -> tuple[float, ...]:
    if not isinstance(x, list):
        raise _Refused("malformed")
    if len(x) != n:
        raise _Refused("shape")
    return tuple(_number(v) for v in x)


def _field(payload, name: str):
    if not isinstance(payload, dict) or name not in payload:
        raise _Refused("malformed")
    return payload[name]


def _servo_jp(payload) -> tuple[float, ...]:
    return _vector(_field(payload, "Goal"), 6)


def _servo_cp(payload) -> tuple[float, ...]:
    goal = _field(payload, "Goal")
    p = _vector(_field(goal, "Translation"), 3)
    if "Rotation" in goal:  # checked, then not used: the wrist is kept straight
        rows = goal["Rotation"]
        if not isinstance(rows, list) or len(rows) != 3:
            raise _Refused("shape" if isinstance(rows, list) else "malformed")
        for row in rows:
            _vector(row, 3)
    return (*p, 0.0, 0.0, 0.0)


def _servo_cf(payload) -> tuple[float, ...]:
    return _vector(_field(payload, "Force"), 6)


def _hold(payload) -> tuple[float, ...]:
    if payload not in ("", None, {}):  # a void command
        raise _Refused("malformed")
    return ZEROS


PSM_COMMANDS = {
    "servo_jp": ("servo_jp", _servo_jp),
    "servo_cp": ("servo_cp", _servo_cp),
    "servo_cf": ("servo_cf", _servo_cf),
    "hold": ("hold", _hold),
}
"""What the PSM service takes: the key, the bridge's command kind, its payload's reader."""

MASTER_COMMANDS = {"servo_cp": ("master", _servo_cp)}
"""What master mode takes: the handle's position as ``servo_cp``."""


def _array(values) -> tuple[str, bool]:
    """``values`` as a JSON array, and whether all of them are finite (the others are written
    ``null``: strict JSON, and the payload says ``"Valid": false``)."""
    vals = values.tolist() if hasattr(values, "tolist") else [float(v) for v in values]
    text = ",".join(map(repr, vals))  # repr: the shortest exact text
    if "n" not in text:  # no "nan", "inf": all finite
        return "[" + text + "]", True
    return "[" + ",".join(repr(v) if math.isfinite(v) else "null" for v in vals) + "]", False


_TRUE = {True: "true", False: "false"}


def _joints(name: str, names: str, js, t: str) -> bytes:
    """A joint state (measured_js, setpoint_js); ``names`` and ``t`` already JSON."""
    (q, a), (v, b), (e, c) = _array(js.position), _array(js.velocity), _array(js.effort)
    return (
        f'{{"{name}":{{"Name":{names},"Position":{q},"Velocity":{v},"Effort":{e},'
        f'"Timestamp":{t},"Valid":{_TRUE[a and b and c]}}}}}'
    ).encode()


def _pose(R, p, frame: str, t: str) -> bytes:
    """measured_cp: rotation ``R`` (3 x 3) and translation ``p`` [m] in ``frame``."""
    rows = [_array(r) for r in R]
    (tr, ok) = _array(p)
    ok = ok and all(r[1] for r in rows)
    rot = "[" + ",".join(r[0] for r in rows) + "]"
    return (
        f'{{"measured_cp":{{"Position":{{"Rotation":{rot},"Translation":{tr}}},'
        f'"ReferenceFrame":"{frame}","MovingFrame":"{CONTACT}","Timestamp":{t},'
        f'"Valid":{_TRUE[ok]}}}}}'
    ).encode()


def _wrench(name: str, w, frame: str, moving: str, t: str) -> bytes:
    """A wrench [N, N m] (measured_cf, body/servo_cf) in ``frame``'s axes."""
    force, ok = _array(w)
    moving = f'"MovingFrame":"{moving}",' if moving else ""
    return (
        f'{{"{name}":{{"Force":{force},"ReferenceFrame":"{frame}",{moving}'
        f'"Timestamp":{t},"Valid":{_TRUE[ok]}}}}}'
    ).encode()


def _operating_state(state: State, t: str) -> bytes:
    s = state
    extra = (
        f'{{"State":"{s.state}","Seq":{s.seq},"Ack":{s.ack},"Rejected":{s.rejected},'
        f'"Limited":{_TRUE[bool(s.flags & FLAG_LIMITED)]},'
        f'"Dropped":{_TRUE[bool(s.flags & FLAG_DROPPED)]}}}'
    )
    head = f'{{"operating_state":{{"State":"{OPERATING_STATES[s.state]}","IsHomed":true,'
    return (head + f'"IsBusy":false,"Timestamp":{t},"Valid":true,"tissuesim":{extra}}}}}').encode()


class DvrkJson:
    """The dVRK streamer's JSON as the bridge uses it.

    Args:
        master: master mode (the client sends the handle's position; see the module).
    """

    name = "dvrk-json"
    max_command = MAX_COMMAND

    def __init__(self, master: bool = False):
        self.master = master
        self.commands = MASTER_COMMANDS if master else PSM_COMMANDS
        self._names: dict[tuple[str, ...], str] = {}  # joint names as JSON

    def decode(self, data: bytes) -> tuple[Command, ...] | str:
        """The datagram's commands in order (without sequence numbers: the bridge numbers
        them by arrival), or the reason it is refused. Never raises."""
        try:
            obj = json.loads(data, parse_constant=_constant)
            if not isinstance(obj, dict) or not obj:
                return "malformed"
            out = []
            for key, payload in obj.items():
                entry = self.commands.get(key)
                if entry is None:
                    return "unknown_command"
                kind, read = entry
                out.append(Command(kind, None, read(payload)))
            return tuple(out)
        except _Refused as exc:
            return exc.reason
        except (ValueError, RecursionError):  # not JSON, not UTF-8, nested too deep
            return "malformed"

    def encode(self, state: State, psm=None) -> tuple[bytes, ...]:
        """One tick's datagrams: the read commands, then ``operating_state``. ``psm``: the
        CRTK PSM (its joints, set-point, pose and wrench); master mode sends the slave's
        contact point and force and the force to render instead. Written from templates
        (json.dumps of the payloads cost 0.2 ms a tick); a test reads them back with json."""
        t = repr(float(state.time))
        if psm is None:
            zeros = (0.0, 0.0, 0.0)
            return (
                _pose(IDENTITY, state.tip, SURFACE, t),
                _wrench("measured_cf", (*state.force, *zeros), SURFACE, CONTACT, t),
                _wrench("body/servo_cf", (*state.master_force, *zeros), "master", "", t),
                _operating_state(state, t),
            )
        js, sp, T = psm.measured_js(), psm.setpoint_js(), psm.measured_cp()
        names = self._names.get(js.name)
        if names is None:
            names = self._names[js.name] = json.dumps(list(js.name), separators=(",", ":"))
        return (
            _joints("measured_js", names, js, t),
            _joints("setpoint_js", names, sp, t),
            _pose(T[:3, :3], T[:3, 3], BASE, t),
            _wrench("measured_cf", psm.measured_cf(), BASE, CONTACT, t),
            _operating_state(state, t),
        )


def wire_format(name: str, master: bool = False):
    """The wire format called ``name`` (``binary`` or ``dvrk-json``) for the PSM service or,
    ``master``, for an external master."""
    if name == "binary":
        return BinaryFormat()
    if name == "dvrk-json":
        return DvrkJson(master)
    raise OptionError(f"--format must be binary or dvrk-json, got {name!r}")
