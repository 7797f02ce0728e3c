"""The ODrive axes' cyclic feedback decoded in C into the gateway's feedback block
(hil/_slcan.c ``dispatch`` with ``fast``, ``health``; hil/feedback_block.py) against
hand-checked frames (ODrive CANSimple: id = node << 5 | cmd; Encoder_Estimates pos,
vel float32 little-endian in turns and turns/s; Heartbeat Axis_Error uint32,
Axis_State, Procedure_Result) and against the Python decoders and health checks,
the reference, on random frames and random health situations, bit for bit: every
field of every axis' state, the FMU-side valid / age, every fault, warning and
mode. Hostile arguments (a malformed table, slots beyond the block, axes beyond the
lists) raise, never write out of bounds.

pyserial's ``loop://`` port stands in for the adapter (what is written is read back).
"""
from __future__ import annotations

import math
import os
import random
import struct
from array import array
from types import SimpleNamespace

import pytest

from cfmmr.hil import can_compat
from cfmmr.hil.safety import Mode
from cfmmr.hil.transport import open_bus

C = can_compat._NATIVE_MODULE


@pytest.fixture(autouse=True)
def built():
    if C is None:
        if os.environ.get("CI") == "true":
            pytest.fail("hil/_slcan.c is not built (pip install -e . with a C compiler)")
        pytest.skip("hil/_slcan.c is not built (no C compiler at install)")
    was = can_compat.native() is not None
    yield
    can_compat.use_native(was)


@pytest.fixture
def slcan_gateway(make_cfg):
    """gateway(native) -> (Gateway over loop://, its port); native picks the frame paths."""
    from cfmmr.hil.gateway import Gateway
    from cfmmr.hil.rt import ManualClock

    made = []

    def make(native: bool):
        can_compat.use_native(native)
        bus = open_bus({"interface": "slcan", "channel": "loop://"})
        made.append(bus)
        gw = Gateway(make_cfg("odrive"), clock=ManualClock(), buses={"main": bus})
        port = bus.serialPortOrig
        port.timeout = 0
        assert port.read(64) == b"O\r"
        return gw, port
    yield make
    for bus in made:
        bus.shutdown()


def _line(cid: int, data: bytes, remote: bool = False, dlc: int | None = None) -> bytes:
    dlc = len(data) if dlc is None else dlc
    if remote:
        return b"r%03X%d\r" % (cid, dlc)
    return b"t%03X%d" % (cid, dlc) + data.hex().upper().encode() + b"\r"


FIELDS = ("q", "qd", "pos_time", "hb_time", "fb_count", "hb_count", "drive_ready", "drive_status", "drive_errors",
          "detail", "reset_events", "jump", "malformed", "payload_change_time", "raw", "invalid_feedback",
          "rejected_now", "hb_axis_state", "hb_axis_error", "procedure_result", "hb_receptions")


def _same(a, b) -> bool:
    """Equal, NaN equal to NaN, and of the same type (bit for bit for floats)."""
    if isinstance(a, float) and isinstance(b, float):
        return struct.pack("<d", a) == struct.pack("<d", b)
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


def _snapshot(gw) -> dict:
    out = {"valid": list(gw.valid), "age": list(gw.age), "max_age": gw.max_age, "mode": gw.mode,
           "faults": [str(f) for f in gw.faults], "warnings": list(gw.warnings), "diag": sorted(gw._diag_axes),
           "counters": dict(gw.counters)}
    for p in gw.profiles:
        for f in FIELDS:
            out[f"{p.axis.name}.{f}"] = getattr(p.state, f)
    return out


def _assert_same(a: dict, b: dict, where: str) -> None:
    assert a.keys() == b.keys()
    bad = [k for k in a if not _same(a[k], b[k])]
    assert not bad, (where, [(k, a[k], b[k]) for k in bad[:6]])


def test_hand_checked_feedback_lands_in_the_block_without_a_python_handler(slcan_gateway):
    gw, port = slcan_gateway(True)
    called = []
    table = gw.dispatch["main"]
    for cid in (0x49, 0x41):                  # the Python handlers would count their calls
        table[cid] = lambda msg, now, cid=cid: called.append(cid)
    # wheel_fr (node 2, direction -1, gear 1): Encoder_Estimates 0x49 pos 1.5 turns
    # (0x3FC00000), vel -2.0 turns/s (0xC0000000); Heartbeat 0x41: no error, state 8, result 0
    port.write(b"t04980000C03F000000C0\rt04180000000008000000\r")
    gw.clock.set(2.5)
    gw.poll()
    assert called == []
    st = gw.profiles[1].state
    assert st.q == -2 * math.pi * 1.5 and st.qd == -2 * math.pi * -2.0 and st.raw == (1.5, -2.0)
    assert (st.fb_count, st.pos_time, st.payload_change_time) == (1, 2.5, 2.5)
    assert (st.hb_count, st.hb_time, st.drive_status, st.drive_ready) == (1, 2.5, "CLOSED_LOOP_CONTROL", True)
    assert gw.profiles[1].hb_axis_state == 8 and gw.profiles[1].hb_axis_error == 0
    i = gw.block.i
    from cfmmr.hil import feedback_block as fb
    assert i[st.slot * fb.NI + fb.I_FB_COUNT] == 1        # the slot itself holds it
    assert gw.valid[1] is True and gw.age[1] == 0.0 and gw.valid[0] is False and gw.age[0] == math.inf
    # a Heartbeat with Axis_Error WATCHDOG_TIMER_EXPIRED (0x01000000), state 1 (IDLE)
    port.write(b"t04180000000101000000\r")
    gw.poll()
    assert (st.drive_errors, st.drive_status, st.drive_ready, st.hb_count) == (0x01000000, "IDLE", False, 2)
    assert st.hb_receptions == 1               # the same poll instant: one reception
    # a remote frame, a short Encoder_Estimates and an unnamed Axis_State: the Python handler's
    port.write(b"r0498\rt0494000000C0\rt04180000000003000000\r")
    gw.poll()
    assert called == [0x49, 0x49, 0x41]


def test_a_refused_reading_goes_to_the_reference(slcan_gateway):
    gw, port = slcan_gateway(True)
    # wheel_fl (node 1): pos NaN (0x7FC00000): refused by accept_feedback, named in detail
    port.write(_line(0x29, struct.pack("<ff", math.nan, 0.0)))
    gw.poll()
    st = gw.profiles[0].state
    assert st.invalid_feedback == 1 and st.fb_count == 0 and "feedback refused" in st.detail
    assert gw.valid[0] is False


def _random_frame(rng: random.Random, nodes: list[int], t: float) -> bytes:
    node = rng.choice(nodes)
    kind = rng.random()
    if kind < 0.55:                           # Encoder_Estimates
        cid = node << 5 | 0x09
        r = rng.random()
        if r < 0.1:
            pos, vel = rng.choice([math.nan, math.inf, -math.inf, 3e38]), rng.uniform(-5, 5)
        elif r < 0.2:
            pos, vel = rng.uniform(-2, 2), rng.choice([math.nan, 1e6, -1e6])
        elif r < 0.35:
            pos, vel = 1.25, 0.5               # a repeated payload (frozen-feedback timer)
        else:
            pos, vel = rng.uniform(-1e3, 1e3) if rng.random() < 0.1 else t + rng.gauss(0, 0.1), rng.gauss(0, 3)
        data = struct.pack("<ff", pos, vel)
    elif kind < 0.85:                         # Heartbeat
        cid = node << 5 | 0x01
        err = rng.choice([0, 0, 0, 0x01000000, 0x200, rng.getrandbits(32)])
        data = struct.pack("<IBBB", err, rng.choice([8, 8, 8, 1, 0, 2, 3, 200]), rng.randrange(4), 0) + b"\0"
    else:                                     # Get_Error or TxSdo, or another id of the node
        cid = node << 5 | rng.choice([0x03, 0x05, 0x1C, 0x0E])
        data = bytes(rng.randrange(256) for _ in range(8))
    if rng.random() < 0.08:
        return b"r%03X%d\r" % (cid, rng.randrange(9))
    if rng.random() < 0.08:
        data = data[:rng.randrange(8)]        # short: malformed for the reference
    return _line(cid, data)


def test_random_frames_and_health_give_the_same_bits_on_both_paths(slcan_gateway):
    """Two gateways on the same random frames and times, one with the C paths and one
    with the Python ones; every cycle forced ACTIVE with random torque-high times and
    saturation counts so that every check runs, both states compared field by field."""
    gws = {True: slcan_gateway(True), False: slcan_gateway(False)}
    nodes = [a.node_id for a in gws[True][0].cfg.axes]
    rng = random.Random(20261224)
    t = 0.0
    checked = {"fault": 0, "clean": 0}
    for cycle in range(1500):
        t += rng.choice([0.01, 0.01, 0.01, 0.001, 0.3, 0.0])
        frames = b"".join(_random_frame(rng, nodes, t) for _ in range(rng.randrange(8)))
        mode = rng.choice([Mode.ACTIVE, Mode.ACTIVE, Mode.SAFE_STOP, Mode.STARTUP])
        high = [rng.choice([math.inf, t - rng.uniform(0, 1)]) for _ in nodes]
        sat = [rng.choice([0, 0, 1, 10 ** 6]) for _ in nodes]
        jump = rng.choice([0.5, 0.5, 0.01])
        snaps = {}
        for native, (gw, port) in gws.items():
            can_compat.use_native(native)
            gw.clock.set(t)
            gw.mode = mode
            gw.faults.clear()
            gw._torque_high_since[:] = high
            for c, s in zip(gw.conditioners, sat):
                c.saturated_cycles = s
            for p in gw.profiles:
                p.jump_rad = jump
            port.write(frames)
            gw.poll()
            snaps[native] = _snapshot(gw)
        _assert_same(snaps[True], snaps[False], cycle)
        checked["fault" if snaps[True]["faults"] else "clean"] += 1
    st = gws[True][0].profiles[0].state
    assert checked["fault"] > 100 and checked["clean"] > 100, checked
    assert st.fb_count > 50 and st.invalid_feedback > 0 and st.reset_events > 0 and st.malformed > 0


def test_hostile_arguments_raise_and_write_nothing_out_of_bounds(slcan_gateway):
    gw, port = slcan_gateway(True)
    blk = gw.block
    good = blk.fast_args(blk.id_table({0x29: 0 * 4 + 1}), {8: "CLOSED_LOOP_CONTROL"})
    msg = gw.buses["main"]._rx_msg
    buf = bytearray(_line(0x29, struct.pack("<ff", 0.25, 0.0)))
    seen = []
    table = {0x29: lambda m, now: seen.append(m.arbitration_id)}
    for bad in ((array("h", [-1] * 100),) + good[1:],                 # a table of the wrong size
                (array("i", [-1] * 2048),) + good[1:],                # of the wrong type
                good[:1] + (array("f", [0.0] * 8),) + good[2:],       # the doubles as floats
                good[:5], "fast", 3):
        with pytest.raises(TypeError):
            C.dispatch(buf, 8, table, msg, 1.0, bad)
    # an entry naming a slot beyond the block: the frame is the Python handler's
    beyond = blk.fast_args(blk.id_table({0x29: 1000 * 4 + 1}), {})
    assert C.dispatch(buf, 8, table, msg, 1.0, beyond)[:2] == (1, 0) and seen == [0x29]
    with pytest.raises(ValueError):
        blk.id_table({0x800: 1})
    # health: an axis beyond the lists, a slot beyond the block
    for plan in (((7, 0, gw.conditioners[0]),), ((0, 99, gw.conditioners[0]),), ((-1, 0, gw.conditioners[0]),)):
        with pytest.raises(IndexError):
            C.health(blk.d, blk.i, blk.p, plan, 1.0, True, 0.5, 0.01, 1.0, gw._torque_high_since, gw.valid,
                     gw.age, blk.max_age)
    with pytest.raises(TypeError):
        C.health(blk.d, blk.i, blk.p, (), 1.0, True, 0.5, 0.01, 1.0, gw._torque_high_since, gw.valid,
                 array("f", [0.0] * 4), blk.max_age)
    # a huge buffer of feedback lines, every one into its slot, the cap respected
    many = bytearray(_line(0x29, struct.pack("<ff", 0.25, 0.0)) * 20000)
    n, unknown, used = C.dispatch(many, 15000, gw.dispatch["main"], msg, 2.0, good)
    assert (n, unknown, used) == (15000, 0, 15000 * 22) and gw.profiles[0].state.fb_count == 15000


class _Truth:
    """A ground-truth snapshot as the rig process' (hil/emulator/rig_process.py): values by
    position in ``row``, refreshed by the test."""

    def __init__(self, keys):
        self.positions = {k: i for i, k in enumerate(keys)}
        self.row = tuple(0.0 for _ in keys)

    def __iter__(self):
        return iter(self.positions)

    def __getitem__(self, key):
        return self.row[self.positions[key]]


def test_the_slave_pull_in_c_equals_the_python_loops(make_cfg):
    """Every output of the gateway slave (encoder angles from the block, strain values,
    held values, tau_applied / saturated / valid, age, the mode, the ground truth)
    pulled by hil/_slcan.c pull and by the Python loops, bit for bit, over random states."""
    import numpy as np

    import can

    from cfmmr.hil.config import check_ports
    from cfmmr.hil.gateway import Gateway
    from cfmmr.hil.rt import ManualClock
    from cfmmr.hil.slave import GatewaySlave
    from tests.hil.test_gateway_config import _scenario

    cfg = make_cfg("odrive")
    sc = _scenario()
    for v in ("strain1", "strain2", "strain3", "x_R", "y_R"):
        sc.connections.append(SimpleNamespace(src="plant", src_var=v, dst="S1", dst_var=v))
    bus = can.Bus(interface="virtual", channel=cfg.buses["main"].kwargs["channel"])
    gw = Gateway(cfg, clock=ManualClock(), buses={"main": bus})
    truth = _Truth(["x_R", "y_R", "phi"])
    try:
        s = GatewaySlave(gw, sc, check_ports(cfg, sc), ground_truth=lambda: truth,
                         start_values={"strain2": 7e-5, "axle1.theta_left": 0.125})
        outputs = [n for n, v in s.variables.items() if v.causality == "output"]
        bufs = {True: np.zeros(len(outputs)), False: np.zeros(len(outputs))}
        pulls = {nat: s.bind([], np.zeros(0), outputs, bufs[nat])[1] for nat in (True, False)}
        rng = random.Random(5)
        reader = gw.readers[0]
        c_pulls = []
        counted = SimpleNamespace(pull=lambda *a: (c_pulls.append(1), C.pull(*a))[1])
        for trial in range(300):
            for i, p in enumerate(gw.profiles):
                p.state.q = rng.choice([math.nan, math.inf, rng.gauss(0, 10)])
                gw.tau_applied[i] = rng.gauss(0, 1)
                gw.saturated[i] = rng.random() < 0.5
                gw.valid[i] = rng.random() < 0.5
                gw.age[i] = rng.choice([math.inf, -math.inf, math.nan, rng.random()])
            gw.mode = rng.choice(list(Mode))
            reader.values.clear()
            for sig in reader.signals:
                if rng.random() < 0.7:
                    reader.values[sig.port] = rng.gauss(0, 1e-4)
            truth.row = tuple(rng.gauss(0, 1) for _ in truth.row)
            for nat in (True, False):
                can_compat.use_native(nat)
                if nat:
                    can_compat._native = counted     # the C pull, counted: it is the one that ran
                bufs[nat][:] = np.nan
                pulls[nat]()
            assert bufs[True].tobytes() == bufs[False].tobytes(), (trial, outputs)
        assert len(c_pulls) == 300
        k = outputs.index("axle1.theta_left")
        gw.profiles[0].state.q = math.nan
        for nat in (True, False):
            can_compat.use_native(nat)
            pulls[nat]()
            assert bufs[nat][k] == 0.125            # the start value while no reading is valid
    finally:
        bus.shutdown()


def test_the_cycles_torque_lines_in_one_call_equal_the_frame_by_frame_path(slcan_gateway):
    """hil/_slcan.c put_torques: hand-checked lines (ODrive Set_Input_Torque 0x2E for node 1,
    0.5 N.m = float32 0x3F000000, four zero bytes), and the gateway's ACTIVE write with it
    against the frame-by-frame path over random commands: the same bytes, counters and
    applied torques."""
    out = bytearray(64)
    assert C.put_torques(out, 0, (0x2E, 0x4E), [0.5, -1.5]) == 44
    assert bytes(out[:44]) == b"t02E80000003F00000000\rt04E80000C0BF00000000\r"
    assert C.put_torques(out, 0, (0x2E,), [math.nan]) == 22
    assert bytes(out[:22]) == b"t02E80000000000000000\r"           # non-finite: 0, as OdriveProfile.write
    assert C.put_torques(out, 50, (0x2E,), [0.5]) == -1              # too short: nothing written
    assert C.put_torques(out, 0, (0x2E, 0x4E), [0.5, 1e39]) == -2    # beyond float32: the reference's
    assert bytes(out[:22]) == b"t02E80000000000000000\r"
    with pytest.raises(ValueError):
        C.put_torques(out, 0, (0x2E, 0x4E), [0.5])
    with pytest.raises(ValueError):
        C.put_torques(out, 0, (0x800,), [0.5])
    gws = {True: slcan_gateway(True), False: slcan_gateway(False)}
    rng = random.Random(11)
    for gw, port in gws.values():
        gw.buses["main"].defer_writes = True
        gw.mode = Mode.ACTIVE
    assert gws[True][0]._torque_batch is not None
    for cycle in range(300):
        cmd = [rng.choice([0.0, rng.gauss(0, 2), rng.gauss(0, 50)]) for _ in gws[True][0].profiles]
        res = {}
        for native, (gw, port) in gws.items():
            can_compat.use_native(native)
            gw.tau_cmd[:] = cmd
            gw.clock.set(cycle * 0.01)
            gw.write()
            res[native] = (port.read(4096), dict(gw.counters), list(gw.tau_applied), list(gw.saturated),
                           list(gw._torque_high_since), gw.mode, [str(f) for f in gw.faults])
        assert res[True] == res[False], cycle
        assert res[True][0].count(b"\r") == 4


def test_strain_frames_decode_in_c_as_the_signal_reader_does(slcan_gateway):
    """The strain board's frames (hil/dbc/cfmmr_strain.dbc Strain_A 0x100: three int16
    strains x 1e-7, a 4-bit counter at bits 48..51) through hil/_slcan.c reader_frame and
    through SignalReader.on_frame: the hand-checked values, then random frames (counters in
    and out of sequence, short and remote frames) with the same values, counters,
    rejections, malformed counts and times on both paths."""
    gw, port = slcan_gateway(True)
    reader = next(r for r in gw.readers if r.frame_id == 0x100)
    called = []
    gw.dispatch["main"][0x100] = lambda msg, now: called.append(now)
    port.write(b"t1008640038FF00000500\r")
    gw.clock.set(1.5)
    gw.poll()
    assert called == [] and reader._counter == 5 and reader.time == 1.5
    assert reader.values["strain1"] == 100 * 1e-07 and reader.values["strain2"] == -200 * 1e-07
    port.write(b"t1008640038FF00000500\r")        # the same counter again: the reader's own (rejected)
    gw.poll()
    assert called == [1.5]
    gws = {True: slcan_gateway(True), False: slcan_gateway(False)}
    rng = random.Random(3)
    counter = 0
    for cycle in range(800):
        lines = []
        for _ in range(rng.randrange(4)):
            counter = (counter + rng.choice([1, 1, 1, 0, 2, 8, 9, 15])) % 16
            data = struct.pack("<hhhBB", *(rng.randrange(-32768, 32768) for _ in range(3)), counter, 0)
            r = rng.random()
            lines.append(b"r1008\r" if r < 0.05 else _line(0x100, data[:rng.randrange(8)]) if r < 0.1 else _line(0x100, data))
        stream = b"".join(lines)
        got = {}
        for native, (g, port) in gws.items():
            can_compat.use_native(native)
            g.clock.set(cycle * 0.01)
            port.write(stream)
            g.poll()
            rd = next(r for r in g.readers if r.frame_id == 0x100)
            got[native] = (dict(rd.values), rd._counter, rd.rejected, rd.malformed, rd.time, dict(rd._fast.values),
                           dict(g.counters))
        assert got[True] == got[False], cycle
        for k, v in got[True][0].items():
            assert _same(v, got[False][0][k])
    assert got[True][2] > 10 and got[True][3] > 10


def _message(line: bytes):
    import can
    remote = line[:1] == b"r"
    dlc = int(line[4:5])
    data = b"" if remote else bytes.fromhex(line[5:-1].decode())
    return can.Message(arbitration_id=int(line[1:4], 16), is_extended_id=False, is_remote_frame=remote,
                       dlc=dlc if remote else len(data), data=data)


def test_a_transport_without_bulk_receive_feeds_the_block_as_the_reference_decodes(make_cfg):
    """The receive path of socketcan-like transports (python-can's ``virtual`` here: one
    can.Message per frame, hil/_slcan.c feed) on the random frames and health situations
    of the test above, against the Python decoders and checks, bit for bit."""
    import can

    from cfmmr.hil.gateway import Gateway
    from cfmmr.hil.rt import ManualClock

    gws, senders = {}, {}
    for native in (True, False):
        cfg = make_cfg("odrive")
        ch = cfg.buses["main"].kwargs["channel"]
        can_compat.use_native(native)
        gws[native] = Gateway(cfg, clock=ManualClock(), buses={"main": can.Bus(interface="virtual", channel=ch)})
        senders[native] = can.Bus(interface="virtual", channel=ch)
    try:
        fed = []
        counted = SimpleNamespace(feed=lambda *a: (fed.append(1), C.feed(*a))[1], health=C.health, pull=C.pull,
                                  dispatch=C.dispatch, put_frame=C.put_frame, le_decode=C.le_decode,
                                  put_torques=C.put_torques)
        nodes = [a.node_id for a in gws[True].cfg.axes]
        rng = random.Random(99)
        t = 0.0
        for cycle in range(600):
            t += rng.choice([0.01, 0.01, 0.3, 0.0])
            msgs = [_message(_random_frame(rng, nodes, t)) for _ in range(rng.randrange(6))]
            if rng.random() < 0.3:
                data = struct.pack("<hhhBB", 100, -200, 0, rng.randrange(16), 0)
                msgs.append(_message(_line(0x100, data)))
            mode = rng.choice([Mode.ACTIVE, Mode.STARTUP])
            snaps = {}
            for native, gw in gws.items():
                can_compat.use_native(native)
                if native:
                    can_compat._native = counted
                gw.clock.set(t)
                gw.mode = mode
                gw.faults.clear()
                for m in msgs:
                    senders[native].send(m)
                gw.poll()
                snaps[native] = _snapshot(gw)
                rd = next(r for r in gw.readers if r.frame_id == 0x100)
                snaps[native]["reader"] = (dict(rd.values), rd._counter, rd.rejected, rd.malformed, rd.time)
            _assert_same(snaps[True], snaps[False], cycle)
        assert len(fed) > 500
    finally:
        for b in list(senders.values()) + [g.buses["main"] for g in gws.values()]:
            b.shutdown()
