"""The gateway for N axles: hil/examples/odrive_virtual_3axles.toml (six ODrive
axes, two strain boards) against builtin:naxle/posture with axles = 3.

* Its ports resolve to the three-axle plant's axle1..axle3 torques and encoders,
  and its [[signal]] entries to the plant's seg1/seg2.strain1..5.
* Bus load: the frames of one cycle counted by hand (tests/hil/test_busload.py's
  field count, 135 bits for an 8-byte frame with an 11-bit identifier).
* The emulated rig builds the three-axle plant from the ports (no plant object
  given), and the gateway run reproduces the CAN transport model of
  tests/hil/test_e2e.py (encoders and strain one cycle late, strain on the
  board's 0.1 microstrain grid, torques rounded to float32) to 1e-9 m: the same
  model with the N-axle plant's strain names.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from cfmmr.orchestrator.recorder import read_timeseries
from tests.hil.conftest import clean_can
from tests.hil.test_busload import hand_bits
from tests.hil.test_e2e import POSE, _cosim, _f32

N = 3
H = 0.01
STOP = 2.0            # s: 200 cycles; the reference leaves the start at once
EXAMPLE = "builtin:hil/odrive_virtual_3axles"
STRAIN = re.compile(r"seg\d+\.strain\d+$")


def _example_text(channel: str) -> str:
    from cfmmr.orchestrator.scenario.builtin import resolve
    text = resolve(EXAMPLE).read_text()
    assert 'channel = "cfmmr-hil"' in text
    return text.replace('channel = "cfmmr-hil"', f'channel = "{channel}"')


def _cfg(tmp_path, name: str = "gw"):
    import os
    from cfmmr.hil.config import load_gateway_config
    src = tmp_path / f"{name}.toml"
    src.write_text(_example_text(f"test-naxle-{os.getpid()}-{name}"))
    # the DBC is named relative to the gateway file: copy it beside the copy
    from cfmmr.orchestrator.scenario.builtin import resolve
    (tmp_path / "cfmmr_strain_2seg.dbc").write_bytes(resolve(EXAMPLE).with_name("cfmmr_strain_2seg.dbc").read_bytes())
    return load_gateway_config(src)


@pytest.fixture(scope="module")
def scenario_factory():
    # built here, before the autouse fixture moves HOME (and the FMU cache) for each test
    from cfmmr.orchestrator.scenario import load_scenario
    load_scenario("builtin:naxle/posture", overrides=[f"axles={N}"], stop_time=STOP, build=True)
    return lambda stop=STOP: load_scenario("builtin:naxle/posture", overrides=[f"axles={N}"], stop_time=stop,
                                           build=True)


def test_axle_count_of_ports():
    from cfmmr.hil.emulator.plant import WHEEL_PORTS, axle_count
    assert axle_count(WHEEL_PORTS) == 2
    assert axle_count({"a": ("axle5.tau_left", None), "b": (None, "axle2.theta_right")}) == 5
    assert axle_count({"a": ("axle1.tau_left", "axle1.theta_left")}) == 2      # the plant's smallest


def test_example_binds_the_three_axle_plant(tmp_path, scenario_factory):
    from cfmmr.hil.config import check_ports
    cfg = _cfg(tmp_path)
    assert len(cfg.axes) == 2 * N and [a.node_id for a in cfg.axes] == list(range(1, 2 * N + 1))
    bindings = check_ports(cfg, scenario_factory())
    want = [(f"wheel_{j}{s[0]}", f"axle{j}.tau_{s}", f"axle{j}.theta_{s}") for j in range(1, N + 1)
            for s in ("left", "right")]
    assert [(b.axis, b.torque_input, b.position_output) for b in bindings] == want
    assert [s.port for s in cfg.signals] == [f"seg{k}.strain{i}" for k in (1, 2) for i in range(1, 6)]


def test_six_axis_example_bits_per_cycle_hand_count(tmp_path, capsys):
    """hil/examples/odrive_virtual_3axles.toml at 100 Hz, frame by frame:
    6 x Set_Input_Torque (11-bit id, DLC 8) every cycle          6 x 135      =  810
    6 x Encoder_Estimates (DLC 8), odrive.expect_encoder_ms = 10  6 x 135      =  810
    6 x Heartbeat (DLC 8), odrive.expect_heartbeat_ms = 100       6 x 135 / 10 =   81
    Seg1_Strain_A/B, Seg2_Strain_A/B (DLC 8, cfmmr_strain_2seg.dbc), 10 ms
                                                                  4 x 135      =  540
                                                                                 2241"""
    from cfmmr.hil.busload import check_rates
    from cfmmr.orchestrator.cli import main
    assert hand_bits(8) == 135
    cfg = _cfg(tmp_path)
    rep = check_rates(cfg)
    (bus,) = rep.buses
    assert bus.bits_per_cycle == pytest.approx(2241)
    assert bus.load(H, 500_000) == pytest.approx(2241 * 100 / 500_000)
    assert not rep.problems
    assert main(["hil", "builtin:naxle/posture", "--set", f"axles={N}", "--gateway", EXAMPLE, "--check"]) == 0
    out = capsys.readouterr().out
    assert f"{EXAMPLE}: ok (6 axes, replaces 'plant')" in out
    assert "2241 bits per cycle" in out and "45 % of 500 kbit/s" in out


def transport_model(spec):
    """The three-axle plant FMU seen through the ODrive transport (tests/hil/test_e2e.py's
    model, with seg<k>.strain<i> for strain)."""
    from cfmmr.orchestrator.fmi2_slave import FmuSlave

    class TransportModel(FmuSlave):
        def bind(self, inputs, in_buf, outputs, out_buf):
            own_in, own_out = np.zeros(len(inputs)), np.zeros(len(outputs))
            push, pull = super().bind(inputs, own_in, outputs, own_out)
            delayed = [i for i, n in enumerate(outputs) if "theta" in n or STRAIN.match(n)]
            lines = {i: [] for i in delayed}

            def qpush():
                for i in range(len(inputs)):
                    own_in[i] = _f32(float(in_buf[i]))
                push()

            def dpull():
                pull()
                for i in range(len(outputs)):
                    v = own_out[i]
                    if i in lines:
                        if STRAIN.match(outputs[i]):
                            v = round(v / 1e-7) * 1e-7
                        line = lines[i]
                        line.append(v)
                        v = line.pop(0) if len(line) > 1 else line[0]   # one cycle late
                    out_buf[i] = v
            return qpush, dpull

    return TransportModel("plant", spec.fmu, spec.parameters)


def test_gateway_drives_the_three_axle_plant_like_the_transport_model(tmp_path, scenario_factory):
    from cfmmr.hil.run import run_hil
    scenario = scenario_factory()
    cfg = _cfg(tmp_path)
    with clean_can(tmp_path / "home"):
        res = run_hil(scenario, cfg, out_dir=tmp_path / "run", emulate=True, lockstep=True)
    assert res.status == "ok", res.message
    assert res.metrics["cycles"] == round(STOP / H)
    # the rig's plant has three axles (its truth names axle3), built from the ports alone
    hil = [res.final[f"truth.{p}"] for p in POSE]
    assert "truth.axle3.x" in res.final and "truth.seg2.strain5" in res.final
    model = _cosim(scenario_factory(), transport_model(scenario.instances["plant"]))[STOP]
    assert hil == pytest.approx(model, abs=1e-9)
    # the FMUs drove the robot: R left its start (the scenario's x0, y0)
    start = (scenario.instances["plant"].parameters["x0"], scenario.instances["plant"].parameters["y0"])
    assert math.dist(hil[:2], start) > 0.05, hil
    # strain came over CAN: after the start values (row 0, before any frame) every
    # recorded gateway strain lies on the board's 1e-7 grid, and not all of it is zero
    ts = read_timeseries(tmp_path / "run")
    for k in (1, 2):
        col = np.asarray(ts[f"plant.seg{k}.strain1"])[1:]
        np.testing.assert_allclose(col, np.round(col / 1e-7) * 1e-7, rtol=0, atol=1e-13)
        assert np.any(col != 0.0)
    for j in range(1, N + 1):
        for s in ("l", "r"):
            assert f"plant.wheel_{j}{s}.tau_applied" in ts
