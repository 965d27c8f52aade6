"""A client of the UDP bridge in tissuesim's binary packets: what an external process does
(the tests and ``scripts/bench_teleop.py`` use it; docs/teleop.md section 7 has the same
in a few lines of ``socket`` and ``struct``)."""

import socket

from tissuesim.teleop.packets import MAX_DATAGRAM, State, decode_state, encode_command


class BridgeClient:
    """A client of the bridge.

    Args:
        address: the bridge's (host, port).
        timeout: how long :meth:`state` waits for a packet [s].
    """

    def __init__(self, address, timeout: float = 0.5):
        self.address = address
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.timeout = timeout
        self.sock.settimeout(timeout)
        self.seq = 0

    def send(self, kind: str, values=(0.0,) * 6) -> None:
        self.seq += 1
        self.sock.sendto(encode_command(kind, self.seq, values), self.address)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.address)

    def state(self) -> State | None:
        """The next state packet (None on timeout or a bad packet)."""
        try:
            data = self.sock.recv(MAX_DATAGRAM)
        except (TimeoutError, OSError):
            return None
        return decode_state(data)

    def drain(self) -> State | None:
        """The newest state packet waiting (None if none)."""
        newest = None
        self.sock.setblocking(False)
        try:
            while True:
                try:
                    data = self.sock.recv(MAX_DATAGRAM)
                except (BlockingIOError, InterruptedError, OSError):
                    break
                newest = decode_state(data) or newest
        finally:
            self.sock.settimeout(self.timeout)
        return newest

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> "BridgeClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
