"""The wheels' drive train: a geared DC motor's torque-speed line and its current limit.

A brushed DC motor on a fixed supply voltage gives at most the torque of its
torque-speed line, tau_line(omega) = tau_s (1 - omega / omega_0) in the direction of
motion (tau_s stall torque, omega_0 no-load speed, both at the wheel, i.e. after the
gearbox), and in the opposite direction (braking, plugging) the line extended,
tau_s (1 + omega / omega_0), which asks for more than the stall current; the
drive's current limit caps the torque at tau_s I_max / I_s there. The commanded
torque (the dynamic controller's, already within its tau_max) is clamped to both.

The paper's robot has "geared dc motors" with encoders, on 7.2 V RC-car batteries
(reference paper, sec. VII); it names no motor. A motor of that class: the Pololu
37D metal gearmotor, 50:1, with 64 CPR encoder (Pololu item 4753), whose datasheet
(Pololu, "37D Metal Gearmotors", performance summary) gives at 12 V a no-load
speed of 200 rpm, a stall torque of 21 kg.cm (2.06 N.m; extrapolated) and a stall
current of 5.5 A, with graphs at 12 V and 6 V. A DC motor's no-load speed, stall
torque and stall current are proportional to the supply voltage, so at 7.2 V:
omega_0 = 120 rpm = 12.57 rad/s (0.80 m/s at the 63.5 mm rim), tau_s = 1.236 N.m,
I_s = 3.3 A. The current limit is taken at the stall current (no drive is named),
so the line and the limit meet at stall. tests/plant/test_plant_motor.py checks the
no-load speed and the stall torque on the plant.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

_RPM = 2.0 * math.pi / 60.0
_KGF_CM = 9.80665e-2            # 1 kg.cm in N.m
_SUPPLY_SCALE = 7.2 / 12.0      # the paper's 7.2 V on a 12 V datasheet


@dataclass(frozen=True)
class GearMotor:
    """Torque-speed line and current limit of a geared DC motor, at the wheel."""

    name: str
    no_load_speed: float        # omega_0 [rad/s]
    stall_torque: float         # tau_s [N.m]
    current_limit_torque: float  # tau_s I_max / I_s [N.m]
    source: str

    def __post_init__(self) -> None:
        for name in ("no_load_speed", "stall_torque", "current_limit_torque"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"GearMotor {self.name}: {name} must be positive, got {value!r}")

    def torque(self, command: float, omega: float) -> float:
        """The torque the motor delivers for `command` at wheel speed omega."""
        slope = self.stall_torque / self.no_load_speed
        high = self.stall_torque - slope * omega        # the line, forward
        low = -self.stall_torque - slope * omega        # the line, backward
        limit = self.current_limit_torque
        if high > limit:
            high = limit
        if low < -limit:
            low = -limit
        if command > high:
            return high
        if command < low:
            return low
        return command

    def line(self) -> tuple[float, float, float]:
        """(tau_s, tau_s / omega_0, current-limit torque): the constants torque() uses,
        for joint_torques."""
        return self.stall_torque, self.stall_torque / self.no_load_speed, self.current_limit_torque


POLOLU_37D_50_7V2 = GearMotor(
    "pololu_37d_50to1_7.2V",
    no_load_speed=200.0 * _RPM * _SUPPLY_SCALE,
    stall_torque=21.0 * _KGF_CM * _SUPPLY_SCALE,
    current_limit_torque=21.0 * _KGF_CM * _SUPPLY_SCALE,
    source="Pololu 37D Metal Gearmotors datasheet, 50:1 with 64 CPR encoder (item 4753): 200 rpm, "
           "21 kg.cm, 5.5 A at 12 V; scaled to the paper's 7.2 V (proportional to voltage); "
           "current limit at the stall current")


def joint_torques(states: Sequence, commands: Sequence[float], resisting: Sequence[float] | None,
                  stiffness: Sequence[float], damping: Sequence[float],
                  line: tuple[float, float, float] | None) -> list[float]:
    """The joint torques of one physics step: per wheel the motor's torque
    (GearMotor.torque of the command at the wheel speed, or the command itself when
    line is None) less the ground's resisting torque, then per frame joint its
    spring and damper -k q - c qdot.

    states: getJointStates items (q, qdot, ...), the n wheels' first when line is
    given, the frame joints' last (one per stiffness). The reference of
    plant/_contact.c joint_torques (the same operations in the same order, so the
    same bits: tests/plant/test_plant_motor.py), which the plant calls at every
    physics step when it is built.
    """
    if line is not None:
        stall, slope, limit = line
        drive = []
        for command, state in zip(commands, states):
            omega = state[1]
            high = stall - slope * omega
            low = -stall - slope * omega
            if high > limit:
                high = limit
            if low < -limit:
                low = -limit
            drive.append(high if command > high else low if command < low else command)
    else:
        drive = list(commands)
    if resisting is not None:
        drive = [t - tr for t, tr in zip(drive, resisting)]
    frame = states[len(states) - len(stiffness):] if stiffness else ()
    return drive + [-kj * s[0] - cj * s[1] for kj, cj, s in zip(stiffness, damping, frame)]
