"""Assemble one native FMU (FMI 2.0 or FMI 3.0 CS, C, no Python) from a ModelSpec.

Layout of <name>.fmu (FMI 2.0, the default):

    modelDescription.xml            fmus.modeldescription, from the spec, with
                                    needsExecutionTool="false" and <SourceFiles>
    binaries/linux64/<name>.so      gcc
    binaries/win64/<name>.dll       x86_64-w64-mingw32-gcc, where it is installed
    sources/framework.c             the FMI 2.0 API layer (fmus/native/fmi2)
    sources/model.h                 the model interface of the framework (fmus/native)
    sources/framework_common.h      the version-neutral framework under both API layers (fmus/native)
    sources/<model>.c               the model's mapping (fmus/native/models)
    sources/model_variables.h       generated from the contract (fmus.cgen)
    sources/cfmmr_*.c, cfmmr_*.h    the C core (components/c) it wraps
    resources/cfmmr_build.json      fingerprint of what the FMU was built from

Every file under sources/ is flat (one folder, `#include "x.h"`), so any host can
build the binary from the FMU alone: fmpy.build.build_platform_binary, or
`cc -shared -fPIC -I<FMI 2.0 headers> -Isources sources/*.c -lm`.

The FMI 3.0 build (fmi_version=3, `cfmmr build --fmi 3`, written as
<name>.fmi3.fmu) has the same layout with the FMI 3.0 framework
(fmus/native/fmi3/framework.c) in sources/, the modelDescription of
fmus.modeldescription3, sources/buildDescription.xml instead of <SourceFiles>,
and the FMI 3.0 platform folders binaries/x86_64-linux and binaries/x86_64-windows.
model.h, the model's mapping, model_variables.h and the C core are the same files.

The fingerprint hashes the spec, the mapping, every source, the compile
commands and the compilers' versions; the GUID is derived from it and compiled
into the binary (model_variables.h), and the zip is written with fixed
timestamps, so the same inputs give the same FMU.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
import uuid
import zipfile
from pathlib import Path

from . import modeldescription3
from .python_fmu import recorded_fingerprint, write_entry
from .cgen import GUID_PLACEHOLDER, NativeMapping, model_variables_header
from .modeldescription import model_description
from .native import BuildError
from .runtime.spec import ModelSpec
from .toolchain import Platform, available_platforms, fmi_include

FORMAT = 1
_NAMESPACE = uuid.UUID("0b7d6a43-52f1-4c0e-9a36-e3f1d5a8c2b4")
_HERE = Path(__file__).parent
NATIVE_DIR = _HERE / "native"
#: the generic framework of each FMI version; model.h (NATIVE_DIR) is shared
FRAMEWORK_DIRS = {2: NATIVE_DIR / "fmi2", 3: NATIVE_DIR / "fmi3"}
#: FMI 2.0 binaries/ folder -> the FMI 3.0 platform tuple (FMI 3.0 2.5.1.4)
FMI3_PLATFORM = {"linux64": "x86_64-linux", "win64": "x86_64-windows"}
MODELS_DIR = _HERE / "native" / "models"
CORES_DIR = _HERE.parent / "components" / "c"
_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)


def core_files(mapping: NativeMapping, cores_dir: Path = CORES_DIR) -> list[Path]:
    """The core's header and every core file it needs: the local includes of its
    headers and sources, followed transitively, and each header's .c twin."""
    todo, seen = [cores_dir / mapping.header], []
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        if not path.is_file():
            raise BuildError(f"C core file {path} not found (is the {mapping.core} core written yet?)")
        seen.append(path)
        twin = path.with_suffix(".c")
        if path.suffix == ".h" and twin.is_file():
            todo.append(twin)
        for name in _INCLUDE.findall(path.read_text()):
            candidate = cores_dir / name
            if candidate.is_file():
                todo.append(candidate)
    return sorted(seen)


def source_files(mapping: NativeMapping, fmi_version: int = 2) -> dict[str, bytes]:
    """name under sources/ -> content, except the generated model_variables.h."""
    files = {"framework.c": (FRAMEWORK_DIRS[fmi_version] / "framework.c").read_bytes(),
             "model.h": (NATIVE_DIR / "model.h").read_bytes(),
             "framework_common.h": (NATIVE_DIR / "framework_common.h").read_bytes(),
             mapping.model_source: (MODELS_DIR / mapping.model_source).read_bytes()}
    for path in core_files(mapping):
        if path.name in files:
            raise BuildError(f"core file {path.name} clashes with a framework file")
        files[path.name] = path.read_bytes()
    return files


def fingerprint(spec: ModelSpec, mapping: NativeMapping, files: dict[str, bytes],
                platforms: list[Platform], fmi_version: int = 2) -> str:
    h = hashlib.sha256()

    def add(label: str, data: bytes) -> None:
        h.update(label.encode() + b"\0" + len(data).to_bytes(8, "little") + data)

    add("format", str(FORMAT).encode())
    if fmi_version != 2:  # FMI 2.0 fingerprints stay what they were
        add("fmi", str(fmi_version).encode())
    add("spec", spec.to_json().encode())
    add("mapping", repr(mapping).encode())
    for name in sorted(files):
        add(name, files[name])
    for p in platforms:
        add(p.name, (p.version() + "\0" + " ".join(p.command([Path("x.c")], [Path("i")], Path("o")))).encode())
    return h.hexdigest()


def _write(z: zipfile.ZipFile, arcname: str, data: bytes, executable: bool = False) -> None:
    write_entry(z, arcname, data, executable, compresslevel=9)


def platform_folder(p: Platform, fmi_version: int = 2) -> str:
    """binaries/<folder> of platform p: linux64/win64 (FMI 2.0), x86_64-linux/-windows (FMI 3.0)."""
    return p.name if fmi_version == 2 else FMI3_PLATFORM[p.name]


def compile_sources(name: str, sources: dict[str, bytes], platforms: list[Platform],
                    fmi_version: int = 2) -> dict[str, bytes]:
    """binaries/<platform>/<name><suffix> -> the compiled library, for each platform."""
    out = {}
    with tempfile.TemporaryDirectory(prefix="cfmmr_native_") as tmp:
        src = Path(tmp) / "sources"
        src.mkdir()
        for fname, data in sources.items():
            (src / fname).write_bytes(data)
        c_files = sorted(Path("sources") / f for f in sources if f.endswith(".c"))
        for p in platforms:
            lib = Path(f"{name}{p.suffix}")
            p.compile(c_files, [Path("sources"), fmi_include()], lib, cwd=Path(tmp))
            out[f"binaries/{platform_folder(p, fmi_version)}/{name}{p.suffix}"] = (Path(tmp) / lib).read_bytes()
    return out


def build(spec: ModelSpec, mapping: NativeMapping, out_dir: Path, *, force: bool = False,
          target: Path | None = None, fmi_version: int = 2) -> Path:
    """Build the native FMU of spec (FMI 2.0, or FMI 3.0 with fmi_version=3) into
    target (default out_dir/<name>.fmu) unless it is up to date; return its path.
    The caller holds the build lock."""
    if fmi_version not in FRAMEWORK_DIRS:
        raise ValueError(f"FMI version {fmi_version!r}: the native FMUs are built for FMI 2 or 3")
    out_dir.mkdir(parents=True, exist_ok=True)
    target = target or out_dir / f"{spec.name}.fmu"
    platforms = available_platforms()
    files = source_files(mapping, fmi_version)
    files["model_variables.h"] = model_variables_header(spec, mapping).encode()
    fp = fingerprint(spec, mapping, files, platforms, fmi_version)
    if not force and target.exists() and recorded_fingerprint(target) == fp:
        return target
    guid = "{" + str(uuid.uuid5(_NAMESPACE, fp)) + "}"
    files["model_variables.h"] = files["model_variables.h"].replace(GUID_PLACEHOLDER.encode(), guid.encode())
    binaries = compile_sources(spec.name, files, platforms, fmi_version)
    # generationTool keeps the module's former name: the modelDescriptions stay byte-identical
    tool = f"cfmmr fmus.native_builder {FORMAT} ({', '.join(p.version() for p in platforms)})"
    c_sources = tuple(sorted(f for f in files if f.endswith(".c")))
    if fmi_version == 3:
        description = modeldescription3.model_description(spec, guid, tool)
        files["buildDescription.xml"] = modeldescription3.build_description(spec, c_sources)
    else:
        description = model_description(spec, guid, tool, source_files=c_sources)
    tmp = out_dir / f".{spec.name}.{os.getpid()}.fmu"
    try:
        with zipfile.ZipFile(tmp, "w") as z:
            _write(z, "modelDescription.xml", description)
            for arc, data in binaries.items():
                _write(z, arc, data, executable=True)
            for fname in sorted(files):
                _write(z, f"sources/{fname}", files[fname])
            _write(z, "resources/cfmmr_build.json", json.dumps(
                {"fingerprint": fp, "format": FORMAT, "backend": "native", "fmi_version": fmi_version,
                 "generation_tool": tool, "platforms": [platform_folder(p, fmi_version) for p in platforms],
                 "sources": sorted(files)}, indent=1).encode())
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
    return target
