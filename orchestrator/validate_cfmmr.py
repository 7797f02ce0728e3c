"""Static checks of the project's own FMUs that a modelDescription cannot
declare (FMI 2.0 has no set of allowed Strings, no relation between values):
run by validate.py through MODEL_CHECKS, keyed by modelName; the FMUs generated
per axle count (``CfmmrPlant_<N>axles``, ``KinematicController_<N>axles``) get the
checks of their family (`checks_for`).

Each uses the core's own validator (components.parameters), so that validate
refuses exactly what the FMU would refuse at initialization, but with the
file and line (tests/orchestrator/test_validate_values.py):

* CfmmrPlant ``terrain``: one of components.parameters.TERRAINS; ``contact``: one of
  plant.model.CONTACT_MODES; ``pile_compliance``: one of plant.model.PILE_MODES;
  ``shear_deformation_modulus`` and
  ``lateral_shear_deformation_modulus`` only with a soil (a sand
  terrain and contact = soil);
* CfmmrPlant and SensorFusion ``gauge_positions``: comma-separated, strictly
  increasing arc fractions s_j/L in [0, 1] (on the frame), one per strain variable
  of the FMU (strain1..strainN);
* CfmmrPlant: every communication step (step_size * decimation, and the
  shortened last one) a whole number of physics steps 1/physics_rate, as the
  FMU runtime requires (fmus/runtime/slave.py);
* D, S: ``axle`` 1 (front) or 2 (rear) (components.parameters.check_axle;
  FMUs that declare min/max are refused by the generic check first);
* K, D, S: the robot's lengths (``frame_length``, ``wheel_radius``,
  ``half_axle_length``: components.parameters.Geometry's positive fields)
  > 0, which a declared ``min = 0`` cannot say.
"""
from __future__ import annotations

import re
from typing import TYPE_CHECKING, Any, Callable, Sequence

from .problems import Problem, did_you_mean

if TYPE_CHECKING:
    from .scenario.model import Scenario


def _value(scenario: "Scenario", inst: str, md: Any, name: str) -> tuple[Any, bool]:
    """(value, set in the scenario?) of a variable: the scenario's, else the start value."""
    params = scenario.instances[inst].parameters
    if name in params:
        return params[name], True
    for v in md.modelVariables:
        if v.name == name:
            return v.start, False
    return None, False


def _one_of(scenario: "Scenario", inst: str, md: Any, name: str, what: str,
            known: Sequence[str]) -> list[Problem]:
    """A String parameter that must be one of `known` (the FMU refuses anything else)."""
    value, given = _value(scenario, inst, md, name)
    if not given or value in known:
        return []
    return [scenario.problem("error", f"instances.{inst}.parameters.{name}",
                             f"{inst}.{name}: unknown {what} {value!r}",
                             " ".join(filter(None, (did_you_mean(str(value), known),
                                                    f"known: {', '.join(sorted(known))}"))))]


def check_terrain(scenario: "Scenario", inst: str, md: Any) -> list[Problem]:
    from ..components.parameters import TERRAINS

    return _one_of(scenario, inst, md, "terrain", "terrain", tuple(TERRAINS))


def check_contact(scenario: "Scenario", inst: str, md: Any) -> list[Problem]:
    from ..plant.model import CONTACT_MODES

    return _one_of(scenario, inst, md, "contact", "contact model", CONTACT_MODES)


def check_pile_compliance(scenario: "Scenario", inst: str, md: Any) -> list[Problem]:
    from ..plant.model import PILE_MODES

    return _one_of(scenario, inst, md, "pile_compliance", "pile compliance mode", PILE_MODES)


#: the plant's parameters that only a soil has (a Bekker soil under contact = soil)
SOIL_PARAMETERS = ("shear_deformation_modulus", "lateral_shear_deformation_modulus")


def check_soil_parameter(scenario: "Scenario", inst: str, md: Any) -> list[Problem]:
    """``shear_deformation_modulus`` and ``lateral_shear_deformation_modulus``
    (non-zero) need a soil to change: a terrain with a Bekker soil and contact = soil
    (plant.CfmmrPlant refuses them otherwise); one problem per parameter set."""
    from ..plant.model import uses_soil_law
    from ..plant.soil import TERRAIN_SURFACES, BekkerSoil

    terrain, _ = _value(scenario, inst, md, "terrain")
    contact, _ = _value(scenario, inst, md, "contact")
    if uses_soil_law(contact, terrain) and isinstance(TERRAIN_SURFACES.get(terrain), BekkerSoil):
        return []
    soils = sorted(t for t, s in TERRAIN_SURFACES.items() if isinstance(s, BekkerSoil))
    problems = []
    for name in SOIL_PARAMETERS:
        value, given = _value(scenario, inst, md, name)
        if not given or value in (0, 0.0) or isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        problems.append(scenario.problem("error", f"instances.{inst}.parameters.{name}",
                                         f"{inst}.{name} is a soil's; terrain {terrain!r} with "
                                         f"contact {contact!r} has none",
                                         f"set contact = \"soil\" and terrain one of {', '.join(soils)}, "
                                         "or drop it"))
    return problems


def check_gauge_positions(scenario: "Scenario", inst: str, md: Any) -> list[Problem]:
    from ..components.parameters import parse_gauge_positions

    value, given = _value(scenario, inst, md, "gauge_positions")
    if not given or not isinstance(value, str):
        return []
    key = f"instances.{inst}.parameters.gauge_positions"
    try:
        stations = parse_gauge_positions(value)
    except ValueError as exc:
        return [scenario.problem("error", key, f"{inst}.{exc}",
                                 'the gauges sit on the frame: e.g. "0,0.25,0.5,0.75,1" (fractions of L)')]
    # one station per strain variable (S's inputs, the plant's outputs): fewer would leave
    # strain variables unread or unset, more would read strains no variable carries
    # (a chain's plant: the first frame's seg1.strain1.., every frame has as many)
    strains = [v.name for v in md.modelVariables if re.fullmatch(r"(seg1\.)?strain\d+", v.name)]
    if strains and len(stations) != len(strains):
        return [scenario.problem("error", key, f"{inst}.gauge_positions: {len(stations)} stations, but the FMU "
                                 f"has {len(strains)} strain variables ({strains[0]}..{strains[-1]})",
                                 f"give one station per strain variable, {len(strains)} in all")]
    return []


def _whole(n: float) -> bool:
    """The FMU runtime's test for a whole number of physics steps."""
    return not (abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1)


def check_physics_steps(scenario: "Scenario", inst: str, md: Any) -> list[Problem]:
    rate, given = _value(scenario, inst, md, "physics_rate")
    spec = scenario.instances[inst]
    h = scenario.step_size
    try:
        rate = float(rate)
        n_ticks = round((scenario.stop_time - scenario.start_time) / h)
    except (TypeError, ValueError, OverflowError, ZeroDivisionError):
        return []                                # reported by the type and time checks
    steps = [spec.decimation * h]
    if n_ticks % spec.decimation:
        steps.append((n_ticks % spec.decimation) * h)     # the master's shortened last step
    bad = [s for s in steps if not _whole(s * rate)]
    if not bad:
        return []
    key = f"instances.{inst}.parameters.physics_rate" if given else (
        f"instances.{inst}.decimation" if f"instances.{inst}.decimation" in scenario.locations else "step_size")
    last = " (the last, shortened step)" if bad[0] != steps[0] else ""
    return [scenario.problem(
        "error", key, f"{inst}: communication step {bad[0]:g} s{last} is {bad[0] * rate:g} physics steps of "
        f"1/physics_rate = 1/{rate:g} s; the plant steps whole physics steps only",
        "make step_size * decimation (and stop_time - start_time) a multiple of 1/physics_rate")]


def check_axle(scenario: "Scenario", inst: str, md: Any) -> list[Problem]:
    from ..components.parameters import check_axle as core_check

    value, given = _value(scenario, inst, md, "axle")
    if not given:
        return []
    try:
        core_check(value)
    except ValueError as exc:
        return [scenario.problem("error", f"instances.{inst}.parameters.axle", f"{inst}.{exc}",
                                 "axle 1 is the front axle, 2 the rear one")]
    return []


def check_lengths(scenario: "Scenario", inst: str, md: Any) -> list[Problem]:
    from ..components.parameters import Geometry

    out = []
    for name in Geometry._positive:                  # the core's own list of lengths that must be > 0
        value, given = _value(scenario, inst, md, name)
        if given and isinstance(value, (int, float)) and not isinstance(value, bool) and not value > 0:
            out.append(scenario.problem("error", f"instances.{inst}.parameters.{name}",
                                        f"{inst}.{name} must be > 0, got {value!r}", "a length of the robot [m]"))
    return out


CHECKS: dict[str, list[Callable[["Scenario", str, Any], list[Problem]]]] = {
    "CfmmrPlant": [check_terrain, check_contact, check_pile_compliance, check_soil_parameter,
                   check_gauge_positions, check_physics_steps],
    "SensorFusion": [check_axle, check_gauge_positions, check_lengths],
    "KinematicController": [check_lengths],
    "DynamicController": [check_axle, check_lengths],
}


def checks_for(model_name: str) -> Sequence[Callable[["Scenario", str, Any], list[Problem]]]:
    """The checks of an FMU by its modelName: its own, else those of its family (a
    modelName ``<family>_<N>axles``, the FMUs generated per axle count)."""
    if model_name in CHECKS:
        return CHECKS[model_name]
    family = re.fullmatch(r"(\w+?)_\d+axles", model_name or "")
    return CHECKS.get(family.group(1), ()) if family else ()
