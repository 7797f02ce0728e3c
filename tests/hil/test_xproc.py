"""F24: a real process boundary. The gateway runs in its own process on python-can's
``slcan`` driver over TCP (socket://127.0.0.1) to an emulated SLCAN adapter in
this process, which bridges to emulated ODrives (wall clock, free wheels). The
gateway process is SIGKILLed while the wheels are driven; every drive must
disarm on its own watchdog (docs/hil-can.md 10.1 F24, 10.2 'time from kill to zero
torque <= drive watchdog + 10 ms')."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from cfmmr.hil import odrive_codec as oc
from cfmmr.hil.config import load_gateway_config
from cfmmr.hil.emulator.plant import WheelPlant
from cfmmr.hil.emulator.rig import EmulatedRig
from cfmmr.hil.emulator.slcan_hub import SlcanTcpHub, decode_line, encode_line
from cfmmr.hil.rt import MonotonicClock
from tests.hil.conftest import config_text  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def test_slcan_line_codec_round_trip():
    for msg in (can.Message(arbitration_id=0x2E, data=bytes.fromhex("0000c03f00000000"), is_extended_id=False),
                can.Message(arbitration_id=0x12345, data=b"\x01\x02", is_extended_id=True),
                can.Message(arbitration_id=0x29, is_remote_frame=True, dlc=8, is_extended_id=False)):
        line = encode_line(msg)
        back = decode_line(line[:-1].decode())
        assert (back.arbitration_id, back.is_extended_id, back.is_remote_frame, back.dlc, bytes(back.data)) == \
            (msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame, msg.dlc, bytes(msg.data))
    assert encode_line(can.Message(arbitration_id=0x2E, data=b"\x00\x00\xc0\x3f", is_extended_id=False)) == b"t02E40000C03F\r"


# The drive-side watchdog under test, and the gateway-side monitors derived from it.
# Robust by design under CPU load (the suite must hold beside two CPU-bound processes):
# * the gateway's own monitors (loop lag, overrun streak, staleness, heartbeat) are
#   set so that only a stall of the order of WD trips them: the scheduling delays of
#   a loaded 2-core machine (tens of ms) must not stop the run before the kill. They
#   are tested on their own in lockstep (tests/hil/test_faults.py);
# * waits are events (the ACTIVE line, every drive armed and driven, every drive's
#   "watchdog expired" event), each with a deadline far above its normal duration;
# * the timing assertions are the drive's own rule (disarm WD after the last
#   setpoint it received) within the emulator's measured granularity: one tick plus
#   the rig thread's worst wake-up lateness in this run (rig.wall_lateness_max).
WD = 0.4                   # s, odrive.watchdog_timeout_s (<= safe_stop_timeout_s = 1.5 s)
MONITOR = WD / 2           # s, lag_fault_s and feedback_timeout_s
HEARTBEAT = WD             # s, heartbeat_timeout_s (>= 2 x the 100 ms heartbeat period)


def _expiry(core):
    """The first watchdog expiry after the drive's last arming (the start-up probe lets
    the watchdog expire once on purpose, before the final arming)."""
    armed_at = max(t for t, e in core.events if e == "armed")
    return core.event_time("watchdog expired", after=armed_at)


def test_the_adapter_in_the_unix_domain_carries_frames_both_ways(tmp_path):
    """SlcanTcpHub(unix_path=...) and the gateway's slcan driver on ``unix:///path``
    (hil/protocol_unix.py): a frame each way, byte for byte; a malformed URL is refused."""
    import serial

    from cfmmr.hil.transport import open_bus

    channel = f"unix-{os.getpid()}"
    hub_bus = can.Bus(interface="virtual", channel=channel)
    side = can.Bus(interface="virtual", channel=channel)
    hub = SlcanTcpHub(hub_bus, unix_path=str(tmp_path / "a.sock"))
    assert hub.url == f"unix://{tmp_path / 'a.sock'}"
    gw = open_bus({"interface": "slcan", "channel": hub.url})
    try:
        assert gw.serialPortOrig._socket.family == __import__("socket").AF_UNIX
        _wait(lambda: hub._client is not None, 10.0, "the hub to accept the gateway")
        gw.send(can.Message(arbitration_id=0x2E, data=bytes.fromhex("0000003f00000000"), is_extended_id=False))
        got = side.recv(10.0)
        assert got is not None and got.arbitration_id == 0x2E and bytes(got.data) == bytes.fromhex("0000003f00000000")
        side.send(can.Message(arbitration_id=0x29, data=bytes.fromhex("0000c03f000000c0"), is_extended_id=False))
        seen = []
        deadline = time.monotonic() + 10.0
        while not seen and time.monotonic() < deadline:
            gw.drain({0x29: lambda m, now: seen.append((m.arbitration_id, bytes(m.data)))}, 0.0, 64)
            time.sleep(0.005)
        assert seen == [(0x29, bytes.fromhex("0000c03f000000c0"))]
    finally:
        gw.shutdown()
        hub.close()
        hub_bus.shutdown()
        side.shutdown()
    assert not (tmp_path / "a.sock").exists()
    for bad in ("unix://host/p", "unix://", "unix:///p?x=1"):
        with pytest.raises(serial.SerialException, match="unix:///path/to/socket"):
            serial.serial_for_url(bad)


def _wait(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.005)


def test_f24_gateway_sigkill_drives_disarm_on_their_watchdog(tmp_path):
    channel = f"xproc-{os.getpid()}"
    text = config_text("odrive", channel=channel, replace={
        "odrive.watchdog_timeout_s = 0.1": f"odrive.watchdog_timeout_s = {WD}",
        "feedback_timeout_s = 0.03": f"feedback_timeout_s = {MONITOR}",
        "heartbeat_timeout_s = 0.3": f"heartbeat_timeout_s = {HEARTBEAT}",
        "lag_fault_s = 0.02": f"lag_fault_s = {MONITOR}",
        "max_consecutive_overruns = 3": f"max_consecutive_overruns = {round(MONITOR / 0.01)}"})
    rig_cfg = tmp_path / "rig.toml"
    rig_cfg.write_text(text)
    cfg = load_gateway_config(rig_cfg)
    assert cfg.axes[0].settings.watchdog_timeout_s == WD
    rig_bus = can.Bus(interface="virtual", channel=channel)
    hub_bus = can.Bus(interface="virtual", channel=channel)
    hub = SlcanTcpHub(hub_bus)
    clock = MonotonicClock()
    rig = EmulatedRig(rig_bus, WheelPlant(), clock, tick_s=0.002)   # 2 ms ticks: half the CPU of 1 ms
    for axis in cfg.axes:
        rig.add_odrive(axis)
    gw_cfg = tmp_path / "gw.toml"
    gw_cfg.write_text(text.replace('interface = "virtual"', 'interface = "slcan"')
                      .replace(f'channel = "{channel}"', f'channel = "{hub.url}"'))
    rig.start()
    env = dict(os.environ, PYTHONPATH=str(ROOT), HOME=str(tmp_path))
    proc = subprocess.Popen([sys.executable, "-m", "cfmmr.hil.scripted", "--gateway", str(gw_cfg), "--torque", "0.2",
                             "--seconds", "60"], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + 60.0
        line = ""
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if line.strip() == "ACTIVE" or not line:
                break
        assert line.strip() == "ACTIVE", f"gateway did not arm: {line!r} {proc.stderr.read() if proc.poll() is not None else ''}"
        _wait(lambda: all(f.core.armed and f.applied_wheel_torque() == pytest.approx(0.2, rel=1e-6) for f in rig.drives),
              10.0, "every drive armed and driven at 0.2 N.m")
        assert proc.poll() is None, f"gateway exited: {proc.stderr.read()}"
        t_kill = time.perf_counter()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        try:
            _wait(lambda: all(_expiry(f.core) is not None for f in rig.drives),
                  WD + 10.0, "every drive's watchdog to expire")
        except AssertionError as exc:
            # what each drive went through, so that a miss on a loaded machine says why
            # (a drive the gateway disarmed before the kill never expires its watchdog)
            state = "; ".join(f"{f.axis.name}: armed {f.core.armed}, errors {f.core.errors:#x}, "
                              f"last feed {f.core.last_feed - t_kill:+.3f} s from the kill, "
                              f"events {[(round(t - t_kill, 3), e) for t, e in f.core.events[-4:]]}"
                              for f in rig.drives)
            raise AssertionError(f"{exc}: {state}; gateway stderr: {proc.stderr.read()[-2000:]}") from None
        grain = rig.tick + rig.wall_lateness_max       # the emulator's own detection granularity in this run
        report = []
        for face in rig.drives:
            core = face.core
            t_safe = _expiry(core)
            assert not core.armed and core.errors & oc.WATCHDOG_TIMER_EXPIRED and face.applied_wheel_torque() == 0.0
            # The drive's rule: disarmed WD after the last setpoint it received (it got none after the kill).
            assert WD <= t_safe - core.last_feed <= WD + grain, (face.axis.name, t_safe - core.last_feed, grain)
            # From the kill: WD, plus whatever was still in flight to the drive when the process died.
            in_flight = max(0.0, core.last_feed - t_kill)
            assert t_safe - t_kill <= WD + in_flight + grain
            report.append((face.axis.name, t_safe - t_kill))
        print("F24 time from SIGKILL to zero torque:", ", ".join(f"{n} {dt * 1e3:.1f} ms" for n, dt in report),
              f"(watchdog {WD * 1e3:.0f} ms, emulator granularity {grain * 1e3:.1f} ms)")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        rig.stop()
        hub.close()
        rig_bus.shutdown()
        hub_bus.shutdown()


def test_the_adapter_drops_what_a_client_that_does_not_read_has_no_room_for(tmp_path):
    """A client that stops reading while 20 000 frames cross the bus: what does not fit
    into its socket is dropped and counted (sent = forwarded + dropped), every line it
    then reads is whole, and once it has read what was there, the next frame from the
    bus is the next line: no backlog was queued behind the full socket to be released
    later, stale and faster than its period (the burst the ODrive start-up check once
    counted as a second node). The old hub blocked 0.1 s per frame on the full socket,
    queuing the rest: 20 000 frames would have trailed for minutes."""
    import socket

    channel = f"drop-{os.getpid()}"
    hub_bus = can.Bus(interface="virtual", channel=channel)
    side = can.Bus(interface="virtual", channel=channel)
    hub = SlcanTcpHub(hub_bus, unix_path=str(tmp_path / "d.sock"))
    client = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        client.connect(str(tmp_path / "d.sock"))
        _wait(lambda: hub._client is not None, 10.0, "the hub to accept the client")
        n = 20000
        for i in range(n):
            side.send(can.Message(arbitration_id=0x21, data=i.to_bytes(4, "little") + bytes(4), is_extended_id=False))
        _wait(lambda: hub.frames_out + hub.frames_dropped == n, 60.0, "the hub to forward or drop every frame")
        assert hub.frames_dropped > 0
        client.settimeout(0.5)
        data = b""
        while True:                          # everything the socket held
            try:
                chunk = client.recv(65536)
            except socket.timeout:
                break
            assert chunk
            data += chunk
        lines = data.split(b"\r")
        assert lines[-1] == b""
        got = [decode_line(x.decode()) for x in lines[:-1]]
        assert len(got) == hub.frames_out and all(m is not None and m.arbitration_id == 0x21 for m in got)
        seq = [int.from_bytes(bytes(m.data[:4]), "little") for m in got]
        assert seq == sorted(seq) and seq[0] == 0     # in order, whole, the first ones (the socket's room)
        side.send(can.Message(arbitration_id=0x22, data=bytes(8), is_extended_id=False))
        client.settimeout(10.0)
        nxt = client.recv(64)
        assert decode_line(nxt.split(b"\r")[0].decode()).arbitration_id == 0x22
    finally:
        client.close()
        hub.close()
        hub_bus.shutdown()
        side.shutdown()
