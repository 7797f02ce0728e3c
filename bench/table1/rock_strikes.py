"""What the rocks do to a sand-with-rocks trial (docs/results.md, "What the rocks do"),
from its run folder (`cfmmr run` records every signal this needs):

    cfmmr run builtin:table1/test7 --set plant.seed=2001 --set S1.bias_seed=2002 \\
        --set S2.bias_seed=2003 --out runs/t7-trial2
    .venv/bin/python bench/table1/rock_strikes.py runs/t7-trial2

The trial's torques are replayed through a CfmmrPlant with the trial's plant
parameters, one physics step at a time (the plant depends on nothing else, so the
replay is the trial bit for bit; the script checks it against the recorded poses).
Per physics step it reads PyBullet's robot-rock contact points and the soil law's
wheel state, and prints:
  * which links touch rocks (wheels, axle bodies, frame);
  * every strike: the wheel, the rock (radius, height), its lateral offset from the
    wheel's mid-plane (the wheel is 30 mm wide; its collision shape is a sphere), the
    soil's load before and its least value during the strike, how far the wheel
    rises, the arc the wheel rolls against the ground it covers (their difference
    is odometry's error; on one wheel it turns the axle's dead-reckoned heading by
    -+difference / 2 d, left/right), its mean slip ratio, the rock's normal and
    lateral impulses, its peak normal force, the deepest penetration, how long it
    presses the wheel, for how much of that its friction is at the Coulomb limit
    mu N, the mean friction along and across the tread against the normal
    force's lateral part, and the wheel's mean vertical support from rock and soil
    together while pressed;
  * each axle's estimate error and the heading error of dead reckoning from the
    encoders alone (true r_w and d), at a few instants.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from cfmmr.components.parameters import DEFAULT
from cfmmr.orchestrator.recorder import read_timeseries

R_W, D = DEFAULT.geometry.wheel_radius, DEFAULT.geometry.half_axle_length
TORQUES = ("axle1.tau_left", "axle1.tau_right", "axle2.tau_left", "axle2.tau_right")
WHEELS = ("1L", "1R", "2L", "2R")
INSTANTS = (5.0, 10.0, 16.5, 18.0, 19.5, 20.0, 25.0, 60.0)
GAP = 0.02   # contacts more than this apart [s] are separate strikes


def _a(c, name: str) -> np.ndarray:
    return np.asarray(c[name], dtype=float)


def replay(run: Path, c, substeps: int) -> dict:
    """Per physics step: rock contacts, wheel states and the soil law's state."""
    from cfmmr.plant import CfmmrPlant
    from cfmmr.plant._pybullet import pb

    info = json.loads((run / "run.json").read_text())
    params = dict(info["parameters"]["plant"])
    order = info["order"]
    # Gauss-Seidel with D before the plant: the plant steps with D's output of the same step.
    shift = 1 if info["algorithm"] == "gauss-seidel" and order.index("plant") > order.index("D1") else 0
    tau = np.stack([_a(c, f"D{a}.tau_{s}") for a in (1, 2) for s in ("left", "right")], 1)
    n = len(c["time"]) - 1 - shift
    h = 0.01 / substeps
    contacts, wheel_state, soil, dev = [], np.zeros((n * substeps, 4, 7)), np.zeros((n * substeps, 4, 7)), 0.0
    with CfmmrPlant(**params) as plant:
        cl, body, rocks = plant._client, plant._body, plant._rock_body
        wheels = plant._wheel_idx
        names = {w: WHEELS[k] for k, w in enumerate(wheels)}
        for k in range(n):
            for s in range(substeps):
                out = plant.step(h, dict(zip(TORQUES, map(float, tau[k + shift]))))
                i = k * substeps + s
                if rocks is not None:
                    for cp in pb.getContactPoints(body, rocks, physicsClientId=cl):
                        friction = np.multiply(cp[10], cp[11]) + np.multiply(cp[12], cp[13])
                        contacts.append((i, cp[3], *cp[7], cp[9], *cp[6], cp[8], *friction))
                wc = plant.wheel_contacts()
                if wc:
                    soil[i] = [list(w.values()) for w in wc]
                ls = pb.getLinkStates(body, wheels, computeLinkVelocity=1, physicsClientId=cl)
                js = pb.getJointStates(body, wheels, physicsClientId=cl)
                for q in range(4):
                    wheel_state[i, q] = [*ls[q][4], *ls[q][6][:2], js[q][1], js[q][0]]
            dev = max(dev, abs(out["axle1.x"] - c["plant.axle1.x"][k + 1]),
                      abs(out["axle2.y"] - c["plant.axle2.y"][k + 1]))
        link_names = {-1: "axle2 body"} | {
            j: pb.getJointInfo(body, j, physicsClientId=cl)[12].decode()
            for j in range(pb.getNumJoints(body, physicsClientId=cl))}
        rock_list = np.array([[r.x, r.y, r.radius, r.height] for r in plant.rocks]) if plant.rocks else np.zeros((0, 4))
        mu = pb.getDynamicsInfo(rocks, -1, physicsClientId=cl)[1] if rocks is not None else 0.0
    return dict(contacts=np.array(contacts).reshape(-1, 13), wheel=wheel_state, soil=soil, dev=dev, h=h,
                names=names, link_names=link_names, rocks=rock_list, wheels=wheels, mu=mu)


def strikes(c, r: dict) -> None:
    C, st, soil, h = r["contacts"], r["wheel"], r["soil"], r["h"]
    if not len(C):
        print("no robot-rock contact")
        return
    step, link = C[:, 0].astype(int), C[:, 1].astype(int)
    print("== robot-rock contact points per link: " + ", ".join(
        f"{r['link_names'].get(l, l)} {int(np.sum(link == l))} ({len(np.unique(step[link == l]))} physics steps)"
        for l in np.unique(link)))
    print("== strikes (a wheel's contacts closer than 20 ms together); offset: the rock's centre from the "
          "wheel's mid-plane (the tread spans +-15 mm); excess: rolled arc - ground travel")
    per = int(round(0.01 / h))
    for l in np.unique(link):
        if l not in r["names"]:
            continue
        q = list(r["wheels"]).index(l)
        axle = 1 if q < 2 else 2
        phi = _a(c, f"plant.axle{axle}.phi")
        m = np.where(link == l)[0]
        s = step[m]
        cut = np.where(np.diff(s) * h > GAP)[0]
        for a, b in zip(np.r_[0, cut + 1], np.r_[cut, len(s) - 1]):
            rows = m[a:b + 1]
            i0, i1 = s[a], s[b]
            ph = phi[i0 // per]
            lat_axis = np.array([-math.sin(ph), math.cos(ph)])
            centre = C[rows, 6:8].mean(0)
            rk = r["rocks"][np.argmin(np.hypot(*(r["rocks"][:, :2] - centre).T))]
            offset = float(lat_axis @ (rk[:2] - st[i0, q, :2]))
            fn = C[rows, 5]
            normal = C[rows, 2:5] * fn[:, None]
            fr = C[rows, 10:13]
            j_lat = float(np.sum(normal[:, :2] @ lat_axis) * h)
            j_n = float(np.sum(fn) * h)
            # per physics step: the sums over the step's contact points
            steps, inv = np.unique(s[a:b + 1], return_inverse=True)
            per_step = lambda v: np.bincount(inv, weights=v, minlength=len(steps))   # noqa: E731
            n_step = per_step(fn)
            pressed = n_step > 0
            f_lon = per_step(fr[:, :2] @ np.array([math.cos(ph), math.sin(ph)]))
            f_lat = per_step(fr[:, :2] @ lat_axis)
            f_abs = np.hypot(np.hypot(f_lon, f_lat), per_step(fr[:, 2]))
            n_lat = per_step(normal[:, :2] @ lat_axis)
            at_limit = np.mean(f_abs[pressed] >= 0.99 * r["mu"] * n_step[pressed]) if pressed.any() else 0.0
            # the wheel's vertical support while pressed: the rock's (normal and friction) plus the soil's
            rock_z = per_step(normal[:, 2] + fr[:, 2])
            support = (rock_z + soil[steps, q, 0])[pressed]
            before = max(i0 - per, 0)
            travel = float(np.sum(np.hypot(*np.diff(st[i0:i1 + 1, q, :2], axis=0).T)))
            rolled = R_W * (st[i1, q, 6] - st[i0, q, 6])
            excess = rolled - travel
            turn = excess / (2 * D) * (1.0 if r["names"][l].endswith("R") else -1.0)
            print(f" {r['names'][l]} {i0 * h:6.2f}-{i1 * h:6.2f} s: rock r {1e3 * rk[2]:.1f} h {1e3 * rk[3]:.1f} mm, "
                  f"offset {1e3 * offset:+5.1f} mm; soil load {soil[before, q, 0]:4.1f} N (sinkage "
                  f"{1e3 * soil[before, q, 1]:.1f} mm) before, "
                  f"{soil[i0:i1 + 1, q, 0].min():4.1f} N least; rises {1e3 * (st[i0:i1 + 1, q, 2].max() - st[before, q, 2]):.1f} mm; "
                  f"rolled {1e3 * rolled:5.1f} mm over {1e3 * travel:5.1f} mm (excess {1e3 * excess:+5.1f} mm, "
                  f"{math.degrees(turn):+5.1f} deg of dead-reckoned heading); mean slip "
                  f"{np.mean(soil[i0:i1 + 1, q, 2]):+.2f}; rock impulse normal {j_n:.2f}, lateral {j_lat:+.2f} N.s, "
                  f"peak {n_step.max():.0f} N, deepest penetration {1e3 * max(-C[rows, 9].min(), 0.0):.2f} mm; pressed {1e3 * h * np.sum(pressed):.0f} ms, "
                  f"{100 * at_limit:.0f} % of it at mu N (mu {r['mu']:.3f}), mean friction along "
                  f"{np.mean(f_lon[pressed]) if pressed.any() else 0:+.2f} across {np.mean(f_lat[pressed]) if pressed.any() else 0:+.2f} N, "
                  f"normal force {np.mean(n_step[pressed]) if pressed.any() else 0:.2f} N with lateral part "
                  f"{np.mean(n_lat[pressed]) if pressed.any() else 0:+.2f} N; rock + soil vertical support "
                  f"{np.mean(support) if pressed.any() else 0:.2f} N")


def errors(c) -> None:
    t = _a(c, "time")
    print("== estimate error |S - truth| [cm] and the heading error of dead reckoning from the encoders "
          "alone (true r_w, d) [deg], per axle")
    odo = {}
    for ax in (1, 2):
        dl = R_W * np.diff(_a(c, f"plant.axle{ax}.theta_left"))
        dr = R_W * np.diff(_a(c, f"plant.axle{ax}.theta_right"))
        odo[ax] = _a(c, f"plant.axle{ax}.phi")[0] + np.r_[0.0, np.cumsum((dr - dl) / (2 * D))]
    for when in INSTANTS:
        k = min(np.searchsorted(t, when - 1e-9), len(t) - 1)
        cells = []
        for ax in (1, 2):
            e = math.hypot(_a(c, f"S{ax}.x_s")[k] - _a(c, f"plant.axle{ax}.x")[k],
                           _a(c, f"S{ax}.y_s")[k] - _a(c, f"plant.axle{ax}.y")[k])
            de = math.degrees(math.remainder(odo[ax][k] - _a(c, f"plant.axle{ax}.phi")[k], 2 * math.pi))
            ds = math.degrees(math.remainder(_a(c, f"S{ax}.phi_s")[k] - _a(c, f"plant.axle{ax}.phi")[k], 2 * math.pi))
            cells.append(f"axle {ax}: {100 * e:5.1f} cm, heading S {ds:+5.1f}, dead reckoning {de:+6.1f}")
        print(f" t {t[k]:4.1f} s (rock-strike steps {_a(c, 'plant.rock_strike_steps')[k]:3.0f}): " + "; ".join(cells))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run folder of a sand_rock trial (cfmmr run or a campaign trial)")
    ap.add_argument("--substeps", type=int, default=10, help="replay steps per control step (10: every physics step)")
    args = ap.parse_args()
    c = read_timeseries(args.run)
    r = replay(args.run, c, args.substeps)
    print(f"== replay of the recorded torques: largest pose deviation from the recording {r['dev']:.3g} m")
    strikes(c, r)
    errors(c)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
