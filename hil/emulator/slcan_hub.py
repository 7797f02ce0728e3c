"""An emulated Lawicel SLCAN adapter on a local stream socket, bridging to a
python-can bus: the cross-process transport of docs/hil-can.md 2.1 option 2.

The socket is TCP on 127.0.0.1 (``socket://127.0.0.1:PORT``) or, with ``unix_path``,
a Unix-domain socket (``unix:///path``, hil/protocol_unix.py), which costs the
gateway about half per system call. The gateway process opens ``interface =
"slcan", channel = hub.url`` (python-can's real slcan driver, through pyserial's
``serial_for_url``); this hub
answers the adapter commands (``C``, ``O``, ``L``, ``Sn``, ``V``, ``N``) with ``\\r``,
turns ``t``/``T``/``r``/``R`` lines into frames on ``bus`` and frames from ``bus``
into lines. One client at a time; a client that disconnects (e.g. SIGKILL) is
simply dropped, the bus side keeps running.

A frame from the bus that does not fit into the socket's buffer (a client that
has not read for a while) is dropped and counted (``frames_dropped``), as a real
adapter's receive FIFO overflows: the hub never queues seconds of frames behind a
full socket and then releases them, stale, faster than their periods (a burst the
gateway's start-up checks would read as drives sending too often).
"""
from __future__ import annotations

import contextlib
import os
import socket
import threading

import can


def encode_line(msg: can.Message) -> bytes:
    if msg.is_remote_frame:
        head = f"R{msg.arbitration_id:08X}{msg.dlc:d}" if msg.is_extended_id else f"r{msg.arbitration_id:03X}{msg.dlc:d}"
        return head.encode() + b"\r"
    head = f"T{msg.arbitration_id:08X}{msg.dlc:d}" if msg.is_extended_id else f"t{msg.arbitration_id:03X}{msg.dlc:d}"
    return head.encode() + bytes(msg.data).hex().upper().encode() + b"\r"


def decode_line(line: str) -> can.Message | None:
    if not line:
        return None
    kind = line[0]
    if kind in "tr":
        cid, dlc, ext = int(line[1:4], 16), int(line[4]), False
        data = line[5:5 + 2 * dlc]
    elif kind in "TR":
        cid, dlc, ext = int(line[1:9], 16), int(line[9]), True
        data = line[10:10 + 2 * dlc]
    else:
        return None
    remote = kind in "rR"
    return can.Message(arbitration_id=cid, is_extended_id=ext, is_remote_frame=remote, dlc=dlc,
                       data=b"" if remote else bytes.fromhex(data))


class SlcanTcpHub:
    def __init__(self, bus: can.BusABC, host: str = "127.0.0.1", port: int = 0, unix_path: str | None = None):
        if host not in ("127.0.0.1", "localhost", "::1"):
            raise ValueError(f"SlcanTcpHub listens on loopback only, got host {host!r}")
        self.bus = bus
        self.unix_path = unix_path
        if unix_path is not None:
            self.server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            self.server.bind(unix_path)
            self.port = 0
        else:
            self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.server.bind((host, port))
            self.port = self.server.getsockname()[1]
        self.server.listen(1)
        self.server.settimeout(0.1)
        self._client: socket.socket | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self.frames_in = 0
        self.frames_out = 0
        self.frames_dropped = 0      # frames from the bus that did not fit into the client's socket
        self._send_lock = threading.Lock()     # one whole line at a time from both threads
        self.disconnects = 0
        self._threads = [threading.Thread(target=self._accept_loop, daemon=True, name="slcan-accept"),
                         threading.Thread(target=self._bus_loop, daemon=True, name="slcan-bus")]
        for t in self._threads:
            t.start()

    @property
    def url(self) -> str:
        return f"unix://{self.unix_path}" if self.unix_path is not None else f"socket://127.0.0.1:{self.port}"

    def _accept_loop(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self.server.accept()
            except (socket.timeout, OSError):
                continue
            if self.unix_path is None:
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._lock:
                self._client = conn
            self._serve(conn)
            with self._lock:
                self._client = None
            self.disconnects += 1

    def _serve(self, conn: socket.socket) -> None:
        buf = b""
        conn.settimeout(0.1)
        while not self._stop.is_set():
            try:
                chunk = conn.recv(4096)
            except socket.timeout:
                continue
            except OSError:
                return
            if not chunk:
                return
            buf += chunk
            while b"\r" in buf:
                line, buf = buf.split(b"\r", 1)
                text = line.decode(errors="replace")
                msg = decode_line(text)
                if msg is not None:
                    self.frames_in += 1
                    self.bus.send(msg)
                    self._write(b"z\r" if text[0] in "tr" else b"Z\r")
                else:
                    self._write(b"\r")

    def _write(self, data: bytes, drop: bool = False) -> bool:
        """Send one line whole; with ``drop``, not at all if the socket's buffer has no
        room now (False). A line once begun is finished, so the stream never tears."""
        with self._lock:
            c = self._client
        if c is None:
            return False
        with self._send_lock:
            try:
                if drop:
                    # os.write on the descriptor, which a socket with a timeout keeps
                    # non-blocking: socket.send would wait out the timeout first
                    try:
                        k = os.write(c.fileno(), data)
                    except BlockingIOError:
                        return False
                    if k < len(data):
                        c.sendall(data[k:])
                else:
                    c.sendall(data)
            except OSError:
                return False
        return True

    def _bus_loop(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(0.05)
            if msg is None or msg.is_error_frame:
                continue
            if self._write(encode_line(msg), drop=True):
                self.frames_out += 1
            elif self._client is not None:
                self.frames_dropped += 1

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        with self._lock:
            if self._client is not None:
                self._client.close()
        self.server.close()
        if self.unix_path is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.unix_path)
