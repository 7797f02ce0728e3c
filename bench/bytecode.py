"""Byte-compile the cfmmr package before a benchmark that starts processes.

pip writes the .pyc of every module when it installs a wheel. An editable install
run with PYTHONDONTWRITEBYTECODE=1 (a development setting, and this machine's)
writes none, so every process a campaign starts, its own and each worker, would
compile the package's sources anew: a few tenths of a second per process that no
installed cfmmr pays. bench/table1/bench_table1_speed.py and
bench/campaign/bench_campaign.py call `byte_compile` first.
"""
from __future__ import annotations

import compileall
import importlib

PACKAGES = ("cfmmr", "cfmmr.components", "cfmmr.fmus", "cfmmr.hil", "cfmmr.orchestrator",
            "cfmmr.plant", "cfmmr.scenarios")


def byte_compile() -> None:
    """Write the .pyc of every module of the cfmmr package (its folders, an editable
    install's or an installed one's), as a wheel install does."""
    for name in PACKAGES:
        for folder in importlib.import_module(name).__path__:
            compileall.compile_dir(folder, quiet=1)
