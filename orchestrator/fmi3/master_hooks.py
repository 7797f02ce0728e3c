"""What orchestrator/master.py, runner.py and engines/libcosim.py call for FMI 3.0
(each call is one delimited hook there; see docs/fmi3.md)."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from ..model_description import load_model_description
from .arrays import expand as expand_arrays
from .description import is_fmi3

if TYPE_CHECKING:
    from ..scenario import Scenario

__all__ = ["decode_recorded", "text_decoder", "expand_arrays", "refuse_on_libcosim"]


def _model_description(fmu: Path) -> Any | None:
    try:
        return load_model_description(Path(fmu))
    except Exception:   # unreadable: the slave that opens it reports it
        return None


def refuse_on_libcosim(scenario: "Scenario") -> None:
    """libcosim (libcosimpy 0.0.6, FMI Library) loads FMI 1.0/2.0 only; handing it an
    FMI 3.0 FMU crashes the process (tests/orchestrator/test_fmi3_engine.py), so refuse first."""
    fmi3 = []
    for name, spec in scenario.instances.items():
        path = Path(spec.fmu)
        md = _model_description(path) if path.is_file() else None
        if md is not None and is_fmi3(md):
            fmi3.append(f"{name} ({path.name})")
    if fmi3:
        raise ValueError(f"the libcosim engine cannot load FMI 3.0 FMUs: {', '.join(fmi3)}; "
                         "run this scenario with --engine ours")


def decode_recorded(columns: Mapping[str, Any], master: Any) -> dict:
    """The recorder's columns with String/Binary tokens turned into text (`opaque.decode_columns`)."""
    from .opaque import decode_columns, opaque_columns

    def type_of(full: str) -> str | None:
        inst, _, var = full.partition(".")
        s = master.slaves.get(inst)
        v = s.variables.get(var) if s is not None else None
        return v.type if v is not None else None

    kinds = opaque_columns([c for c in columns if c != "time"], type_of)
    return decode_columns(columns, kinds) if kinds else dict(columns)


def text_decoder(master: Any):
    """decode(column, tokens) -> texts for the results file's String/Binary columns
    (recorder.ParquetSink writes a chunk at a time)."""
    from .opaque import OPAQUE_TYPES, VALUES, text_of

    def decode(column: str, tokens: Any) -> list[str]:
        inst, _, var = column.partition(".")
        v = master.slaves[inst].variables[var]
        binary = v.type == "Binary"
        assert v.type in OPAQUE_TYPES
        return [text_of(VALUES.value(float(x), binary)) for x in tokens.tolist()]
    return decode
