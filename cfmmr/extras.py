"""The optional extras, FMPy's way: `pip install cfmmr` runs, validates, builds the FMUs
and drives HIL; three parts need more, each an extra of pyproject.toml:

| extra      | modules           | needed by                                                |
|------------|-------------------|----------------------------------------------------------|
| `dask`     | dask, distributed | `cfmmr campaign --dask`                                  |
| `libcosim` | libcosimpy        | `cfmmr run --engine libcosim`                            |
| `plot`     | matplotlib        | `cfmmr plot`, the Fig. 6 panels of `cfmmr campaign table1` |

(`[test]` holds all three.) Every use goes through :func:`require` first, which
imports the extra's modules and raises :class:`MissingExtraError` naming the extra
when one is missing; the command line turns that into exit code 2
(orchestrator/cli.py). tests/test_extras.py blocks each module and runs each command.
"""
from __future__ import annotations

import importlib

#: extra -> the top-level modules it installs (pyproject.toml [project.optional-dependencies])
EXTRAS: dict[str, tuple[str, ...]] = {
    "dask": ("dask", "distributed"),
    "libcosim": ("libcosimpy",),
    "plot": ("matplotlib",),
}


class MissingExtraError(RuntimeError):
    """``what`` needs ``module``, which the extra ``extra`` installs."""

    def __init__(self, what: str, extra: str, module: str):
        self.what, self.extra, self.module = what, extra, module
        super().__init__(f"{what} needs {module}: pip install 'cfmmr[{extra}]'")


def require(extra: str, what: str) -> None:
    """Import the modules of ``extra`` (cheap once imported); MissingExtraError for
    the first that cannot be imported. ``what`` is the command or function that
    needs them, e.g. "cfmmr plot"."""
    for module in EXTRAS[extra]:
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise MissingExtraError(what, extra, module) from exc
