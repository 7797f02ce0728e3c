"""An FMU's modelDescription as the run and the validator read it: fmpy's
ModelDescription, validated and cached per file (path, modification time and
size), and the one given for an instance instead of reading its file.

The one cache of the process: the scenario's validation, the slaves
(orchestrator/open_slave.py) and a campaign's trials (orchestrator/trial.py) all
read through it, so each FMU file is parsed once per process however many
instances, checks and trials use it (a rebuilt file is read again).
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription

_cache: dict[tuple[str, int, int], Any] = {}


def load_model_description(path: Path) -> "ModelDescription":
    """fmpy's ModelDescription of an .fmu (or modelDescription.xml / extracted
    directory), cached per file path and modification time."""
    from fmpy import read_model_description

    path = Path(path)
    stat = path.stat()
    key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
    if key not in _cache:
        # validated as the run reads it (slave.py: fmpy's default validate=True), so that
        # an FMU the run refuses is refused here, with its instance and file
        _cache[key] = read_model_description(str(path), validate=True)
    return _cache[key]


def given_model_description(given: Mapping[str, Any], name: str, fmu: Path) -> Any:
    """The ModelDescription given for an instance: keyed by its name, its FMU path or the FMU's stem."""
    for key in (name, str(fmu), fmu, fmu.stem):
        if key in given:
            return given[key]
    return None
