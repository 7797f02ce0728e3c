"""Where a scenario's FMUs are: the project's FMUs by name in the FMU folder,
any other FMU by path; and the one function that builds the project FMUs (the
missing ones, and the stale ones whose sources changed since their build).

Loading a scenario never builds: whoever is about to run it (``cfmmr run``,
``validate``, the campaign, ``hil``) passes :func:`build_project_fmus` as the
``build`` argument of ``load_scenario`` (tests/orchestrator/test_config_build.py).
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

#: FMUs built by this project (fmus.cmd_build.ensure_built); any other FMU is given by path.
PROJECT_FMUS = ("KinematicController", "DynamicController", "SensorFusion", "CfmmrPlant")
#: K, D, S are native FMUs by default; "<name>.python" is the Python-backed build of a
#: controller (fmus.cmd_build: `cfmmr build --backend python`), e.g. fmu = "KinematicController.python".
PYTHON_BACKED_FMUS = tuple(f"{n}.python" for n in PROJECT_FMUS if n != "CfmmrPlant")
#: "<name>.fmi3" is the FMI 3.0 build of a native controller (`cfmmr build --fmi 3`),
#: e.g. fmu = "KinematicController.fmi3"; it runs through the FMI 3.0 import (docs/fmi3.md).
FMI3_FMUS = tuple(f"{n}.fmi3" for n in PROJECT_FMUS if n != "CfmmrPlant")


def is_project_fmu(ref: str) -> bool:
    """A reference fmus.cmd_build.ensure_built can build: fmus.cmd_build.project_refs() and the
    N-axle FMUs (``KinematicController_<N>axles``, ``DynamicController_Naxle``, ...,
    fmus.cmd_build.is_project_ref)."""
    if ref in PROJECT_FMUS or ref in PYTHON_BACKED_FMUS or ref in FMI3_FMUS:
        return True
    from ...fmus.cmd_build import is_project_ref

    return is_project_ref(ref)

#: builds the named project FMUs into a folder; raises when it cannot
Builder = Callable[[Sequence[str], Path], object]


def default_fmu_dir() -> Path:
    """$CFMMR_FMU_DIR, else the per-user cache folder of this installation's FMUs
    (fmus.cache, where `cfmmr build` puts them by default)."""
    from ...fmus.cache import default_fmu_dir as cached

    return cached()


def is_fmu_name(ref: str) -> bool:
    """An FMU name (looked up in the FMU folder) rather than a path: no slash, no .fmu suffix."""
    return not ("/" in ref or "\\" in ref or ref.lower().endswith(".fmu"))


def resolve_fmu(ref: str, base_dir: Path, fmu_dir: Path) -> Path:
    """An FMU name -> fmu_dir/<name>.fmu; anything with a slash or a .fmu
    suffix is a path, relative to the scenario file that names it."""
    if not is_fmu_name(ref):
        path = Path(ref).expanduser()
        return path if path.is_absolute() else (base_dir / path)
    return fmu_dir / f"{ref}.fmu"


def build_project_fmus(names: Sequence[str], fmu_dir: Path) -> None:
    """Build the named project FMUs into ``fmu_dir`` (fmus.cmd_build.ensure_built:
    skipped when an up-to-date build is there)."""
    from ...fmus.cmd_build import ensure_built

    ensure_built(Path(fmu_dir), list(names))


def try_build(build: Builder, names: Sequence[str], fmu_dir: Path) -> str | None:
    """Run ``build``; None if done, else why it failed (a Problem's text, not a traceback)."""
    try:
        build(list(names), Path(fmu_dir))
    except ImportError as exc:
        return f"the FMU builder is not available ({exc})"
    except Exception as exc:  # a build failure must become a Problem, not a traceback
        return f"building {', '.join(names)} failed: {type(exc).__name__}: {exc}"
    return None
