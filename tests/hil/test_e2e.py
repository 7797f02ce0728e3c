"""End to end without hardware: the K, D and S FMUs regulate the posture through
the gateway, CAN frames (python-can ``virtual``) and emulated drives of each
profile, with the project's PyBullet plant behind them (lockstep, 10 s).

Two comparisons of the final posture of R:

1. Against a co-simulation whose plant FMU is wrapped in a model of the CAN
   transport, written from the protocol facts alone (hil-can.md 3, 4, 9.2):
   encoder angles one tick late for ODrive (cyclic Encoder_Estimates drained at the
   next cycle) and two for CiA 402 (TPDOs sample at the SYNC sent at the end of the
   cycle, before the plant moves); strain one tick late and quantized to 0.1
   microstrain (hil/dbc/cfmmr_strain.dbc); torque rounded to float32 (ODrive
   Set_Input_Torque) or to per mille of the 1000 mN.m rated torque (CiA 402 0x6071).
   The gateway must reproduce it to 1e-9 m: every other conversion (direction,
   gear ratio, turns, counts, float32 turns on a 4096-count grid) is exact.
2. Against the pure co-simulation: R within 0.5 m and its heading within 0.6 rad
   at t = 10 s. This tolerance is loose on purpose: the closed loop of the current
   controllers is very sensitive mid-manoeuvre (when this test was written, the
   float32 rounding of the torques alone moved R by about 5 cm at 10 s, the
   one-tick delay by about 11 cm, and the heading swings by tenths of a radian
   within a second), so comparison 1 is the one that pins the gateway down.
"""
from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest

STOP = 10.0
POSE = ("x_R", "y_R", "phi_R")

pytest.importorskip("orchestrator.master")
pytest.importorskip("fmus.build")


@pytest.fixture(scope="module")
def scenario_factory():
    from orchestrator.config import load_scenario
    try:
        load_scenario("builtin:default", stop_time=STOP)
    except Exception as exc:  # noqa: BLE001 - no compiler / FMU build failure on this machine
        pytest.skip(f"FMUs not available: {exc}")
    return lambda: load_scenario("builtin:default", stop_time=STOP)


def _f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def _permille(v: float) -> float:
    return max(-1000, min(1000, round(v * 1000))) / 1000


def transport_model_slave(spec, theta_delay: int, torque_q):
    from orchestrator.slave import FmuSlave

    class TransportModel(FmuSlave):
        """The plant FMU seen through the CAN transport (see the module docstring)."""

        def bind(self, inputs, in_buf, outputs, out_buf):
            own_in, own_out = np.zeros(len(inputs)), np.zeros(len(outputs))
            push, pull = super().bind(inputs, own_in, outputs, own_out)
            delay = {i: (theta_delay if "theta" in n else 1) for i, n in enumerate(outputs)
                     if "theta" in n or n.startswith("strain")}
            lines = {i: [] for i in delay}

            def qpush():
                for i in range(len(inputs)):
                    own_in[i] = torque_q(float(in_buf[i]))
                push()

            def dpull():
                pull()
                for i in range(len(outputs)):
                    v = own_out[i]
                    if i in delay:
                        if outputs[i].startswith("strain"):
                            v = round(v / 1e-7) * 1e-7
                        line = lines[i]
                        line.append(v)
                        # Initialization pulls repeat the initial values: the line fills with them.
                        v = line.pop(0) if len(line) > delay[i] else line[0]
                    out_buf[i] = v
            return qpush, dpull

    return TransportModel("plant", spec.fmu, spec.parameters)


def _final_pose(master):
    return master.values([f"plant.{p}" for p in POSE])


def _cosim(scenario, plant=None):
    from orchestrator.master import Master
    m = Master(scenario, slaves={"plant": plant} if plant else None, record=[f"plant.{p}" for p in POSE])
    m.initialize()
    m.run()
    pose = _final_pose(m)
    m.terminate()
    return pose


@pytest.fixture(scope="module")
def pure_cosim(scenario_factory):
    return _cosim(scenario_factory())


@pytest.mark.parametrize("profile, theta_delay, torque_q", [("odrive", 1, _f32), ("cia402", 2, _permille)])
def test_fmus_regulate_through_the_gateway(scenario_factory, pure_cosim, tmp_path, profile, theta_delay, torque_q):
    from hil.config import load_gateway_config
    from hil.run import run_hil
    from tests.hil.conftest import config_text

    path = tmp_path / "gw.toml"
    path.write_text(config_text(profile))
    cfg = load_gateway_config(path)
    res = run_hil(scenario_factory(), cfg, out_dir=tmp_path / "run", emulate=True, lockstep=True)
    assert res.status == "ok", res.message
    assert res.metrics["cycles"] == round(STOP / cfg.period_s)
    hil = [res.final[f"truth.{p}"] for p in POSE]
    sc = scenario_factory()
    model = _cosim(sc, transport_model_slave(sc.instances["plant"], theta_delay, torque_q))
    assert hil == pytest.approx(model, abs=1e-9)
    # The FMUs did drive the robot: it left the start (-1.342, -1.342) towards the origin.
    start = (-1.342, -1.342)
    assert math.dist(hil[:2], start) > 0.8 and math.dist(hil[:2], (0, 0)) < math.dist(start, (0, 0)) - 0.5
    assert math.dist(hil[:2], pure_cosim[:2]) < 0.5
    assert abs(math.remainder(hil[2] - pure_cosim[2], 2 * math.pi)) < 0.6
    # The run folder has the recorded FMU signals and the gateway diagnostics.
    import csv
    header = next(csv.reader(open(res.out_dir / "timeseries.csv")))
    assert "D1.tau_left" in header and "plant.wheel_fl.tau_applied" in header and "plant.x_R" in header
    assert (Path(res.out_dir) / "run.json").exists()
