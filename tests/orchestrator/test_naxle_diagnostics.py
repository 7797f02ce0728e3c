"""The N-axle diagnostic tools of bench/ (docs/results.md, "N axles"): the
slip-free encoders of bench/naxle_fusion_replay.py against the rolling kinematics
of an axle on a circle, and bench/naxle_wheel_loads.py's loads against the statics
of a two-axle robot at rest and the weight of a four-axle chain."""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from cfmmr.components.parameters import DEFAULT

BENCH = Path(__file__).resolve().parents[2] / "bench"
G = 9.81


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_slip_free_encoders_roll_each_wheel_on_its_own_circle():
    """An axle whose midpoint runs on a circle of radius rho at omega for 2 s: the
    left wheel rolls on radius rho - d, the right on rho + d, so each turns by
    (rho -+ d) omega t / r (by hand, not from the code); the start angles carry over."""
    replay = _load("naxle_fusion_replay")
    rho, omega, d, r = 0.8, 0.3, 0.14, 0.0614
    t = np.arange(0.0, 2.0 + 1e-9, 0.01)
    phi = 0.4 + omega * t
    x, y = rho * np.sin(phi), -rho * np.cos(phi)          # centre at the origin, heading phi
    left, right = replay.slip_free_encoders(x, y, phi, r, d, (1.5, -2.0))
    # per step of angle a the midpoint moves along the chord 2 rho sin(a / 2), which lies
    # along the mid-step heading, so the midpoint's travel is rho f a, f = sin(a/2) / (a/2)
    a = omega * 0.01
    f = math.sin(a / 2.0) / (a / 2.0)
    np.testing.assert_allclose(left - 1.5, (rho * f - d) * omega * t / r, rtol=0, atol=1e-9)
    np.testing.assert_allclose(right + 2.0, (rho * f + d) * omega * t / r, rtol=0, atol=1e-9)


@pytest.fixture(scope="module")
def loads_tool():
    return _load("naxle_wheel_loads")


def _at_rest(tool, n: int) -> list[float]:
    from cfmmr.plant.cfmmr_plant import CfmmrPlant

    with CfmmrPlant(terrain="carpet", seed=0, n_axles=n) as plant:
        for _ in range(100):
            plant.step(0.01, dict.fromkeys(plant.input_names, 0.0))
        return tool.wheel_loads(plant), plant._robot_mass()


def test_two_axles_at_rest_carry_each_module_and_half_the_frame(loads_tool):
    """Two axles at rest: statically determinate (the frame's torsion joint frees the
    fourth wheel), so each axle carries its module and half of the frame:
    (m_i + m_frame / 2) g, shared by its two wheels."""
    loads, mass = _at_rest(loads_tool, 2)
    m = DEFAULT.inertia
    frame = mass - m.m1 - m.m2
    assert 0.1 < frame < 0.2                                  # the 0.14 kg strip
    front, rear = (m.m1 + frame / 2) * G, (m.m2 + frame / 2) * G
    assert loads[0] + loads[1] == pytest.approx(front, rel=0.01)
    assert loads[2] + loads[3] == pytest.approx(rear, rel=0.01)


def test_a_four_axle_chain_at_rest_carries_its_weight(loads_tool):
    """Four axles at rest: the eight loads add up to the chain's weight (the split
    among them, which statics alone leaves open, follows the carpet's pile:
    tests/plant/test_pile_compliance.py)."""
    loads, mass = _at_rest(loads_tool, 4)
    assert len(loads) == 8
    assert sum(loads) == pytest.approx(mass * G, rel=0.01)


def _relative(own: tuple[float, float, float], other: tuple[float, float, float]):
    """other's pose in own's frame (by hand)."""
    dx, dy = other[0] - own[0], other[1] - own[1]
    c, s = math.cos(own[2]), math.sin(own[2])
    return (c * dx + s * dy, -s * dx + c * dy, other[2] - own[2])


def test_the_rps_consistency_residual_is_zero_for_rolling_and_b_times_an_odometry_error():
    """Two axles rolling without slip on one circle (radius 1.2 m, the neighbour a
    chord of 0.45 m ahead, R's speed 0.15 m/s): the neighbour's implied lateral velocity
    is 0 (their relative pose is constant, and v - w y = w rho cos(theta) against
    w x = w rho sin(theta) cancel along the neighbour's normal); an error dw in this
    axle's yaw rate moves it by b dw with b = x cos(theta) + y sin(theta) = rho sin(theta),
    an error dv by -sin(theta) dv (theta = 2 asin(c / 2 rho), the arc between the axles)."""
    replay = _load("naxle_fusion_replay")
    rho, chord, v, dt = 1.2, 0.45, 0.15, 0.01
    w = v / rho
    theta = 2.0 * math.asin(chord / (2.0 * rho))          # the arc angle between the axles

    def pose(angle: float) -> tuple[float, float, float]:  # on the circle, centre (0, rho)
        return (rho * math.sin(angle), rho * (1.0 - math.cos(angle)), angle)

    a0 = _relative(pose(0.0), pose(theta))
    a1 = _relative(pose(w * dt), pose(theta + w * dt))
    r, b = replay.rps_consistency_residual(a0, a1, v, w, dt)
    assert abs(r) < 1e-9
    # the neighbour in own frame: x = rho sin(theta), y = rho (1 - cos(theta)), phi = theta
    b_hand = rho * math.sin(theta)
    assert b == pytest.approx(b_hand, rel=1e-12)
    r2, _ = replay.rps_consistency_residual(a0, a1, v, w + 0.3, dt)
    assert r2 == pytest.approx(b_hand * 0.3, rel=1e-9)
    r3, _ = replay.rps_consistency_residual(a0, a1, v + 0.1, w, dt)
    assert r3 == pytest.approx(-math.sin(theta) * 0.1, rel=1e-9)
