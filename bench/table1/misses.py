"""The numbers behind Table I's misses (docs/results.md, "Why test 3 misses, and what
made test 6 fail"),
from a campaign of tests 1, 3, 5 and 6 run with every signal recorded:

    cfmmr campaign table1 --tests 1,3,5,6 --trials 2 --workers 2 --record all --out runs/misses
    .venv/bin/python bench/table1/misses.py runs/misses

Test 6 (I+I+OD on sand), trial 1:
  * the odometry heading error of each axle, phi_s - phi, against the integral of
    the left-right slip-velocity difference (u_R - u_L) / (2 d), u = r_w omega - v from
    the recorded slip ratio and encoder rate: the kinematic source of the drift;
  * per phase: the slip difference, the yaw moment of the commanded torques
    d (tau_R - tau_L) / r_w and the frame's elastic moment 2 EI |psi| / L;
  * the wheels' loads, sinkages, slips, lateral slips, pulls and lateral forces, from
    a replay of the trial's recorded torques through a CfmmrPlant with the trial's
    plant seed (the replay follows the recorded axle heading within a few degrees;
    the campaign's plant FMU does not record the contact forces);
  * R's path curvature against the bend's, 2 sin(psi_1) / |C_1 C_2|.
Tests 1, 5 and 6, trial 1: the mean |off-tracking| and each axle's slip difference
s_R - s_L per phase.
Test 3 (I+NR+I on carpet) against test 1 (I+I+I): the largest bend, off-tracking,
heading and lateral errors of D, and the smallest wheel gap.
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
EI, L = DEFAULT.frame.EI, DEFAULT.geometry.frame_length
PHASES = [(0, 1), (1, 2), (2, 3), (3, 5), (5, 10), (10, 20), (20, 60)]
TORQUES = ("axle1.tau_left", "axle1.tau_right", "axle2.tau_left", "axle2.tau_right")


def _a(c, name: str) -> np.ndarray:
    return np.asarray(c[name], dtype=float)


def slip_velocity(c, axle: int, side: str, t: np.ndarray) -> np.ndarray:
    """u = r_w omega - v of a wheel from its slip ratio s = u / max(|r_w omega|, |v|)."""
    rw = R_W * np.gradient(np.unwrap(_a(c, f"plant.axle{axle}.theta_{side}")), t)
    s = _a(c, f"plant.axle{axle}.slip_{side}")
    u_rim = s * np.abs(rw)                         # |r_w omega| >= |v|
    v_ground = np.where(np.abs(rw / (1 + s)) > np.abs(rw), rw / (1 + s), rw / (1 - s + 1e-12))
    return np.where(np.abs(rw - u_rim) <= np.abs(rw) + 1e-12, u_rim, rw - v_ground)


def test6(folder: Path) -> None:
    run = folder / "test6-trial1"
    c = read_timeseries(run)
    t = _a(c, "time")
    print(f"== {run}: odometry heading error against the slip-difference integral, per phase")
    for axle in (1, 2):
        err = np.unwrap(_a(c, f"S{axle}.phi_s")) - np.unwrap(_a(c, f"plant.axle{axle}.phi"))
        du = slip_velocity(c, axle, "right", t) - slip_velocity(c, axle, "left", t)
        pred = np.concatenate([[0.0], np.cumsum(0.5 * (du[1:] + du[:-1]) * np.diff(t))]) / (2 * D)
        sl, sr = _a(c, f"plant.axle{axle}.slip_left"), _a(c, f"plant.axle{axle}.slip_right")
        tl, tr = _a(c, f"D{axle}.tau_left"), _a(c, f"D{axle}.tau_right")
        psi = np.abs(_a(c, f"plant.axle{axle}.psi"))
        x, y = _a(c, f"plant.axle{axle}.x"), _a(c, f"plant.axle{axle}.y")
        travel = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
        for a, b in PHASES:
            i, j = np.searchsorted(t, a), np.searchsorted(t, b) - 1
            sel = slice(i, j)
            print(f" axle {axle} {a:2d}-{b:2d} s: heading error {math.degrees(err[j] - err[i]):+6.2f} deg "
                  f"(slip integral {math.degrees(pred[j] - pred[i]):+6.2f}) over {100 * (travel[j] - travel[i]):5.1f} cm;"
                  f" s_R - s_L {np.mean(sr[sel] - sl[sel]):+.3f}; d (tau_R - tau_L) / r_w "
                  f"{np.mean(D * (tr[sel] - tl[sel]) / R_W):+.2f} N.m; 2 EI |psi| / L {np.mean(2 * EI * psi[sel] / L):.2f} N.m")
        print(f" axle {axle} at 60 s: heading error {math.degrees(err[-1]):+.1f} deg, "
              f"slip integral {math.degrees(pred[-1]):+.1f} deg")
    x, y, phi = _a(c, "plant.x_R"), _a(c, "plant.y_R"), np.unwrap(_a(c, "plant.phi_R"))
    v = np.hypot(np.gradient(x, t), np.gradient(y, t))
    w = np.gradient(phi, t)
    chord = np.hypot(_a(c, "plant.axle1.x") - _a(c, "plant.axle2.x"), _a(c, "plant.axle1.y") - _a(c, "plant.axle2.y"))
    bend = 2 * np.sin(_a(c, "plant.axle1.psi")) / chord
    print(" R's path curvature against the bend's [1/m]:")
    for a, b in PHASES[:-1]:
        s = (t > a) & (t <= b) & (v > 0.01)
        print(f"  {a:2d}-{b:2d} s: path {np.mean(w[s] / v[s]):+.2f}, bend {np.mean(bend[s]):+.2f}")
    replay(run, c, t)


def replay(run: Path, c, t: np.ndarray) -> None:
    """The trial's torques through a CfmmrPlant with its seed: the wheels' contact state."""
    from cfmmr.plant import CfmmrPlant

    trial = json.loads((run / "trial.json").read_text())
    seed = 1000 * int(trial["seed"]) + 1            # plant.seed of trial k (docs/results.md)
    tau = np.stack([_a(c, f"D{a}.tau_{s}") for a in (1, 2) for s in ("left", "right")], 1)
    rows, phi = [], []
    with CfmmrPlant(terrain="sand", seed=seed) as plant:
        for k in range(len(t) - 1):
            out = plant.step(0.01, dict(zip(TORQUES, map(float, tau[k]))))
            phi.append(out["axle1.phi"])
            rows.append([list(w.values()) for w in plant.wheel_contacts()])
    dev = np.angle(np.exp(1j * (np.asarray(phi) - _a(c, "plant.axle1.phi")[1:])))
    print(f" replay of the torques (plant seed {seed}): axle 1 heading within "
          f"{math.degrees(np.max(np.abs(dev))):.1f} deg of the trial's; per wheel 1L 1R 2L 2R:")
    w = np.asarray(rows)
    tt = t[1:]
    for a, b in PHASES:
        m = w[(tt > a) & (tt <= b)].mean(0)
        cols = lambda q, f: " ".join(f.format(m[k, q]) for k in range(4))   # noqa: E731
        print(f"  {a:2d}-{b:2d} s: load {cols(0, '{:5.2f}')} N | sinkage {cols(1, '{:.5f}')} m | s {cols(2, '{:+.3f}')}"
              f" | s_y {cols(3, '{:+.3f}')} | pull {cols(4, '{:+5.2f}')} N | F_y {cols(5, '{:+5.2f}')} N"
              f" | yaw moments about R: pulls d (F_R - F_L) {D * (m[1, 4] - m[0, 4] + m[3, 4] - m[2, 4]):+.2f},"
              f" lateral forces (L/2)(F_y1 - F_y2) {L / 2 * (m[0, 5] + m[1, 5] - m[2, 5] - m[3, 5]):+.2f} N.m")


def sinkage_sensitivity() -> None:
    """The slips the soil law's closed form needs for test 6's measured pulls, at Bekker's
    sinkage and at 1.5 and 2 times it (the direction of the small-wheel literature)."""
    from cfmmr.plant.soil import SMALL_WHEEL_SAND as soil, WheelSoil

    ws = WheelSoil.of(soil, R_W, DEFAULT.geometry.wheel_width)

    def pull(s: float, load: float, factor: float) -> float:
        i = min(abs(s), 1.0)
        z = ws.static_sinkage(load) * factor * (1 + i) / (1 - 0.5 * i)     # Lyasko's slip-sinkage
        length = math.sqrt(2 * R_W * z - z * z)
        cap = soil.c * ws.width * length + load * ws.tan_phi
        x = abs(s) * length / soil.K
        shear = cap * (1 - (1 - math.exp(-x)) / x) if x > 1e-9 else 0.0
        return math.copysign(shear, s) - ws.resistance_gain * z ** ws.n1

    def slip_for(force: float, load: float, factor: float) -> float:
        for s in np.linspace(0.0, 0.999, 20000) * math.copysign(1.0, force):
            p = pull(s, load, factor)
            if (force > 0 and p >= force) or (force < 0 and p <= force):
                return s
        return math.nan                     # the pull is out of reach at any slip

    # (load, pull) of the left and right wheel: the replay's means of these phases.
    cases = {"front axle, 0-5 s": ((9.9, -2.8), (9.6, 2.3)), "rear axle, 5-10 s": ((12.45, -4.21), (14.55, 4.54))}
    print("== the slips the law's closed form needs for test 6's pulls (left, right; nan: out of reach)")
    for factor in (1.0, 1.5, 2.0):
        row = []
        for name, ((wl, fl), (wr, fr)) in cases.items():
            sl, sr = slip_for(fl, wl, factor), slip_for(fr, wr, factor)
            row.append(f"{name} {sl:+.3f} {sr:+.3f} (difference {sr - sl:.3f})")
        print(f" sinkage x {factor}: " + "; ".join(row))


def offtracking(folder: Path) -> None:
    print("== mean |off-tracking| [deg] and s_R - s_L of axles 1, 2 per phase, trial 1")
    for test in (1, 5, 6):
        c = read_timeseries(folder / f"test{test}-trial1")
        t = _a(c, "time")
        off = np.degrees(np.abs(_a(c, "plant.off_tracking")))
        ds = [_a(c, f"plant.axle{a}.slip_right") - _a(c, f"plant.axle{a}.slip_left") for a in (1, 2)]
        cells = []
        for a, b in PHASES:
            s = (t > a) & (t <= b)
            cells.append(f"{a}-{b} s {np.mean(off[s]):4.1f} ({np.mean(ds[0][s]):+.3f}, {np.mean(ds[1][s]):+.3f})")
        print(f" test {test}: " + "; ".join(cells))


def test3(folder: Path) -> None:
    print("== tests 1 (I+I+I) and 3 (I+NR+I) on carpet")
    for test in (1, 3):
        for run in sorted(folder.glob(f"test{test}-trial*")):
            c = read_timeseries(run)
            s = json.loads((run / "trial.json").read_text())["summary"]
            psi = [math.degrees(np.max(np.abs(_a(c, f"plant.axle{a}.psi")))) for a in (1, 2)]
            ephi = [math.degrees(np.max(np.abs(_a(c, f"D{a}.e_phi")))) for a in (1, 2)]
            e_y = [100 * np.max(np.abs(_a(c, f"D{a}.e_Y"))) for a in (1, 2)]
            print(f" {run.name}: max |psi_1|, |psi_2| {psi[0]:.1f}, {psi[1]:.1f} deg; max |off-tracking| "
                  f"{math.degrees(np.max(np.abs(_a(c, 'plant.off_tracking')))):.1f} deg; smallest wheel gap "
                  f"{100 * s['min_wheel_gap']:.1f} cm; E_d {100 * s['E_d']:.1f} cm, e_d^phi "
                  f"{math.degrees(s['e_d_phi']):.1f} deg; max |e_phi| of D1, D2 {ephi[0]:.0f}, {ephi[1]:.0f} deg; "
                  f"max |e_Y| {e_y[0]:.1f}, {e_y[1]:.1f} cm")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign", type=Path)
    args = ap.parse_args()
    test6(args.campaign)
    sinkage_sensitivity()
    offtracking(args.campaign)
    test3(args.campaign)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
