"""CfmmrPlant FMU (PyBullet: two axles, four wheels and a compliant frame).

Contract: docs/interfaces.md, CfmmrPlant. Core: plant.CfmmrPlant
(docs/plant-pybullet.md). No direct feedthrough: the outputs after a step
depend on the torques only through the physics. Every communication step must be an
integer number of physics steps (h * physics_rate integral), so the FMU declares
canHandleVariableCommunicationStepSize=false and rejects other steps with a message.

`plant_spec(n_axles)` is the generated family CfmmrPlant_<N>axles (N = 2 .. 8, a
chain of N modules, docs/plant.md "N modules"): the same parameters, inputs
axle<j>.tau_left/right, per axle the encoders, pose, psi and slips, per frame
seg<k>.strain1..5, and R, off_tracking, collision and the diagnostics of the whole
chain. SPEC, the two-axle CfmmrPlant, is not generated from it and stays as it is.
"""
from __future__ import annotations

from ....components.kinematic.arc import check_axle_count
from ....components.parameters import DEFAULT as P, TERRAINS
from .._declare import inp, out, param
from ...runtime.spec import ModelSpec, Variable

_GAUGES = ",".join(f"{g:g}" for g in P.sensing.gauge_positions)


def _axle(i: int) -> list:
    a, where = f"axle{i}", "front" if i == 1 else "rear"
    return [
        out(f"{a}.x", "m", f"ground truth x of C{i} ({where} axle midpoint)"),
        out(f"{a}.y", "m", f"ground truth y of C{i} ({where} axle midpoint)"),
        out(f"{a}.phi", "rad", f"ground truth heading of the {where} axle"),
    ]


# The parameters of every plant FMU, two-axle or chain.
_PARAMETERS: tuple[Variable, ...] = (
    param("terrain", "String", "carpet", "", "ground surface, one of: " + ", ".join(TERRAINS),
          allowed=tuple(TERRAINS)),
    param("contact", "String", "auto", "",
          "wheel-ground contact: auto (the default: the soil law on sand and sand_rock, rigid "
          "elsewhere), pybullet (rigid Coulomb) or soil (the wheel-terrain law of plant/soil.py: "
          "Bekker/Janosi-Hanamoto sand, creep-curve carpet; docs/plant.md)",
          allowed=("auto", "pybullet", "soil"), contract=False),
    param("pile_compliance", "String", "auto", "",
          "carpet under PyBullet's contact with the pile's normal compliance: auto (the default: "
          "from three axles on, where the supports are redundant), on or off for every axle count "
          "(docs/plant.md, N modules)",
          allowed=("auto", "on", "off"), contract=False, omit_if="auto"),
    param("shear_deformation_modulus", "Real", 0.0, "m",
          "Janosi-Hanamoto shear deformation modulus K of the sand under the soil law; "
          "0 = the published value of the terrain's soil (docs/plant.md)",
          contract=False, omit_if=0.0, min=0.0),
    param("lateral_shear_deformation_modulus", "Real", 0.0, "m",
          "Janosi-Hanamoto shear deformation modulus K_y of the sand sideways under the soil law; "
          "0 = the same as the longitudinal K (docs/plant.md)",
          contract=False, omit_if=0.0, min=0.0),
    # The strain-gauge chain's errors: the defaults of plant/gauge_errors.py's
    # GaugeErrors (written out: importing the plant here would need pybullet;
    # tests/plant/test_plant_gauge_errors.py checks they agree).
    param("strain_gain_error", "Real", 0.01, "1",
          "standard deviation of each gauge's gain error, drawn per seed; 0 = off (plant/gauge_errors.py)",
          contract=False, min=0.0),
    param("strain_offset", "Real", 20e-6, "1",
          "standard deviation of each gauge's zero offset, drawn per seed; 0 = off", contract=False, min=0.0),
    param("strain_drift", "Real", 1e-6, "1",
          "random-walk drift of each gauge per sqrt(s); 0 = off", contract=False, min=0.0),
    param("frame_thickness_error", "Real", 0.025, "1",
          "standard deviation of the frame strip's thickness against S's beam model (a common strain "
          "gain), drawn per seed; 0 = off", contract=False, min=0.0),
    # The default of plant/soil.py's CARPET_ROLLING_RADIUS_DEFICIT (checked by
    # tests/plant/test_plant_gauge_errors.py).
    param("carpet_rolling_radius_deficit", "Real", 2.1e-3, "m",
          "r_w - r_e of the wheels on carpet under the rigid contact: the encoders count r_w / r_e "
          "times the turns (plant/soil.py, the plant's declared calibration)", contract=False, min=0.0),
    param("seed", "Integer", 0, "", "seed of all randomness (rocks, sensor noise)", min=0),
    param("x0", "Real", P.task.x0, "m", "initial x of R (frame straight)"),
    param("y0", "Real", P.task.y0, "m", "initial y of R (frame straight)"),
    param("phi0", "Real", P.task.phi0, "rad", "initial heading of R (frame straight)"),
    param("physics_rate", "Real", P.rates.physics_rate, "Hz",
          "internal physics rate; every communication step must be a whole number of its steps", min=0.0),
    param("strain_noise", "Real", P.sensing.strain_noise, "1", "standard deviation of the gauge noise",
          min=0.0),
    param("encoder_cpr", "Integer", P.sensing.encoder_cpr, "", "encoder counts per wheel revolution",
          min=1),
    param("n_segments", "Integer", 0, "", "frame segments of the PyBullet model; 0 = the model default",
          contract=False, omit_if=0, min=0),
    param("gauge_positions", "String", _GAUGES, "",
          "comma-separated arc fractions s_j/L of the 5 gauges strain1..strain5", contract=False),
)

SPEC = ModelSpec(
    name="CfmmrPlant",
    description="PyBullet plant of the two-axle compliant framed modular mobile robot on carpet, "
                "sand or sand with rocks: wheel torques in, encoders, frame strains and ground truth out",
    core="plant:CfmmrPlant",
    packages=("components", "plant"),
    step_size=P.rates.dt,
    variable_step=False,
    step_rate_parameter="physics_rate",
    variables=(
        *_PARAMETERS,
        *[inp(f"axle{i}.tau_{s}", "N.m", f"{'front' if i == 1 else 'rear'} axle {s} wheel torque")
          for i in (1, 2) for s in ("left", "right")],
        *[out(f"axle{i}.theta_{s}", "rad",
              f"{'front' if i == 1 else 'rear'} axle {s} wheel encoder angle, quantized, not wrapped")
          for i in (1, 2) for s in ("left", "right")],
        *[out(f"strain{j}", "1", f"bending strain at gauge {j} (positions of plant-pybullet.md)")
          for j in range(1, 6)],
        *_axle(1),
        *_axle(2),
        out("x_R", "m", "ground truth x of R, the midpoint of C1 and C2"),
        out("y_R", "m", "ground truth y of R"),
        out("phi_R", "rad", "ground truth heading of R (circular mean of the axle headings)"),
        out("off_tracking", "rad", "off-tracking Delta = gamma - phi_R"),
        out("collision", "", "latched true once a wheel of one axle touches the other axle or its wheels",
            type_="Boolean"),
        out("gamma", "rad", "heading of the chord C2 -> C1", contract=False),
        out("axle1.psi", "rad", "front axle bend psi_1 = phi_1 - phi_R", contract=False),
        out("axle2.psi", "rad", "rear axle bend psi_2 = phi_2 - phi_R", contract=False),
        *[out(f"axle{i}.slip_{s}", "1", f"longitudinal slip ratio of the axle {i} {s} wheel", contract=False)
          for i in (1, 2) for s in ("left", "right")],
        out("frame_twist", "rad", "total torsion of the frame about its axis", contract=False),
        out("rock_contacts", "1", "robot-rock contact points now", contract=False),
        out("rock_strike_steps", "1", "control steps so far with a rock contact", contract=False),
    ),
)


def plant_fmu_name(n_axles: int) -> str:
    """The FMU type (model identifier, file stem) of the N-axle plant: CfmmrPlant_<N>axles."""
    return f"CfmmrPlant_{check_axle_count(n_axles)}axles"


def plant_spec(n_axles: int) -> ModelSpec:
    """The ModelSpec of CfmmrPlant_<N>axles, a chain of N = 2 .. 8 modules over the core
    plant.chains:CfmmrPlant_<N>axles (plant.CfmmrPlant with n_axles = N)."""
    name = plant_fmu_name(n_axles)
    n = n_axles
    axles = range(1, n + 1)

    def where(j: int) -> str:
        return "front axle" if j == 1 else "rear axle" if j == n else f"axle {j}"

    return ModelSpec(
        name=name,
        description=f"PyBullet plant of the {n}-axle compliant framed modular mobile robot (a chain of "
                    f"{n} modules and {n - 1} compliant frames) on carpet, sand or sand with rocks: wheel "
                    "torques in, encoders, frame strains and ground truth out",
        core=f"plant.chains:{name}",
        packages=("components", "plant"),
        step_size=P.rates.dt,
        variable_step=False,
        step_rate_parameter="physics_rate",
        variables=(
            *_PARAMETERS,
            *[inp(f"axle{j}.tau_{s}", "N.m", f"{where(j)} {s} wheel torque", contract=False)
              for j in axles for s in ("left", "right")],
            *[out(f"axle{j}.theta_{s}", "rad", f"{where(j)} {s} wheel encoder angle, quantized, not wrapped",
                  contract=False)
              for j in axles for s in ("left", "right")],
            *[out(f"seg{k}.strain{i}", "1", f"bending strain at gauge {i} of frame {k} (axle {k + 1} -> "
                  f"axle {k}; positions of plant-pybullet.md)", contract=False,
                  # for N = 2 the core names them strain1..5, the two-axle outputs
                  core_name=f"strain{i}" if n == 2 else "")
              for k in range(1, n) for i in range(1, 6)],
            *[out(f"axle{j}.{q}", "rad" if q == "phi" else "m",
                  f"ground truth {'heading' if q == 'phi' else q} of C{j} ({where(j)})", contract=False)
              for j in axles for q in ("x", "y", "phi")],
            out("x_R", "m", f"ground truth x of R, the midpoint of C1 and C{n}", contract=False),
            out("y_R", "m", "ground truth y of R", contract=False),
            out("phi_R", "rad", "ground truth heading of R (circular mean of the end axles' headings "
                f"phi_1 and phi_{n}: the chord's heading on the arc)", contract=False),
            out("off_tracking", "rad", "off-tracking Delta = gamma - phi_R", contract=False),
            out("collision", "", "latched true once a wheel or the body of one module touches another "
                "module (neighbours: the two-axle test)", type_="Boolean", contract=False),
            out("gamma", "rad", f"heading of the chord C{n} -> C1", contract=False),
            *[out(f"axle{j}.psi", "rad", f"{where(j)} bend psi_{j} = phi_{j} - phi_R", contract=False)
              for j in axles],
            *[out(f"axle{j}.slip_{s}", "1", f"longitudinal slip ratio of the axle {j} {s} wheel", contract=False)
              for j in axles for s in ("left", "right")],
            out("frame_twist", "rad", "total torsion of the frames about their axes", contract=False),
            out("rock_contacts", "1", "robot-rock contact points now", contract=False),
            out("rock_strike_steps", "1", "control steps so far with a rock contact", contract=False),
        ),
    )
