"""C compilers of the native FMUs, one per FMI 2.0 platform.

linux64: the system C compiler ($CC, else cc); win64: the mingw-w64 cross
compiler (Debian package gcc-mingw-w64-x86-64), used where it is installed.
Both build the same sources/ the FMU ships, with the FMI 2.0 headers FMPy
carries (fmus.native.fmi_headers). Flags: C99, -Os without floating-point
contraction (the cores must match their Python twins to 1e-9, which a fused
multiply-add would not break but makes platform-dependent), hidden symbols but
the fmi2 API, unused sections dropped and symbols stripped (size: at most 100 KB
per FMU with both platforms and sources, docs/using-fmus.md).
"""
from __future__ import annotations

import functools
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from .native import BuildError, fmi_headers

# -Os, not -O2: the same IEEE operations (no -ffast-math, no contraction), 15-20 %
# smaller binaries; no unwind tables (C only, nothing unwinds through it).
_COMMON = ("-std=c99", "-Os", "-ffp-contract=off", "-Wall", "-Wextra", "-Wno-unused-parameter",
           "-fno-asynchronous-unwind-tables", "-ffunction-sections", "-fdata-sections",
           "-Wl,--gc-sections", "-s", "-shared")


@functools.lru_cache(maxsize=None)
def _compiler_version(compiler: str) -> str:
    # once per compiler and process: every native FMU's up-to-date check asks
    res = subprocess.run([compiler, "--version"], capture_output=True, text=True)
    return res.stdout.splitlines()[0] if res.returncode == 0 and res.stdout else compiler


@dataclass(frozen=True)
class Platform:
    """One FMI 2.0 binaries/<name> folder and the compiler that fills it."""

    name: str
    compiler_env: str       # environment variable that overrides the compiler
    default_compiler: str
    suffix: str             # shared-library suffix
    flags: tuple[str, ...]  # platform flags besides _COMMON
    libs: tuple[str, ...]

    @property
    def compiler(self) -> str:
        return os.environ.get(self.compiler_env) or self.default_compiler

    def available(self) -> bool:
        return shutil.which(self.compiler) is not None

    def version(self) -> str:
        """The compiler's identification (part of a build's fingerprint)."""
        return _compiler_version(self.compiler)

    def command(self, sources: list[Path], include: list[Path], out: Path) -> list[str]:
        return [self.compiler, *_COMMON, *self.flags, *[f"-I{d}" for d in include],
                *map(str, sources), "-o", str(out), *self.libs]

    def compile(self, sources: list[Path], include: list[Path], out: Path, cwd: Path | None = None) -> None:
        """Compile; with cwd, relative paths there (nothing of a temporary folder's
        name ends up in the binary: the same inputs give the same bytes)."""
        res = subprocess.run(self.command(sources, include, out), capture_output=True, text=True, cwd=cwd)
        if res.returncode != 0:
            raise BuildError(f"compiling {out.name} for {self.name} with {self.compiler} failed:\n"
                             f"{res.stderr.strip()}")


LINUX64 = Platform("linux64", "CC", "cc", ".so",
                   ("-fPIC", "-fvisibility=hidden", "-Wl,-z,defs", "-Wl,--build-id=none"), ("-lm",))
# -static-libgcc: the DLL must not need the cross toolchain's libgcc at run time;
# msvcrt's printf (not mingw's ANSI one, 30 KB) formats the log messages; no link
# time stamp in the PE header, so a rebuild gives the same bytes.
WIN64 = Platform("win64", "CFMMR_MINGW_CC", "x86_64-w64-mingw32-gcc", ".dll",
                 ("-static-libgcc", "-D__USE_MINGW_ANSI_STDIO=0", "-Wl,--no-insert-timestamp"), ())
PLATFORMS: tuple[Platform, ...] = (LINUX64, WIN64)


def fmi_include() -> Path:
    return fmi_headers()


def available_platforms() -> list[Platform]:
    """The platforms this machine can build: linux64 (required), win64 if mingw-w64 is there."""
    if not LINUX64.available():
        raise BuildError(f"C compiler {LINUX64.compiler!r} not found (install gcc, or set CC)")
    return [p for p in PLATFORMS if p.available()]
