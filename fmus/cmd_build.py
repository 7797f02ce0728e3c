"""Build the four FMUs (KinematicController, DynamicController, SensorFusion, CfmmrPlant).

`cfmmr build [--out DIR] [--force] [--backend native|python] [--fmi 2|3] [NAME ...]` writes the
FMUs into DIR (default: $CFMMR_FMU_DIR, else the per-user cache folder of this
installation, fmus/cache.py; nothing is written into the current folder). A build is
skipped when the FMU there was built from the same inputs (a fingerprint
recorded in resources/cfmmr_build.json inside the FMU); a build that does happen
says so on stderr, since it takes seconds. DIR receives only the FMUs (the
builders' lock files and scratch stay in the cache).

Two interchangeable backends (BACKENDS, after python-can's BusABC/BACKENDS):

- **native** (default for K, D, S): C FMUs, fmus/native_fmu.py: the C cores
  of components/c under one generic FMI 2.0 framework (fmus/native/fmi2), with
  binaries/linux64, binaries/win64 where the mingw-w64 cross compiler is installed,
  and sources/ to build other platforms. A host needs nothing but the FMU.
  Written as <NAME>.fmu.
- **python**: the pythonfmu FMUs over the Python cores (fmus/python_fmu.py), for
  research on the algorithms. They need the Python environment they were built
  with. K, D, S are written as <NAME>.python.fmu, so both backends sit side by
  side in one folder; CfmmrPlant (PyBullet) is always this backend, as
  CfmmrPlant.fmu.

FMI version (`--fmi`, default 2): `--fmi 3` builds the native K, D, S as FMI 3.0
co-simulation FMUs from the same C sources and contract (fmus/native/fmi3), written
as <NAME>.fmi3.fmu beside the FMI 2.0 ones; the Python backend and CfmmrPlant are
FMI 2.0 only (refused with --fmi 3).

An FMU reference is a type name (its default backend), "<NAME>.python" or
"<NAME>.fmi3"; a scenario selects the Python-backed controllers with
fmu = "KinematicController.python", the FMI 3.0 native ones with
fmu = "KinematicController.fmi3" (docs/using-fmus.md). See docs/using-fmus.md for what each needs at run time.

N axles (docs/fmus.md): `cfmmr build --axles N` (N = 2 .. 8) builds KinematicController_<N>axles,
DynamicController_Naxle, SensorFusion_Naxle and the plant (build_naxle_plant); with --fmi 3
KinematicController_Naxle.fmi3 (n_axles and arrays) and the D and S .fmi3 instead.
"""
from __future__ import annotations

import argparse
import fcntl
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

PYTHON_SUFFIX = ".python"
FMI3_SUFFIX = ".fmi3"
FMI_VERSIONS = (2, 3)


@dataclass(frozen=True)
class Backend:
    """One way to turn a ModelSpec into an FMU."""

    name: str
    description: str
    fmi_version: int = 2

    def can_build(self, fmu_type: str) -> bool:
        from .contract import FMI3_ONLY_NAMES, NATIVE_NAMES, is_native

        # the N-axle controllers are native only, K with arrays FMI 3.0 only (docs/fmus.md)
        python = self.name == "python" and self.fmi_version == 2
        return (python and (fmu_type in NATIVE_NAMES or not is_native(fmu_type))) or \
            (self.name == "native" and is_native(fmu_type)
             and (self.fmi_version == 3 or fmu_type not in FMI3_ONLY_NAMES))

    def file_name(self, fmu_type: str) -> str:
        return f"{self.reference(fmu_type)}.fmu"

    def reference(self, fmu_type: str) -> str:
        """The FMU's name in a scenario: fmu_type, fmu_type.python or fmu_type.fmi3."""
        from .contract import NATIVE_NAMES

        if self.fmi_version == 3:
            return fmu_type + FMI3_SUFFIX
        return fmu_type + (PYTHON_SUFFIX if self.name == "python" and fmu_type in NATIVE_NAMES else "")

    def build(self, spec: Any, out_dir: Path, *, force: bool = False) -> Path:
        target = out_dir / self.file_name(spec.name)
        if self.name == "python":
            from .python_fmu import build

            return build(spec, out_dir, force=force, target=target)
        from .cache import lock_file
        from .contract import native_mapping
        from .native_fmu import build as build_native

        out_dir.mkdir(parents=True, exist_ok=True)
        with open(lock_file(out_dir), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            return build_native(spec, native_mapping(spec.name), out_dir, force=force, target=target,
                                fmi_version=self.fmi_version)


BACKENDS: dict[str, Backend] = {
    "native": Backend("native", "C FMU: linux64 + win64 binaries and sources, no Python needed"),
    "python": Backend("python", "pythonfmu FMU over the Python core, needs the build's Python"),
}
#: the native backend as FMI 3.0 (`--fmi 3`, references "<NAME>.fmi3")
NATIVE_FMI3 = Backend("native", "C FMU, FMI 3.0: x86_64-linux + x86_64-windows binaries and sources",
                      fmi_version=3)


def _with_fmi(backend: Backend, fmu_type: str, fmi: int | None) -> Backend:
    """backend for FMI version fmi (None: as chosen); ValueError where it has none."""
    if fmi is None or fmi == backend.fmi_version:
        return backend
    if fmi not in FMI_VERSIONS:
        raise ValueError(f"unknown FMI version {fmi!r}; known: {', '.join(map(str, FMI_VERSIONS))}")
    if fmi == 3 and backend.name == "native" and NATIVE_FMI3.can_build(fmu_type):
        return NATIVE_FMI3
    if fmi == 3:
        raise ValueError(f"{fmu_type} ({backend.name} backend) is built as FMI 2.0 only; "
                         f"--fmi 3 builds the native KinematicController, DynamicController, SensorFusion")
    raise ValueError(f"{fmu_type}{FMI3_SUFFIX} is the FMI 3.0 build; --fmi 2 contradicts it")


def default_backend(fmu_type: str) -> Backend:
    """native where the type has a C core, else python (the plant); an FMI 3.0-only
    type: its FMI 3.0 build."""
    if NATIVE_FMI3.can_build(fmu_type) and not BACKENDS["native"].can_build(fmu_type):
        return NATIVE_FMI3
    return BACKENDS["native"] if BACKENDS["native"].can_build(fmu_type) else BACKENDS["python"]


def parse_ref(ref: str, backend: str | None = None, fmi: int | None = None) -> tuple[str, Backend]:
    """'KinematicController' / '.python' / '.fmi3' -> (type, backend).
    An explicit backend applies where the type has it (the plant is always python);
    fmi=3 selects the FMI 3.0 native build (ValueError where there is none)."""
    from .contract import FMU_NAMES, NAXLE_NAMES, is_known, is_native

    fmu_type, chosen = ref, None
    if ref.endswith(PYTHON_SUFFIX):
        fmu_type, chosen = ref[: -len(PYTHON_SUFFIX)], BACKENDS["python"]
    elif ref.endswith(FMI3_SUFFIX) and is_native(ref[: -len(FMI3_SUFFIX)]):
        fmu_type, chosen = ref[: -len(FMI3_SUFFIX)], NATIVE_FMI3
    if not is_known(fmu_type):
        raise ValueError(f"unknown FMU type {ref!r}; known: {', '.join(FMU_NAMES + NAXLE_NAMES)}, "
                         f"KinematicController_<N>axles, CfmmrPlant_<N>axles (N = 2 .. 8) "
                         f"(add {PYTHON_SUFFIX} for the Python-backed controllers, {FMI3_SUFFIX} "
                         f"for the FMI 3.0 native ones)")
    if chosen is not None and not chosen.can_build(fmu_type):
        raise ValueError(f"{ref}: the N-axle controllers are native FMUs only (no {PYTHON_SUFFIX} build)")
    if chosen is None and backend is not None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
        chosen = BACKENDS[backend] if BACKENDS[backend].can_build(fmu_type) else default_backend(fmu_type)
    return fmu_type, _with_fmi(chosen or default_backend(fmu_type), fmu_type, fmi)


def is_project_ref(ref: str) -> bool:
    """A reference ensure_built can build: project_refs() and the N-axle FMUs
    (KinematicController_<N>axles, DynamicController_Naxle, SensorFusion_Naxle,
    CfmmrPlant_<N>axles, with .fmi3 for the native ones)."""
    try:
        parse_ref(ref)
    except ValueError:
        return False
    return True


def project_refs() -> tuple[str, ...]:
    """Every FMU reference `ensure_built` knows: the types, the '.python' and the
    '.fmi3' variants."""
    from .contract import FMU_NAMES, NATIVE_NAMES

    return (FMU_NAMES + tuple(n + PYTHON_SUFFIX for n in NATIVE_NAMES)
            + tuple(n + FMI3_SUFFIX for n in NATIVE_NAMES))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help="FMU types to build (default: all four; with --fmi 3 the three "
                             "controllers): KinematicController, DynamicController, SensorFusion, "
                             "CfmmrPlant; NAME.python for the Python-backed controllers, NAME.fmi3 "
                             "for the FMI 3.0 native ones")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="output folder (default: $CFMMR_FMU_DIR, else the per-user cache "
                             "that `cfmmr run` uses; `cfmmr build` prints it)")
    parser.add_argument("--force", action="store_true", help="rebuild even if up to date")
    parser.add_argument("--backend", choices=sorted(BACKENDS), default=None,
                        help="native (default for K, D, S: C FMUs) or python (pythonfmu, "
                             "written as NAME.python.fmu); CfmmrPlant is always python")
    parser.add_argument("--fmi", type=int, choices=FMI_VERSIONS, default=None,
                        help="FMI version (default 2); 3 builds the native controllers as FMI 3.0 "
                             "co-simulation FMUs, written as NAME.fmi3.fmu")
    parser.add_argument("--axles", type=int, default=None, metavar="N",
                        help="build the N-axle family instead (N = 2 .. 8): KinematicController_<N>axles, "
                             "DynamicController_Naxle, SensorFusion_Naxle and the plant CfmmrPlant_<N>axles "
                             "(docs/fmus.md)")


def axle_count_problem(n_axles: int) -> str:
    """'' for an axle count `cfmmr build --axles` builds, else why not."""
    from ..components.kinematic.arc import MAX_AXLES

    return "" if 2 <= n_axles <= MAX_AXLES else f"--axles must be from 2 to {MAX_AXLES}, got {n_axles}"


def naxle_refs(n_axles: int, fmi: int | None = None) -> list[str]:
    """The controllers of an N-axle chain, as references: K for N axles (FMI 3.0: the
    one K with the structural parameter n_axles), D and S with a role."""
    from .contract import FMI3_ONLY_NAMES, NAXLE_NAMES, kinematic_name

    if fmi == 3:
        return [n + FMI3_SUFFIX for n in (*FMI3_ONLY_NAMES, *NAXLE_NAMES)]
    return [kinematic_name(n_axles), *NAXLE_NAMES]


def build_naxle_plant(n_axles: int, out_dir: Path | None, *, force: bool = False) -> dict[str, Path]:
    """Build CfmmrPlant_<N>axles (FMI 2.0, the Python backend) where this installation
    has the N-axle plant (fmus.contract.PLANT_NAXLE_MODULE with spec_for(n_axles));
    {} where it has not, said on stderr."""
    from .contract import has_naxle_plant, plant_name

    if not has_naxle_plant():
        _say(f"cfmmr build: {plant_name(n_axles)} not built: the N-axle plant is not in this installation")
        return {}
    return ensure_built(out_dir, [plant_name(n_axles)], force=force)


def main(args: argparse.Namespace) -> int:
    from .native import BuildError

    axles = getattr(args, "axles", None)
    if axles is not None and (axle_count_problem(axles) or args.names):
        print(f"cfmmr build: {axle_count_problem(axles) or '--axles builds the N-axle family, name no FMU'}",
              file=sys.stderr)
        return 2
    fmi = getattr(args, "fmi", None)
    if args.out is not None and Path(args.out).exists() and not Path(args.out).is_dir():
        print(f"cfmmr build: --out {args.out} is a file, not a folder", file=sys.stderr)
        return 2
    try:
        names = naxle_refs(axles, fmi) if axles is not None else args.names or None
        built = ensure_built(args.out, names, force=args.force, backend=getattr(args, "backend", None), fmi=fmi)
        if axles is not None and fmi != 3:   # the plant is FMI 2.0 only
            built.update(build_naxle_plant(axles, args.out, force=args.force))
    except (BuildError, ValueError) as exc:
        print(f"cfmmr build: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, ValueError) else 1
    for name, path in built.items():
        print(f"{name}: {path}")
    return 0


def ensure_built(out_dir: Path | None = None, names: Iterable[str] | None = None, *,
                 force: bool = False, backend: str | None = None,
                 fmi: int | None = None) -> dict[str, Path]:
    """Build (if needed) the named FMUs into out_dir; return {reference: path to .fmu}.

    out_dir defaults to fmus.cache.default_fmu_dir() ($CFMMR_FMU_DIR or the per-user
    cache); a build that happens is announced on stderr; names (FMU types,
    "<type>.python" or "<type>.fmi3") default to all four types (with fmi=3: the
    three native controllers); backend ("native" or "python") overrides the
    default backend where the type has it; fmi=3 builds the native ones as FMI 3.0. Idempotent and safe to
    call from several processes at once (a lock file serializes builders; FMUs are
    replaced atomically). Raises ValueError for an unknown name or backend,
    fmus.native.BuildError when the machine cannot build (no C compiler; for the
    Python backend also no shared libpython, not Linux x86_64).
    """
    from .cache import default_fmu_dir
    from .contract import FMU_NAMES, NATIVE_NAMES, spec

    out = Path(out_dir) if out_dir is not None else default_fmu_dir()
    wanted = list((NATIVE_NAMES if fmi == 3 else FMU_NAMES) if names is None else names)
    parsed = [(ref, *parse_ref(ref, backend, fmi)) for ref in wanted]   # ValueError for an unknown name
    built = {}
    for ref, fmu_type, b in parsed:
        target = out / b.file_name(fmu_type)
        before = _stamp(target)
        if before is None:
            _say(f"cfmmr: building {target.name} into {out} (not there yet; takes seconds)")
        built[ref] = path = b.build(spec(fmu_type), out, force=force)
        if before is not None and _stamp(path) != before:
            _say(f"cfmmr: rebuilt {path} (its sources changed)" if not force else f"cfmmr: rebuilt {path}")
    return built


def _stamp(path: Path) -> tuple[int, int] | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return st.st_mtime_ns, st.st_ino


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def build_fmu(model: Any, out_dir: Path, *, force: bool = False) -> Path:
    """Build one Python-backed FMU from a ModelSpec into out_dir/<name>.fmu (fmus.python_fmu)."""
    from .python_fmu import build

    return build(model, Path(out_dir), force=force)
