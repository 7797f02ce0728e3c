"""The drive train (plant/motor.py): the geared DC motor's torque-speed line and current
limit, against the datasheet numbers (Pololu 37D 50:1: 200 rpm, 21 kg.cm at 12 V,
scaled to 7.2 V) and, on the plant, the closed-form spin-up of a free wheel."""
import math

import pytest

from external import missing
from plant_helpers import DT, P, torques
from cfmmr.plant import CfmmrPlant, PlantModel
from cfmmr.plant._pybullet import pb
from cfmmr.plant.motor import POLOLU_37D_50_7V2 as M

NO_LOAD = 200.0 * 2 * math.pi / 60 * 7.2 / 12      # 12.566 rad/s
STALL = 21.0 * 0.0980665 * 7.2 / 12                # 1.2356 N.m


def test_the_line_through_the_datasheets_no_load_speed_and_stall_torque():
    assert M.no_load_speed == pytest.approx(NO_LOAD, rel=1e-12)
    assert M.stall_torque == pytest.approx(STALL, rel=1e-12)
    assert M.torque(5.0, 0.0) == pytest.approx(STALL)            # stalled
    assert M.torque(5.0, NO_LOAD) == pytest.approx(0.0, abs=1e-12)  # no-load speed
    assert M.torque(5.0, 0.5 * NO_LOAD) == pytest.approx(0.5 * STALL)
    assert M.torque(0.3, 0.5 * NO_LOAD) == 0.3                   # inside the line: as commanded
    assert M.torque(-5.0, -NO_LOAD) == pytest.approx(0.0, abs=1e-12)
    # Braking against the motion: the line extended asks for more than the stall
    # current; the current limit holds it at the stall torque.
    assert M.torque(-5.0, 0.5 * NO_LOAD) == pytest.approx(-STALL)
    assert M.torque(5.0, -0.5 * NO_LOAD) == pytest.approx(STALL)


def test_a_free_wheel_spins_up_along_the_line_to_the_no_load_speed():
    # Lifted robot, rear axle pinned, 2 N.m commanded (above stall): J_w domega/dt =
    # tau_s (1 - omega / omega_0), so omega = omega_0 (1 - exp(-t / T)), T = J_w omega_0 / tau_s
    # (20 ms); the initial slope is the stall torque over J_w.
    J = P.inertia.J_w
    T = J * NO_LOAD / STALL
    with CfmmrPlant(terrain="carpet", x0=0.0, y0=0.0, model=PlantModel(fixed_base=True, lift=0.05)) as plant:
        c, body, wheel = plant._client, plant._body, plant._wheel_idx[2]
        rates = []
        for _ in range(30):
            plant.step(DT, torques(0.0, 0.0, 2.0, 2.0))
            rates.append(pb.getJointState(body, wheel, physicsClientId=c)[1])
    for k, omega in enumerate(rates):
        t = (k + 1) * DT
        # Semi-implicit Euler at 1 ms against the exponential: within 3 % of omega_0.
        assert omega == pytest.approx(NO_LOAD * (1 - math.exp(-t / T)), abs=0.03 * NO_LOAD)
    assert rates[-1] == pytest.approx(NO_LOAD, rel=1e-3)


def test_the_ideal_motor_switch_drops_the_line():
    with CfmmrPlant(terrain="carpet", x0=0.0, y0=0.0,
                    model=PlantModel(fixed_base=True, lift=0.05, motor="ideal")) as plant:
        c, body, wheel = plant._client, plant._body, plant._wheel_idx[2]
        plant.step(DT, torques(0.0, 0.0, 2.0, 2.0))
        omega = pb.getJointState(body, wheel, physicsClientId=c)[1]
    assert omega == pytest.approx(2.0 * DT / P.inertia.J_w, rel=0.01)     # 10 rad/s in 10 ms
    with pytest.raises(ValueError, match="motor must be one of"):
        PlantModel(motor="servo")


def test_joint_torques_in_c_and_python_are_the_motor_line_less_resistance_and_the_springs():
    # The per-physics-step torques (plant/motor.py joint_torques, its C twin in
    # plant/_contact.c) against their definition written out here: GearMotor.torque
    # per wheel, minus the resisting torque, then -k q - c qdot per frame joint.
    import random

    from cfmmr.plant import contact
    from cfmmr.plant.motor import joint_torques

    implementations = [joint_torques]
    if contact._native is not None:
        implementations.append(contact._native.joint_torques)
    rng = random.Random(3)
    m = M
    for case in range(300):
        n, frames = rng.choice([4, 6, 16]), rng.choice([0, 4, 8])
        # speeds beyond no-load both ways, commands beyond the limits both ways
        wheels = [(rng.uniform(-9, 9), rng.uniform(-2.0, 2.0) * m.no_load_speed) for _ in range(n)]
        joints = [(rng.uniform(-0.5, 0.5), rng.uniform(-3, 3)) for _ in range(frames)]
        tau = [rng.uniform(-2.0, 2.0) * m.stall_torque for _ in range(n)]
        k = [rng.uniform(0, 50) for _ in range(frames)]
        c = [rng.uniform(0, 0.01) for _ in range(frames)]
        resisting = None if case % 3 == 0 else tuple(rng.uniform(-0.2, 0.2) for _ in range(n))
        for motor in (True, False):
            states = (wheels if motor else []) + joints
            drive = [m.torque(t, s[1]) if motor else t for t, s in zip(tau, wheels)]
            if resisting is not None:
                drive = [t - r for t, r in zip(drive, resisting)]
            expected = drive + [-kj * q - cj * qd for kj, cj, (q, qd) in zip(k, c, joints)]
            for f in implementations:
                assert f(states, tau, resisting, k, c, m.line() if motor else None) == expected, (f, case)
    if contact._native is None:
        missing("plant/_contact.c is not built here (no C compiler at pip install)")
