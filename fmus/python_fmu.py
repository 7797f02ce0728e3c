"""Assemble one Python-backed FMU (FMI 2.0 CS, linux64, pythonfmu) from a ModelSpec
(the `python` backend of fmus.cmd_build; the native one is fmus/native_fmu.py).

Layout of <name>.fmu:

    modelDescription.xml                      fmus.modeldescription, from the spec
    binaries/linux64/<name>.so                the shim (fmus/native/cfmmr_shim.c)
    resources/cfmmr_native/libpythonfmu-export.so   pythonfmu's binary (the shim forwards to it)
    resources/slavemodule.txt, <slave module>.py    pythonfmu's entry point (unique per build)
    resources/<name>.json                     the spec, read by fmus.runtime.slave
    resources/cfmmr_python.cfg                interpreter to start in a non-Python host, GUID,
                                              the runtime module the shim's fast path calls
    resources/cfmmr_build.json                fingerprint of what the FMU was built from
    resources/pythonfmu/                      pythonfmu's Python side
    resources/cfmmr_<fp>/{fmus/runtime, components, plant ...}   the project code it runs
    resources/**/__pycache__/*.pyc            its bytecode for the build's interpreter

The project code goes in under a package name derived from the fingerprint
(`cfmmr_<first 16 hex digits>`), not as `cfmmr`: the package's own modules import
each other relatively, so the copy runs as it is, and two builds, or an FMU and the
installed cfmmr, never share modules in one Python process
(tests/fmus/test_build.py::test_two_builds_coexist_in_one_process).

The fingerprint hashes the spec, every shipped file, the shim source, pythonfmu's
binary and the interpreter; the GUID is derived from it, and the zip is written
with fixed timestamps, so the same inputs give the same FMU byte for byte.

The bytecode (`_bytecode`) is checked-hash .pyc (PEP 552): the interpreter uses it
only while the source beside it hashes the same, so an edited resource is still
compiled from its source; it spares every process that instantiates the FMU
compiling the shipped sources (a few tenths of a second per campaign worker and
per `cfmmr run`). It is compiled in a fresh interpreter with a fixed hash seed and
a fixed file order, so that it is the same bytes in every build.
"""
from __future__ import annotations

import fcntl
import hashlib
import importlib.metadata
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path

from .modeldescription import model_description
from .native import BuildError, PLATFORM, SHIM_SOURCE, compile_shim, pythonfmu_binary, pythonfmu_package, python_config
from .runtime.spec import ModelSpec

FORMAT = 1
_NAMESPACE = uuid.UUID("6f1c2a4e-9b0d-4c1e-8a57-0c3f6f2d9e11")
_SKIP_DIRS = {"__pycache__", "tests", ".pytest_cache"}
_SKIP_SUFFIXES = {".pyc", ".pyo"}


def _package_dir(name: str) -> Path:
    found = importlib.util.find_spec(name)
    if found is None or not found.submodule_search_locations:
        raise BuildError(f"package {name!r} needed by the FMU is not importable")
    return Path(next(iter(found.submodule_search_locations)))


# The installed package's name (cfmmr); a build ships it as vendored_name(fp).
ROOT_PACKAGE = __package__.split(".")[0]
_PROJECT = "cfmmr/"  # arcname prefix of the project's files before vendoring


def _package_files(name: str) -> list[tuple[str, Path]]:
    root = _package_dir(f"{ROOT_PACKAGE}.{name}")
    files = []
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root)
        if p.is_file() and not (_SKIP_DIRS & set(rel.parts)) and p.suffix not in _SKIP_SUFFIXES:
            files.append((f"{_PROJECT}{name}/{rel.as_posix()}", p))
    return files


def shipped_files(spec: ModelSpec) -> list[tuple[str, Path]]:
    """(path under resources/, source file) of the Python code the FMU runs; the
    project's files are under cfmmr/, which build() renames to vendored_name()."""
    fmus_dir = Path(__file__).parent
    files = [(f"pythonfmu/{p.name}", p) for p in sorted(pythonfmu_package().glob("*.py"))]
    files.append((f"{_PROJECT}__init__.py", _package_dir(ROOT_PACKAGE) / "__init__.py"))
    files.append((f"{_PROJECT}fmus/__init__.py", fmus_dir / "__init__.py"))
    files += [(f"{_PROJECT}fmus/runtime/{p.name}", p) for p in sorted((fmus_dir / "runtime").glob("*.py"))]
    for pkg in spec.packages:
        files += _package_files(pkg)
    return files


def vendored_name(fp: str) -> str:
    """The package name a build's project code runs under inside the FMU."""
    return f"cfmmr_{fp[:16]}"


def _vendored(arc: str, package: str) -> str:
    return package + "/" + arc[len(_PROJECT):] if arc.startswith(_PROJECT) else arc


def _check_core(spec: ModelSpec) -> None:
    module, _, cls = spec.core.partition(":")
    try:
        found = importlib.util.find_spec(f"{ROOT_PACKAGE}.{module}")
    except ModuleNotFoundError:
        found = None
    if found is None:
        raise BuildError(f"{spec.name}: core module {module} not found (is it written yet?)")
    if module.split(".")[0] not in spec.packages:
        raise BuildError(f"{spec.name}: core {spec.core} is outside the shipped packages {spec.packages}")


def _slave_source(spec: ModelSpec, package: str) -> str:
    return (f'"""Generated by cfmmr.fmus.python_fmu: entry point of the {spec.name} FMU (pythonfmu loads it)."""\n'
            f"from {package}.fmus.runtime import slave as _runtime\n\n"
            "_runtime.hold_module_dict(globals())  # balances pythonfmu's findClass (see slave.py)\n\n\n"
            f"class {spec.name}(_runtime.CoreSlave):\n"
            f'    spec_file = "{spec.name}.json"\n')


def fingerprint(spec: ModelSpec, files: list[tuple[str, Path]], shim: Path) -> str:
    h = hashlib.sha256()

    def add(label: str, data: bytes) -> None:
        h.update(label.encode() + b"\0" + len(data).to_bytes(8, "little") + data)

    add("format", str(FORMAT).encode())
    add("spec", spec.to_json().encode())
    add("python", json.dumps(python_config(), sort_keys=True).encode())
    add("shim-source", SHIM_SOURCE.read_bytes())
    add("shim", shim.read_bytes())
    add("pythonfmu", pythonfmu_binary().read_bytes())
    for arc, src in files:
        add(arc, src.read_bytes())
    return h.hexdigest()


def recorded_fingerprint(fmu: Path) -> str | None:
    try:
        with zipfile.ZipFile(fmu) as z:
            return json.loads(z.read("resources/cfmmr_build.json"))["fingerprint"]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


# Compiles the sources named on stdin (one path per line, relative to the working
# folder) to checked-hash .pyc beside them, each showing its arcname as its file name.
_COMPILE = """
import importlib.util, py_compile, sys
for rel in sys.stdin.read().split():
    py_compile.compile(rel, cfile=importlib.util.cache_from_source(rel), dfile=rel, doraise=True,
                       invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
"""


def _bytecode(sources: list[tuple[str, bytes]]) -> list[tuple[str, bytes]]:
    """(arcname, .pyc bytes) of each (arcname, source) ending in .py, compiled by
    this interpreter in a fresh process (PYTHONHASHSEED=0: set and frozenset
    constants are marshalled in hash order)."""
    py = sorted((arc, data) for arc, data in sources if arc.endswith(".py"))
    with tempfile.TemporaryDirectory(prefix="cfmmr-pyc-") as tmp:
        for arc, data in py:
            path = Path(tmp, arc)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")} | {"PYTHONHASHSEED": "0"}
        res = subprocess.run([sys.executable, "-c", _COMPILE], input="\n".join(a for a, _ in py),
                             capture_output=True, text=True, cwd=tmp, env=env)
        if res.returncode != 0:
            raise BuildError(f"compiling the FMU's Python sources failed:\n{res.stderr.strip()}")
        out = []
        for arc, _ in py:
            cache = importlib.util.cache_from_source(arc)
            out.append((Path(cache).as_posix(), Path(tmp, cache).read_bytes()))
        return out


def write_entry(z: zipfile.ZipFile, arcname: str, data: bytes, executable: bool = False,
                compresslevel: int | None = None) -> None:
    """One FMU archive entry with a fixed timestamp and mode (reproducible builds)."""
    info = zipfile.ZipInfo(arcname, date_time=(1980, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = (0o755 if executable else 0o644) << 16
    z.writestr(info, data, compresslevel=compresslevel)


def build(spec: ModelSpec, out_dir: Path, *, force: bool = False, target: Path | None = None) -> Path:
    """Build spec into target (default out_dir/<spec.name>.fmu) unless it is up to
    date; return its path."""
    _check_core(spec)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = target or out_dir / f"{spec.name}.fmu"
    from .cache import lock_file, scratch_dir

    # lock and shim in the user's cache: `--out DIR` gets the FMUs and nothing else
    with open(lock_file(out_dir), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        shim = compile_shim(scratch_dir() / "native")
        files = shipped_files(spec)
        fp = fingerprint(spec, files, shim)
        if not force and target.exists() and recorded_fingerprint(target) == fp:
            return target
        guid = "{" + str(uuid.uuid5(_NAMESPACE, fp)) + "}"
        # generationTool keeps the module's former name (as fmus.native_fmu does)
        tool = f"cfmmr fmus.builder {FORMAT} (pythonfmu {importlib.metadata.version('pythonfmu')})"
        package = vendored_name(fp)
        slave_module = f"{spec.slave_module}_{fp[:16]}"
        pycfg = python_config()
        cfg_text = ("".join(f"{k}={v}\n" for k, v in pycfg.items()) + f"guid={guid}\n"
                    + f"runtime={package}.fmus.runtime.slave\n")
        tmp = out_dir / f".{spec.name}.{os.getpid()}.fmu"
        try:
            with zipfile.ZipFile(tmp, "w") as z:
                write_entry(z, "modelDescription.xml", model_description(spec, guid, tool))
                write_entry(z, f"binaries/{PLATFORM}/{spec.name}.so", shim.read_bytes(), executable=True)
                write_entry(z, "resources/cfmmr_native/libpythonfmu-export.so",
                       pythonfmu_binary().read_bytes(), executable=True)
                write_entry(z, "resources/slavemodule.txt", slave_module.encode())
                slave = (f"resources/{slave_module}.py", _slave_source(spec, package).encode())
                write_entry(z, *slave)
                write_entry(z, f"resources/{spec.name}.json", spec.to_json().encode())
                write_entry(z, "resources/cfmmr_python.cfg", cfg_text.encode())
                write_entry(z, "resources/cfmmr_build.json", json.dumps(
                    {"fingerprint": fp, "format": FORMAT, "generation_tool": tool, "python": pycfg,
                     "package": package, "files": [_vendored(arc, package) for arc, _ in files]},
                    indent=1).encode())
                sources = [slave]
                for arc, src in files:
                    sources.append((f"resources/{_vendored(arc, package)}", src.read_bytes()))
                    write_entry(z, *sources[-1])
                for arc, data in _bytecode(sources):
                    write_entry(z, arc, data)
            os.replace(tmp, target)
        finally:
            tmp.unlink(missing_ok=True)
    return target
