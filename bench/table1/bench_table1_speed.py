"""Table I's wall time against PyBullet's Husky stepping the same simulated time.

Runs, in one invocation and on the same number of worker processes:

  campaign  `cfmmr campaign table1 --trials T --workers W` into a fresh folder
            (7 tests x T trials of 60 s each, every FMU and the master included);
  husky     PyBullet's own Husky (pybullet_data/husky/husky.urdf on plane.urdf,
            DIRECT, 1 kHz physics) driven for the same total simulated time, split
            over W processes: one trial's 60 s per task, wheel velocity targets and
            a base-pose read every 10 physics steps (100 Hz, the CFMMR's control
            rate), so each physics step carries what a minimal robot loop would.

and prints both wall times and their ratio, the machine-independent form of the
Table I speed target (at most 0.5). With --repeat R the two alternate R times (a
virtual machine's speed drifts over minutes); it prints each pair's ratio and the
ratio of the best of each. Run from the repository root:

    .venv/bin/python bench/table1/bench_table1_speed.py [--trials 5] [--workers 2] [--repeat 1]
        [--set plant.physics_rate=500 ...]

`--set` is passed to the campaign (repeatable). The Husky part alone:
`--only husky`; the campaign alone: `--only campaign`.

Before the campaign, the cfmmr package is byte-compiled, as pip does when it
installs a wheel (bench/bytecode.py says why), and the FMUs are built into the
cache the campaign loads them from.
"""
from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bytecode import byte_compile  # noqa: E402  (bench/bytecode.py)

TESTS = 7
TRIAL_SECONDS = 60.0
PHYSICS_RATE = 1000
CONTROL_EVERY = 10


def husky_trial(seconds: float) -> float:
    """Wall time of one Husky drive of `seconds` simulated seconds at 1 kHz."""
    import pybullet as p
    import pybullet_data

    cid = p.connect(p.DIRECT)
    try:
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        p.setTimeStep(1.0 / PHYSICS_RATE, physicsClientId=cid)
        # the URDF importer writes a warning per massless link to fd 1: keep the table readable
        saved = os.dup(1)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 1)
                p.loadURDF("plane.urdf", physicsClientId=cid)
                husky = p.loadURDF("husky/husky.urdf", [0, 0, 0.1], physicsClientId=cid)
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        wheels = [j for j in range(p.getNumJoints(husky, physicsClientId=cid))
                  if b"wheel" in p.getJointInfo(husky, j, physicsClientId=cid)[1]]
        left = [j for j in wheels if b"left" in p.getJointInfo(husky, j, physicsClientId=cid)[1]]
        steps = int(round(seconds * PHYSICS_RATE))
        t0 = time.perf_counter()
        for k in range(steps):
            if k % CONTROL_EVERY == 0:
                t = k / PHYSICS_RATE
                turn = 0.5 * math.sin(0.5 * t)       # slow S-turns at about 0.3 m/s
                for j in wheels:
                    target = 2.0 - turn if j in left else 2.0 + turn
                    p.setJointMotorControl2(husky, j, p.VELOCITY_CONTROL, targetVelocity=target,
                                            force=20.0, physicsClientId=cid)
                p.getBasePositionAndOrientation(husky, physicsClientId=cid)
            p.stepSimulation(physicsClientId=cid)
        return time.perf_counter() - t0
    finally:
        p.disconnect(cid)


def husky_wall(trials: int, workers: int) -> float:
    """Wall time of 7 x `trials` Husky drives of 60 s on `workers` processes."""
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(workers) as pool:
        pool.map(husky_trial, [TRIAL_SECONDS] * (TESTS * trials), chunksize=1)
    return time.perf_counter() - t0


def campaign_wall(trials: int, workers: int, sets: list[str]) -> float:
    """Wall time of `cfmmr campaign table1 --trials T --workers W` into a fresh folder."""
    with tempfile.TemporaryDirectory(prefix="bench-table1-") as d:
        cmd = [sys.executable, "-m", "cfmmr", "campaign", "table1", "--trials", str(trials),
               "--workers", str(workers), "--out", str(Path(d) / "table1"), "-q"]
        for s in sets:
            cmd += ["--set", s]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1,
                    help="alternate the campaign and the Husky this many times; the best of each")
    ap.add_argument("--set", action="append", default=[], metavar="INST.VAR=VALUE")
    ap.add_argument("--only", choices=("campaign", "husky"))
    a = ap.parse_args(argv)
    sim = TESTS * a.trials * TRIAL_SECONDS
    print(f"{TESTS} tests x {a.trials} trials x {TRIAL_SECONDS:g} s = {sim:g} s simulated, {a.workers} workers")
    if a.only != "husky":
        byte_compile()
        # the FMUs the campaign loads, built into the cache it uses before the clock
        # starts (a changed source would otherwise put its rebuild into the first pair)
        from cfmmr.fmus.cmd_build import ensure_built

        ensure_built()
    camps: list[float] = []
    huskies: list[float] = []
    for r in range(max(1, a.repeat)):
        if a.only != "husky":
            camps.append(campaign_wall(a.trials, a.workers, a.set))
            print(f"campaign table1 {' '.join('--set ' + s for s in a.set)}: {camps[-1]:8.1f} s wall")
        if a.only != "campaign":
            huskies.append(husky_wall(a.trials, a.workers))
            print(f"PyBullet Husky, 1 kHz:        {huskies[-1]:8.1f} s wall "
                  f"({huskies[-1] / (sim * PHYSICS_RATE) * a.workers * 1e6:.1f} us per physics step per worker)")
        if camps and huskies:
            print(f"campaign / Husky, this pair: {camps[-1] / huskies[-1]:.3f}")
    if camps and huskies:
        print(f"best of {len(camps)}: campaign {min(camps):.1f} s, Husky {min(huskies):.1f} s; "
              f"campaign / Husky: {min(camps) / min(huskies):.3f} (target <= 0.5)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
