"""The wheels' normal loads of an N-axle run: the plant replayed open loop on the
run's recorded wheel torques (docs/results.md, "N axles", the diagnosis of the slip).

The plant is deterministic given its inputs, so stepping a fresh plant (the run's
terrain, seed, axle count and start pose, from run.json) with the recorded
D<j>.tau_left / D<j>.tau_right row by row re-runs the run's physics; the script
prints the largest distance of axle 1 from its recorded pose (0 when the replay
is exact) and, at chosen instants, each wheel's normal load from PyBullet's
contact points with the ground [N], next to its share of the static load, the
traction torque it can carry on rigid Coulomb contact, mu N r_w [N.m], the torque
D asks of it and its slip ratio.

    python bench/naxle_wheel_loads.py RUN_FOLDER [--times 0.5,5,10,15,20]
    python bench/naxle_wheel_loads.py --at-rest N      # a straight chain at rest
    python bench/naxle_wheel_loads.py --at-rest 4 --pile off --solver-iterations 1000
        # the rigid contact's loads, with 1000 solver iterations instead of PyBullet's 50
        # (docs/plant.md, "N modules": they do not move)

Reads the plant's private handles (the Bullet body, the ground, the wheel links):
a diagnostic, not an interface.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pybullet as pb

from cfmmr.components.parameters import DEFAULT
from cfmmr.orchestrator.recorder import read_timeseries, timeseries_path
from cfmmr.plant.cfmmr_plant import CfmmrPlant
from cfmmr.plant.model import PILE_MODES
from cfmmr.plant.terrain import terrain_by_name

_SIDES = ("left", "right")


def wheel_loads(plant: CfmmrPlant) -> list[float]:
    """Normal force of the ground on each wheel at the last physics step [N], in the
    plant's wheel order (axle 1 left, axle 1 right, axle 2 left, ...)."""
    return [sum(cp[9] for cp in pb.getContactPoints(plant._body, plant._plane, link, -1,
                                                    physicsClientId=plant._client))
            for link in plant._wheel_links]


def _row(label: str, loads: list[float], mu: float, extra: str = "") -> str:
    r_w = DEFAULT.geometry.wheel_radius
    return (f"{label}  load [N] " + " ".join(f"{w:5.1f}" for w in loads)
            + "  mu N r_w [N.m] " + " ".join(f"{mu * w * r_w:4.2f}" for w in loads) + extra)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, nargs="?")
    ap.add_argument("--times", default="0.5,1,5,8,10,12,15,20,60")
    ap.add_argument("--at-rest", type=int, metavar="N", help="a straight N-axle chain at rest, 1 s")
    ap.add_argument("--pile", choices=PILE_MODES, default="auto",
                    help="with --at-rest: the plant's pile_compliance (default auto)")
    ap.add_argument("--solver-iterations", type=int, metavar="K",
                    help="with --at-rest: PyBullet's numSolverIterations (its default is 50)")
    a = ap.parse_args(argv)
    if a.at_rest:
        with CfmmrPlant(terrain="carpet", seed=0, n_axles=a.at_rest, pile_compliance=a.pile) as plant:
            if a.solver_iterations:
                pb.setPhysicsEngineParameter(numSolverIterations=a.solver_iterations,
                                             physicsClientId=plant._client)
            for _ in range(100):
                plant.step(0.01, dict.fromkeys(plant.input_names, 0.0))
            loads = wheel_loads(plant)
            print(_row(f"N = {a.at_rest} at rest", loads, terrain_by_name("carpet").mu))
            print("per axle [N] " + " ".join(f"{loads[2 * j] + loads[2 * j + 1]:5.1f}" for j in range(a.at_rest)))
        return 0
    if a.run is None:
        ap.error("give a run folder or --at-rest N")
    cols = read_timeseries(timeseries_path(a.run))
    info = json.loads((a.run / "run.json").read_text())
    inst = info["scenario"]["instances"]
    n = sum(1 for name in inst if name.startswith("D") and name[1:].isdigit())
    p = inst["plant"]["parameters"]
    dt = float(info["step_size"])
    times = sorted(float(s) for s in a.times.split(","))
    last = min(len(cols["time"]) - 1, round(times[-1] / dt))
    mu = terrain_by_name(p.get("terrain", "carpet")).mu
    worst = 0.0
    with CfmmrPlant(terrain=p.get("terrain", "carpet"), seed=int(p.get("seed", 0)), n_axles=n,
                    x0=p["x0"], y0=p["y0"], phi0=p["phi0"]) as plant:
        print(f"N = {n}; per wheel: axle 1 left, axle 1 right, .., axle {n} right")
        for k in range(1, last + 1):
            tau = {f"axle{j}.tau_{s}": float(cols[f"D{j}.tau_{s}"][k])
                   for j in range(1, n + 1) for s in _SIDES}
            out = plant.step(dt, tau)
            worst = max(worst, float(np.hypot(out["axle1.x"] - cols["plant.axle1.x"][k],
                                              out["axle1.y"] - cols["plant.axle1.y"][k])))
            if any(abs(k * dt - t) < dt / 2 for t in times):
                extra = ("  |tau| " + " ".join(f"{abs(v):4.2f}" for v in tau.values())
                         + "  slip " + " ".join(f"{out[f'axle{j}.slip_{s}']:+5.2f}"
                                                for j in range(1, n + 1) for s in _SIDES))
                print(_row(f"t = {k * dt:5.2f} s", wheel_loads(plant), mu, extra))
    print(f"largest |replayed - recorded| position of axle 1: {worst:.3g} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
