"""The `cfmmr` command line.

Each sub-command lives in its own module exposing
``add_arguments(parser: argparse.ArgumentParser) -> None`` and
``main(args: argparse.Namespace) -> int``; those modules keep their top-level
imports light (heavy imports go inside ``main``) so that ``cfmmr --help`` is fast.
Exit codes: 0 ok, 1 run failed, 2 invalid input, 130 / 143 interrupted by
SIGINT / SIGTERM (128 + the signal number, orchestrator.interrupt).
"""
from __future__ import annotations

import argparse
import importlib
import sys
from importlib import metadata

_ROOT_PACKAGE = __package__.split(".")[0]

# (name, module under the cfmmr package, one-line help). A module that is not present is not offered.
COMMANDS: list[tuple[str, str, str]] = [
    ("run", "orchestrator.cmd_run", "run a scenario (default: the built-in one)"),
    ("validate", "orchestrator.cmd_validate", "check a scenario without running it"),
    ("build", "fmus.cmd_build", "build the four FMUs"),
    ("info", "orchestrator.cmd_info", "show an FMU's interface"),
    ("plot", "orchestrator.cmd_plot", "plot a run folder"),
    ("export-ssp", "orchestrator.cmd_export_ssp", "export a scenario as SSP 1.0"),
    ("export-csv", "orchestrator.cmd_export_csv", "export a run's results as CSV"),
    ("campaign", "orchestrator.cmd_campaign", "run a campaign of scenarios (Table I, sweeps)"),
    ("hil", "hil.cmd_hil", "run a scenario against CAN motor controllers"),
]


def version() -> str:
    try:
        return metadata.version("cfmmr")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cfmmr",
        description="FMI co-simulation of the two-axle compliant framed modular mobile robot (CFMMR).",
    )
    parser.add_argument("--version", action="version", version=f"cfmmr {version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name, help_text in COMMANDS:
        full_name = f"{_ROOT_PACKAGE}.{module_name}"
        try:
            module = importlib.import_module(full_name)
        except ModuleNotFoundError as exc:
            if exc.name == full_name:
                continue
            raise
        # the module docstring as written: its line breaks keep examples and tables readable
        p = sub.add_parser(name, help=help_text, description=(module.__doc__ or help_text).strip(),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(_main=module.main)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_main", None):
        parser.print_help()
        return 0 if argv is None and len(sys.argv) == 1 else 2
    from ..extras import MissingExtraError

    try:
        return int(args._main(args) or 0)
    except MissingExtraError as exc:   # cfmmr/extras.py: an optional extra is not installed
        print(exc, file=sys.stderr)
        return 2
    except KeyboardInterrupt:   # a command without its own handling of SIGINT
        print(f"cfmmr {args.command}: interrupted by SIGINT", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
