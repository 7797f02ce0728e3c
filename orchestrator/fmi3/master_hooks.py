"""The slave factory the master calls: an `Fmi3Slave` for an FMI 3.0 FMU, else an
FMI 2.0 slave (docs/fmi3.md)."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..model_description import load_model_description

if TYPE_CHECKING:
    from ..scenario import InstanceSpec
    from ..slave import Slave

__all__ = ["make_slave"]


def _model_description(fmu: Path) -> Any | None:
    try:
        return load_model_description(Path(fmu))
    except Exception:   # unreadable: let FmuSlave report it as before
        return None


def make_slave(name: str, spec: "InstanceSpec") -> "Slave":
    """An `Fmi3Slave` for an FMI 3.0 FMU, else the FMI 2.0 `FmuSlave` (dispatch on fmiVersion)."""
    from ..slave import FmuSlave

    path = Path(spec.fmu)
    md = _model_description(path) if path.is_file() else None
    if md is not None and str(md.fmiVersion).startswith("3."):
        from .slave import Fmi3Slave

        return Fmi3Slave(name, path, spec.parameters, model_description=md)
    if md is not None and any(v.type == "String" and v.causality in ("input", "output") for v in md.modelVariables):
        from .fmi2_strings import FmuSlaveStrings

        return FmuSlaveStrings(name, spec.fmu, spec.parameters)
    return FmuSlave(name, spec.fmu, spec.parameters)
