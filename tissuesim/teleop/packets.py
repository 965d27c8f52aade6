"""The UDP bridge's packets: a compact little-endian binary layout, checked field by field.

Command (client to bridge), :data:`COMMAND_SIZE` = 68 bytes::

    offset size type    field
    0      4    char[4] magic   b"TSC1"
    4      1    uint8   version 1
    5      1    uint8   kind    1 servo_cp, 2 servo_jp, 3 servo_cf, 4 master, 5 hold
    6      2    uint16  flags   0 (reserved)
    8      4    uint32  seq     increasing per client, modulo 2^32 (the bridge's rule:
                                tissuesim.teleop.sequence, SEQ_WINDOW and RESYNC)
    12     4    uint32  0       (reserved, keeps the doubles aligned)
    16     48   float64 values[6]
    64     4    uint32  crc32 of bytes 0..63 (zlib.crc32)

``values`` by kind (SI; "base" is the PSM's base frame, the remote centre of
motion; "master" the master frame, z up, pressing along -z):

- servo_cp: contact-point position x, y, z [m] (base), then 0, 0, 0;
- servo_jp: the six joint positions [rad, rad, m, rad, rad, rad];
- servo_cf: force fx, fy, fz [N] and torque tx, ty, tz [N m] the tool applies
  at the contact point (base axes);
- master: the master handle's position x, y, z [m] (master frame, from its
  start), then 0, 0, 0 (the simulator runs the teleoperation and returns the
  force to render);
- hold: six zeros (stay where the set-point is).

State (bridge to client), :data:`STATE_SIZE` = 152 bytes::

    0      4    char[4] magic   b"TSS1"
    4      1    uint8   version 1
    5      1    uint8   state   0 waiting for a first command, 1 following, 2 halted
    6      2    uint16  flags   bit 0 (1): the command was limited this tick (cut to the
                                slave's limits or rate-limited); bit 1 (2): datagrams were
                                dropped unjudged this tick (a flood)
    8      4    uint32  seq     the bridge's, increasing (wraps)
    12     4    uint32  ack     seq of the last command applied (0: none)
    16     8    float64 time    simulation time [s]
    24     24   float64 tip[3]  measured_cp position [m] (base)
    48     24   float64 force[3] measured_cf force [N] (base, the tissue's push on the tool)
    72     48   float64 joints[6] measured_js positions
    120    24   float64 master_force[3] force to render at the master [N] (master mode)
    144    4    uint32  rejected packets so far
    148    4    uint32  crc32 of bytes 0..147

:func:`decode_command` checks, in this order, and names the first failure:
``size`` (not exactly 68 bytes), ``malformed`` (magic, version, kind, flags,
reserved or checksum), ``non_finite`` (a NaN or infinity in ``values``).
Ranges, staleness and the sender are the bridge's business
(:mod:`tissuesim.teleop.bridge`). :class:`BinaryFormat` is this format as the bridge
plugs it in (the other one: :class:`tissuesim.teleop.streamer.DvrkJson`).
"""

import math
import struct
import zlib
from typing import NamedTuple

COMMAND_MAGIC = b"TSC1"
STATE_MAGIC = b"TSS1"
VERSION = 1
KINDS = {1: "servo_cp", 2: "servo_jp", 3: "servo_cf", 4: "master", 5: "hold"}
KIND_CODES = {name: code for code, name in KINDS.items()}
STATES = {"waiting": 0, "following": 1, "halted": 2}
FLAG_LIMITED = 1
"""State flag: the command was limited this tick (the slave's limits, or its rate)."""
FLAG_DROPPED = 2
"""State flag: datagrams were dropped unjudged this tick (more arrived than one tick reads)."""

_COMMAND = struct.Struct("<4sBBHII6d")
_STATE = struct.Struct("<4sBBHIId3d3d6d3dI")
_CRC = struct.Struct("<I")
COMMAND_SIZE = _COMMAND.size + _CRC.size
STATE_SIZE = _STATE.size + _CRC.size
MAX_DATAGRAM = 2048
"""Receive buffer [bytes]: a larger datagram is cut to it, and counted as oversized."""


class Command(NamedTuple):
    kind: str
    seq: int
    values: tuple[float, ...]


class State(NamedTuple):
    state: str
    seq: int
    ack: int
    time: float
    tip: tuple[float, float, float]
    force: tuple[float, float, float]
    joints: tuple[float, ...]
    master_force: tuple[float, float, float]
    rejected: int
    flags: int = 0


def encode_command(kind: str, seq: int, values=(0.0,) * 6) -> bytes:
    """A command packet (``kind`` a name of :data:`KINDS`, six ``values``)."""
    body = _COMMAND.pack(
        COMMAND_MAGIC,
        VERSION,
        KIND_CODES[kind],
        0,
        seq & 0xFFFFFFFF,
        0,
        *[float(v) for v in values],
    )
    return body + _CRC.pack(zlib.crc32(body))


def decode_command(data: bytes) -> Command | str:
    """The command in ``data``, or the reason it is refused: ``size``, ``malformed`` or
    ``non_finite``. Never raises for any bytes."""
    if len(data) != COMMAND_SIZE:
        return "size"
    body = data[: _COMMAND.size]
    (crc,) = _CRC.unpack_from(data, _COMMAND.size)
    if zlib.crc32(body) != crc:
        return "malformed"
    magic, version, kind, flags, seq, reserved, *values = _COMMAND.unpack(body)
    if magic != COMMAND_MAGIC or version != VERSION or kind not in KINDS or flags or reserved:
        return "malformed"
    if not all(math.isfinite(v) for v in values):
        return "non_finite"
    return Command(KINDS[kind], seq, tuple(values))


def encode_state(state: State) -> bytes:
    body = _STATE.pack(
        STATE_MAGIC,
        VERSION,
        STATES[state.state],
        state.flags & 0xFFFF,
        state.seq & 0xFFFFFFFF,
        state.ack & 0xFFFFFFFF,
        state.time,
        *state.tip,
        *state.force,
        *state.joints,
        *state.master_force,
        state.rejected & 0xFFFFFFFF,
    )
    return body + _CRC.pack(zlib.crc32(body))


def decode_state(data: bytes) -> State | None:
    """The state in ``data`` (None if it is not a valid state packet)."""
    if len(data) != STATE_SIZE:
        return None
    body = data[: _STATE.size]
    if zlib.crc32(body) != _CRC.unpack_from(data, _STATE.size)[0]:
        return None
    f = _STATE.unpack(body)
    if f[0] != STATE_MAGIC or f[1] != VERSION:
        return None
    names = {code: name for name, code in STATES.items()}
    if f[2] not in names:
        return None
    return State(
        names[f[2]],
        f[4],
        f[5],
        f[6],
        tuple(f[7:10]),
        tuple(f[10:13]),
        tuple(f[13:19]),
        tuple(f[19:22]),
        f[22],
        f[3],
    )


class BinaryFormat:
    """The binary wire format as the bridge uses it (``--format binary``): a datagram is one
    command; every tick one state packet."""

    name = "binary"
    max_command = COMMAND_SIZE
    """[bytes] a longer datagram is refused as ``oversized`` unread."""

    def decode(self, data: bytes) -> tuple[Command, ...] | str:
        """The datagram's commands (one), or the reason it is refused. Never raises."""
        cmd = decode_command(data)
        return cmd if isinstance(cmd, str) else (cmd,)

    def encode(self, state: State, psm=None) -> tuple[bytes, ...]:
        """The datagrams of one tick's state (``psm``: unused, the packet holds it all)."""
        return (encode_state(state),)
