"""docs/interfaces.md lists exactly the variables each FMU type declares
(fmus/models/<type>/description.py), with their causality, type, unit, start value
and contract flag, so the page cannot drift from the contract in code."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from cfmmr.fmus.contract import FMU_NAMES, NAXLE_NAMES, kinematic_name, spec

DOC = Path(__file__).resolve().parents[2] / "docs" / "interfaces.md"
_ROW = re.compile(r"^\| `([^`]+)` \| (\w+) \| (\w+) \| ([^|]*) \| ([^|]*) \| [^|]* \| (v1|added) \|")


def _start_text(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def _rows_by_section() -> dict[str, list[tuple[str, ...]]]:
    rows: dict[str, list[tuple[str, ...]]] = {}
    section = ""
    for line in DOC.read_text(encoding="utf-8").splitlines():
        if line.startswith("## "):
            section = line[3:].strip()
        m = _ROW.match(line)
        if m:
            rows.setdefault(section, []).append(tuple(g.strip() for g in m.groups()))
    return rows


#: section -> the FMU type its table lists (K for N axles: the page's table is N = 3)
SECTIONS = {**{n: n for n in FMU_NAMES + NAXLE_NAMES}, "KinematicController_<N>axles": kinematic_name(3)}


@pytest.mark.parametrize("section", SECTIONS)
def test_the_page_lists_every_declared_variable_as_declared(section: str) -> None:
    documented = _rows_by_section().get(section)
    assert documented, f"docs/interfaces.md has no variable table under '## {section}'"
    declared = [(v.name, v.causality, v.type, v.unit or "-", _start_text(v.start),
                 "v1" if v.contract else "added") for v in spec(SECTIONS[section]).variables]
    assert documented == declared

