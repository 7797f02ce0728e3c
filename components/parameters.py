"""The one parameter set of the CFMMR: every default of geometry, frame, gains,
noise and rates, used by every tier (K, D, S) and by the plant.

Symbols follow docs/glossary.md and docs/algorithms.md section 9.

Reconciliation of docs/algorithms.md (section 9) with docs/plant-pybullet.md (section 2)
------------------------------------------------------------------------------
The two notes disagree on EI (0.427 vs 1.00 N.m^2), wheel radius (63.5 vs 50 mm)
and half track (0.14 vs 0.15 m). We keep docs/algorithms.md's set, because it is
physically consistent and it is the set the hand-checked test vectors use:

* Frame: spring steel, E = 200 GPa, strip 50 mm high (vertical) x 0.8 mm thick
  (horizontal): EI = E b t^3 / 12 = 0.4267 N.m^2 about the vertical axis.
* Traction check (the frame must bend to psi_max within wheel traction).
  Total mass m1 + m2 + frame = 2.0 + 2.6 + 0.14 = 4.74 kg, so the lighter front
  wheel carries N ~ (2.0 + 0.07) g / 2 = 10.2 N. Pure bending to psi needs the
  end moment M = 2 EI psi / L (docs/algorithms.md 2.2); at psi_max = 35 deg
  (0.611 rad) M = 1.16 N.m, i.e. 4.14 N of opposite tangential force on the two
  front wheels (lever d = 0.14 m). What a wheel can push depends on the contact:
  - rigid Coulomb contact (carpet; sand with the rigid contact): mu N, so the axle's
    yaw moment is at most 2 d mu N = 2.85 N.m on carpet (mu = 0.9), 1.28 N.m on
    rigid sand (mu = 0.45); the wheel torque for psi_max, M r_w / (2 d) =
    0.26 N.m, is under the stall limit mu N r_w = 0.58 N.m (carpet).
  - the soil law (sand's default, plant/soil.py): the Janosi-Hanamoto thrust
    H(S) = (c A + W tan phi)(1 - K/(S l)(1 - exp(-S l / K))), not mu N. Under the
    front wheel's static load (sinkage 1.08 mm, contact length l = 11.6 mm)
    c A + W tan phi = 6.58 N and, with the small-scale K = 0.515 mm, the ceiling
    at 100 % slip is H(1) = 6.29 N (0.956 of it): a yaw moment of at most
    1.76 N.m. psi_max's 4.14 N per wheel is 0.63 of c A + W tan phi, reached at
    11 % slip.
    With the classical K = 10 mm (Wong's firm sand) H(1) would be only 2.69 N
    (0.41 of it) and the front axle could not hold even the reference bend
    (0.79-0.86 N.m): the failure of the first soil campaign (docs/results.md).
  tests/plant/test_plant_shear_state.py checks these numbers on the plant.
  The EI = 1.0 of docs/plant-pybullet.md needs 2.7 N.m at psi_max: beyond sand
  traction, which is why that note had to raise the strip to 60 x 1.0 mm with
  a smaller wheel; with the thinner strip that is not needed.
* Strain scale: at kappa_f = 2 psi / L = 2.0 1/m the gauge strain is
  kappa t / 2 = 800 microstrain, well above the 3 microstrain noise.
* tau_max = 1.0 N.m per wheel exceeds traction (the wheels spin above ~0.6 N.m
  on carpet, ~0.41 N.m on the soil law's sand): it is a saturation level, not a
  working point (docs/plant-pybullet.md 2); the plant's gearmotor line (plant/motor.py,
  stall 1.24 N.m at 7.2 V) delivers it only below 2.4 rad/s.
* Reflected rotor inertia J_w = 2e-3 kg.m^2 per wheel (docs/plant-pybullet.md pitfall 9:
  with bare wheel inertia a 100 Hz torque loop chatters once a wheel slips).
* Gauge stations s/L = 0, 0.25, 0.5, 0.75, 1 (docs/plant-pybullet.md 2 and the plant's
  contract); they coincide with the nodes of an N = 2 or N = 4 segment frame.

Values tagged [P] in docs/algorithms.md are proposals; where the experiments tune
them (the closed-loop tuning, docs/results.md "Tuning") the reason is written next to the value.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, fields, replace, asdict
from typing import Any

from .checks import nonnegative, positive


class _Validated:
    """Mixin: every float field named in _positive/_nonnegative is checked."""

    _positive: tuple[str, ...] = ()
    _nonnegative: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for name in self._positive:
            positive(name, getattr(self, name), owner)
        for name in self._nonnegative:
            nonnegative(name, getattr(self, name), owner)


@dataclass(frozen=True)
class Geometry(_Validated):
    """Robot geometry [P] (docs/algorithms.md 9)."""

    frame_length: float = 0.45        # L, arc length C2 -> C1 [m]
    wheel_radius: float = 0.0635      # r_w [m]
    half_axle_length: float = 0.14    # d, C_i to wheel centre [m]
    wheel_width: float = 0.03         # [m], plant collision/visual only
    ground_clearance: float = 0.035   # axle body underside above ground [m]
    body_length: float = 0.08         # axle box along x_i [m]
    body_height: float = 0.03         # [m]

    _positive = ("frame_length", "wheel_radius", "half_axle_length", "wheel_width",
                 "ground_clearance", "body_length", "body_height")


@dataclass(frozen=True)
class FrameMaterial(_Validated):
    """Compliant frame: spring-steel strip [P] (docs/algorithms.md 2.2, 9)."""

    youngs_modulus: float = 200e9     # E [Pa]
    shear_modulus: float = 79e9       # G [Pa]
    density: float = 7850.0           # [kg/m^3]
    height: float = 0.05              # b, vertical strip height [m]
    thickness: float = 0.8e-3         # t, horizontal thickness [m]
    axial_stiffness: float = 2e4      # k_a = EA_eff / L, mount compliance [N/m]
    psi_max: float = math.radians(35.0)  # bend limit [rad]

    _positive = ("youngs_modulus", "shear_modulus", "density", "height", "thickness",
                 "axial_stiffness", "psi_max")

    @property
    def EI(self) -> float:
        """Bending stiffness about the vertical axis, E b t^3 / 12 [N.m^2]."""
        return self.youngs_modulus * self.height * self.thickness ** 3 / 12.0

    @property
    def GJ(self) -> float:
        """Torsional stiffness of a thin strip, G b t^3 / 3 (1 - 0.63 t / b) [N.m^2]."""
        b, t = self.height, self.thickness
        return self.shear_modulus * b * t ** 3 / 3.0 * (1.0 - 0.63 * t / b)


@dataclass(frozen=True)
class Inertia(_Validated):
    """Masses and inertias [P]. Axle masses include their two wheels."""

    m1: float = 2.0        # front axle module [kg]
    m2: float = 2.6        # rear axle module, carries the two battery packs [kg]
    I1: float = 0.030      # yaw inertia of the front module about C1 [kg.m^2]
    I2: float = 0.038      # [kg.m^2]
    wheel_mass: float = 0.2   # each, included in m1/m2 [kg]
    J_w: float = 2.0e-3    # wheel spin inertia incl. reflected gearmotor rotor [kg.m^2]

    _positive = ("m1", "m2", "I1", "I2", "wheel_mass", "J_w")

    def axle_mass(self, axle: int) -> float:
        return self.m1 if check_axle(axle) == 1 else self.m2

    def axle_inertia(self, axle: int) -> float:
        return self.I1 if check_axle(axle) == 1 else self.I2


@dataclass(frozen=True)
class KinematicGains(_Validated):
    """Tier K: path-manifold controller, eq. (10), and its guards (docs/algorithms.md 3.4-3.5)."""

    k1: float = 0.2          # [m/s] distance-to-manifold gain
    k2: float = 0.3          # [rad/s] heading gain; must exceed k1 (docs/algorithms.md 3.4)
    r_m: float = 0.3         # path-manifold radius [m] (paper's r in eq. 10)
    epsilon: float = 1e-6    # zeta = 1 + epsilon
    e_stop: float = 1e-3     # freeze below this distance [m]
    v_max: float = 0.3       # |v_r| clip [m/s]

    _positive = ("k1", "k2", "r_m", "epsilon", "e_stop", "v_max")


@dataclass(frozen=True)
class DynamicGains(_Validated):
    """Tier D: robust law eq. (13), tracking law eq. (16), NR variant (docs/algorithms.md 5, 7)."""

    K1: float = 30.0         # [N.s/m]
    # K2, k_Y, k_phi tuned in closed loop with the PyBullet plant (docs/results.md
    # "Tuning"). Why: the frame's restoring moment 2 EI psi / L
    # (0.86 N.m per axle at the final bend psi = -26 deg) must come from the yaw
    # velocity error of eq. (13), M = K2 ||xi||^2 e_omega, and the heading/lateral
    # corrections of eq. (16) scale with v_r, which decays to 0 at the goal. With
    # K2 = 0.5, k_Y = 50, k_phi = 14 the front axle lagged its reference by up to
    # 55 deg and 20 cm (carpet, seed 1: E_d = 9.2 cm, e_d^phi = 29 deg). K2 = 1.5
    # brings the yaw loop to the forward loop's rate (K2 / I1 = 50 1/s against
    # K1 / m1 = 15 1/s; with the 5.7 clip both stay at dt K ||xi||^2 / I <= 0.9).
    # k_Y = 250 1/m^2 with k_phi = 2 sqrt(k_Y) = 31.6 1/m keeps the lateral loop
    # critically damped at sqrt(k_Y) v_r = 3.2 rad/s (v_r = 0.2 m/s), a decade
    # below the ~50 rad/s velocity loop, so the cascade stays separated; E_d
    # ~1.7 cm, e_d^phi ~12 deg on carpet with xi_clip_gain 0.9 (3.5 cm, 17 deg
    # with the delay-tolerant 0.5 below). (k_Y = 400 tracked slightly better,
    # E_d ~1.0 cm, but makes the hand-checked vector of tests/components/
    # test_dynamic.py saturate at tau_max.)
    K2: float = 1.5          # [N.m.s/rad]
    k_X: float = 2.0         # [1/s]
    k_Y: float = 250.0       # [1/m^2]
    k_phi: float = 31.6      # [1/m], 2 sqrt(k_Y)
    K4: tuple[float, float] = (10.0, 10.0)   # NR velocity-loop gains [1/s]
    tau_max: float = 1.0     # per-wheel saturation [N.m]
    # Per-step loop gain g of the optional xi_clip bound (docs/algorithms.md 5.7 proposes
    # 0.9): ||xi||^2 <= g / (dt max(K1/m, K2/I)). 0.5, below the (sqrt(5) - 1) / 2 =
    # 0.618 stability limit of a velocity loop with one sample of extra feedback
    # delay (e_{k+1} = e_k - g e_{k-2}), so the same gains also hold through a CAN
    # drive whose feedback is a cycle old (CiA 402 TPDOs sampled at the SYNC ending
    # the cycle: with 0.9 that loop diverged within 20 s, with 0.5 it tracks as
    # without the delay; tests/hil/test_e2e.py). In co-simulation the two agree to
    # 2 mm at 20 s.
    xi_clip_gain: float = 0.5

    _positive = ("K1", "K2", "k_X", "k_Y", "k_phi", "tau_max", "xi_clip_gain")


@dataclass(frozen=True)
class Sensing(_Validated):
    """Tier S: EKF (6.1), relative position sensor (6.2), CI (6.3), sensors (2.3-2.4)."""

    encoder_cpr: int = 4096
    sigma_a: float = 1.0          # EKF process noise, linear acceleration [m/s^2]
    sigma_alpha: float = 5.0      # EKF process noise, angular acceleration [rad/s^2]
    k_s: float = 0.03             # EKF slip noise on position [-]
    k_phi: float = 0.05           # EKF slip noise on heading from yaw [-] (not D's k_phi)
    k_sphi: float = 0.02          # EKF heading noise from travel [rad/m]
    sigma_enc: float = 0.08       # encoder-rate measurement noise [rad/s]
    gauge_positions: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)   # s_j / L
    strain_noise: float = 3e-6    # sigma_b [1] (3 microstrain)
    strain_fit_degree: int = 2    # n_p (2 with >= 5 gauges)
    rps_model_sigma: tuple[float, float, float] = (3e-3, 3e-3, math.radians(0.5))
    # Per-trial odometry bias (uniform half-widths), docs/algorithms.md 2.4 / 9.
    wheel_radius_bias: float = 0.005   # +-0.5 % per wheel
    half_axle_bias: float = 0.02       # +-2 %
    # EKF initial covariance P0 over [x, y, phi, v, omega] and the Q floor (docs/algorithms.md 6.1).
    ekf_initial_variance: tuple[float, float, float, float, float] = (1e-6, 1e-6, 1e-6, 1e-4, 1e-4)
    ekf_q_floor: float = 1e-10
    ci_tolerance: float = 1e-3        # golden-section tolerance on the CI weight (6.3)
    # CI topology (an open question, docs/algorithms.md 6.3): "relative" = CI of the odometry-relative pose with
    # z_RPS, each axle taking its Kalman share of the correction (components/fusion,
    # default, because the absolute form's P_b >= P_a for two alike axles forces
    # omega* = 1, i.e. no fusion); "absolute" = docs/algorithms.md 6.3 literally.
    ci_form: str = "relative"

    _positive = ("sigma_a", "sigma_alpha", "sigma_enc")
    _nonnegative = ("k_s", "k_phi", "k_sphi", "strain_noise", "wheel_radius_bias",
                    "half_axle_bias")

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.encoder_cpr, int) or self.encoder_cpr < 1:
            raise ValueError(f"Sensing.encoder_cpr must be a positive integer, got {self.encoder_cpr!r}")
        check_gauge_positions(self.gauge_positions)


@dataclass(frozen=True)
class Terrain(_Validated):
    """One ground surface; see TERRAINS for the physical reasoning of each value."""

    name: str
    mu: float                 # Coulomb friction coefficient wheel-ground
    rolling_friction: float   # PyBullet rolling friction [m]; c_rr = rolling_friction / r_w
    contact_stiffness: float = 0.0   # soft contact k [N/m] (0 = rigid)
    contact_damping: float = 0.0     # soft contact c [N.s/m]
    rocks: int = 0                   # number of rocks in the static mesh
    rock_radius: tuple[float, float] = (0.01, 0.02)   # uniform range [m]
    rock_area: float = 3.0           # rocks scattered over a square of this half-width [m]
    # Heightfield bumps (plant terrain "rough"; 0 = flat), over the rock_area square.
    roughness: float = 0.0           # peak bump height above/below the mean [m]
    roughness_wavelength: float = 0.15   # shortest bump wavelength [m]

    _positive = ("mu", "roughness_wavelength")
    _nonnegative = ("rolling_friction", "contact_stiffness", "contact_damping", "rock_area",
                    "roughness")


TERRAINS: dict[str, Terrain] = {
    # Carpet: high-traction indoor surface, mu ~ 0.9, little rolling loss.
    "carpet": Terrain("carpet", mu=0.9, rolling_friction=0.001),
    # Sand: loose surface, lower traction and a large rolling resistance from
    # sinkage (c_rr ~ 0.1 for small wheels on dry sand).
    "sand": Terrain("sand", mu=0.45, rolling_friction=0.0065),
    # Sand with rocks: the sand surface plus scattered pebbles the wheels strike
    # and climb (one static mesh, docs/plant-pybullet.md pitfall 4). Radius 3-6 mm (was
    # 10-20 mm), height U(0.5, 1) r, i.e. steps of 1.5-6 mm (fine gravel): the
    # paper's rocks are disturbances every trial got over (Table I test 7: 100 %
    # success), so each must be climbable. A wheel driven only by its own
    # traction mu climbs a step of h = r_w (1 - 1 / sqrt(1 + mu^2)) = 5.6 mm
    # (mu = 0.45, r_w = 63.5 mm; under the soil law the rocks grip with the sand's
    # tan phi = 0.60, 9.1 mm: plant/terrain.py rock_friction). With 10-20 mm (and
    # 4-10 mm) pebbles a wheel stalled against one while it spun (slip ratio 1-1.6
    # for 1-2 s at only 0.26 N.m), the spin put tens of degrees into the odometry
    # heading and the robot drove off (E = 4-39 m) in 2 of 10 trials (the Table I
    # campaign, docs/results.md).
    "sand_rock": Terrain("sand_rock", mu=0.45, rolling_friction=0.0065, rocks=300,
                         rock_radius=(0.003, 0.006)),
    # Rough ground (plant option, not in the paper): packed dirt, mu ~ 0.8, c_rr ~ 0.03,
    # with +-12 mm bumps (heightfield, docs/plant-pybullet.md 1): uneven load, twist and slip.
    "rough": Terrain("rough", mu=0.8, rolling_friction=0.002, roughness=0.012),
}


@dataclass(frozen=True)
class Rates(_Validated):
    """Sampling rates [S]/[P] (docs/algorithms.md 2.6)."""

    control_rate: float = 100.0    # K, D, S, encoders, strain [Hz]
    physics_rate: float = 1000.0   # plant substeps [Hz], an integer multiple of control_rate

    _positive = ("control_rate", "physics_rate")

    @property
    def dt(self) -> float:
        return 1.0 / self.control_rate


@dataclass(frozen=True)
class Task(_Validated):
    """Posture regulation task of the paper's Table I (docs/algorithms.md 3.7)."""

    x0: float = -1.342
    y0: float = -1.342
    phi0: float = 0.0
    x_d: float = 0.0
    y_d: float = 0.0
    phi_d: float = 0.0
    stop_time: float = 60.0


@dataclass(frozen=True)
class Parameters:
    """The whole parameter set. Build variants with dataclasses.replace or `with_`."""

    geometry: Geometry = field(default_factory=Geometry)
    frame: FrameMaterial = field(default_factory=FrameMaterial)
    inertia: Inertia = field(default_factory=Inertia)
    kinematic: KinematicGains = field(default_factory=KinematicGains)
    dynamic: DynamicGains = field(default_factory=DynamicGains)
    sensing: Sensing = field(default_factory=Sensing)
    rates: Rates = field(default_factory=Rates)
    task: Task = field(default_factory=Task)

    @property
    def EI(self) -> float:
        return self.frame.EI

    def with_(self, **groups: dict[str, Any]) -> "Parameters":
        """Return a copy with fields of groups replaced, e.g. with_(kinematic={"k1": 0.1})."""
        changes = {}
        for group, values in groups.items():
            if group not in {f.name for f in fields(self)}:
                raise ValueError(f"unknown parameter group {group!r}")
            changes[group] = replace(getattr(self, group), **values)
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)



def check_axle(axle: int) -> int:
    """Axle index: 1 = front, 2 = rear (paper's i)."""
    if axle not in (1, 2) or isinstance(axle, bool):
        raise ValueError(f"axle must be 1 (front) or 2 (rear), got {axle!r}")
    return int(axle)


def check_gauge_positions(positions: tuple[float, ...]) -> tuple[float, ...]:
    pos = tuple(float(p) for p in positions)
    if len(pos) < 2:
        raise ValueError(f"gauge_positions needs at least 2 stations, got {positions!r}")
    if any(not math.isfinite(p) or p < 0.0 or p > 1.0 for p in pos):
        raise ValueError(f"gauge_positions must be arc fractions in [0, 1], got {positions!r}")
    if any(b <= a for a, b in zip(pos, pos[1:])):
        raise ValueError(f"gauge_positions must be strictly increasing, got {positions!r}")
    return pos


#: The language of the String parameter gauge_positions, the same as the C core's
#: parser (components/c/cfmmr_fusion.c; tests/components/gauge_positions_cases.py
#: holds the cases both are held to): fields separated by ",", each blank (skipped)
#: or one decimal number with spaces or tabs around it, "." the decimal point; no
#: hexadecimal, inf, nan or digit separators; a number of at most
#: GAUGE_NUMBER_MAX characters, at most MAX_GAUGE_STATIONS numbers.
GAUGE_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
GAUGE_NUMBER_MAX = 1023
MAX_GAUGE_STATIONS = 8


def parse_gauge_positions(text: str) -> tuple[float, ...]:
    """Parse the FMU String parameter 'gauge_positions' ('0,0.25,0.5,0.75,1')."""
    values = []
    for raw in text.split(","):
        number = raw.strip(" \t")
        if not number:
            continue
        if not GAUGE_NUMBER.fullmatch(number):
            raise ValueError(f"gauge_positions must be comma-separated decimal numbers, got {text!r}")
        if len(number) > GAUGE_NUMBER_MAX:
            raise ValueError(f"gauge_positions: station {len(values) + 1} has more than "
                             f"{GAUGE_NUMBER_MAX} characters")
        if len(values) == MAX_GAUGE_STATIONS:
            raise ValueError(f"gauge_positions has more than {MAX_GAUGE_STATIONS} stations")
        values.append(float(number))
    return check_gauge_positions(tuple(values))


DEFAULT = Parameters()
