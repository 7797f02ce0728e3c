"""The FMU interface contract (docs/interfaces.md) in code, one place.

Each FMU type is declared once, in fmus/models/<folder>/description.py as a
ModelSpec (variables with causality, type, unit, start, description; the core
class). This module is the registry the builder, the modelDescription writer and
the conformance tests read; the orchestrator reads the same information back from
each built FMU's modelDescription.xml.
"""
from __future__ import annotations

import importlib
import importlib.util
import re
from typing import Any

from .runtime.spec import ModelSpec, Variable

__all__ = ["FMU_NAMES", "FMI3_ONLY_NAMES", "NATIVE_NAMES", "NAXLE_NAMES", "is_generated", "is_known", "is_native", "kinematic_name",
           "plant_name", "has_naxle_plant", "UNITS", "ModelSpec", "Variable", "native_mapping", "spec", "specs"]

_ROOT_PACKAGE = __package__.split(".")[0]

# FMU type (= modelIdentifier = file stem) -> description module (under the cfmmr package).
_MODULES: dict[str, str] = {
    "KinematicController": "fmus.models.kinematic_controller.description",
    "DynamicController": "fmus.models.dynamic_controller.description",
    "SensorFusion": "fmus.models.sensor_fusion.description",
    "CfmmrPlant": "fmus.models.cfmmr_plant.description",
}
FMU_NAMES: tuple[str, ...] = tuple(_MODULES)
# FMU types with a C core (fmus/models/<folder>/native.py): built native by default.
NATIVE_NAMES: tuple[str, ...] = ("KinematicController", "DynamicController", "SensorFusion")

# The N-axle FMUs (docs/naxle.md, docs/fmus.md), beside the two-axle ones above,
# which they leave as they are: D and S of one axle with a role, native only
# (fmus/models/<folder>/naxle_description.py, naxle_native.py) ...
_NAXLE_MODULES: dict[str, str] = {
    "DynamicController_Naxle": "fmus.models.dynamic_controller.naxle_description",
    "SensorFusion_Naxle": "fmus.models.sensor_fusion.naxle_description",
}
NAXLE_NAMES: tuple[str, ...] = tuple(_NAXLE_MODULES)
#: K for every N under FMI 3.0: one FMU with the structural parameter n_axles and
#: arrays (fmus/models/kinematic_controller/naxle_fmi3_description.py), FMI 3.0 only
FMI3_ONLY_NAMES: tuple[str, ...] = ("KinematicController_Naxle",)
_FMI3_ONLY_MODULES = {"KinematicController_Naxle": "fmus.models.kinematic_controller.naxle_fmi3_description"}
# ... and K, generated per N (KinematicController_<N>axles, N = 2 .. 8); the
# N-axle plant CfmmrPlant_<N>axles comes from plant_spec (the plant's folder).
_K_NAXLE = re.compile(r"KinematicController_(\d+)axles")
_PLANT_NAXLE = re.compile(r"CfmmrPlant_(\d+)axles")
#: the N-axle plant's description module, which provides plant_spec(n_axles)
PLANT_NAXLE_MODULE = "fmus.models.cfmmr_plant.description"


def kinematic_name(n_axles: int) -> str:
    """The FMU type of K for n_axles axles."""
    return f"KinematicController_{n_axles}axles"


def plant_name(n_axles: int) -> str:
    """The FMU type of the plant for n_axles axles."""
    return f"CfmmrPlant_{n_axles}axles"


def _in_range(pattern: "re.Pattern[str]", name: str) -> bool:
    from ..components.kinematic.arc import MAX_AXLES

    m = pattern.fullmatch(name)
    return m is not None and 2 <= int(m.group(1)) <= MAX_AXLES


def is_native(name: str) -> bool:
    """True for the FMU types with a C core (built native by default)."""
    return name in NATIVE_NAMES or name in NAXLE_NAMES or name in FMI3_ONLY_NAMES or _in_range(_K_NAXLE, name)


def is_generated(name: str) -> bool:
    """Whether `name` is a generated plant type: CfmmrPlant_<N>axles, N = 2 .. 8."""
    plant = _PLANT_NAXLE.fullmatch(name)
    return plant is not None and 2 <= int(plant.group(1)) <= 8


def is_known(name: str) -> bool:
    """True for every FMU type spec() resolves by its name (not whether it builds here)."""
    return name in _MODULES or is_native(name) or _in_range(_PLANT_NAXLE, name)


def has_naxle_plant() -> bool:
    """True where this installation has the N-axle plant's description."""
    return importlib.util.find_spec(f"{_ROOT_PACKAGE}.{PLANT_NAXLE_MODULE}") is not None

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


def _axle_count(match: "re.Match[str]", name: str) -> int:
    from ..components.kinematic.arc import MAX_AXLES

    n = int(match.group(1))
    if not 2 <= n <= MAX_AXLES:
        raise ValueError(f"unknown FMU type {name!r}: the N-axle FMUs are built for N = 2 .. {MAX_AXLES}")
    return n


def _module(name: str) -> Any:
    return importlib.import_module(f"{_ROOT_PACKAGE}.{name}")


def spec(name: str) -> ModelSpec:
    """The ModelSpec of FMU type `name`: one of FMU_NAMES or NAXLE_NAMES,
    KinematicController_<N>axles or CfmmrPlant_<N>axles (N = 2 .. 8)."""
    k, plant = _K_NAXLE.fullmatch(name), _PLANT_NAXLE.fullmatch(name)
    if name in _MODULES or name in _NAXLE_MODULES or name in _FMI3_ONLY_MODULES:
        s = _module({**_MODULES, **_NAXLE_MODULES, **_FMI3_ONLY_MODULES}[name]).SPEC
    elif k:
        s = _module("fmus.models.kinematic_controller.naxle_description").spec_for(_axle_count(k, name))
    elif plant:
        n = _axle_count(plant, name)
        try:
            s = _module(PLANT_NAXLE_MODULE).plant_spec(n)
        except ModuleNotFoundError as exc:
            if exc.name != f"{_ROOT_PACKAGE}.{PLANT_NAXLE_MODULE}":
                raise
            raise ValueError(f"FMU type {name!r}: the N-axle plant is not in this installation "
                             f"({PLANT_NAXLE_MODULE.replace('.', '/')}.py with plant_spec(n_axles))") from None
    else:
        raise ValueError(f"unknown FMU type {name!r}; known: {', '.join(FMU_NAMES + NAXLE_NAMES + FMI3_ONLY_NAMES)}, "
                         f"KinematicController_<N>axles, CfmmrPlant_<N>axles (N = 2 .. 8)")
    unknown = sorted({v.unit for v in s.variables if v.unit} - set(UNITS))
    if unknown:
        raise ValueError(f"{name}: units {unknown} are not in fmus.contract.UNITS")
    return s


def specs() -> dict[str, ModelSpec]:
    return {name: spec(name) for name in FMU_NAMES}


def native_mapping(name: str) -> "Any":
    """The NativeMapping (fmus.cgen) of FMU type `name`, from its native.py
    (naxle_native.py for the N-axle types)."""
    if not is_native(name):
        raise ValueError(f"FMU type {name!r} has no native build; native: "
                         f"{', '.join(NATIVE_NAMES + NAXLE_NAMES)}, KinematicController_<N>axles")
    k = _K_NAXLE.fullmatch(name)
    if k:
        return _module("fmus.models.kinematic_controller.naxle_native").mapping_for(_axle_count(k, name))
    if name in FMI3_ONLY_NAMES:
        return _module("fmus.models.kinematic_controller.naxle_native").fmi3_mapping()
    if name in _NAXLE_MODULES:
        return _module(_NAXLE_MODULES[name].replace("naxle_description", "naxle_native")).NATIVE
    return _module(_MODULES[name].rsplit(".", 1)[0] + ".native").NATIVE
