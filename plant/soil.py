"""Wheel-terrain contact laws of the plant: published soil and carpet parameters and
the closed-form Bekker / Janosi-Hanamoto integrals of a rigid wheel.

The model of a rigid wheel on a Bekker soil (Bekker, Theory of Land Locomotion 1956;
Wong, Theory of Ground Vehicles, ch. 2.2-2.4 and 4.1):

* sinkage z0 under the wheel load W, Bekker's rigid-wheel formula
  z0 = (3 W / ((3 - n) (k_c + b k_phi) sqrt(D)))^(2 / (2 n + 1)), D = 2 r (or, with a
  soil's DiameterSinkage p = k_hat D^m z^n, the same integral with b k_hat D^m for
  k_c + b k_phi);
* contact patch: length l = r sin(theta_1) = sqrt(D z0 - z0^2) (theta_1 =
  acos(1 - z0 / r), the entry angle), width b, area A = b l, mean normal
  pressure p = W / A;
* shear along the patch (Janosi-Hanamoto): a soil element at distance x behind the
  patch's leading edge has been sheared by j = S x, so
  tau = (c + p tan phi)(1 - exp(-S x / K)) and the traction is the closed-form
  integral H = b int_0^l tau dx = (c A + W tan phi)(1 - K / (S l)(1 - exp(-S l / K)));
  S = |(s, s_y)| is the magnitude of the slip vector (longitudinal slip ratio s,
  lateral s_y = -v_y / V), and the shear acts along (s, s_y) (the lateral shear
  displacement j_y = s_y x of Ishigami et al., J. Field Robotics 24(3), 2007), with
  the one modulus K in both directions unless a lateral K_y is given: then the
  shear is that of the scaled displacement (j_x, (K / K_y) j_y), along it
  (`BekkerSoil.K_y`; plant/contact.py);
* compaction resistance R = b int_0^z0 k z^n dz = b k z0^(n+1) / (n + 1),
  k = k_c / b + k_phi (Bekker; Wong 4.1), opposing the rolling direction;
* drawbar pull DP = H s / S - R, lateral force F_y = H s_y / S, resisting torque
  on the wheel T = r H s / S (the shear acts at the rim);
* in the plant the slip is that of each wheel's shear-displacement state (S = 2 |j|
  / l, plant/contact.py), and a slipping wheel sinks Lyasko's k_s = (1 + i) /
  (1 - i / 2) times z0 (J. Terramechanics 47, 2010), with l and R those of that
  sinkage.

Carpet has no sinkage; its traction-slip curve is a creep law
F = mu W tanh(C_s S / mu) (linear creep C_s W S at small slip, saturating at mu W)
and a rolling resistance c_rr W.

tests/plant/test_plant_soil.py checks the plant against scipy.integrate.quad of
these stress distributions.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class DiameterSinkage:
    """A pressure-sinkage law with a wheel-diameter term, p = k_hat D^m z^n: a law of
    the kind of Meirion-Griffith and Spenko's for small rigid wheels (J.
    Terramechanics 48, 2011, 149-155: a diameter-dependent pressure-sinkage
    relationship, more accurate than Bekker's for wheels under about 50 cm; their
    2014 model for dilative soils adds the wheel width). Their fitted constants are
    not in this parameter set (docs/plant.md: not available here), so no terrain
    uses it by default; CfmmrPlant(pressure_sinkage=...) selects it. k_hat replaces Bekker's
    k_c / b + k_phi; m = 0 with k_hat = k_c / b + k_phi is Bekker's law. Integrated
    over the flat-patch wheel as Bekker's (x^2 = D (z0 - z)):
    W = (3 - n) / 3 b k_hat D^(m + 1/2) z0^(n + 1/2), R = b k_hat D^m z0^(n+1) / (n + 1)."""

    k_hat: float        # modulus [N/m^(n+m+2)]
    n: float            # sinkage exponent [-]
    m: float            # diameter exponent [-]
    source: str

    def __post_init__(self) -> None:
        if not math.isfinite(self.k_hat) or self.k_hat <= 0:
            raise ValueError(f"DiameterSinkage: k_hat must be positive, got {self.k_hat!r}")
        if not 0 < self.n < 3:
            raise ValueError(f"DiameterSinkage: the wheel integral needs 0 < n < 3, got {self.n!r}")
        if not math.isfinite(self.m):
            raise ValueError(f"DiameterSinkage: m must be finite, got {self.m!r}")


@dataclass(frozen=True)
class BekkerSoil:
    """A deformable soil: Bekker pressure-sinkage (or, with `sinkage`, a
    diameter-dependent one), Mohr-Coulomb shear strength and Janosi-Hanamoto shear
    deformation."""

    name: str
    n: float            # sinkage exponent [-]
    k_c: float          # cohesive modulus [N/m^(n+1)]
    k_phi: float        # frictional modulus [N/m^(n+2)]
    c: float            # cohesion [Pa]
    phi: float          # internal friction angle [rad]
    K: float            # shear deformation modulus [m]
    source: str
    sinkage: DiameterSinkage | None = None   # None: Bekker's k_c, k_phi, n
    # lateral shear deformation modulus K_y [m]; None: K in every direction (the
    # sources measure K along the direction of travel only)
    K_y: float | None = None

    def __post_init__(self) -> None:
        for name in ("n", "k_c", "k_phi", "K") + (("K_y",) if self.K_y is not None else ()):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"BekkerSoil {self.name}: {name} must be positive, got {value!r}")
        if not 0 < self.n < 3:
            raise ValueError(f"BekkerSoil {self.name}: Bekker's wheel formula needs 0 < n < 3, got {self.n!r}")
        if self.c < 0 or not 0 < self.phi < math.pi / 2:
            raise ValueError(f"BekkerSoil {self.name}: c >= 0 and 0 < phi < pi/2 required")


@dataclass(frozen=True)
class CreepSurface:
    """A firm surface with a traction-slip creep curve: F = mu W tanh(C_s S / mu)."""

    name: str
    mu: float           # saturation traction coefficient [-]
    slip_stiffness: float   # C_s = dF/dS / W at S = 0 [-]
    rolling_resistance: float   # c_rr [-]
    normal_stiffness: float     # k_n of the pile under a wheel [N/m]
    source: str

    def __post_init__(self) -> None:
        for name in ("mu", "slip_stiffness", "normal_stiffness"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"CreepSurface {self.name}: {name} must be positive, got {value!r}")
        if not math.isfinite(self.rolling_resistance) or self.rolling_resistance < 0:
            raise ValueError(f"CreepSurface {self.name}: rolling_resistance must be >= 0")


# ---------------------------------------------------------------- parameter sets
# Dry sand of the Land Locomotion Laboratory: Bekker values of Wong, Theory of Ground
# Vehicles, Table 2.3 (n = 1.1, k_c = 0.99 kN/m^(n+1), k_phi = 1528.43 kN/m^(n+2),
# c = 1.04 kPa, phi = 28 deg); K = 0.0254 m for this sand, tabulated with the same
# Bekker values in "Coordinated control of slip ratio for wheeled mobile robots
# climbing loose sloped terrain" (The Scientific World Journal 2014, art. 396382,
# Table 2). No terrain uses it: under this robot's 3 cm wide wheels it sinks 13 mm and
# its compaction resistance (0.24 W) exceeds the shear traction up to 67 % slip, so
# the robot could hardly move, unlike the paper's robot on its sand.
LOOSE_DRY_SAND = BekkerSoil(
    "loose_dry_sand", n=1.1, k_c=0.99e3, k_phi=1528.43e3, c=1.04e3, phi=math.radians(28.0),
    K=0.0254,
    source="Wong, Theory of Ground Vehicles, Table 2.3 (dry sand, LLL); K from "
           "Sci. World J. 2014:396382 Table 2")

# LETE sand, a firmer dry sand: Wong, Table 2.3 (n = 0.79, k_c = 102 kN/m^(n+1),
# k_phi = 5301 kN/m^(n+2), c = 1.3 kPa, phi = 31.1 deg), with K = 0.01 m, the order
# Wong gives for firm sandy terrain (Theory of Ground Vehicles, ch. 2), not a
# measurement on LETE sand. At this robot's 12 mm contact patch K / l = 0.86: at
# 100 % slip a wheel reaches only H(1) = 0.41 (c A + W tan phi) (2.69 N on the front
# wheel, tests/plant/test_plant_soil.py), and the closed loop spins out on it
# (docs/results.md). Kept as the classical large-wheel reference.
LETE_SAND = BekkerSoil(
    "lete_sand", n=0.79, k_c=102e3, k_phi=5301e3, c=1.3e3, phi=math.radians(31.1),
    K=0.01,
    source="Wong, Theory of Ground Vehicles, Table 2.3 (LETE sand); K: Wong's order "
           "for firm sand (ch. 2), not measured on LETE sand")

# Shear deformation moduli of dry sand at the scale of light vehicles, low normal
# stress: the two parameter sets of the public wheel-soil model of D. Melanz
# (github.com/melanz/wheel-soil, WheelSoil.m and WheelSoilExampleDriver.m), a
# co-author of Jayakumar et al., "Scalability of classical terramechanics models for
# lightweight vehicle applications", J. Terramechanics 54 (2014): K = 0.515 mm
# (c = 139.28 Pa, phi = 34.74 deg) and K = 0.685 mm (c = 298.1 Pa, phi = 19.7 deg),
# for a 0.13 m radius wheel at 130-135 N. Direct-shear tests of dry sand at low
# normal stress (< 15 kPa; Senatore and Iagnemma, "Direct shear behaviour of dry,
# granular soils for low normal stress with application to lightweight robotic
# vehicle modelling", ISTVS 2011) show shear moduli far below the classical ones.
SMALL_SCALE_K_BAND = (0.515e-3, 0.685e-3)

# The plant's "sand": LETE sand's pressure-sinkage and Mohr-Coulomb strength (Wong,
# Table 2.3) with the small-scale K = 0.515 mm, the lower end of the band above
# (docs/results.md runs the band's other end, 0.685 mm). Under the static loads the
# wheel sinks about 1 mm (l = 12 mm, K / l = 0.044) and reaches 0.96 of
# c A + W tan phi at 100 % slip. Not calibrated: fitting K to Table I test 6's E
# instead would need K = 0.20 mm (bench/calibrate_plant.py --scalar K), and then
# tests 5 and 7 fall to E = 1.9 cm (docs/results.md).
#
# Its lateral modulus K_y is the plant's second declared calibration (docs/results.md,
# "The declared calibrations"): none of the sources measures K sideways, so K_y was
# fitted to Table I test 6's E (odometry only on sand, 21.6 cm), the cell whose error
# the lateral shear's yaw resistance drives (docs/results.md, "What made test 6
# fail"): `bench/calibrate_plant.py --scalar K_y`, 2 trials per value on 2026-12-24,
# K_y = 2.06 / 3.5 / 5.15 / 8 / 12 mm gave E = 36.7 / 29.1 / 24.0 / 19.0 / 15.5 cm,
# fit 6.34 mm: K_y = 6.3 mm, 12 times K. That anisotropy is a fit, not a measurement.
SAND_LATERAL_SHEAR_MODULUS = 6.3e-3
SMALL_WHEEL_SAND = BekkerSoil(
    "small_wheel_sand", n=0.79, k_c=102e3, k_phi=5301e3, c=1.3e3, phi=math.radians(31.1),
    K=SMALL_SCALE_K_BAND[0], K_y=SAND_LATERAL_SHEAR_MODULUS,
    source="n, k_c, k_phi, c, phi: Wong, Theory of Ground Vehicles, Table 2.3 (LETE sand); "
           "K = 0.515 mm: light-vehicle dry sand set of github.com/melanz/wheel-soil "
           "(Jayakumar et al., J. Terramechanics 54, 2014, co-author); band 0.515-0.685 mm; "
           "K_y = 6.3 mm: calibrated against Table I test 6's E (bench/calibrate_plant.py --scalar K_y)")

# Carpet: mu = 0.9 and c_rr = 0.016 are the plant's carpet values (rubber on carpet,
# docs/plant-pybullet.md 2; c_rr = 1 mm rolling-friction arm / r_w). The creep
# stiffness C_s = 20 per unit load is the order of a rubber tyre's longitudinal slip
# stiffness on a firm surface (Pacejka, Tire and Vehicle Dynamics, 3rd ed. 2012,
# ch. 1: C_Fkappa / F_z ~ 15-30); no published traction-slip curve of a small wheel on
# carpet was found, so this value is the weakest of the set. The pile's normal
# stiffness k_n = 12 kN/m puts about 1 mm of compression under a wheel's static load
# (11-13 N), the order of a low-pile carpet under a small hard wheel [P]; it only sets
# how the wheel sits in the pile (no traction term depends on it).
CARPET = CreepSurface("carpet", mu=0.9, slip_stiffness=20.0, rolling_resistance=0.001 / 0.0635,
                      normal_stiffness=12e3,
                      source="mu, c_rr: docs/plant-pybullet.md (rubber on carpet); C_s: Pacejka 2012 ch. 1 "
                             "(tyre order of magnitude, not a carpet measurement); k_n: [P] "
                             "about 1 mm of pile compression under the static wheel load")

# Effective rolling radius of the hard wheels on carpet (under the rigid contact, the
# carpet default): r_e = r_w - delta. A wheel pressed into a pile rolls on a layer
# that compresses and shears under it, so it travels less than r_w per radian, and
# odometry, which assumes r_w, over-counts every wheel alike: an error neither the
# relative position sensor nor CI can see. delta is the plant's declared
# calibration, against Table I test 1's E_s = 9.8 cm (bench/calibrate_plant.py, 2
# trials per value on 2026-12-23: delta = 1 / 2 / 3 / 4 mm gave E_s = 5.4 / 9.5 /
# 13.4 / 17.4 cm; fit 2.07 mm): delta = 2.1 mm, r_e = 0.967 r_w. For scale: the
# carpet model's pile compresses about 1 mm under a wheel's static load.
CARPET_ROLLING_RADIUS_DEFICIT = 2.1e-3

SOILS: dict[str, BekkerSoil | CreepSurface] = {
    s.name: s for s in (LOOSE_DRY_SAND, LETE_SAND, SMALL_WHEEL_SAND, CARPET)}

# Contact law of each plant terrain; None = PyBullet's rigid Coulomb contact.
TERRAIN_SURFACES: dict[str, BekkerSoil | CreepSurface | None] = {
    "carpet": CARPET,
    "sand": SMALL_WHEEL_SAND,
    "sand_rock": SMALL_WHEEL_SAND,  # the rocks themselves keep rigid contact
    "rough": None,                  # packed dirt heightfield: rigid, PyBullet friction
}


# ---------------------------------------------------------------- closed forms
@dataclass(frozen=True)
class WheelSoil:
    """Per-wheel constants of the closed forms (plant/contact.py evaluates them inline
    in the physics step): z0 = (load_gain W)^exponent, R = resistance_gain z0^n1,
    n1 = n + 1. Both pressure-sinkage laws have this form, so the law in Python and in
    C is the same for either; only the constants differ."""

    soil: BekkerSoil
    radius: float
    width: float
    load_gain: float
    exponent: float
    resistance_gain: float
    tan_phi: float
    n1: float

    @classmethod
    def of(cls, soil: BekkerSoil, radius: float, width: float) -> "WheelSoil":
        ps = soil.sinkage
        if ps is None:      # Bekker: k = k_c / b + k_phi, written as Bekker's wheel formula
            n = soil.n
            load_gain = 3.0 / ((3.0 - n) * (soil.k_c + width * soil.k_phi) * math.sqrt(2.0 * radius))
            resistance_gain = width * (soil.k_c / width + soil.k_phi) / (n + 1.0)
        else:               # p = k_hat D^m z^n (DiameterSinkage)
            n, diameter = ps.n, 2.0 * radius
            modulus = width * ps.k_hat * diameter ** ps.m
            load_gain = 3.0 / ((3.0 - n) * modulus * math.sqrt(diameter))
            resistance_gain = modulus / (n + 1.0)
        return cls(soil, radius, width, load_gain=load_gain, exponent=2.0 / (2.0 * n + 1.0),
                   resistance_gain=resistance_gain, tan_phi=math.tan(soil.phi), n1=n + 1.0)

    def static_sinkage(self, load: float) -> float:
        """z0 of a wheel load W [N] on this soil (the closed form) [m]."""
        return (self.load_gain * load) ** self.exponent
