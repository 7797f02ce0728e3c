"""The FMU interface contract (docs/interfaces.md) in code, one place.

Each FMU type is declared once, in fmus/models/<folder>/description.py as a
ModelSpec (variables with causality, type, unit, start, description; the core
class). This module is the registry the builder, the modelDescription writer and
the conformance tests read; the orchestrator reads the same information back from
each built FMU's modelDescription.xml.
"""
from __future__ import annotations

import importlib
import re
from typing import Any

from .runtime.spec import ModelSpec, Variable

__all__ = ["FMU_NAMES", "NATIVE_NAMES", "UNITS", "ModelSpec", "Variable", "is_generated", "native_mapping",
           "spec", "specs"]

_ROOT_PACKAGE = __package__.split(".")[0]

# FMU type (= modelIdentifier = file stem) -> description module (under the cfmmr package).
_MODULES: dict[str, str] = {
    "KinematicController": "fmus.models.kinematic_controller.description",
    "DynamicController": "fmus.models.dynamic_controller.description",
    "SensorFusion": "fmus.models.sensor_fusion.description",
    "CfmmrPlant": "fmus.models.cfmmr_plant.description",
}
FMU_NAMES: tuple[str, ...] = tuple(_MODULES)
# Generated FMU types, one per axle count (fmus/models/cfmmr_plant plant_spec):
# built on demand, never listed in FMU_NAMES.
_GENERATED = re.compile(r"CfmmrPlant_([2-8])axles")
# FMU types with a C core (fmus/models/<folder>/native.py): built native by default.
NATIVE_NAMES: tuple[str, ...] = ("KinematicController", "DynamicController", "SensorFusion")

# Every unit a variable may use, as SI base-unit exponents (FMI 2.0 BaseUnit:
# kg, m, s, A, K, mol, cd, rad) and display units (name, factor).
UNITS: dict[str, tuple[dict[str, int], tuple[tuple[str, float], ...]]] = {
    "1": ({}, ()),
    "m": ({"m": 1}, ()),
    "m2": ({"m": 2}, ()),
    "rad": ({"rad": 1}, (("deg", 57.29577951308232),)),
    "rad2": ({"rad": 2}, ()),
    "m.rad": ({"m": 1, "rad": 1}, ()),
    "s": ({"s": 1}, ()),
    "Hz": ({"s": -1}, ()),
    "1/s": ({"s": -1}, ()),
    "m/s": ({"m": 1, "s": -1}, ()),
    "rad/s": ({"rad": 1, "s": -1}, ()),
    "m/s2": ({"m": 1, "s": -2}, ()),
    "rad/s2": ({"rad": 1, "s": -2}, ()),
    "1/m": ({"m": -1}, ()),
    "1/m2": ({"m": -2}, ()),
    "N": ({"kg": 1, "m": 1, "s": -2}, ()),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, ()),
    "N.m2": ({"kg": 1, "m": 3, "s": -2}, ()),
    "N.s/m": ({"kg": 1, "s": -1}, ()),
    "N.m.s/rad": ({"kg": 1, "m": 2, "s": -1, "rad": -1}, ()),
    "kg": ({"kg": 1}, ()),
    "kg.m2": ({"kg": 1, "m": 2}, ()),
    "N/m": ({"kg": 1, "s": -2}, ()),
}


def is_generated(name: str) -> bool:
    """Whether `name` is a generated FMU type: CfmmrPlant_<N>axles, N = 2 .. 8."""
    return _GENERATED.fullmatch(name) is not None


def spec(name: str) -> ModelSpec:
    """The ModelSpec of FMU type `name` (one of FMU_NAMES, or is_generated)."""
    generated = _GENERATED.fullmatch(name)
    if generated is not None:
        from .models.cfmmr_plant.description import plant_spec

        return plant_spec(int(generated.group(1)))
    try:
        module = _MODULES[name]
    except KeyError:
        raise ValueError(f"unknown FMU type {name!r}; known: {', '.join(FMU_NAMES)}") from None
    s = importlib.import_module(f"{_ROOT_PACKAGE}.{module}").SPEC
    unknown = sorted({v.unit for v in s.variables if v.unit} - set(UNITS))
    if unknown:
        raise ValueError(f"{name}: units {unknown} are not in fmus.contract.UNITS")
    return s


def specs() -> dict[str, ModelSpec]:
    return {name: spec(name) for name in FMU_NAMES}


def native_mapping(name: str) -> "Any":
    """The NativeMapping (fmus.cgen) of FMU type `name`, from its native.py."""
    if name not in NATIVE_NAMES:
        raise ValueError(f"FMU type {name!r} has no native build; native: {', '.join(NATIVE_NAMES)}")
    module = _MODULES[name].rsplit(".", 1)[0] + ".native"
    return importlib.import_module(f"{_ROOT_PACKAGE}.{module}").NATIVE
