"""Where the project FMUs live when no folder is named: a per-user cache.

`default_fmu_dir()` is ``$CFMMR_FMU_DIR`` when set, else
``<cache>/cfmmr/fmus/<key>/`` with ``<cache>`` the platform's per-user cache
folder (``$XDG_CACHE_HOME``, else ``~/.cache``; ``~/Library/Caches`` on macOS,
``%LOCALAPPDATA%`` on Windows) and ``<key>`` the build fingerprint of this
installation: the package version, the Python that runs it (a Python-backed FMU
loads the Python that built it) and every file the FMUs are built from
(components/, fmus/, plant/). Two checkouts or two virtual environments
therefore never rebuild each other's FMUs, and running from any folder writes
nothing there (no ``./build/fmus``). Each FMU's own fingerprint (its
resources/cfmmr_build.json) still decides whether it is up to date.

The N-axle FMUs key on N by their file: K for N axles is its own type,
``KinematicController_<N>axles.fmu`` (and ``CfmmrPlant_<N>axles.fmu``), whose
fingerprint hashes its N-sized description; D and S with a role are one FMU for
every N. The FMUs of several N sit side by side in one folder, and building one
N leaves the others up to date (tests/fmus/test_naxle_fmus.py::
test_cli_build_axles_builds_the_family_and_refuses_a_count_outside_2_to_8).

`scratch_dir()` holds what a build needs besides its output (the builders' lock
files, the compiled pythonfmu shim), so that ``cfmmr build --out DIR`` leaves
only the FMUs in DIR.
"""
from __future__ import annotations

import hashlib
import os
import sys
from functools import lru_cache
from pathlib import Path

#: the folders of the package the FMUs are built from (their files are the cache key)
SOURCE_FOLDERS = ("components", "fmus", "plant")
_PACKAGE_ROOT = Path(__file__).resolve().parents[1]


def cache_root() -> Path:
    """<the platform's per-user cache folder>/cfmmr."""
    if sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    elif os.name == "nt":
        base = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "cfmmr"


@lru_cache(maxsize=1)
def build_key() -> str:
    """16 hex digits: version, Python executable and the FMUs' source files."""
    from importlib import metadata

    try:
        version = metadata.version("cfmmr")
    except metadata.PackageNotFoundError:
        version = "0+unknown"
    h = hashlib.sha256(f"{version}\0{sys.executable}\0{sys.version}\0".encode())
    for folder in SOURCE_FOLDERS:
        for p in sorted((_PACKAGE_ROOT / folder).rglob("*")):
            if p.is_file() and "__pycache__" not in p.parts and p.suffix not in (".pyc", ".o", ".so"):
                h.update(str(p.relative_to(_PACKAGE_ROOT)).encode() + b"\0" + p.read_bytes())
    return f"{version.replace('+', '_')}-{h.hexdigest()[:16]}"


def default_fmu_dir() -> Path:
    """$CFMMR_FMU_DIR, else the per-user cache folder of this installation's FMUs."""
    env = os.environ.get("CFMMR_FMU_DIR")
    return Path(env) if env else cache_root() / "fmus" / build_key()


def scratch_dir() -> Path:
    """Build scratch (locks, the compiled shim), never inside an output folder."""
    return cache_root() / "scratch"


def lock_file(out_dir: Path) -> Path:
    """The lock serializing builders of one output folder (by its absolute path)."""
    key = hashlib.sha256(str(Path(out_dir).resolve()).encode()).hexdigest()[:16]
    path = scratch_dir() / "locks" / f"{key}.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    return path
