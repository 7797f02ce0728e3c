"""`open_slave(name, spec)`: the `Slave` for one scenario instance's FMU.

Dispatch on the FMU's fmiVersion: `Fmi3Slave` (orchestrator/fmi3/slave.py) for
FMI 3.0; for FMI 2.0 `FmuSlaveStrings` (orchestrator/fmi3/fmi2_strings.py)
when it has String inputs or outputs, else `FmuSlave`
(orchestrator/fmi2_slave.py). Inside `SlavePool.reusing` (a campaign worker,
orchestrator/slave_pool.py) an instance kept from the previous run of the same
FMU files is handed out instead, with this run's parameters.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import slave_pool
from .fmi2_slave import FmuSlave
from .model_view import view_of
from .model_description import load_model_description

if TYPE_CHECKING:
    from .scenario import InstanceSpec
    from .slave import Slave


def _model_description(path: Path) -> Any | None:
    try:
        return load_model_description(path) if path.is_file() else None
    except Exception:   # unreadable: the slave's constructor reports it, naming the instance
        return None


def new_slave(name: str, spec: "InstanceSpec") -> "Slave":
    """A new (not yet instantiated) slave of the class the FMU's version calls for."""
    path = Path(spec.fmu)
    md = _model_description(path)
    if md is not None and view_of(md).is_fmi3:
        from .fmi3.slave import Fmi3Slave

        return Fmi3Slave(name, path, spec.parameters, model_description=md)
    if md is not None and any(v.type == "String" and v.causality in ("input", "output") for v in md.modelVariables):
        from .fmi3.fmi2_strings import FmuSlaveStrings

        return FmuSlaveStrings(name, spec.fmu, spec.parameters, model_description=md)
    return FmuSlave(name, spec.fmu, spec.parameters, model_description=md)


def open_slave(name: str, spec: "InstanceSpec") -> "Slave":
    """The slave of instance `name`: kept by the active `SlavePool`, else `new_slave`."""
    pool = slave_pool.active()
    if pool is None:
        return new_slave(name, spec)
    kept = pool.take(name, spec)
    if kept is not None:
        return kept
    return pool.keep(name, new_slave(name, spec))
