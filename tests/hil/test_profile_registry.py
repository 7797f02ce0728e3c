"""A new drive profile is one module: a tiny profile defined here registers, is
configured from a gateway file (its own settings section and top-level table, its
own rules, located errors) and runs on the gateway, which knows nothing about it."""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import can
import pytest

from cfmmr.hil.config import GatewayConfigError, can_ids, load_gateway_config
from cfmmr.hil.profiles import base
from cfmmr.hil.profiles.base import DriveProfile, profile_class, profile_names, register_profile
from cfmmr.hil.safety import Mode
from tests.hil.conftest import drive_one_setpoint


@dataclass(frozen=True)
class TinySettings:
    scale: float = 1.0             # device torque units per motor N.m


@dataclass(frozen=True)
class TinyBus:
    tick_id: int = 0x7E0           # a frame the device expects once per cycle after every setpoint


class TinyTick:
    def __init__(self, table: TinyBus, tx):
        self.msg = can.Message(arbitration_id=table.tick_id, data=b"", is_extended_id=False)
        self.tx = tx

    def tail(self, now: float) -> None:
        self.tx(self.msg)


class TinyProfile(DriveProfile):
    """Torque float32 at 0x100 + node, position float32 [rad] at 0x180 + node."""

    profile = "tiny"
    section = "tiny"
    Settings = TinySettings
    table = "tinybus"
    Table = TinyBus
    node_ids = range(1, 16)
    has_heartbeat = False

    @classmethod
    def can_ids(cls, axis, cfg=None, report=None, path=()):
        return {0x100 + axis.node_id, 0x180 + axis.node_id}

    @classmethod
    def bus_ids(cls, cfg):
        return {cfg.table_as("tinybus", TinyBus).tick_id}

    @classmethod
    def check_axis(cls, axis, cfg, report, path):
        if not 0 < axis.settings_as(TinySettings).scale <= 100:
            report(path + ("tiny", "scale"), f"tiny.scale must be in (0, 100], got {axis.settings_as(TinySettings).scale}")

    @classmethod
    def bus_master(cls, cfg, tx):
        return TinyTick(cfg.table_as("tinybus", TinyBus), tx)

    def __init__(self, axis, cfg, tx, shared):
        super().__init__(axis, cfg, tx, shared)
        self.msg = can.Message(arbitration_id=0x100 + axis.node_id, data=bytearray(4), is_extended_id=False)

    def rx_ids(self):
        return {0x180 + self.axis.node_id}

    def on_frame(self, msg, now):
        (q,) = struct.unpack("<f", bytes(msg.data[:4]))
        self.accept_feedback(q, 0.0, (q,), now)

    def startup_begin(self, now, verify):
        self.state.drive_ready = False

    def startup_step(self, now):
        self.write(0.0, now)
        return self.state.fb_count > 0

    def write(self, tau_motor, now):
        struct.pack_into("<f", self.msg.data, 0, tau_motor * self.axis.settings_as(TinySettings).scale)
        self.tx(self.msg)

    def estop(self, now):
        self.write(0.0, now)

    def disarm(self, now):
        self.write(0.0, now)

    def drive_fault(self, now):
        return None


TEXT = """
[gateway]
period_s = 0.01

[tinybus]
tick_id = 0x7E1

[bus.main]
interface = "virtual"
channel = "CHANNEL"

[[axis]]
name = "wheel_fl"
profile = "tiny"
node_id = 3
gear_ratio = 2.0
torque_limit_nm = 1.0
torque_slew_nm_per_s = 1000.0
tiny.scale = 4.0
"""


@pytest.fixture
def tiny():
    register_profile(TinyProfile)
    yield TinyProfile
    base._CLASSES.pop("tiny", None)


def test_registered_profile_is_configured_from_a_gateway_file(tiny, tmp_path):
    assert "tiny" in profile_names() and profile_class("tiny") is TinyProfile
    p = tmp_path / "gw.toml"
    p.write_text(TEXT.replace("CHANNEL", f"tiny-{id(p)}"))
    cfg = load_gateway_config(p)
    a = cfg.axes[0]
    assert a.profile == "tiny" and a.settings == TinySettings(scale=4.0) and cfg.table_as("tinybus", TinyBus).tick_id == 0x7E1
    assert can_ids(a, cfg) == {0x103, 0x183}


def test_registered_profile_rules_and_unknown_keys_are_located(tiny, tmp_path):
    p = tmp_path / "gw.toml"
    text = TEXT.replace("CHANNEL", "x").replace("tiny.scale = 4.0", "tiny.scale = 400.0\ntiny.scal = 1.0\nodrive.watchdog_timeout_s = 0.1")
    text = text.replace("node_id = 3", "node_id = 16")
    p.write_text(text)
    with pytest.raises(GatewayConfigError) as info:
        load_gateway_config(p)
    errs = [str(e) for e in info.value.problems]
    lines = {k: i for i, t in enumerate(text.splitlines(), 1) for k in ("scale = 400", "scal = 1", "odrive.", "node_id")
             if k in t}
    assert any(f"{p}:{lines['scale = 400']}: axis[0].tiny.scale: tiny.scale must be in (0, 100], got 400.0" in e
               for e in errs), errs
    assert any(f"{p}:{lines['scal = 1']}: axis[0].tiny.scal: unknown key 'scal'" in e for e in errs), errs
    assert any(f"{p}:{lines['odrive.']}: axis[0].odrive: odrive.* settings on a 'tiny' axis" in e for e in errs), errs
    assert any(f"{p}:{lines['node_id']}: axis[0].node_id: tiny node_id must be 1..15, got 16" in e for e in errs), errs


def test_registered_profile_runs_on_the_gateway(tiny, tmp_path):
    channel = f"tiny-run-{id(tmp_path)}"
    p = tmp_path / "gw.toml"
    p.write_text(TEXT.replace("CHANNEL", channel))
    mode, q, frames, applied = drive_one_setpoint(load_gateway_config(p), channel, 0x183, q=0.5, tau_wheel=0.2)
    assert mode == Mode.ACTIVE and q == 0.5
    # wheel 0.2 N.m -> motor 0.1 N.m (gear 2) -> device units x 4 = 0.4, then the bus duty last
    assert [cid for cid, _ in frames] == [0x103, 0x7E1]
    assert frames[0][1] == pytest.approx(0.4, rel=1e-7)
    assert math.isclose(applied, 0.2)
