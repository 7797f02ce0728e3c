"""The plant's declared calibration: one scalar against one Table I cell.

  carpet  (the calibration the plant uses) the carpet's effective rolling-radius
          deficit delta = r_w - r_e (plant/soil.py) against test 1's E_s (carpet,
          I+I+I: 9.8 cm in the paper). Why this pair: on carpet the paper's sensing
          error is as large with the relative position sensor (test 1, 9.8 cm) as
          without it (test 4, 9.2 cm), i.e. an odometry error common to all wheels,
          which a relative sensor cannot see; a wheel rolling on a compressed pile
          travels less than r_w per radian. The scan starts at the pile compression
          of the plant's carpet model (about 1 mm).
  K       (a study, not adopted) the sand's shear deformation modulus against
          test 6's E (odometry only on sand: 21.6 cm): the fit lands 2.5 times below
          the small-scale literature band, and tests 5 and 7 then miss (docs/results.md).
  K_y     the sand's lateral shear deformation modulus (no source measures it; the
          plant's default is K sideways too) against test 6's E: the lateral shear's
          yaw resistance is what makes odometry drift on sand (docs/results.md, "Why
          tests 3 and 6 miss"), and K_y leaves the longitudinal law as published.

Every other Table I cell stays a held-out prediction (docs/results.md).

The script runs `cfmmr campaign table1 --tests N` at each value of the grid, with the
campaign's own trial seeds, reads the target column from each trials.csv, and
interpolates its mean linearly in log(value) to the target. It prints the scan and
the fitted value; the value used by the plant is written, rounded, into
plant/soil.py by hand, with this fit.

Run from the repository root (about 12 s per trial on a busy 2-core machine):
    .venv/bin/python bench/calibrate_plant.py [--scalar carpet|K|K_y] [--trials 2] [--grid ...]
                                              [--out runs/calibrate]
"""
from __future__ import annotations

import argparse
import csv
import math
import statistics
import subprocess
import sys
from pathlib import Path

# scalar: (plant FMU parameter, test, trials.csv column, Table I target [m], grid [mm])
SCALARS = {
    "carpet": ("carpet_rolling_radius_deficit", 1, "E_s [m]", 0.098, "1,2,3,4"),
    "K": ("shear_deformation_modulus", 6, "E [m]", 0.216, "0.15,0.2,0.3,0.4,0.515"),
    "K_y": ("lateral_shear_deformation_modulus", 6, "E [m]", 0.216, "2.06,3.5,5.15,8,12"),
}


def mean_cell(scalar: str, value_mm: float, trials: int, out: Path) -> tuple[float, list[float], int]:
    """(mean of the target column [m], its value per trial, successes) at one value."""
    parameter, test, column, _, _ = SCALARS[scalar]
    folder = out / f"{scalar}{value_mm:g}mm"
    cmd = [sys.executable, "-m", "cfmmr", "campaign", "table1", "--tests", str(test),
           "--trials", str(trials), "--set", f"plant.{parameter}={value_mm * 1e-3!r}",
           "--out", str(folder), "-q"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with open(folder / "trials.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["status"] == "ok"]
    values = [float(r[column]) for r in rows]
    return statistics.fmean(values), values, sum(r["success"] == "1" for r in rows)


def fit(points: list[tuple[float, float]], target: float) -> float | None:
    """K [mm] where the piecewise-linear E(log K) first crosses the target, or None."""
    for (k0, e0), (k1, e1) in zip(points, points[1:]):
        if (e0 - target) * (e1 - target) <= 0 and e0 != e1:
            u = (target - e0) / (e1 - e0)
            return math.exp(math.log(k0) + u * (math.log(k1) - math.log(k0)))
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scalar", choices=sorted(SCALARS), default="carpet")
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--grid", default=None, help="values [mm] (default: the scalar's)")
    ap.add_argument("--out", default="runs/calibrate")
    args = ap.parse_args()
    parameter, test, column, target, grid = SCALARS[args.scalar]
    grid = sorted(float(k) for k in (args.grid or grid).split(","))
    out = Path(args.out)
    print(f"calibration: plant.{parameter} against Table I test {test} {column.split()[0]} = "
          f"{100 * target:.1f} cm, {args.trials} trials per value")
    print(f"{'value [mm]':>10} {'mean [cm]':>10} {'success':>8}  per trial [cm]")
    points = []
    for k in grid:
        e, values, ok = mean_cell(args.scalar, k, args.trials, out)
        points.append((k, e))
        print(f"{k:10.3f} {100 * e:10.1f} {ok:>5}/{len(values)}  " + " ".join(f"{100 * v:.1f}" for v in values),
              flush=True)
    k_fit = fit(points, target)
    if k_fit is None:
        print(f"fit: the mean does not cross {100 * target:.1f} cm on this grid")
        sys.exit(1)
    print(f"fit: {parameter} = {k_fit:.3f} mm gives test {test} {column.split()[0]} = {100 * target:.1f} cm "
          f"(log-linear interpolation of the scan)")


if __name__ == "__main__":
    main()
