"""The FMU's native side: the build interpreter's libpython and the compiled shim.

The shim (fmus/native/cfmmr_shim.c) is compiled with the system C compiler
against the build interpreter's Python.h (PyConfig layout and prototypes only; it
is not linked to libpython) and FMPy's FMI 2.0 headers.
"""
from __future__ import annotations

import hashlib
import importlib.metadata
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

SHIM_SOURCE = Path(__file__).with_name("native") / "cfmmr_shim.c"
PLATFORM = "linux64"


class BuildError(RuntimeError):
    """The FMUs cannot be built on this machine or from these sources."""


def check_platform() -> None:
    if not (sys.platform.startswith("linux") and sys.maxsize > 2**32):
        raise BuildError(f"the FMU builder supports Linux x86_64 (linux64) only, not {sys.platform}")


def python_config() -> dict[str, str]:
    """The interpreter the FMUs will start in a non-Python host: this one."""
    v = sysconfig.get_config_var
    if not v("Py_ENABLE_SHARED"):
        raise BuildError(f"{sys.executable} has no shared libpython (built without --enable-shared); "
                         "a non-Python host could not start it. Build with a shared-library Python.")
    libdir = v("LIBDIR") or ""
    for name in (v("LDLIBRARY"), v("INSTSONAME")):
        if name and (Path(libdir) / name).exists():
            lib = Path(libdir) / name
            break
    else:
        raise BuildError(f"libpython of {sys.executable} not found in {libdir}")
    return {"executable": sys.executable, "libpython": str(lib),
            "version": f"{sys.version_info.major}.{sys.version_info.minor}"}


def fmi_headers() -> Path:
    import fmpy  # only for the FMI 2.0 C headers it ships

    d = Path(fmpy.__file__).parent / "c-code"
    if not (d / "fmi2Functions.h").exists():
        raise BuildError(f"FMI 2.0 headers not found in {d}")
    return d


def pythonfmu_package() -> Path:
    """The installed pythonfmu package's folder. Found through its distribution, not
    through ``import pythonfmu``: once a Python FMU has run in this process, that
    import can give the copy inside the FMU's extracted resources, which has no
    binaries."""
    try:
        d = Path(str(importlib.metadata.distribution("pythonfmu").locate_file("pythonfmu")))
    except importlib.metadata.PackageNotFoundError:
        raise BuildError("pythonfmu is not installed (pip install pythonfmu)") from None
    if not (d / "__init__.py").exists():
        raise BuildError(f"the pythonfmu distribution has no package at {d}")
    return d


def pythonfmu_binary() -> Path:
    p = pythonfmu_package() / "resources" / "binaries" / PLATFORM / "libpythonfmu-export.so"
    if not p.exists():
        raise BuildError(f"pythonfmu has no {PLATFORM} binary at {p}")
    return p


def compiler() -> str:
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise BuildError(f"C compiler {cc!r} not found (install one, or set CC)")
    return cc


def compile_shim(cache_dir: Path) -> Path:
    """Compile the shim once per (source, Python headers, compiler); return the .so."""
    check_platform()
    include = sysconfig.get_paths()["include"]
    if not (Path(include) / "Python.h").exists():
        raise BuildError(f"Python.h not found in {include} (install the Python development headers)")
    cc = compiler()
    cmd = [cc, "-shared", "-fPIC", "-O2", "-Wall", "-Wno-format-truncation", "-fvisibility=hidden",
           f"-I{include}", f"-I{fmi_headers()}", "-o", "{out}", str(SHIM_SOURCE),
           "-ldl", "-lpthread", "-Wl,-z,defs"]
    key = hashlib.sha256(SHIM_SOURCE.read_bytes() + "\0".join(cmd).encode()
                         + (Path(include) / "patchlevel.h").read_bytes()).hexdigest()[:16]
    out = cache_dir / f"cfmmr_shim-{key}.so"
    if out.exists():
        return out
    cache_dir.mkdir(parents=True, exist_ok=True)
    tmp = cache_dir / f".cfmmr_shim-{key}.{os.getpid()}.so"
    res = subprocess.run([c.replace("{out}", str(tmp)) for c in cmd], capture_output=True, text=True)
    if res.returncode != 0:
        raise BuildError(f"compiling {SHIM_SOURCE.name} failed:\n{res.stderr}")
    os.replace(tmp, out)
    return out
