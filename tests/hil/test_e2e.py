"""End to end without hardware: the K, D and S FMUs regulate the posture through
the gateway, CAN frames (python-can ``virtual``) and emulated drives of each
profile (ODrive, CiA 402, generic DBC), with the project's PyBullet plant behind
them (lockstep, so every run is deterministic).

Three checks, all on the true pose of R:

1. Transport model (every profile, t = 10 s). The plant FMU wrapped in a model of
   the CAN transport, written from the protocol facts alone (docs/hil-can.md 3, 4, 8.3,
   9.2): encoder angles one tick late for ODrive (cyclic Encoder_Estimates drained
   at the next cycle) and for DBC (the device's cyclic feedback frame, same timing),
   two for CiA 402 (TPDOs sample at the SYNC sent at the end of the cycle, before
   the plant moves); strain one tick late and quantized to 0.1 microstrain
   (hil/dbc/cfmmr_strain.dbc); torque rounded to float32 (ODrive Set_Input_Torque,
   the DBC Torque signal, SIG_VALTYPE float in hil/dbc/generic_axis.dbc) or to per
   mille of the 1000 mN.m rated torque (CiA 402 0x6071). The gateway must reproduce
   it to 1e-9 m: every other conversion (direction, gear ratio, turns, counts,
   float32 turns on the plant's 4096-count grid) is exact.

2. Pure co-simulation, mid-manoeuvre (every profile, t = 10 s), and 3. the full
   regulation through ODrive (t = LONG_STOP): R within TOL_P per cycle of
   feedback delay and its heading within TOL_PHI per cycle of the pure
   co-simulation's, and at LONG_STOP a final posture error E < E_MAX.

Why TOL_P = 5 v_max h and TOL_PHI = 5 w_max h (h = 10 ms; v_max = 0.21 m/s and
w_max = 0.43 rad/s are the reference's peaks, docs/algorithms.md 3.7):

* K runs open loop (velocity_feedback = false, "ideal kinematics", docs/algorithms.md
  3.6): its reference q_r(t) is bit-identical in both runs. Only D and S see the
  transport, and the robot is tied to the same q_r in both.
* One cycle of feedback delay makes D act on the pose of h earlier: to first order
  the gateway run trails the pure one by h, i.e. by at most v_max h = 2.1 mm and
  w_max h = 4.3 mrad (0.25 deg). n cycles: n times that.
* Quantization adds nothing comparable directly: the encoder grid (4096 counts per
  turn) is the plant's own, the same in both runs; torque float32 is 2^-24
  relative (6e-8 N.m at tau_max); strain at most 0.05 microstrain, 1/60 of the
  gauges' own noise (3 microstrain).
* But the closed loop does not keep a difference at the size of its cause: it
  amplifies any difference up to the millimetre scale, where D's contraction
  towards the common q_r bounds it, and the robot comes to rest inside D's residual
  set (E_d of about 3.5 cm on carpet, docs/results.md) wherever that approach
  leaves it. When this was first measured (xi_clip_gain 0.9), at 35 s, the float32 torque rounding alone
  moved R by 1.6 mm and 0.05 deg, the one-tick delay alone by 1.9 mm, both by
  2.1 mm and 0.03 deg (10 s: 1.1 mm / 0.08 deg, 1.9 mm / 0.06 deg, 1.9 mm /
  0.06 deg): the size of v_max h, not of the rounding.
* So the difference is of the order of v_max h and w_max h; the factor 5 is the
  margin for that reshuffling (measured with xi_clip_gain 0.5: ODrive and DBC
  2.3 mm and 0.16 deg at 10 s, ODrive 3.3 mm and 0.10 deg at 30 s; CiA 402, two
  cycles, 3.1 mm and 0.25 deg at 10 s).

E_MAX = 7.05 cm from eq. (4) of docs/algorithms.md 8, E <= E_k + E_d + E_s: E_k(30 s) =
1.55 cm is the open-loop reference's own distance to the goal (docs/algorithms.md 3.7),
E_d = 3.5 cm and E_s = 2.0 cm the co-simulation campaign's Test 1 means
(docs/results.md). Measured: E = 3.74 cm through ODrive, 4.07 cm in the pure
co-simulation at 30 s; a run that does not regulate (CiA 402 with xi_clip_gain
0.9, below) is metres off.

CiA 402 has two cycles of feedback delay. With the 5.7 clip's per-step gain at
docs/algorithms.md's 0.9 the dynamic controllers' torques chattered between +-tau_max
from about 2 s on and R ran away at 11-13 s (the transport model with the delay
alone did the same): a velocity loop e_{k+1} = e_k - g e_{k-2} is stable only for
g < 0.618. The parameter set's xi_clip_gain = 0.5 keeps it stable, so check 2
holds for every profile.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

STOP = 10.0          # transport-model and mid-manoeuvre checks [s]
# Full regulation through ODrive [s]: the gateway run + the pure run cost about 0.85 s of
# wall time per simulated second on the 2-core VM, so 30 s (~25 s) rather than the
# scenario's 60 s (~50 s); by 30 s the reference is 1.55 cm from the goal (docs/algorithms.md 3.7).
LONG_STOP = 30.0
H = 0.01             # the scenario's step = the gateway period [s]
V_MAX, W_MAX = 0.21, 0.43        # peaks of the reference, docs/algorithms.md 3.7 [m/s, rad/s]
TOL_P = 5 * V_MAX * H            # per cycle of feedback delay [m]
TOL_PHI = 5 * W_MAX * H          # per cycle of feedback delay [rad]
E_MAX = 0.0155 + 0.035 + 0.020   # final posture error bound, eq. (4) [m]
POSE = ("x_R", "y_R", "phi_R")
START = (-1.342, -1.342)

@pytest.fixture(scope="module")
def scenario_factory():
    # No skip: the FMUs are the project's own (built on first use); a failure here is a failure.
    from cfmmr.orchestrator.scenario import load_scenario
    load_scenario("builtin:default", stop_time=STOP, build=True)
    return lambda stop=STOP: load_scenario("builtin:default", stop_time=stop, build=True)


def _f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def _permille(v: float) -> float:
    return max(-1000, min(1000, round(v * 1000))) / 1000


# profile -> (cycles of encoder delay, torque quantization): the facts of check 1.
TRANSPORT = {"odrive": (1, _f32), "cia402": (2, _permille), "dbc": (1, _f32)}


def transport_model_slave(spec, theta_delay: int, torque_q):
    from cfmmr.orchestrator.fmi2_slave import FmuSlave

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


def _cosim(scenario, plant=None, at: tuple[float, ...] = ()) -> dict[float, list[float]]:
    """Pose of R at each time in ``at`` and at the stop time (one run)."""
    from cfmmr.orchestrator.master import Master
    m = Master(scenario, slaves={"plant": plant} if plant else None, record=[f"plant.{p}" for p in POSE])
    m.initialize()
    poses = {}
    for t in sorted(at):
        m.run(until_tick=round(t / scenario.step_size))
        poses[t] = m.values([f"plant.{p}" for p in POSE])
    m.run()
    poses[float(scenario.stop_time)] = m.values([f"plant.{p}" for p in POSE])
    m.terminate()
    return poses


@pytest.fixture(scope="module")
def pure_cosim(scenario_factory) -> dict[float, list[float]]:
    """Pose of R in the pure co-simulation at STOP and LONG_STOP (one run)."""
    return _cosim(scenario_factory(LONG_STOP), at=(STOP,))


@dataclass
class GatewayRun:
    profile: str
    stop: float
    cycles: int
    status: str
    message: str | None
    at_stop: list[float]     # true pose of R at t = STOP
    final: list[float]       # true pose of R at t = stop
    out_dir: Path


@pytest.fixture(scope="module")
def gateway_run(request, scenario_factory, tmp_path_factory) -> GatewayRun:
    """One lockstep gateway run per profile (ODrive to LONG_STOP, the others to STOP),
    shared by the checks; the true pose at STOP is read from the plant after cycle
    STOP/h, exactly where a run stopping at STOP ends."""
    from cfmmr.hil.config import load_gateway_config
    from cfmmr.hil.run import _plant_parameters, run_hil
    from cfmmr.plant import CfmmrPlant
    from tests.hil.conftest import clean_can, config_text

    profile = request.param
    stop = LONG_STOP if profile == "odrive" else STOP
    tmp = tmp_path_factory.mktemp(f"e2e-{profile}")
    scenario = scenario_factory(stop)
    core = CfmmrPlant(**_plant_parameters(scenario, "plant"))
    at_stop: list[float] = []

    def on_cycle(_gw, k: int) -> None:
        if k + 1 == round(STOP / H):
            out = core.outputs()
            at_stop.extend(float(out[p]) for p in POSE)

    with clean_can(tmp / "home"):
        path = tmp / "gw.toml"
        path.write_text(config_text(profile))
        cfg = load_gateway_config(path)
        assert cfg.period_s == H
        try:
            res = run_hil(scenario, cfg, out_dir=tmp / "run", emulate=True, lockstep=True, plant_core=core,
                          on_cycle=on_cycle)
        finally:
            core.close()
    final = [res.final.get(f"truth.{p}", math.nan) for p in POSE]
    return GatewayRun(profile, stop, res.metrics.get("cycles", 0), res.status, res.message, at_stop, final,
                      Path(res.out_dir))


def _ok(run: GatewayRun) -> None:
    assert run.status == "ok", f"gateway run ({run.profile}, {run.stop} s): {run.message}"
    assert run.cycles == round(run.stop / H), f"gateway run ({run.profile}): {run.cycles} cycles for {run.stop} s"
    assert len(run.at_stop) == 3, f"gateway run ({run.profile}): no pose recorded at t = {STOP} s"


def _heading_diff(a: float, b: float) -> float:
    return abs(math.remainder(a - b, 2 * math.pi))


PROFILES = ["odrive", "cia402", "dbc"]


@pytest.mark.parametrize("gateway_run", PROFILES, indirect=True)
def test_gateway_reproduces_the_transport_model(scenario_factory, gateway_run):
    run = gateway_run
    _ok(run)
    sc = scenario_factory(STOP)
    model = _cosim(sc, transport_model_slave(sc.instances["plant"], *TRANSPORT[run.profile]))[STOP]
    assert run.at_stop == pytest.approx(model, abs=1e-9), f"{run.profile}: R at t = {STOP} s"
    # The FMUs did drive the robot: it left the start (-1.342, -1.342) towards the origin.
    p = run.at_stop[:2]
    assert math.dist(p, START) > 0.8 and math.dist(p, (0, 0)) < math.dist(START, (0, 0)) - 0.5, \
        f"{run.profile}: R = {p} at t = {STOP} s"
    # The run folder has the recorded FMU signals and the gateway diagnostics.
    from cfmmr.orchestrator.recorder import read_metadata

    header = list(read_metadata(run.out_dir)["columns"])
    assert "D1.tau_left" in header and "plant.wheel_fl.tau_applied" in header and "plant.x_R" in header
    assert (run.out_dir / "run.json").exists()


@pytest.mark.parametrize("gateway_run", ["odrive", "cia402", "dbc"],
                         indirect=True)
def test_fmus_regulate_through_the_gateway(pure_cosim, gateway_run):
    """Mid-manoeuvre (t = STOP) the gateway run trails the pure co-simulation by the
    feedback delay only: within n TOL_P and n TOL_PHI for n cycles of delay."""
    run = gateway_run
    _ok(run)
    n = TRANSPORT[run.profile][0]
    pure = pure_cosim[STOP]
    dp = math.dist(run.at_stop[:2], pure[:2])
    dphi = _heading_diff(run.at_stop[2], pure[2])
    assert dp < n * TOL_P, f"{run.profile}: R {dp * 100:.2f} cm from the pure co-simulation at t = {STOP} s"
    assert dphi < n * TOL_PHI, \
        f"{run.profile}: phi_R {math.degrees(dphi):.2f} deg from the pure co-simulation at t = {STOP} s"


@pytest.mark.parametrize("gateway_run", ["odrive"], indirect=True)
def test_full_regulation_through_odrive(pure_cosim, gateway_run):
    """The whole posture regulation through ODrive: R ends at the goal (E < E_MAX)
    and within TOL_P / TOL_PHI of the pure co-simulation's final pose."""
    run = gateway_run
    _ok(run)
    assert run.stop == LONG_STOP
    x, y, phi = run.final
    e = math.hypot(x, y)                # q_d = 0 (docs/algorithms.md 3.7)
    assert e < E_MAX, f"odrive: E = {e * 100:.2f} cm at t = {LONG_STOP} s"
    pure = pure_cosim[LONG_STOP]
    dp = math.dist((x, y), pure[:2])
    dphi = _heading_diff(phi, pure[2])
    assert dp < TOL_P, f"odrive: R {dp * 100:.2f} cm from the pure co-simulation at t = {LONG_STOP} s"
    assert dphi < TOL_PHI, \
        f"odrive: phi_R {math.degrees(dphi):.2f} deg from the pure co-simulation at t = {LONG_STOP} s"
