"""The fault catalogue of docs/hil-can.md 10.1, in lockstep on python-can's ``virtual``
bus: gateway (through FaultyBus) <-> emulated drives <-> free-wheel plant, with a
scripted torque source. Defaults: h = 10 ms, feedback timeout 30 ms, heartbeat
timeout 300 ms, drive watchdog 100 ms (hil/examples/*.toml)."""
from __future__ import annotations

import math
import struct
import time

import can
import pytest

from cfmmr.hil import cia402_od as cod
from cfmmr.hil import odrive_codec as oc
from cfmmr.hil.loop import CycleRunner
from cfmmr.hil.safety import FaultClass, Mode

H = 0.01
TAU = [0.2, 0.2, -0.2, 0.2]


class Sniffer:
    """A third handle on the channel; frames stamped with the lockstep clock when drained."""

    def __init__(self, h):
        self.h = h
        self.bus = can.Bus(interface="virtual", channel=h.cfg.buses["main"].kwargs["channel"])
        self.frames: list[tuple[float, can.Message]] = []

    def drain(self):
        while (m := self.bus.recv(0.0)) is not None:
            self.frames.append((self.h.clock.now(), m))
        return self.frames

    def ids(self, ids, after=-math.inf):
        return [(t, m) for t, m in self.drain() if m.arbitration_id in ids and t > after]

    def close(self):
        self.bus.shutdown()


@pytest.fixture
def sniff():
    made = []

    def make(h):
        s = Sniffer(h)
        made.append(s)
        return s
    yield make
    for s in made:
        s.close()


def step_and_sniff(h, sn, torques=TAU, **kw):
    h.step(torques, **kw)
    sn.drain()


def faults_of(h, klass=None):
    return [f for f in h.gateway.faults if klass is None or f.klass == klass]


# --------------------------------------------------------------------------------- F1
def test_f1_watchdog_disarms_when_setpoints_stop(harness, sniff):
    h = harness("odrive")
    sn = sniff(h)
    h.run(0.3, TAU)
    t_last = h.clock.now() - H          # the last write happened at the start of the last cycle
    for _ in range(30):
        step_and_sniff(h, sn, send=False)     # loop hung: no poll, no write
    hb_ids = {oc.frame_id(a.node_id, oc.HEARTBEAT): a.name for a in h.cfg.axes}
    for face in h.rig.drives:
        expired = face.core.event_time("watchdog expired", after=t_last)
        assert expired is not None and t_last + 0.1 < expired <= t_last + 0.1 + 0.0011
        assert not face.core.armed and face.core.errors & oc.WATCHDOG_TIMER_EXPIRED
        assert face.applied_wheel_torque() == 0.0 and h.plant.torque[face.axis.name] == 0.0
    # The drive reports it within watchdog + 1 heartbeat (<= 200 ms).
    for cid, name in hb_ids.items():
        reports = [t for t, m in sn.ids({cid}, after=t_last)
                   if struct.unpack_from("<IB", m.data)[0] & oc.WATCHDOG_TIMER_EXPIRED and m.data[4] == oc.AXIS_STATE_IDLE]
        assert reports and reports[0] <= t_last + 0.2 + H, name


@pytest.mark.parametrize("feed_on, stays_armed", [("any", True), ("setpoints", False)])
def test_f1_an_independent_rtr_poller_would_keep_a_05_drive_alive(harness, feed_on, stays_armed):
    """Regression guard for 'no independent poller' (docs/hil-can.md 3.4): with 0.5 feed
    semantics an RTR poller feeds the watchdog although the control loop is dead."""
    h = harness("odrive", face_kwargs={a: {"feed_on": feed_on} for a in ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")})
    h.run(0.2, TAU)
    poller = can.Bus(interface="virtual", channel=h.cfg.buses["main"].kwargs["channel"])
    try:
        rtr = can.Message(arbitration_id=oc.frame_id(1, oc.ENCODER_ESTIMATES), is_remote_frame=True, dlc=8,
                          is_extended_id=False)
        for _ in range(50):
            poller.send(rtr)
            h.step(send=False)
    finally:
        poller.shutdown()
    assert h.rig.face("wheel_fl").core.armed is stays_armed
    assert not h.rig.face("wheel_fr").core.armed       # not polled: expires either way


# --------------------------------------------------------------------------------- F3
def test_f3_overrun_streak_safe_stop_with_damping(harness):
    h = harness("odrive")
    h.run(0.3, [0.3] * 4)                 # spin the wheels up
    gw = h.gateway
    slow = {"n": 0}

    def step() -> bool:
        for i in range(4):
            gw.tau_cmd[i] = 0.3
        if slow["n"] < 3:                 # three 25 ms compute spikes in a row
            slow["n"] += 1
            h.clock.advance(0.025)
        return False

    runner = CycleRunner(gw, step, advance=lambda: h.rig.advance(H))
    runner.start()
    for _ in range(3):
        runner.cycle()
    assert [f.klass for f in gw.faults] == [FaultClass.A] and "3 consecutive overruns" in gw.faults[0].cause
    assert gw.mode == Mode.SAFE_STOP
    t0 = h.clock.now()
    runner.cycle()
    qd = [p.state.qd for p in gw.profiles]
    kd = h.cfg.safety.damping_nm_per_rad_s
    assert all(abs(v) > 1.0 for v in qd)
    assert gw.tau_applied == pytest.approx([max(-1.0, min(1.0, -kd * v)) for v in qd], rel=1e-12)
    while gw.mode == Mode.SAFE_STOP and h.clock.now() - t0 < 3.0:
        runner.cycle()
    assert gw.mode == Mode.FAULTED
    assert h.clock.now() - t0 <= h.cfg.safety.safe_stop_timeout_s
    assert all(abs(p.state.qd) < h.cfg.safety.standstill_rad_s for p in gw.profiles)
    h.run(0.05)
    assert not any(f.core.armed for f in h.rig.drives)


def test_f3_rt_lag_is_class_a(harness):
    h = harness("odrive")
    gw = h.gateway
    runner = CycleRunner(gw, None, advance=lambda: h.rig.advance(H))
    runner.start()
    runner.cycle()
    h.clock.advance(0.021)               # the next wake comes 21 ms late
    runner.cycle()
    assert gw.faults[0].klass == FaultClass.A and "real-time lag 21.0 ms" in gw.faults[0].cause
    assert gw.mode == Mode.SAFE_STOP


# --------------------------------------------------------------------------------- F4
def test_f4_encoder_stops_on_one_axis(harness):
    h = harness("odrive")
    gw = h.gateway
    rl = gw.axis_index("wheel_rl")
    h.run(0.2, TAU)
    h.rig.face("wheel_rl").stop_feedback()
    first_invalid = None
    for _ in range(10):
        h.step(TAU)
        if gw.valid[rl]:
            q_last = gw.profiles[rl].state.q
        elif first_invalid is None:
            first_invalid = gw.clock.now() - H   # poll happened at the start of the cycle
    t_last = gw.profiles[rl].state.pos_time     # arrival of the last frame
    assert first_invalid is not None and 0.03 < first_invalid - t_last <= 0.03 + H
    assert gw.profiles[rl].state.q == q_last and math.isfinite(q_last)     # held, not zeroed
    assert gw.mode == Mode.FAULTED
    f = faults_of(h, FaultClass.B)[0]
    assert f.axis == "wheel_rl" and "feedback stale" in f.cause
    assert not any(face.core.armed for face in h.rig.drives)             # all axes stopped


# --------------------------------------------------------------------------------- F5
def test_f5_frozen_feedback(harness):
    h = harness("odrive")
    h.run(0.1, [0.5] * 4)
    t0 = h.clock.now()
    h.faulty.add("rx", "freeze", can_id=oc.frame_id(1, oc.ENCODER_ESTIMATES), start=t0)
    while h.gateway.mode == Mode.ACTIVE and h.clock.now() - t0 < 1.0:
        h.step([0.5] * 4)
    f = faults_of(h, FaultClass.B)[0]
    assert f.axis == "wheel_fl" and "frozen feedback" in f.cause
    assert 0.2 <= f.time - t0 <= 0.2 + 2 * H


def test_f5_no_false_alarm_when_the_wheel_turns(harness):
    h = harness("odrive")
    h.run(1.0, [0.5] * 4)
    assert h.gateway.mode == Mode.ACTIVE and not h.gateway.faults


# --------------------------------------------------------------------------------- F6
def test_f6_heartbeat_lost_while_encoder_continues(harness):
    h = harness("odrive")
    h.run(0.1, TAU)
    h.rig.face("wheel_fr").stop_heartbeat()
    last_hb = h.gateway.profiles[1].state.hb_time
    h.run(0.5, TAU)
    f = faults_of(h, FaultClass.B)[0]
    assert f.axis == "wheel_fr" and "heartbeat lost" in f.cause
    assert 0.3 < f.time - last_hb <= 0.3 + H
    assert h.gateway.valid[1] or h.gateway.mode == Mode.FAULTED   # encoder validity alone does not keep it ACTIVE


# --------------------------------------------------------------------------------- F7
def test_f7_drive_error_detected_decoded_no_auto_clear(harness, sniff):
    h = harness("odrive")
    sn = sniff(h)
    h.run(0.15, TAU)
    sn.drain()
    t0 = h.clock.now()
    h.rig.face("wheel_fr").set_error("DC_BUS_UNDER_VOLTAGE")
    h.run(0.3, TAU)
    f = faults_of(h, FaultClass.B)[0]
    assert f.axis == "wheel_fr" and "DC_BUS_UNDER_VOLTAGE" in f.cause
    assert f.time - t0 <= 0.1 + H
    detail = h.gateway.profiles[1].state.detail
    assert "Active_Errors=0x00000200 DC_BUS_UNDER_VOLTAGE" in detail and "Disarm_Reason=0x00000200" in detail
    assert not any(face.core.armed for face in h.rig.drives)
    clear_ids = {oc.frame_id(a.node_id, oc.CLEAR_ERRORS) for a in h.cfg.axes}
    assert not sn.ids(clear_ids, after=t0)
    rtr = [m for t, m in sn.ids({oc.frame_id(2, oc.GET_ERROR)}, after=t0) if m.is_remote_frame]
    assert len(rtr) == 1


# --------------------------------------------------------------------------------- F8
def test_f8_bus_off_no_stale_replay_full_rearm(harness, sniff):
    h = harness("odrive")
    sn = sniff(h)
    gw = h.gateway
    h.run(0.2, [0.3] * 4)
    sn.drain()
    t0 = h.clock.now()
    h.faulty.bus_off(t0, 0.4, replay_queued=True)
    h.step([0.3] * 4)
    assert gw.mode == Mode.FAULTED and faults_of(h)[0].klass == FaultClass.C
    assert "No buffer space" in faults_of(h)[0].cause
    sent_before = gw.counters["tx_frames"]
    h.run(0.3, [0.3] * 4)
    assert gw.counters["tx_frames"] == sent_before          # TX stopped in the same cycle
    assert any("CAN_ERR_BUSOFF" in f.cause for f in gw.faults)
    for face in h.rig.drives:                               # drives time out on their own (F1)
        assert not face.core.armed and face.core.errors & oc.WATCHDOG_TIMER_EXPIRED
    for _ in range(30):                                     # bus back: RESTARTED, queued frame replayed
        step_and_sniff(h, sn, [0.3] * 4)
    assert gw.counters["bus_restarts"] == 1 and gw.mode == Mode.FAULTED
    replayed = [m for t, m in sn.ids({oc.frame_id(1, oc.SET_INPUT_TORQUE)}, after=t0 + 0.4)]
    assert replayed, "the outage's queued frame reached the drive"
    assert all(face.applied_wheel_torque() == 0.0 for face in h.rig.drives)
    with pytest.raises(RuntimeError, match="torque command"):
        gw.reset()
    h.run(0.05, [0.0] * 4)
    gw.reset()
    sn.drain()
    t_reset = h.clock.now()
    while gw.mode == Mode.STARTUP and h.clock.now() - t_reset < 2.0:
        step_and_sniff(h, sn, [0.0] * 4)
    assert gw.mode == Mode.ACTIVE
    arm_ids = {oc.frame_id(a.node_id, oc.SET_AXIS_STATE) for a in h.cfg.axes}
    assert len(sn.ids(arm_ids, after=t_reset - H)) == 4    # full re-arm with state confirmation
    assert all(face.core.armed for face in h.rig.drives)


# -------------------------------------------------------------------------------- F10
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_f10_non_finite_torque_never_reaches_the_bus(harness, sniff, bad):
    h = harness("odrive")
    sn = sniff(h)
    h.run(0.1, TAU)
    h.step([0.2, bad, -0.2, 0.2])
    gw = h.gateway
    assert gw.faults[0].klass == FaultClass.A and gw.faults[0].axis == "wheel_fr"
    assert gw.mode == Mode.SAFE_STOP
    h.run(1.0, [0.2, bad, -0.2, 0.2])
    torque_ids = {oc.frame_id(a.node_id, oc.SET_INPUT_TORQUE) for a in h.cfg.axes}
    values = [struct.unpack_from("<f", m.data)[0] for _, m in sn.ids(torque_ids)]
    assert values and all(math.isfinite(v) for v in values)
    assert all(f.core.nonfinite_commands == 0 for f in h.rig.drives)
    assert gw.tau_applied[1] == 0.0


# -------------------------------------------------------------------------------- F11/F12
def test_f11_saturation_is_exposed_not_a_fault(harness, sniff):
    h = harness("odrive")
    sn = sniff(h)
    h.run(0.05, [0.0] * 4)
    sn.drain()
    t0 = h.clock.now()
    h.run(0.1, [1e6, 0.0, 0.0, 0.0])
    gw = h.gateway
    vals = [struct.unpack_from("<f", m.data)[0] for _, m in sn.ids({oc.frame_id(1, oc.SET_INPUT_TORQUE)}, after=t0)]
    assert vals[-1] == 1.0                     # tau_max / G, G = 1 in the example
    assert gw.saturated[0] and gw.tau_applied[0] == 1.0 and not gw.saturated[1]
    assert gw.mode == Mode.ACTIVE and not gw.faults


def test_f12_slew_limit(harness, sniff):
    h = harness("odrive", {"torque_slew_nm_per_s = 200.0": "torque_slew_nm_per_s = 20.0"})
    sn = sniff(h)
    h.run(0.05, [0.0] * 4)
    sn.drain()
    t0 = h.clock.now()
    h.run(0.08, [1.0, 0.0, 0.0, -1.0])
    fl = [struct.unpack_from("<f", m.data)[0] for _, m in sn.ids({oc.frame_id(1, oc.SET_INPUT_TORQUE)}, after=t0)]
    rr = [struct.unpack_from("<f", m.data)[0] for _, m in sn.ids({oc.frame_id(4, oc.SET_INPUT_TORQUE)}, after=t0)]
    assert fl[:6] == pytest.approx([0.2, 0.4, 0.6, 0.8, 1.0, 1.0], abs=1e-6)     # slew h = 0.2 N.m per cycle
    assert rr[:3] == pytest.approx([0.2, 0.4, 0.6], abs=1e-6)                    # direction -1: motor side sign flips
    assert h.gateway.tau_applied[3] == pytest.approx(-1.0)


# -------------------------------------------------------------------------------- F13
def test_f13_software_estop_odrive(harness, sniff):
    h = harness("odrive")
    sn = sniff(h)
    gw = h.gateway
    h.run(0.1, TAU)
    gw.estop()
    gw.poll()
    gw.write()                                    # the same cycle
    estops = [m.arbitration_id for _, m in sn.ids({oc.frame_id(a.node_id, oc.ESTOP) for a in h.cfg.axes})]
    assert sorted(estops) == sorted(oc.frame_id(n, oc.ESTOP) for n in (1, 2, 3, 4))
    h.rig.advance(H)
    assert all(not f.core.armed and f.core.errors & oc.ESTOP_REQUESTED for f in h.rig.drives)
    assert gw.mode == Mode.FAULTED and gw.faults[-1].klass == FaultClass.E
    with pytest.raises(RuntimeError, match="E-stop still asserted"):
        gw.reset()
    gw.release_estop()
    gw.tau_cmd[:] = [0.5, 0, 0, 0]
    with pytest.raises(RuntimeError, match="wheel_fl: torque command 0.5"):
        gw.reset()


def test_f13_software_estop_cia402(harness):
    h = harness("cia402")
    gw = h.gateway
    h.run(0.3, [0.3] * 4)
    gw.estop()
    h.run(1.0, [0.3] * 4)
    for face in h.rig.drives:
        states = [s for _, s in face.statusword_log]
        assert states[-2:] == ["QUICK STOP ACTIVE", "SWITCH ON DISABLED"]
        assert face.cw == cod.CW_QUICK_STOP
    assert gw.mode == Mode.FAULTED and gw.faults[0].klass == FaultClass.E


# -------------------------------------------------------------------------------- F14
def test_f14_odrive_reboot_mid_run(harness, sniff):
    h = harness("odrive")
    sn = sniff(h)
    gw = h.gateway
    h.run(0.5, TAU)
    sn.drain()
    t0 = h.clock.now()
    h.rig.face("wheel_rl").reboot()
    invalid_cycles = 0
    for _ in range(20):
        step_and_sniff(h, sn, TAU)
        invalid_cycles += not gw.valid[2]
    st = gw.profiles[2].state
    assert st.reset_events == 1 and invalid_cycles == 1      # the jump: valid = false for one cycle
    f = faults_of(h, FaultClass.B)[0]
    assert f.axis == "wheel_rl" and "IDLE" in f.cause
    arm_ids = {oc.frame_id(3, oc.SET_AXIS_STATE)}
    assert all(m.data[0] == oc.AXIS_STATE_IDLE for _, m in sn.ids(arm_ids, after=t0))   # no auto re-arm
    assert not h.rig.face("wheel_rl").core.armed


def test_f14_cia402_boot_up_is_a_drive_reset(harness):
    h = harness("cia402")
    h.run(0.3, TAU)
    h.rig.face("wheel_fr").reboot()
    h.run(0.1, TAU)
    f = faults_of(h, FaultClass.B)[0]
    assert f.axis == "wheel_fr" and "drive reset (NMT boot-up seen)" in f.cause
    assert h.gateway.profiles[1].state.reset_events >= 1


# -------------------------------------------------------------------------------- F16
def test_f16_malformed_frames_counted_not_applied_then_stale(harness):
    h = harness("odrive")
    gw = h.gateway
    h.run(0.1, TAU)
    q_before = gw.profiles[0].state.q
    h.faulty.add("rx", "corrupt_dlc", can_id=oc.frame_id(1, oc.ENCODER_ESTIMATES), param=4, start=h.clock.now())
    h.run(0.1, TAU)
    st = gw.profiles[0].state
    assert st.malformed >= 3 and st.q == q_before
    f = faults_of(h, FaultClass.B)[0]
    assert f.axis == "wheel_fl" and "feedback stale" in f.cause


# -------------------------------------------------------------------------------- F19
def test_f19_flood_is_capped_then_feedback_goes_stale(harness):
    h = harness("odrive")
    gw = h.gateway
    h.run(0.1, TAU)
    t0 = h.clock.now()
    h.faulty.flood(0x6AA, 3000.0, t0, t0 + 0.2)        # 30 frames/cycle: absorbed
    before = gw.counters["rx_frames"]
    h.run(0.2, TAU)
    assert gw.mode == Mode.ACTIVE and gw.counters["rx_cap_hit"] == 0 and gw.counters["rx_unknown"] >= 550
    t1 = h.clock.now()
    h.faulty.flood(0x6AA, 20000.0, t1, t1 + 1.0)       # 200 frames/cycle > max_rx_per_cycle = 64
    cycles = 0
    while gw.mode == Mode.ACTIVE and cycles < 50:
        before = gw.counters["rx_frames"]
        h.step(TAU)
        cycles += 1
        assert gw.counters["rx_frames"] - before <= gw.cfg.realtime.max_rx_per_cycle
    assert gw.counters["rx_cap_hit"] > 0
    assert "feedback stale" in faults_of(h, FaultClass.B)[0].cause


# -------------------------------------------------------------------------------- F20/F21
def test_f20_master_heartbeat_stops(harness):
    h = harness("cia402")
    h.run(0.3, TAU)
    t0 = h.clock.now()
    last_hb = h.gateway.bus_masters[0].next_heartbeat - 0.1     # the last master heartbeat that got out
    h.faulty.add("tx", "drop", can_id=0x700 + 0x7F, start=t0)
    h.run(0.6, TAU)
    for face in h.rig.drives:
        assert 0x8130 in face.emcy_sent
        assert "QUICK STOP ACTIVE" in [s for _, s in face.statusword_log]
    f = faults_of(h, FaultClass.B)[0]
    assert "EMCY 0x8130 (heartbeat / life guard error)" in f.cause
    assert h.gateway.mode == Mode.FAULTED
    assert h.gateway.profiles[0].sw_name in ("QUICK STOP ACTIVE", "SWITCH ON DISABLED")   # the state is seen too
    assert 0.3 < f.time - last_hb <= 0.3 + 2 * H      # consumer timeout (300 ms) after the last heartbeat


def test_f21_rpdo_deadline_fault_and_operator_reset(harness):
    h = harness("cia402")
    gw = h.gateway
    h.run(0.3, TAU)
    t0 = h.clock.now()
    h.faulty.add("tx", "drop", can_id=0x221, start=t0, end=t0 + 0.06)   # > the 50 ms event timer
    h.run(0.1, TAU)
    face = h.rig.face("wheel_fl")
    assert 0x8250 in face.emcy_sent and face.state in ("FAULT",)
    f = faults_of(h, FaultClass.B)[0]
    assert f.axis == "wheel_fl" and "EMCY 0x8250 (RPDO timeout)" in f.cause
    h.run(0.2, [0.0] * 4)
    assert face.state == "FAULT"                     # no automatic fault reset
    gw.reset()
    t_reset = h.clock.now()
    while gw.mode == Mode.STARTUP and h.clock.now() - t_reset < 2.0:
        h.step([0.0] * 4)
    assert gw.mode == Mode.ACTIVE
    log = [s for t, s in face.statusword_log if t >= t_reset]
    assert log[:4] == ["SWITCH ON DISABLED", "READY TO SWITCH ON", "SWITCHED ON", "OPERATION ENABLED"]
    assert 0x0000 in face.emcy_sent                  # fault reset acknowledged (0x80 edge)


# -------------------------------------------------------------------------------- F23
def test_f23_encoder_period_zero_refused_nothing_armed(harness):
    from cfmmr.hil.safety import StartupError
    h = harness("odrive", start=False, face_kwargs={"wheel_rr": {"encoder_ms": 0}})
    with pytest.raises(StartupError, match="wheel_rr .*no Encoder_Estimates.*encoder_msg_rate_ms is 0"):
        h.start()
    assert not any(f.core.event_time("armed") for f in h.rig.drives)


def test_f23_heartbeat_off_refused(harness):
    from cfmmr.hil.safety import StartupError
    h = harness("odrive", start=False, face_kwargs={"wheel_fl": {"heartbeat_ms": 0}})
    with pytest.raises(StartupError, match="wheel_fl .*no Heartbeat"):
        h.start()


def test_f23_watchdog_disabled_is_refused_by_the_probe(harness):
    from cfmmr.hil.emulator.core import DriveParams
    from cfmmr.hil.safety import StartupError
    h = harness("odrive", start=False, face_kwargs={"wheel_fr": {"params": DriveParams(watchdog_timeout_s=None)}})
    with pytest.raises(StartupError, match="wheel_fr .*watchdog did not expire"):
        h.start()
    h.run(0.05, send=False)
    assert not any(f.core.armed for f in h.rig.drives)
    assert all(f.core.tau_cmd == 0.0 for f in h.rig.drives)   # probe at zero torque only


def test_f23_watchdog_verified_over_sdo_without_arming(harness):
    from cfmmr.hil.safety import StartupError
    repl = {'odrive.watchdog_check = "probe"': 'odrive.watchdog_check = "sdo"\n'
                                               'odrive.enable_watchdog_endpoint = 401\nodrive.watchdog_timeout_endpoint = 402'}
    good = {401: 1, 402: struct.unpack("<I", struct.pack("<f", 0.1))[0]}
    bad = {401: 0, 402: good[402]}
    kw = {n: {"endpoints": good} for n in ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")}
    h = harness("odrive", repl, face_kwargs=kw)
    assert h.gateway.mode == Mode.ACTIVE
    kw["wheel_rl"] = {"endpoints": bad}
    h2 = harness("odrive", repl, start=False, face_kwargs=kw)
    with pytest.raises(StartupError, match="wheel_rl .*enable_watchdog is False"):
        h2.start()
    assert not any(f.core.event_time("armed") for f in h2.rig.drives)


def test_f23_cia402_rated_torque_mismatch(harness):
    from cfmmr.hil.safety import StartupError
    h = harness("cia402", start=False, face_kwargs={"wheel_rl": {"rated_torque_mnm": 2000}})
    with pytest.raises(StartupError, match=r"wheel_rl .*0x6076 motor rated torque is 2000 mN.m on the drive, configured rated_torque_mnm = 1000"):
        h.start()
    assert all(f.state != "OPERATION ENABLED" for f in h.rig.drives)


def test_f23_cia402_pdo_map_differs(harness):
    from cfmmr.hil.safety import StartupError
    other = ((0x60410010, 0x60640020), (0x606C0020,))
    h = harness("cia402", {"cia402.configure_pdos = true": "cia402.configure_pdos = false",
                          "cia402.rpdo_event_timer_ms = 50": ""}, start=False,
                face_kwargs={"wheel_fr": {"tpdo_maps": other}})
    with pytest.raises(StartupError, match=r"wheel_fr .*PDO map differs: TPDO2 maps \[0x606C0020\], expected \[0x606C0020, 0x60770010\]"):
        h.start()


# -------------------------------------------------------------------------------- F25
def test_f25_wall_clock_jump_has_no_effect(harness, monkeypatch):
    runs = []
    for jump in (False, True):
        if jump:
            real = time.time
            calls = {"n": 0}

            def jumpy():
                calls["n"] += 1
                return real() + (3600.0 if calls["n"] % 2 else -3600.0)
            monkeypatch.setattr(time, "time", jumpy)
        h = harness("odrive")
        h.gateway.feedback_log = []
        h.run(0.5, TAU)
        runs.append((list(h.gateway.feedback_log), list(h.gateway.faults), h.gateway.mode))
        monkeypatch.undo()
    assert runs[0][0] and runs[0] == runs[1]
    assert runs[1][2] == Mode.ACTIVE and not runs[1][1]


def test_f25_wall_clock_loop_paces_on_the_monotonic_clock(make_cfg, monkeypatch):
    """A real-time run while time.time() jumps by +-1 h: pacing and staleness unaffected.

    Robust under CPU load by design: a jump of 1 h would trip any monitor and make a
    period of 1 h, so the monitors (loop lag, overruns, staleness, heartbeat, the
    drives' watchdog) are set to WD = 0.4 s and the period is checked to H/2: still
    about 10^6 below what a jump does, and far above a loaded machine's scheduling
    delays. The emulator ticks every 2 ms (half the CPU of the default 1 ms)."""
    from tests.hil.conftest import run_wall_clock, wall_clock_replacements
    cfg = make_cfg("odrive", wall_clock_replacements())
    real = time.time
    monkeypatch.setattr(time, "time", lambda: real() - 3600.0 if int(real() * 20) % 2 else real() + 3600.0)
    gw, runner = run_wall_clock(cfg, TAU, 30)
    assert gw.mode == Mode.ACTIVE and not gw.faults
    assert runner.metrics.period.summary()["p50"] == pytest.approx(H, abs=H / 2)


# ------------------------------------------------------------- F9, F15, F17, F18, F22
def test_f9_error_passive_frames_are_a_warning_only(harness):
    from cfmmr.hil.transport import CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE, error_frame
    h = harness("odrive")
    h.faulty.inject_rx(error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE))
    h.run(0.1, TAU)
    assert h.gateway.counters["error_warnings"] == 1 and h.gateway.mode == Mode.ACTIVE and not h.gateway.faults


def test_f15_two_nodes_with_one_id_refused_at_start_up(harness):
    from cfmmr.hil.safety import StartupError
    h = harness("odrive", start=False)
    h.rig.add_odrive(h.cfg.axes[2], phase_s=0.05)        # a second drive answering as node 3
    with pytest.raises(StartupError, match=r"wheel_rl .*\d+ heartbeats in 0.3\d s \(\d+ polls received them\), "
                                           r"expected about \d: two nodes share node id 3"):
        h.start()


def _observe_then_arm(h, before) -> None:
    """configure, activate, run ``before(h)`` inside the heartbeat observe window, then
    the start-up to ACTIVE (run_startup raises the StartupError of a refused check)."""
    from cfmmr.hil.gateway import run_startup
    with h.rig.serving():
        h.gateway.configure()
    h.gateway.activate()
    h.step()
    before(h)
    run_startup(h.gateway, lambda: h.rig.advance(h.h))
    assert h.gateway.mode == Mode.ACTIVE, h.gateway.startup_error


def test_f15_a_loop_stalled_in_the_observe_window_is_not_a_second_node(harness):
    """The loop stalls 1.2 s (3.4 windows) after the observation began: the drives go on
    at their configured periods and the next polls drain 1.2 s of heartbeats. Those are
    counted against the time that passed, not the nominal 0.35 s window (whose 1.6 x 3.5
    + 1 = 6.6 they exceed: 13 heartbeats of each node)."""
    h = harness("odrive", start=False)

    def stall(h):
        for _ in range(120):
            h.step(send=False)
    _observe_then_arm(h, stall)


def test_f15_a_backlog_drained_in_one_poll_is_not_a_second_node(harness):
    """Twelve heartbeats of node 1 queued in the transport (a backlog released at once)
    arrive in one poll: one reception, not twelve; node 1 is not refused as two nodes."""
    h = harness("odrive", start=False)
    hb = oc.HEARTBEAT_STRUCT.pack(0, oc.AXIS_STATE_IDLE, 0, 0) + b"\x00"

    def burst(h):
        for _ in range(12):
            h.faulty.inject_rx(can.Message(arbitration_id=oc.frame_id(1, oc.HEARTBEAT), data=hb, dlc=8,
                                           is_extended_id=False))
        h.step()
    _observe_then_arm(h, burst)


@pytest.mark.parametrize("delay, faults", [(0.015, False), (0.035, True)])
def test_f17_added_feedback_latency(harness, delay, faults):
    """Latency added at t0 opens a gap of ``delay`` in the arrivals: 15 ms stays valid
    (age visible), 35 ms exceeds the 30 ms timeout (F4). Limitation: ages are host
    arrival times (CANSimple frames carry no sample time), so a *constant* latency is
    only visible at its onset."""
    h = harness("odrive")
    gw = h.gateway
    h.faulty.add("rx", "delay", can_id=oc.frame_id(2, oc.ENCODER_ESTIMATES), start=h.clock.now(), param=delay)
    ages = []
    for _ in range(20):
        h.step(TAU)
        ages.append(gw.age[1])
    if faults:
        assert "feedback stale" in faults_of(h, FaultClass.B)[0].cause and faults_of(h)[0].axis == "wheel_fr"
    else:
        assert gw.mode == Mode.ACTIVE and not gw.faults
        assert 0.015 <= max(ages) <= 0.025


def test_f18_duplicated_feedback_latest_wins_no_crash(harness):
    h = harness("odrive")
    h.faulty.add("rx", "duplicate", can_id=oc.frame_id(1, oc.ENCODER_ESTIMATES), start=h.clock.now(), param=2)
    h.run(0.3, TAU)
    assert h.gateway.mode == Mode.ACTIVE and not h.gateway.faults
    assert h.gateway.profiles[0].state.q == pytest.approx(h.plant.theta["wheel_fl"], abs=0.5)


def test_f22_cia402_drive_fault_no_automatic_reset(harness):
    h = harness("cia402")
    h.run(0.3, TAU)
    face = h.rig.face("wheel_rr")
    face.fault(0x2310, h.clock.now())
    h.run(0.5, [0.0] * 4)
    f = faults_of(h, FaultClass.B)[0]
    assert f.axis == "wheel_rr" and "EMCY 0x2310 (over-current)" in f.cause
    assert face.state == "FAULT" and not any(s == "SWITCH ON DISABLED" for t, s in face.statusword_log if t > f.time)
    others = [x for x in h.rig.drives if x is not face]
    assert all(x.state in ("QUICK STOP ACTIVE", "SWITCH ON DISABLED") for x in others)
