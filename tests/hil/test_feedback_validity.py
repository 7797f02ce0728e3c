"""Feedback plausibility lives in the profile base class (DriveProfile.accept_feedback),
so every profile refuses a non-finite or out-of-range reading the same way: counted,
the axis invalid for the cycle, nothing stored, no timer refreshed. Limits have
physical bounds, and nothing escapes gateway.write()."""
from __future__ import annotations

import dataclasses
import math
import struct

import can
import pytest

from cfmmr.hil import cia402_od as cod
from cfmmr.hil import odrive_codec as oc
from cfmmr.hil.profiles.base import make_profile, same_payload
from cfmmr.hil.safety import FaultClass, Mode
from tests.hil.conftest import config_text

NAN, INF = math.nan, math.inf
TWO_PI = 2 * math.pi


def _odrive_frame(node: int, pos: float, vel: float) -> can.Message:
    return can.Message(arbitration_id=oc.frame_id(node, oc.ENCODER_ESTIMATES), data=struct.pack("<ff", pos, vel),
                       is_extended_id=False)


def _dbc_frame(pos_rev: float, vel_raw: int, counter: int) -> can.Message:
    # hil/dbc/generic_axis.dbc WheelFL_Feedback (0x311): Position float32 @0, Velocity int16 x0.001 @32,
    # Counter 4 bit @48 -- written out by hand, so a NaN reaches the decoder as the wire carries it.
    return can.Message(arbitration_id=0x311, data=struct.pack("<fhBB", pos_rev, vel_raw, counter & 0xF, 0),
                       is_extended_id=False)


def _tpdo1(node: int, counts: int) -> can.Message:
    return can.Message(arbitration_id=0x180 + node, data=cod.TPDO1.pack(0x0027, counts), is_extended_id=False)


def _tpdo2(node: int, vel_counts: int) -> can.Message:
    return can.Message(arbitration_id=0x280 + node, data=cod.TPDO2.pack(vel_counts, 0), is_extended_id=False)


def _profile(make_cfg, profile: str):
    cfg = make_cfg(profile)
    return make_profile(cfg.axes[0], cfg, lambda m: True, {})


def test_same_payload_treats_nan_as_equal():
    assert same_payload((NAN, 1.0), (NAN, 1.0)) and not same_payload((NAN, 1.0), (NAN, 2.0))
    assert not same_payload((0.0,), (NAN,)) and same_payload((), ())


@pytest.mark.parametrize("bad", [(NAN, 0.0), (0.0, NAN), (INF, 0.0), (0.0, -INF)])
def test_odrive_non_finite_feedback_is_refused(make_cfg, bad):
    p = _profile(make_cfg, "odrive")
    p.on_frame(_odrive_frame(1, 0.25, 0.5), 1.0)
    p.on_frame(_odrive_frame(1, *bad), 2.0)
    st = p.state
    # node 1, direction +1, gear 1: q = 2 pi x 0.25 rev, kept from the good frame at t = 1
    assert (st.q, st.qd, st.pos_time, st.payload_change_time) == (TWO_PI * 0.25, TWO_PI * 0.5, 1.0, 1.0)
    assert st.invalid_feedback == 1 and st.fb_count == 1 and st.rejected_now


def test_dbc_ieee_float_nan_is_refused_every_frame(make_cfg):
    p = _profile(make_cfg, "dbc")
    p.on_frame(_dbc_frame(0.5, 100, 0), 1.0)
    for k in range(1, 6):       # the same NaN payload five times: NaN != NaN must not look like a change
        p.on_frame(_dbc_frame(NAN, 100, k), 1.0 + k)
    st = p.state
    assert st.q == pytest.approx(TWO_PI * 0.5) and st.pos_time == 1.0 and st.payload_change_time == 1.0
    assert st.hb_time == 1.0 and st.invalid_feedback == 5 and st.fb_count == 1


def test_out_of_range_feedback_is_refused_for_every_profile(make_cfg):
    # Bounds: feedback_max_speed_rad_s = 200 rad/s, feedback_max_position_rad = 1e6 rad (defaults).
    od = _profile(make_cfg, "odrive")
    od.on_frame(_odrive_frame(1, 0.0, 200 / TWO_PI * 1.01), 1.0)          # 202 rad/s
    od.on_frame(_odrive_frame(1, 1e6 / TWO_PI * 1.01, 0.0), 1.0)          # 1.01e6 rad
    od.on_frame(_odrive_frame(1, 1.0, 200 / TWO_PI * 0.99), 1.0)          # 198 rad/s: accepted
    assert od.state.invalid_feedback == 2 and od.state.fb_count == 1
    db = _profile(make_cfg, "dbc")
    db.on_frame(_dbc_frame(1e6 / TWO_PI * 1.01, 0, 1), 1.0)
    assert db.state.invalid_feedback == 1 and db.state.fb_count == 0
    cfg = make_cfg("cia402")
    # int32 counts cannot be NaN; 2^31 - 1 counts at 65536 counts/rev is 2.1e5 rad, so bound at 1e5 rad
    axis = dataclasses.replace(cfg.axes[0], feedback_max_position_rad=1e5)
    co = make_profile(axis, cfg, lambda m: True, {})
    n, cpr = axis.node_id, axis.settings.counts_per_rev
    co.on_frame(_tpdo1(n, cpr), 1.0)
    assert co.state.q == pytest.approx(TWO_PI)
    co.on_frame(_tpdo2(n, round(202 / TWO_PI * cpr)), 1.1)                 # 202 rad/s
    co.on_frame(_tpdo1(n, 2**31 - 1), 1.2)                                 # 2.1e5 rad
    assert co.state.invalid_feedback == 2 and co.state.q == pytest.approx(TWO_PI) and co.state.pos_time == 1.0
    co.on_frame(_tpdo2(n, cpr), 1.3)                                       # 2 pi rad/s: accepted
    assert co.state.qd == pytest.approx(TWO_PI) and co.state.payload_change_time == 1.3


def test_cia402_repeated_position_without_velocity_frame_is_frozen(make_cfg):
    """Only TPDO1 arrives (no TPDO2 yet): the payload's velocity part is unknown, and an
    unchanged position must not count as a change (it did while that part was NaN)."""
    co = _profile(make_cfg, "cia402")
    n = co.axis.node_id
    for k in range(5):
        co.on_frame(_tpdo1(n, 1000), 1.0 + k)
    assert co.state.payload_change_time == 1.0 and co.state.pos_time == 5.0


def test_dbc_nan_stream_is_invalid_then_stale_class_b(harness):
    """End to end on the bus: wheel_fl's device switches to NaN positions. The FMU input
    keeps the last valid angle with valid = false, and the feedback goes stale after
    feedback_timeout_s (30 ms): a class B fault, every axis disarmed."""
    h = harness("dbc")
    gw = h.gateway
    h.run(0.2, [0.1] * 4)
    assert gw.mode == Mode.ACTIVE
    face = h.rig.face("wheel_fl")
    face.send_feedback = False
    h.step([0.1] * 4)                       # drains the device's last good frame
    inject = can.Bus(interface="virtual", channel=h.cfg.buses["main"].kwargs["channel"])
    try:
        q_last = gw.profiles[0].state.q
        counter = face.counter
        t_bad = gw.profiles[0].state.pos_time      # arrival of the last good frame
        faulted_at = None
        for k in range(10):
            inject.send(_dbc_frame(NAN, 0, counter + k))
            h.step([0.1] * 4)
            if faulted_at is None and gw.mode == Mode.FAULTED:
                faulted_at = h.clock.now()
            if k == 0:
                assert gw.valid[0] is False and gw.profiles[0].state.q == q_last
        st = gw.profiles[0].state
        assert st.invalid_feedback >= 9 and st.q == q_last
        f = [f for f in gw.faults if f.klass == FaultClass.B][0]
        assert f.axis == "wheel_fl" and "feedback stale" in f.cause
        # stale once the age exceeds 30 ms: within 30 ms + 2 cycles of the last good frame
        assert faulted_at - t_bad <= 0.03 + 2 * h.h + 1e-9
    finally:
        inject.shutdown()


# ----------------------------------------------------------------------------- limits
@pytest.mark.parametrize("key, value", [("torque_limit_nm = 1.0", "torque_limit_nm = 1e39"),
                                        ("torque_slew_nm_per_s = 200.0", "torque_slew_nm_per_s = 1e41"),
                                        ("gear_ratio = 1.0", "gear_ratio = 1e30")])
def test_limits_have_physical_bounds_located(tmp_path, key, value):
    from cfmmr.hil.config import GatewayConfigError, load_gateway_config
    p = tmp_path / "gw.toml"
    p.write_text(config_text("odrive", {key: value}))
    with pytest.raises(GatewayConfigError) as info:
        load_gateway_config(p)
    line = next(i for i, t in enumerate(p.read_text().splitlines(), 1) if value in t)
    name = key.split(" ")[0]
    assert any(f"{p}:{line}: defaults.axis.{name}: {name} = {float(value.split('= ')[1])!r} is beyond the physical bound"
               in str(e) for e in info.value.problems), info.value


def test_nothing_escapes_write_with_absurd_limits(harness):
    """Limits that bypass the validator (1e39 N.m: a float32 overflow in Set_Input_Torque):
    write() turns the OverflowError into a class A fault and disarms every axis."""
    h = harness("odrive")
    gw = h.gateway
    a = gw.cfg.axes[0]
    object.__setattr__(gw.profiles[0], "axis", dataclasses.replace(a, torque_limit_nm=1e39))
    gw.conditioners[0].limit = 1e39
    gw.conditioners[0].step = 1e41 * gw.h
    h.step([1e39, 0.0, 0.0, 0.0])            # must not raise
    assert gw.mode == Mode.FAULTED
    f = gw.faults[-1]
    assert f.klass == FaultClass.A and "write() failed: OverflowError" in f.cause
    h.run(0.05)
    assert all(not face.core.armed for face in h.rig.drives)
