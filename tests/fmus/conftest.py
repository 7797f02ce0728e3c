"""Session fixtures for the FMU conformance tests (fmu_harness.py): each FMU is
built once into a temporary folder; the C host is compiled once with `cc`; wine
runs with a private prefix per module that asks for it."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path
from typing import Callable

import pytest

from cfmmr.fmus.native import fmi_headers
from external import need

HERE = Path(__file__).parent


@pytest.fixture(scope="session")
def fmu_out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("built_fmus")


@pytest.fixture(scope="session")
def built_fmu(fmu_out: Path) -> Callable[..., Path]:
    """built_fmu(type, backend=None) -> the FMU (backend: fmus.cmd_build.BACKENDS; None = the
    type's default, native for K, D, S)."""
    from cfmmr.fmus.cmd_build import ensure_built

    cache: dict[tuple[str, str | None], Path] = {}

    def get(name: str, backend: str | None = None) -> Path:
        if (name, backend) not in cache:
            cache[(name, backend)] = ensure_built(fmu_out, [name], backend=backend)[name]
        return cache[(name, backend)]

    return get


@pytest.fixture(scope="session")
def c_host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    exe = tmp_path_factory.mktemp("c_host") / "host"
    subprocess.run(["cc", "-O1", "-Wall", "-Werror", f"-I{fmi_headers()}", "-o", str(exe),
                    str(HERE / "host.c"), "-ldl"], check=True, capture_output=True, text=True)
    return exe


@pytest.fixture(scope="module")
def wine(tmp_path_factory: pytest.TempPathFactory):
    """wine with a private prefix, initialised once (wineboot) and kept up by one
    persistent wineserver for the module. Wine's helper processes inherit the
    standard streams, so output goes to files, never to pipes we would wait on."""
    path = need("wine", "runs the win64 host and binaries")
    env = {**os.environ, "WINEPREFIX": str(tmp_path_factory.mktemp("wineprefix")), "WINEDEBUG": "-all",
           "WINEDLLOVERRIDES": "mscoree,mshtml="}
    server = shutil.which("wineserver") or "wineserver"
    quiet = {"stdin": subprocess.DEVNULL, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    subprocess.run([server, "-p"], env=env, timeout=60, **quiet)
    subprocess.run([path, "wineboot", "--init"], env=env, timeout=300, **quiet)
    yield path, env
    subprocess.run([server, "-k"], env=env, timeout=60, **quiet)
