"""Shared fixtures: a clean CAN environment (no can.rc, no CAN_* variables, HOME in
a temporary folder, docs/hil-can.md 11 'test hygiene') and gateway configurations on a
unique ``virtual`` channel per test."""
from __future__ import annotations

import contextlib
import itertools
import os
from pathlib import Path
from typing import Iterator

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "hil" / "examples"
_counter = itertools.count()


@contextlib.contextmanager
def clean_can(home: Path) -> Iterator[None]:
    """No can.rc, no CAN_* variables, HOME = ``home``; restored on exit. Also for
    module-scoped fixtures, which are set up before the autouse one below."""
    import can
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HOME", str(home))
        for key in list(os.environ):
            if key.startswith("CAN_"):
                mp.delenv(key)
        saved = dict(can.rc)
        can.rc.clear()
        try:
            yield
        finally:
            can.rc.clear()
            can.rc.update(saved)


@pytest.fixture(autouse=True)
def clean_can_env(tmp_path):
    with clean_can(tmp_path / "home"):
        yield


DBC_WHEELS = {"wheel_fl": "FL", "wheel_fr": "FR", "wheel_rl": "RL", "wheel_rr": "RR"}


def _dbc_axes(text: str) -> str:
    """The ODrive example with its axes turned into generic DBC devices of
    hil/dbc/generic_axis.dbc (float32 torque in N.m, float32 position in turns,
    4-bit alive counters); the strain board is the same in every profile."""
    text = text.replace('profile = "odrive_cansimple"', 'profile = "dbc"')
    text = "\n".join(line for line in text.splitlines() if not line.startswith("odrive."))
    text = text.replace("heartbeat_timeout_s = 0.3", 'heartbeat_timeout_s = 0.3\ndbc.file = "builtin:generic_axis"\n'
                        'dbc.torque_signal = "Torque"\ndbc.position_signal = "Position"\n'
                        'dbc.velocity_signal = "Velocity"\ndbc.position_unit = "rev"\ndbc.counter_signal = "Counter"\n'
                        "dbc.drive_watchdog_s = 0.1")
    for name, w in DBC_WHEELS.items():
        text = text.replace(f'name = "{name}"\n', f'name = "{name}"\ndbc.torque_message = "Wheel{w}_Command"\n'
                                                  f'dbc.feedback_message = "Wheel{w}_Feedback"\n')
    return text


def config_text(profile: str = "odrive", replace: dict[str, str] | None = None, channel: str | None = None) -> str:
    """An example gateway configuration on a unique channel; profile "dbc" is the
    ODrive example rewired to the generic DBC profile (no example file of its own)."""
    name = {"odrive": "odrive_virtual.toml", "cia402": "cia402_virtual.toml", "dbc": "odrive_virtual.toml"}[profile]
    text = (EXAMPLES / name).read_text()
    if profile == "dbc":
        text = _dbc_axes(text)
    channel = channel or f"test-{os.getpid()}-{next(_counter)}"
    text = text.replace('channel = "cfmmr-hil"', f'channel = "{channel}"')
    for old, new in (replace or {}).items():
        if old not in text:
            raise AssertionError(f"{old!r} not in {name}")
        text = text.replace(old, new, 1)
    return text


@pytest.fixture
def make_cfg(tmp_path):
    from cfmmr.hil.config import load_gateway_config

    def make(profile: str = "odrive", replace: dict[str, str] | None = None, **kw):
        path = tmp_path / f"gw-{next(_counter)}.toml"
        path.write_text(config_text(profile, replace, **kw))
        return load_gateway_config(path)
    return make


@pytest.fixture
def harness(make_cfg):
    """harness(profile, replace=..., **Harness kwargs) -> a started lockstep Harness (closed after)."""
    from cfmmr.hil.emulator.harness import Harness
    from cfmmr.hil.emulator.plant import WheelPlant

    made = []

    def make(profile: str = "odrive", replace: dict[str, str] | None = None, start: bool = True, **kw):
        cfg = make_cfg(profile, replace)
        h = Harness(cfg, kw.pop("plant", None) or WheelPlant(), faulty=kw.pop("faulty", True), **kw)
        made.append(h)
        if start:
            h.start()
        return h
    yield make
    for h in made:
        h.close()


def drive_one_setpoint(cfg, channel: str, feedback_id: int, q: float = 0.5, tau_wheel: float = 0.2):
    """The gateway on ``cfg`` (one axis, bus "main") against a scripted device on the
    ``virtual`` channel that answers every cycle with position ``q`` (float32, at
    ``feedback_id``): start-up under a manual clock, then one cycle writing ``tau_wheel``.
    Returns (mode after start-up, the axis' q then, [(id, float32 of bytes 0-3 or None)] of
    that cycle's frames, the applied wheel torque). Also run by
    tests/hil/test_profile_entry_points.py in a fresh interpreter."""
    import struct

    import can

    from cfmmr.hil.gateway import Gateway, run_startup
    from cfmmr.hil.rt import ManualClock

    device = can.Bus(interface="virtual", channel=channel)
    gw_bus = can.Bus(interface="virtual", channel=channel)
    clock = ManualClock()
    try:
        with Gateway(cfg, clock=clock, buses={"main": gw_bus}) as gw:
            gw.configure()
            gw.activate()

            def advance():
                clock.advance(cfg.period_s)
                device.send(can.Message(arbitration_id=feedback_id, data=struct.pack("<f", q),
                                        is_extended_id=False))
            run_startup(gw, advance)
            mode, q_started = gw.mode, gw.profiles[0].state.q
            while device.recv(0.0) is not None:
                pass
            advance()
            gw.poll()
            gw.tau_cmd[0] = tau_wheel
            gw.write()
            frames = []
            while (m := device.recv(0.0)) is not None:
                value = struct.unpack("<f", bytes(m.data[:4]))[0] if len(m.data) >= 4 else None
                frames.append((m.arbitration_id, value))
            return mode, q_started, frames, gw.tau_applied[0]
    finally:
        device.shutdown()
        gw_bus.shutdown()


#: a wall-clock run's monitors (loop lag, overruns, staleness, heartbeat, the drives'
#: watchdog), widened to WALL_WD: far above a loaded machine's scheduling delays
WALL_WD = 0.4


def wall_clock_replacements(wd: float = WALL_WD, h: float = 0.01) -> dict[str, str]:
    """config_text replacements that widen the example's monitors to ``wd``."""
    return {"odrive.watchdog_timeout_s = 0.1": f"odrive.watchdog_timeout_s = {wd}",
            "feedback_timeout_s = 0.03": f"feedback_timeout_s = {wd / 2}",
            "heartbeat_timeout_s = 0.3": f"heartbeat_timeout_s = {wd}",
            "lag_fault_s = 0.02": f"lag_fault_s = {wd / 2}",
            "max_consecutive_overruns = 3": f"max_consecutive_overruns = {round(wd / 2 / h)}"}


def run_wall_clock(cfg, torques, cycles: int):
    """Start an emulated rig on the monotonic clock (2 ms ticks: half the CPU of 1 ms),
    arm, and run ``cycles`` cycles of hil.loop.CycleRunner at constant ``torques``;
    returns (gateway, runner) after the rig has stopped."""
    from cfmmr.hil.emulator.harness import Harness
    from cfmmr.hil.emulator.plant import WheelPlant
    from cfmmr.hil.loop import CycleRunner

    h = Harness(cfg, WheelPlant(), lockstep=False, tick_s=0.002)
    h.rig.start()
    try:
        h.start()
        gw = h.gateway
        runner = CycleRunner(gw, lambda: (gw.tau_cmd.__setitem__(slice(None), torques), False)[1])
        runner.start()
        for _ in range(cycles):
            runner.cycle()
        return gw, runner
    finally:
        h.close()
