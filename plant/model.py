"""Plant-only modelling settings of the PyBullet CFMMR (docs/plant-pybullet.md 2, 4, 7).

The physical parameters (geometry, frame material, masses, terrains, rates, sensing)
come from components.parameters; this dataclass holds only the choices of the
multibody discretisation and of the numerical scheme, which no controller sees.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

TORSION_MODES = ("none", "center")
SPRING_MODES = ("pd_plugin", "python")
MOTOR_MODES = ("gearmotor", "ideal")
CONTACT_MODES = ("auto", "soil", "pybullet")
# Terrains on which contact = "auto" applies the soil law (the others: rigid).
SOIL_BY_DEFAULT = ("sand", "sand_rock")


PILE_MODES = ("auto", "on", "off")


def uses_soil_law(contact: str, terrain: str) -> bool:
    """Whether the plant applies the soil law of plant/soil.py on `terrain`."""
    return contact == "soil" or (contact == "auto" and terrain in SOIL_BY_DEFAULT)


def uses_pile_compliance(pile: str, n_axles: int) -> bool:
    """Whether PyBullet's contact with carpet gets the pile's normal compliance
    (`PlantModel.pile_compliance`): "auto" from three axles on, where the supports
    are redundant (docs/plant.md, "N modules")."""
    return pile == "on" or (pile == "auto" and n_axles >= 3)


@dataclass(frozen=True)
class PlantModel:
    """Discretisation and solver settings of the plant.

    n_segments: N rigid frame segments (inscribed chord, docs/plant-pybullet.md 2); N + 1
        bending joints with k = 2 EI / dL at the clamps and EI / dL inside.
    torsion: "center" = one torsion joint at s = L/2 with k = GJ / L, or "none".
    spring_damping: beta [s] of the joint springs, c = beta k (docs/plant-pybullet.md 4:
        explicit damping lowers the stability limit, keep beta h omega_max^2 << 1).
    springs: "pd_plugin" (C++ PD plugin, kp = k, kd = c, target 0) or "python"
        (explicit torques from getJointStates); both act at every physics step.
    max_joint_velocity: PyBullet's joint-velocity clamp [rad/s], a numerical guard
        only (1000 rad/s, never reached: the motor line of plant/motor.py bounds a
        driven wheel at its no-load speed, 12.6 rad/s). It was 60 rad/s as a stand-in
        for a gearmotor's no-load speed, before the drive train was modelled: on sand
        a wheel at the 1 N.m torque saturation spun up at 300 rad/s^2, and at
        1000 rad/s a rock strike threw the robot off the ground.
    motor: "gearmotor" = the wheel torque is clamped to the torque-speed line and
        current limit of plant/motor.py's geared DC motor at every physics step;
        "ideal" = the commanded torque acts at any speed.
    inertia_scale: factor on the frame-segment inertia tensors (mass scaling,
        docs/plant-pybullet.md 4.3; keep <= 10, 1 = physical).
    gravity: [m/s^2]; 0 for static calibration checks.
    fixed_base: pin the rear axle (static calibration checks).
    lift: raise the robot by this height [m] at spawn (calibration off the ground,
        pitfall 14).
    rock_keepout: rocks are not placed within this distance [m] of the initial
        wheel contacts, so the robot never spawns inside a rock.
    contact: "soil" = the wheel-terrain law of plant/soil.py on the terrains that
        have one (carpet's creep curve, sand's Bekker/Janosi-Hanamoto soil), applied
        by plant/contact.py with the ground's PyBullet friction set to 0; "pybullet"
        = PyBullet's rigid Coulomb contact with the terrain's mu and rolling
        friction; "auto" (the default) = the soil law on sand and sand_rock, the
        rigid contact on carpet and rough (SOIL_BY_DEFAULT, docs/plant.md).
    slip_sinkage: the soil law's slip-sinkage (Lyasko's k_s = (1 + i) / (1 - i/2));
        off, the wheel sinks its static sinkage at any slip.
    self_collision: PyBullet self-collision of the robot's links (the plant before
        the geometric collision test; it also latches `collision` from the contact query). Off, the
        collision is detected from the geometry (plant/collision.py) at less cost.
    pile_compliance: carpet under PyBullet's contact with the pile's normal stiffness
        (plant/soil.py CARPET.normal_stiffness) and a critically damped normal, instead
        of the rigid contact: "auto" (the default) from three axles on, where a chain
        on 2N wheels has N - 2 redundant supports and the rigid contact leaves their
        loads to the solver; two axles are statically determinate and keep the rigid
        contact that Table I was calibrated with; "on" / "off" for every axle count.
    """

    n_segments: int = 2
    torsion: str = "center"
    spring_damping: float = 2e-4
    springs: str = "python"
    max_joint_velocity: float = 1000.0
    motor: str = "gearmotor"
    inertia_scale: float = 1.0
    gravity: float = 9.81
    fixed_base: bool = False
    lift: float = 0.0
    rock_keepout: float = 0.15
    contact: str = "auto"
    slip_sinkage: bool = True
    self_collision: bool = False
    pile_compliance: str = "auto"

    def __post_init__(self) -> None:
        if (not isinstance(self.n_segments, int) or isinstance(self.n_segments, bool)
                or not 1 <= self.n_segments <= 16):
            raise ValueError(f"n_segments must be an integer in 1..16, got {self.n_segments!r}")
        if self.torsion not in TORSION_MODES:
            raise ValueError(f"torsion must be one of {TORSION_MODES}, got {self.torsion!r}")
        if self.springs not in SPRING_MODES:
            raise ValueError(f"springs must be one of {SPRING_MODES}, got {self.springs!r}")
        if self.motor not in MOTOR_MODES:
            raise ValueError(f"motor must be one of {MOTOR_MODES}, got {self.motor!r}")
        if self.contact not in CONTACT_MODES:
            raise ValueError(f"contact must be one of {CONTACT_MODES}, got {self.contact!r}")
        if self.pile_compliance not in PILE_MODES:
            raise ValueError(f"pile_compliance must be one of {PILE_MODES}, got {self.pile_compliance!r}")
        for name in ("self_collision", "slip_sinkage"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")

        for name in ("spring_damping", "gravity", "lift", "rock_keepout"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite non-negative number, got {value!r}")
        for name in ("max_joint_velocity", "inertia_scale"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a finite positive number, got {value!r}")
