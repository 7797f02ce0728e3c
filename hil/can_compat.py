"""The one place where the gateway leans on python-can beyond its plain public calls
(``can.Bus``, ``send``, ``recv``, ``Notifier``, ``Logger``). Checked by
tests/hil/test_can_compat.py, which fails when python-can changes what this
module relies on.

* :func:`interface_class`: the bus class of an interface name from the public
  registry ``can.interfaces.BACKENDS`` (built-ins plus ``can.interface`` entry
  points). ``can.Bus(...)`` itself would merge missing keys from ``can.rc``,
  ``CAN_*`` environment variables and ``~/.canrc`` (docs/hil-can.md 2.2), so the
  gateway instantiates the class with exactly the TOML's keyword arguments.
* :func:`whole_line_slcan_class`: python-can's ``slcanBus`` (4.6) reads one byte
  per ``read(1)`` call (``in_waiting`` of them per pass), and pyserial's
  ``socket://`` reports ``in_waiting`` as 0 or 1, so a non-blocking drain gets one
  byte per call and starves, and each byte costs a select and a recv. There is no
  public option for this; the subclass overrides ``_read`` to take every pending
  byte in one ``read`` and queue the complete lines on the base class's own
  ``_queue`` (which its ``_recv_internal`` empties first; its ``_buffer``, ``_OK``
  and ``_ERROR`` are used as they are), and ``_recv_internal``, python-can's
  documented extension point for ``BusABC`` subclasses, to skip the adapter's
  acknowledgement lines, which decode to no frame. With ``defer_writes`` (set by
  the gateway while its loop runs) ``_write`` collects the cycle's lines and
  ``flush_deferred()`` sends them in one write: one system call per cycle instead
  of one per frame (over TCP each ``send`` wakes the receiving process, which under
  SCHED_OTHER can take the CPU from the loop inside the call; bench/RESULTS.md).
  While deferring, ``send`` formats the frame's ASCII line itself into that one
  preallocated buffer (a cached header per id and DLC, the payload hex-encoded in
  one call), without python-can's f-strings and ``str.encode`` per frame.
* ``WholeLineSlcanBus.drain(table, now, cap)``: the gateway's per-cycle receive in
  bulk (one ``read`` of every pending byte, the lines parsed in place, every frame
  handed to its handler in ``table`` as one reused ``can.Message``), instead of one
  ``recv`` per frame, each building a ``can.Message`` from a ``str`` line
  (bench/hil/profile_hil.py; the frames and bytes against hand-checked lines in
  tests/hil/test_frame_paths.py).
* The line parsing with the hand-over to the handlers, and the formatting of a line,
  run in C (hil/_slcan.c ``dispatch``, ``put_frame``) when the extension is built;
  the Python code below is the reference (:func:`use_native` switches; the tests run
  both and compare them on random lines). A frame line that is not well formed (not
  hex, a DLC beyond 8, shorter than its DLC) raises ValueError on both paths, which
  the gateway takes as a fault of the bus.
* ``register_unix_urls``: pyserial opens ``unix:///path`` (hil/protocol_unix.py), the
  emulated rig's adapter in the Unix domain.
"""
from __future__ import annotations

import importlib
import socket
import time
from binascii import b2a_hex, unhexlify
from typing import Any

import can
from can.interfaces import BACKENDS


def interface_class(interface: str) -> type[can.BusABC]:
    """The BusABC subclass registered for ``interface``; ValueError if there is none."""
    try:
        module_name, class_name = BACKENDS[interface]
    except KeyError:
        raise ValueError(f"unknown CAN interface {interface!r}; python-can knows: "
                         f"{', '.join(sorted(BACKENDS))}") from None
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
    except Exception as exc:  # noqa: BLE001 - a driver's own import problem, e.g. a missing extra
        raise can.CanInterfaceNotImplementedError(
            f"CAN interface {interface!r} ({module_name}.{class_name}) cannot be loaded: {exc}") from None
    return cls


try:
    from . import _slcan as _NATIVE_MODULE     # hil/_slcan.c: the same frame paths in C
except ImportError:                             # built without a C compiler: the Python paths
    _NATIVE_MODULE = None
_native: Any = _NATIVE_MODULE


def use_native(on: bool) -> bool:
    """Take the frame paths of hil/_slcan.c (``on``, the default when it is built) or
    the Python ones, the reference (tests, bench/hil/bench_frames.py ``--python``);
    returns whether the C paths are now in use. Also for hil/signal_codec.py."""
    global _native
    _native = _NATIVE_MODULE if on else None
    return _native is not None


def native() -> Any:
    """hil/_slcan.c when in use, else None."""
    return _native


_WHOLE_LINE_SLCAN: type[can.BusABC] | None = None
_CHUNK = 4096
_IDLE_S = 0.0002        # poll interval of a blocking recv while nothing is pending


def frame_head(arbitration_id: int, dlc: int, extended: bool) -> bytes:
    """The SLCAN line's head of a data frame: ``t`` + 3 hex digits (``T`` + 8 for a
    29-bit id) + the DLC digit, as python-can's ``slcanBus.send`` writes it."""
    return (b"T%08X%d" if extended else b"t%03X%d") % (arbitration_id, dlc)


def _split_lines(buffer: bytearray, queue: Any, ends: tuple[int, int]) -> None:
    """Move every complete SLCAN line (ending in CR or BEL, kept) from ``buffer`` to ``queue``."""
    cr, bel = ends
    if bel in buffer:                       # an error reply (rare): byte by byte, in order
        start = 0
        for i, b in enumerate(buffer):
            if b == cr or b == bel:
                queue.put_nowait(buffer[start:i + 1].decode())
                start = i + 1
        del buffer[:start]
        return
    *lines, rest = bytes(buffer).split(b"\r")
    for line in lines:
        queue.put_nowait(line.decode() + "\r")
    buffer[:] = rest


def register_unix_urls() -> None:
    """Let pyserial open ``unix:///path`` (hil/protocol_unix.py: the emulated rig's
    adapter in the Unix domain); idempotent."""
    import serial

    if __package__ not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(__package__)


def whole_line_slcan_class() -> type[can.BusABC]:
    """``slcanBus`` whose non-blocking ``recv`` returns whole frames (see the module docstring)."""
    global _WHOLE_LINE_SLCAN
    if _WHOLE_LINE_SLCAN is None:
        base: Any = interface_class("slcan")
        register_unix_urls()

        class WholeLineSlcanBus(base):
            def _read(self, timeout: float | None) -> str | None:
                # Every pending byte in one read (base: one read(1) call per byte, i.e.
                # a select and a recv each over socket://); complete lines are queued
                # for the base class, which takes them from ``_queue`` first.
                port = self.serialPortOrig
                port.timeout = 0            # a read returns what is there, the wait is ours
                if self._buffer.find(self._OK) >= 0 or self._buffer.find(self._ERROR) >= 0:
                    # complete lines left by drain() (its per-cycle cap) come first
                    _split_lines(self._buffer, self._queue, (self._OK[0], self._ERROR[0]))
                    if self._queue.qsize():
                        return self._queue.get_nowait()
                deadline = None if timeout is None else time.perf_counter() + timeout
                while True:
                    chunk = port.read(_CHUNK)
                    if chunk:
                        self._buffer.extend(chunk)
                        _split_lines(self._buffer, self._queue, (self._OK[0], self._ERROR[0]))
                        if self._queue.qsize():
                            return self._queue.get_nowait()
                        continue
                    now = time.perf_counter()
                    if deadline is not None and now >= deadline:
                        return None
                    time.sleep(_IDLE_S if deadline is None else min(_IDLE_S, deadline - now))

            defer_writes = False      # set by the gateway's loop: frames go out at flush_deferred()
            _out_n = 0

            def __init__(self, *args: Any, **kwargs: Any) -> None:
                self._out = bytearray(_CHUNK)     # the cycle's lines, written at offset _out_n
                self._heads: dict[int, bytes] = {}    # SLCAN line heads by id, DLC and id length
                self._rx_msg = can.Message(is_extended_id=False)    # drain()'s one frame object
                self._rx = bytearray(_CHUNK)
                super().__init__(*args, **kwargs)
                # pyserial's socket:// keeps its socket as ``_socket``: drain() and
                # flush_deferred() use it directly (one recv / one send system call per
                # cycle instead of select + recv and a copy in pyserial); other ports
                # (a USB adapter's tty, loop://) go through pyserial's read and write.
                sock = getattr(self.serialPortOrig, "_socket", None)
                self._sock = sock if isinstance(sock, socket.socket) else None

            def _put(self, data: bytes) -> None:
                out = self._out
                n = self._out_n
                m = n + len(data)
                if m > len(out):                 # more than a cycle ever sent so far: grow once
                    out.extend(bytes(max(m, 2 * len(out)) - len(out)))
                out[n:m] = data                  # same-length slice assignment: in place
                self._out_n = m

            def _write(self, string: str) -> None:
                if self.defer_writes:
                    self._put(string.encode() + self.LINE_TERMINATOR)
                else:
                    super()._write(string)

            def send(self, msg: can.Message, timeout: float | None = None) -> None:
                if not self.defer_writes or msg.is_remote_frame or msg.is_fd:
                    super().send(msg, timeout)
                    return
                dlc = msg.dlc
                c = _native
                if c is not None:
                    m = c.put_frame(self._out, self._out_n, msg.arbitration_id, dlc, msg.is_extended_id, msg.data)
                    if m < 0:                    # more than a cycle ever sent so far: grow once
                        self._out.extend(bytes(len(self._out)))
                        m = c.put_frame(self._out, self._out_n, msg.arbitration_id, dlc, msg.is_extended_id,
                                        msg.data)
                    self._out_n = m
                    return
                key = msg.arbitration_id << 5 | dlc << 1 | msg.is_extended_id
                head = self._heads.get(key)
                if head is None:
                    head = self._heads[key] = frame_head(msg.arbitration_id, dlc, msg.is_extended_id)
                out = self._out
                n = self._out_n
                h = n + len(head)
                m = h + 2 * dlc + 1
                if m > len(out):                 # more than a cycle ever sent so far: grow once
                    out.extend(bytes(max(m, 2 * len(out)) - len(out)))
                out[n:h] = head                  # same-length slice assignments: in place
                data = msg.data
                out[h:m - 1] = b2a_hex(data if len(data) == dlc else data[:dlc]).upper()
                out[m - 1] = 13                  # CR
                self._out_n = m

            def put_torque_lines(self, ids: tuple, taus: list) -> bool:
                """The cycle's ODrive Set_Input_Torque frames (ids, motor-side torques) into
                the one buffer in a single C call (hil/_slcan.c put_torques): True if
                done; False (nothing written) while not deferring, without the C paths,
                or for a torque beyond float32, which the caller then sends frame by
                frame (the reference, which refuses it)."""
                c = _native
                if c is None or not self.defer_writes:
                    return False
                m = c.put_torques(self._out, self._out_n, ids, taus)
                if m == -1:                      # more than a cycle ever sent so far: grow once
                    self._out.extend(bytes(max(len(self._out), 22 * len(ids))))
                    m = c.put_torques(self._out, self._out_n, ids, taus)
                if m < 0:
                    return False
                self._out_n = m
                return True

            def drain(self, table: dict, now: float, cap: int, fast: tuple | None = None) -> tuple[int, int]:
                """Hand every frame received since the last call (at most ``cap``) to its
                handler ``table[arbitration_id](msg, now)``; returns (frames, frames
                without a handler). ``msg`` is one ``can.Message`` reused for every frame:
                a handler reads it and keeps nothing of it but values (its ``data`` is a
                new ``bytes`` per frame, so a copy of that is safe to keep). ``fast``
                (hil/feedback_block.py): the C path decodes the cyclic feedback of the
                block's axes itself; the Python path hands those frames to their
                handlers too, the reference it is compared with."""
                msg = self._rx_msg
                buf = self._buffer
                if self._queue.qsize():          # lines an earlier recv() queued (rare): first, in order
                    queued = []
                    while self._queue.qsize():
                        queued.append(self._queue.get_nowait())
                    buf[:0] = "".join(queued).encode()
                sock = self._sock
                if sock is not None:
                    rx = self._rx
                    while True:
                        try:
                            k = sock.recv_into(rx, _CHUNK, socket.MSG_DONTWAIT)
                        except BlockingIOError:
                            break
                        if not k:
                            raise ConnectionError("SLCAN adapter socket disconnected")
                        buf += memoryview(rx)[:k]
                        if k < _CHUNK:
                            break
                else:
                    port = self.serialPortOrig
                    port.timeout = 0
                    while True:
                        chunk = port.read(_CHUNK)
                        if not chunk:
                            break
                        buf += chunk
                        if len(chunk) < _CHUNK:
                            break
                c = _native
                if c is not None:
                    n, unknown, start = c.dispatch(buf, cap, table, msg, now, fast)
                    if start:
                        del buf[:start]
                    return n, unknown
                n = unknown = 0
                start = 0
                find = buf.find
                while n < cap:
                    end = find(13, start)        # CR
                    if end < 0:
                        break
                    bel = find(7, start, end)    # an error reply (BEL) inside: skip up to it
                    if bel >= 0:
                        start = bel + 1
                        continue
                    kind = buf[start]
                    if kind == 116 or kind == 114:           # 't', 'r': 11-bit id
                        lo, ext = start + 4, False
                    elif kind == 84 or kind == 82:           # 'T', 'R': 29-bit id
                        lo, ext = start + 9, True
                    else:                                    # an acknowledgement ('z', 'Z', '') or other reply
                        start = end + 1
                        continue
                    remote = kind == 114 or kind == 82
                    dlc = buf[lo] - 48 if lo < end else -1
                    if not 0 <= dlc <= 8 or (not remote and lo + 1 + 2 * dlc > end):
                        raise ValueError(f"malformed SLCAN frame line {bytes(buf[start:end])!r}")
                    cid = int(buf[start + 1:lo], 16)
                    msg.arbitration_id = cid
                    msg.is_extended_id = ext
                    msg.is_remote_frame = remote
                    msg.dlc = dlc
                    msg.data = b"" if remote else unhexlify(buf[lo + 1:lo + 1 + 2 * dlc])
                    start = end + 1
                    n += 1
                    handler = table.get(cid)
                    if handler is None:
                        unknown += 1
                    else:
                        handler(msg, now)
                if start:
                    del buf[:start]
                return n, unknown

            def flush_deferred(self) -> None:
                """Write the frames of this cycle in one write (one syscall, one USB
                transfer on an adapter) instead of one per frame."""
                n = self._out_n
                if not n:
                    return
                self._out_n = 0
                lines = memoryview(self._out)[:n]
                sent = 0
                if self._sock is not None:
                    try:
                        sent = self._sock.send(lines)
                    except BlockingIOError:     # the socket's buffer is full: pyserial waits for it
                        sent = 0
                if sent < n:
                    self.serialPortOrig.write(lines[sent:])

            def _recv_internal(self, timeout: float | None):
                msg, filtered = super()._recv_internal(timeout)
                # adapter acknowledgements ("z", "Z") decode to no frame: skip those already read
                while msg is None and self._queue.qsize():
                    msg, filtered = super()._recv_internal(0)
                return msg, filtered

        _WHOLE_LINE_SLCAN = WholeLineSlcanBus
    return _WHOLE_LINE_SLCAN
