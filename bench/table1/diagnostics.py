"""Diagnostics of docs/results.md from a Table I campaign folder: per test, the mean over
its 5 trials of the largest |Delta| (off-tracking) during the run and of the largest S1
position error |p_s1 - p_1| during the run, from the metrics' signals every trial records;
with a campaign run with `--record all` also the mean |wheel slip ratio| and the
control steps with a rock strike (the plant's diagnostics).

    python bench/table1/diagnostics.py runs/table1
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from cfmmr.orchestrator.metrics import DEFAULT_SIGNALS
from cfmmr.orchestrator.recorder import read_timeseries


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign", type=Path)
    ap.add_argument("--trials", type=int, default=5)
    args = ap.parse_args()
    s = DEFAULT_SIGNALS
    print("| No. | max \\|Delta\\| during the run | max \\|S1 position error\\| during the run "
          "| mean \\|slip\\| | rock-strike steps |")
    print("|---|---|---|---|---|")
    slips = [f"plant.axle{i}.slip_{side}" for i in (1, 2) for side in ("left", "right")]
    for test in range(1, 8):
        delta, err, slip, rocks = [], [], [], []
        for k in range(1, args.trials + 1):
            c = read_timeseries(args.campaign / f"test{test}-trial{k}")
            x1, y1, p1, x2, y2, p2 = (c[s[n]] for n in ("x_1", "y_1", "phi_1", "x_2", "y_2", "phi_2"))
            gamma = np.arctan2(y1 - y2, x1 - x2)                                   # chord heading
            phi_r = np.arctan2(np.sin(p1) + np.sin(p2), np.cos(p1) + np.cos(p2))   # circular mean
            delta.append(np.max(np.abs(np.angle(np.exp(1j * (gamma - phi_r))))))
            err.append(np.max(np.hypot(c[s["x_s1"]] - x1, c[s["y_s1"]] - y1)))
            if all(n in c for n in slips):
                slip.append(np.mean([np.mean(np.abs(c[n])) for n in slips]))
            if "plant.rock_strike_steps" in c:
                rocks.append(c["plant.rock_strike_steps"][-1])
        slip_cell = f"{np.mean(slip):.3f}" if len(slip) == len(delta) else "-"
        rock_cell = f"{np.mean(rocks):.0f}" if len(rocks) == len(delta) else "-"
        print(f"| {test} | {math.degrees(np.mean(delta)):.1f} deg | {100 * np.mean(err):.1f} cm "
              f"| {slip_cell} | {rock_cell} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
