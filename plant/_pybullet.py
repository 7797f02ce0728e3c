"""Import pybullet without its build banner.

pybullet writes "pybullet build time: ..." from C to stderr at import: noise in
every CLI run and every FMU host's log. The fd is pointed at /dev/null for the
import only (Python exceptions raised by the import still propagate).
"""
from __future__ import annotations

import os
import sys


def _quiet_import():
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no usable fd 2 (embedded host)
        import pybullet
        return pybullet
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)
        os.close(devnull)
        import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


pb = _quiet_import()
