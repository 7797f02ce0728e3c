"""PyBullet model of the compliant-framed robot (two axles, or a chain of up to
eight: CfmmrPlant(n_axles=N), plant/chains.py), its terrains
(carpet, sand, sand_rock, rough) with their wheel-terrain contact laws, and its
simulated sensors (encoders, strain gauges).

The names below load their module on first use (PEP 562): a scenario check that
reads plant.model's constants (orchestrator/validate_cfmmr.py, in every `cfmmr run`
and every campaign trial) does not import PyBullet and the whole plant with them
(tests/plant/test_plant_import.py)."""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .cfmmr_plant import DIAGNOSTICS, INPUTS, OUTPUTS, CfmmrPlant
    from .model import PlantModel

__all__ = ["CfmmrPlant", "PlantModel", "INPUTS", "OUTPUTS", "DIAGNOSTICS"]

_MODULE_OF = {"CfmmrPlant": ".cfmmr_plant", "INPUTS": ".cfmmr_plant", "OUTPUTS": ".cfmmr_plant",
              "DIAGNOSTICS": ".cfmmr_plant", "PlantModel": ".model"}


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
