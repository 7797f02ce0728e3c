"""What hil/can_compat.py relies on in python-can: these tests fail when python-can
changes it (then adapt or drop the adapter)."""
from __future__ import annotations

import fcntl
import inspect
import struct
import termios
import time

import can
import pytest

from cfmmr.hil.can_compat import interface_class, whole_line_slcan_class


def _pending(fd: int) -> int:
    """Bytes waiting in a socket (FIONREAD), exact, unlike pyserial's socket:// in_waiting."""
    return struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0"))[0]


def test_backends_registry_is_public_and_resolves_our_interfaces():
    from can.interfaces import BACKENDS, VALID_INTERFACES
    for name in ("virtual", "socketcan", "slcan", "pcan", "kvaser", "udp_multicast"):
        assert name in VALID_INTERFACES and len(BACKENDS[name]) == 2
    assert interface_class("virtual") is can.interfaces.virtual.VirtualBus
    assert issubclass(interface_class("socketcan"), can.BusABC)
    with pytest.raises(ValueError, match="unknown CAN interface 'virtaul'"):
        interface_class("virtaul")


def test_recv_internal_is_the_subclass_extension_point():
    # BusABC.recv calls _recv_internal(timeout) -> (msg, filtered), which "new
    # implementations should always override" (its docstring): the contract the adapter uses.
    sig = inspect.signature(can.BusABC._recv_internal)
    assert list(sig.parameters) == ["self", "timeout"]
    assert "New implementations should always override this method" in can.BusABC._recv_internal.__doc__
    assert "_recv_internal" in inspect.getsource(can.BusABC.recv)
    assert interface_class("slcan")._recv_internal is not can.BusABC._recv_internal


def test_slcan_recv_reads_in_waiting_bytes_and_the_adapter_reads_whole_lines():
    """python-can's slcanBus reads ``in_waiting`` bytes per call; over pyserial's
    socket:// that is one byte, so a frame that has fully arrived takes one
    ``recv(0)`` per byte. If this stops holding (python-can reads whole lines), the
    adapter is no longer needed."""
    from cfmmr.hil.emulator.slcan_hub import SlcanTcpHub
    channel = f"compat-{id(object())}"
    hub_bus = can.Bus(interface="virtual", channel=channel)
    side = can.Bus(interface="virtual", channel=channel)
    hub = SlcanTcpHub(hub_bus)
    plain = interface_class("slcan")(channel=hub.url, sleep_after_open=0.0)
    adapted = None
    try:
        assert hasattr(plain, "serialPortOrig")            # the attribute the adapter reads

        def arrive(bus) -> None:
            # Wait (an event, exact) until the socket holds the hub's answer to python-can's
            # open command ("O\r" -> "\r", 1 byte): the hub forwards frames to a client only
            # once it is open, so a frame sent earlier would be dropped. Then a frame from the
            # drive side, and wait until its whole line ("t02E8" + 16 hex digits + "\r",
            # 22 bytes) is there too.
            fd = bus.serialPortOrig.fileno()
            deadline = time.monotonic() + 30
            while _pending(fd) < 1:
                assert time.monotonic() < deadline, "no answer to the open command"
                time.sleep(0.005)
            side.send(can.Message(arbitration_id=0x2E, data=bytes(range(8)), is_extended_id=False))
            while _pending(fd) < 1 + 22:
                assert time.monotonic() < deadline, f"{_pending(fd)} bytes pending"
                time.sleep(0.005)

        arrive(plain)
        assert plain.recv(0.0) is None                      # one byte of the 23 pending
        assert _pending(plain.serialPortOrig.fileno()) == 22
        plain.shutdown()
        plain = None
        deadline = time.monotonic() + 10
        while hub._client is not None and time.monotonic() < deadline:   # hub: one client at a time
            time.sleep(0.01)
        adapted = whole_line_slcan_class()(channel=hub.url, sleep_after_open=0.0)
        arrive(adapted)
        msg = adapted.recv(0.0)
        assert msg is not None and msg.arbitration_id == 0x2E and bytes(msg.data) == bytes(range(8))
        # the loop's bulk receive uses pyserial's socket itself (``_socket``): still there
        assert adapted._sock is not None and adapted._sock.fileno() == adapted.serialPortOrig.fileno()
        side.send(can.Message(arbitration_id=0x2E, data=bytes(range(8)), is_extended_id=False))
        got = []
        deadline = time.monotonic() + 30
        while not got and time.monotonic() < deadline:     # until the hub has forwarded it
            adapted.drain({0x2E: lambda m, now: got.append((m.arbitration_id, bytes(m.data)))}, 0.0, 64)
            time.sleep(0.002)
        assert got[:1] == [(0x2E, bytes(range(8)))]
    finally:
        for b in (plain, adapted):
            if b is not None:
                b.shutdown()
        hub.close()
        hub_bus.shutdown()
        side.shutdown()


def test_slcan_lines_are_split_whole_and_in_order():
    """Frames and acknowledgements end in CR, an error reply is a lone BEL; a partial
    line stays in the buffer for the next read."""
    import queue
    from cfmmr.hil.can_compat import _split_lines
    for data, lines, rest in ((b"t1238AABB\rz\rt12", ["t1238AABB\r", "z\r"], b"t12"),
                              (b"z\r\aV1013\r", ["z\r", "\a", "V1013\r"], b""),
                              (b"t00", [], b"t00")):
        q, buf = queue.Queue(), bytearray(data)
        _split_lines(buf, q, (0x0D, 0x07))
        assert [q.get_nowait() for _ in range(q.qsize())] == lines and bytes(buf) == rest
