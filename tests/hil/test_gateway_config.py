"""Bad configurations are refused with located messages, and nothing is armed."""
from types import SimpleNamespace

import can
import pytest

from cfmmr.hil.config import GatewayConfigError, can_ids, check_ports, load_gateway_config
from tests.hil.conftest import config_text


def load_text(tmp_path, text):
    p = tmp_path / "gw.toml"
    p.write_text(text)
    return load_gateway_config(p), p


def errors_of(tmp_path, text):
    p = tmp_path / "gw.toml"
    p.write_text(text)
    with pytest.raises(GatewayConfigError) as info:
        load_gateway_config(p)
    return [str(e) for e in info.value.problems if e.severity == "error"], p


def line_of(path, needle, nth=1):
    n = 0
    for i, line in enumerate(path.read_text().splitlines(), start=1):
        if needle in line:
            n += 1
            if n == nth:
                return i
    raise AssertionError(needle)


@pytest.mark.parametrize("profile", ["odrive", "cia402"])
def test_examples_load(tmp_path, profile):
    cfg, _ = load_text(tmp_path, config_text(profile))
    assert [a.name for a in cfg.axes] == ["wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"]
    assert cfg.axes[1].direction == -1 and cfg.axes[0].torque_port == "D1.tau_left"
    if profile == "odrive":
        assert cfg.axes[0].settings.watchdog_timeout_s == 0.1
    else:
        assert cfg.axes[0].settings.rated_torque_mnm == 1000 and cfg.axes[2].node_id == 0x23



def test_profile_settings_are_declared_fields_read_typed(tmp_path):
    # No __getattr__: what a configuration holds is its declared fields (readers and type
    # checkers see them); a profile's section and table are read typed, and a read of the
    # wrong kind names the axis and its profile, or the tables there are.
    import dataclasses

    from cfmmr.hil.config import AxisConfig, GatewayConfig
    from cfmmr.hil.profiles.cia402 import CanopenConfig, Cia402Config
    from cfmmr.hil.profiles.odrive import OdriveConfig

    assert "__getattr__" not in vars(AxisConfig) and "__getattr__" not in vars(GatewayConfig)
    cfg, _ = load_text(tmp_path, config_text("cia402"))
    axis = cfg.axes[0]
    assert {"section", "settings"} <= {f.name for f in dataclasses.fields(axis)}
    assert axis.settings_as(Cia402Config).rated_torque_mnm == 1000
    assert cfg.table_as("canopen", CanopenConfig) is cfg.tables["canopen"]
    with pytest.raises(AttributeError):
        axis.cia402   # noqa: B018 (the section is no attribute of its own any more)
    with pytest.raises(TypeError, match="axis 'wheel_fl' \\(cia402\\) has no OdriveConfig settings"):
        axis.settings_as(OdriveConfig)
    with pytest.raises(KeyError, match="no \\[odrive\\] table of OdriveConfig \\(tables: canopen\\)"):
        cfg.table_as("odrive", OdriveConfig)

def test_unknown_profile_is_located_with_hint(tmp_path):
    text = config_text("odrive", {'name = "wheel_fr"\n': 'name = "wheel_fr"\nprofile = "odrive_cansimpel"\n'})
    errs, p = errors_of(tmp_path, text)
    line = line_of(p, "odrive_cansimpel")
    assert any(f"{p}:{line}: axis[1].profile: unknown profile 'odrive_cansimpel'" in e and "did you mean 'odrive_cansimple'" in e
               for e in errs), errs


def test_firmware_05_is_refused_with_a_reason(tmp_path):
    errs, _ = errors_of(tmp_path, config_text("odrive", {'profile = "odrive_cansimple"': 'profile = "odrive_cansimple@0.5"'}))
    assert any("0.5" in e and "not implemented" in e for e in errs)


def test_duplicate_node_id(tmp_path):
    errs, p = errors_of(tmp_path, config_text("odrive", {"node_id = 3": "node_id = 1"}))
    assert any(f":{line_of(p, 'node_id = 1', 2)}: axis[2].node_id: duplicate node id 1 on bus 'main'" in e
               and "wheel_fl" in e for e in errs), errs


def test_can_id_overlap_between_profiles(tmp_path):
    # ODrive node 12 uses 0x180..0x19F; CiA 402 node 5 has TPDO1 at 0x185 (docs/hil-can.md 3.4).
    text = config_text("odrive") + """
[canopen]
master_node_id = 0x7F

[[axis]]
name = "aux"
profile = "cia402"
node_id = 5
"""
    text = text.replace("node_id = 4", "node_id = 12")
    errs, _ = errors_of(tmp_path, text)
    assert any("CAN id 0x185 of aux overlaps wheel_rr" in e for e in errs), errs


def test_id_sets_follow_the_protocols():
    a = SimpleNamespace(profile="odrive_cansimple", node_id=2)
    assert can_ids(a) == set(range(0x40, 0x60))
    c = SimpleNamespace(profile="cia402", node_id=0x21)
    assert can_ids(c) == {0xA1, 0x1A1, 0x2A1, 0x221, 0x321, 0x5A1, 0x621, 0x721}


def test_missing_watchdog(tmp_path):
    errs, p = errors_of(tmp_path, config_text("odrive", {"odrive.watchdog_timeout_s = 0.1\n": ""}))
    assert any("missing odrive.watchdog_timeout_s" in e and "last line of defence" in e for e in errs), errs
    errs, _ = errors_of(tmp_path, config_text("cia402", {"cia402.rpdo_event_timer_ms = 50": "",
                                                          "cia402.consumer_heartbeat_ms = 300": ""}))
    assert any("missing drive watchdog: set cia402.consumer_heartbeat_ms" in e for e in errs), errs


def test_missing_cia402_watchdogs_and_zero_abort_option(tmp_path):
    cfg_text = config_text("cia402", {"cia402.abort_connection_option = 3": "cia402.abort_connection_option = 0"})
    errs, _ = errors_of(tmp_path, cfg_text)
    assert any("0x6007 = 0" in e for e in errs)


def test_watchdog_shorter_than_three_periods(tmp_path):
    errs, _ = errors_of(tmp_path, config_text("odrive", {"odrive.watchdog_timeout_s = 0.1": "odrive.watchdog_timeout_s = 0.02"}))
    assert any("watchdog 0.02 s must be >= 3 loop periods" in e for e in errs)


def test_bus_needs_explicit_interface_and_channel(tmp_path):
    errs, _ = errors_of(tmp_path, config_text("odrive", {'interface = "virtual"\n': ""}))
    assert any("missing 'interface'" in e and "can.rc" in e for e in errs)


def test_unknown_keys_and_all_errors_at_once(tmp_path):
    text = config_text("odrive", {"spin_us = 200": "spin_uss = 200", "node_id = 2": "node_id = 1"})
    errs, _ = errors_of(tmp_path, text)
    assert any("unknown key 'spin_uss'" in e and "spin_us" in e for e in errs)
    assert any("duplicate node id" in e for e in errs)


def _scenario():
    inst = {n: SimpleNamespace(fmu="/nonexistent.fmu", parameters={}) for n in ("K", "D1", "D2", "S1", "S2", "plant")}
    conns = []
    for ax, d, s in (("axle1", "D1", "S1"), ("axle2", "D2", "S2")):
        for side in ("left", "right"):
            conns.append(SimpleNamespace(src=d, src_var=f"tau_{side}", dst="plant", dst_var=f"{ax}.tau_{side}"))
            conns.append(SimpleNamespace(src="plant", src_var=f"{ax}.theta_{side}", dst=s, dst_var=f"theta_{side}"))
    return SimpleNamespace(name="t", instances=inst, connections=conns)


def _md(*variables):
    return SimpleNamespace(modelVariables=[SimpleNamespace(name=n, causality=c) for n, c in variables])


def test_ports_resolve_through_the_scenario(make_cfg):
    b = check_ports(make_cfg("odrive"), _scenario())
    assert [(x.axis, x.torque_input, x.position_output) for x in b] == [
        ("wheel_fl", "axle1.tau_left", "axle1.theta_left"), ("wheel_fr", "axle1.tau_right", "axle1.theta_right"),
        ("wheel_rl", "axle2.tau_left", "axle2.theta_left"), ("wheel_rr", "axle2.tau_right", "axle2.theta_right")]


def test_port_that_does_not_exist(make_cfg, tmp_path):
    cfg = make_cfg("odrive", {'torque_port = "D2.tau_right"': 'torque_port = "D2.tau_rigth"',
                              'position_port = "S1.theta_left"': 'position_port = "S7.theta_left"'})
    mds = {"D2": _md(("tau_left", "output"), ("tau_right", "output")), "S1": _md(("theta_left", "input"))}
    with pytest.raises(GatewayConfigError) as info:
        check_ports(cfg, _scenario(), mds)
    text = str(info.value)
    assert "axis[3].torque_port: port 'D2.tau_rigth': D2 has no variable 'tau_rigth'" in text
    assert "did you mean 'tau_right'" in text
    assert "axis[0].position_port: port 'S7.theta_left': no instance 'S7'" in text


def test_port_with_wrong_causality(make_cfg):
    cfg = make_cfg("odrive", {'torque_port = "D1.tau_left"': 'torque_port = "S1.theta_left"'})
    with pytest.raises(GatewayConfigError, match="is an input, expected an output"):
        check_ports(cfg, _scenario(), {"S1": _md(("theta_left", "input"))})


def test_bad_config_arms_nothing(tmp_path):
    """A refused configuration never reaches a bus: a sniffer on the channel sees no frame."""
    sniffer = can.Bus(interface="virtual", channel="nothing-armed")
    try:
        errs, _ = errors_of(tmp_path, config_text("odrive", {"node_id = 3": "node_id = 1"}, channel="nothing-armed"))
        assert errs
        assert sniffer.recv(0.05) is None
    finally:
        sniffer.shutdown()


def test_open_bus_ignores_can_rc_and_environment(tmp_path, monkeypatch):
    from cfmmr.hil.transport import open_bus
    home = tmp_path / "home"
    home.mkdir(parents=True, exist_ok=True)
    (home / ".canrc").write_text("[default]\ninterface = socketcan\nchannel = can0\nreceive_own_messages = True\n")
    monkeypatch.setenv("CAN_CONFIG", '{"receive_own_messages": true}')
    can.rc["receive_own_messages"] = True
    bus = open_bus({"interface": "virtual", "channel": "rc-test"})
    try:
        assert bus.receive_own_messages is False
        bus.send(can.Message(arbitration_id=1, data=b"\x01"))
        assert bus.recv(0.01) is None
    finally:
        bus.shutdown()


def test_unknown_interface_is_located(tmp_path):
    errs, p = errors_of(tmp_path, config_text("odrive", {'interface = "virtual"': 'interface = "socketcna"'}))
    assert any(f"{p}:{line_of(p, 'socketcna')}: bus.main.interface: unknown CAN interface 'socketcna'" in e
               and "did you mean 'socketcan'" in e for e in errs), errs
