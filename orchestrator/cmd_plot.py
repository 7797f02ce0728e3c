"""Plot a run folder into RUN/plots/: the path of R and of the wheels with the
robot drawn at chosen times (like the paper's Fig. 6), the error components
E_k, E_d, E_s over time, the wheel torques and the frame bend, and for three
or more axles the chain's paths (orchestrator/plot_naxle.py). Panels whose
signals were not recorded are skipped with a message."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _times(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--times expects comma-separated seconds, e.g. 4,12,60; got {text!r}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run", type=Path, help="run folder (holding timeseries.parquet and run.json)")
    parser.add_argument("--times", type=_times, default=[4.0, 12.0, 60.0], metavar="T1,T2,...",
                        help="times at which the robot is drawn on the path (default: 4,12,60)")


def _columns(run: Path) -> dict:
    from .recorder import read_timeseries, timeseries_path

    return read_timeseries(timeseries_path(run))


def main(args: argparse.Namespace) -> int:
    from ..extras import require
    from .plot import plot_run

    require("plot", "cfmmr plot")   # MissingExtraError: exit 2 (orchestrator/cli.py)

    if not args.run.exists():
        print(f"cfmmr plot: {args.run}: no such folder", file=sys.stderr)
        return 2
    try:
        written, skipped = plot_run(args.run, times=args.times)
        from .fig6 import write_fig6        # the paper's Fig. 6, one panel per instant

        fig6 = write_fig6(args.run, Path(args.run) / "plots" / "fig6.png", times=args.times)
        written += [fig6] if fig6 is not None else []
        from .plot_naxle import axle_count, plot_chain   # a chain of three or more axles

        if axle_count(_columns(args.run)) > 2:
            chain = plot_chain(args.run, Path(args.run) / "plots" / "chain.png", times=args.times)
            written += [chain] if chain is not None else []
    except (OSError, ValueError) as exc:
        print(f"cfmmr plot: {exc}", file=sys.stderr)
        return 2
    for msg in skipped:
        print(msg, file=sys.stderr)
    for p in written:
        print(p)
    return 0 if written else 1
