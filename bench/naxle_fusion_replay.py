"""Replay the S tier of an N-axle run offline: the Python cores on the recorded
encoders and strains (docs/results.md, "N axles", the diagnosis of N = 4).

S reads only the plant's encoders and gauges and its neighbours' estimates, so the
chain S1..SN can be re-run on a run folder's recorded plant.axle<j>.theta_* and
plant.seg<k>.strain* (the plant is not re-simulated: the same trajectory, open
loop). Each S_j is built from the parameters run.json records for it (role, start
pose, bias_seed, cooperative), stepped in the run's order (the plant first, then
S1..SN, each neighbour's EKF estimate one step old, as the scenario's delayed
connections give). Prints, at chosen instants, each axle's position and heading
error against the plant's pose, E_s (the midpoint of S1 and SN against that of C1
and CN), and the reported heading sigma; `--od` runs every axle on its odometry
alone (cooperative = false), `--ekf-covariance` the inner axles reporting their
EKF's covariance instead of the composed pose's (the fusion before docs/naxle.md 7's
change), `--slip-free 1,3` the counterfactual in which the listed axles' wheels roll
without slip: their encoders are replaced by the angles of wheels rolling on the
plant's recorded axle motion (slip_free_encoders), so the difference to the plain
replay is what those axles' wheel slip does to the estimates; `--slip-q` a candidate
slip detector (_SlipAdaptiveQ), measured and not built.

    python bench/naxle_fusion_replay.py RUN_FOLDER [--od] [--ekf-covariance] [--slip-free J,..] [--slip-q]

The run must record plant.* and S*.x_s, S*.y_s, S*.phi_s (builtin:naxle/posture
does). The replayed estimates equal the recorded ones up to the native core's
rounding (the script prints the largest difference) unless a variant is chosen.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from cfmmr.components.fusion.naxle import NaxleSensorFusion
from cfmmr.components.parameters import DEFAULT
from cfmmr.plant.soil import CARPET_ROLLING_RADIUS_DEFICIT
from cfmmr.orchestrator.recorder import read_timeseries, timeseries_path

_P = ("11", "12", "13", "22", "23", "33")
_NEIGHBOUR = ("x", "y", "phi") + tuple(f"P{n}" for n in _P)
_EKF = ("ekf_x", "ekf_y", "ekf_phi") + tuple(f"ekf_P{n}" for n in _P)


class _EkfCovarianceKept(NaxleSensorFusion):
    """The inner axle as before docs/naxle.md 7's change: anchored pose, EKF covariance."""

    def _anchored_pose(self, side, cur):  # type: ignore[no-untyped-def]
        return super()._anchored_pose(side, cur)[0], None


def _neighbour_in_own_frame(z: tuple[float, float, float], side: str) -> tuple[float, float, float]:
    """The neighbour's pose in this axle's frame from the segment's z_RPS (the front
    axle in the rear axle's frame): z itself on the front side, its inverse on the rear."""
    if side == "front":
        return z
    x, y, p = z
    c, s = math.cos(p), math.sin(p)
    return (-(c * x + s * y), s * x - c * y, -p)


def rps_consistency_residual(a0: tuple[float, float, float], a1: tuple[float, float, float],
                             v: float, w: float, dt: float) -> tuple[float, float]:
    """(r, b) of _SlipAdaptiveQ over one step: a0, a1 the neighbour's pose in this
    axle's frame at t_{k-1} and t_k, (v, w) this axle's velocity over the step; r the
    neighbour's implied lateral velocity (0 for two axles rolling without slip),
    b = x cos(phi) + y sin(phi) its sensitivity to an error in w (at the midpoint)."""
    x, y, p = ((u + t) / 2.0 for u, t in zip(a1, a0))
    r = (-math.sin(p) * ((a1[0] - a0[0]) / dt + v - w * y)
         + math.cos(p) * ((a1[1] - a0[1]) / dt + w * x))
    return r, x * math.cos(p) + y * math.sin(p)


class _SlipAdaptiveQ(NaxleSensorFusion):
    """A candidate, measured, not built (docs/results.md "N axles"): heading process
    noise inflated while this axle's odometry disagrees with a segment's RPS.

    With q = (x, y, phi) the neighbour's pose in this axle's frame, this axle moving
    at (v, omega) (its encoders) and the neighbour rolling without side slip, the
    relative kinematics x' = v_n cos phi - v + omega y, y' = v_n sin phi - omega x
    leave one consistency residual, the neighbour's implied lateral velocity
        r = -sin(phi) (x' + v - omega y) + cos(phi) (y' + omega x),
    which an odometry error (dv, domega) moves by -sin(phi) dv + b domega,
    b = x cos(phi) + y sin(phi) (about +-L). Its mean over WINDOW steps, r_bar, has
    the variance 2 (Sigma_xx + Sigma_yy) / (WINDOW dt)^2 from the RPS noise (the
    differences of z telescope); the excess over GATE times that, attributed to the
    heading rate, is added to this step's heading process noise,
    (r_bar^2 - GATE var) dt^2 / b^2 (covariance matching), the larger over the sides."""

    WINDOW, GATE = 10, 9.0

    def reset(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        super().reset(*args, **kwargs)
        self._window = {side: [] for side in self.sides}

    def step(self, dt, inputs=None):  # type: ignore[no-untyped-def]
        theta_prev, rps_prev = self.ekf.theta_prev, self._rps_prev
        out = super().step(dt, inputs)
        wl = (self._inputs["theta_left"] - theta_prev[0]) / dt
        wr = (self._inputs["theta_right"] - theta_prev[1]) / dt
        rl, rr = self.odometry_wheel_radius_left, self.odometry_wheel_radius_right
        v = (rr * wr + rl * wl) / 2.0
        w = (rr * wr - rl * wl) / (2.0 * self.odometry_half_axle_length)
        q = 0.0
        for side in (self.sides if rps_prev is not None else ()):
            z1, cov = self._rps_prev[side]
            a1 = _neighbour_in_own_frame(z1, side)
            a0 = _neighbour_in_own_frame(rps_prev[side][0], side)
            r, b = rps_consistency_residual(a0, a1, v, w, dt)
            window = self._window[side]
            window.append(r)
            if len(window) > self.WINDOW:
                window.pop(0)
            if len(window) == self.WINDOW:
                r_bar = sum(window) / self.WINDOW
                excess = r_bar * r_bar - self.GATE * 2.0 * (cov[0] + cov[3]) / (self.WINDOW * dt) ** 2
                b = max(abs(b), 0.5 * math.hypot(a1[0], a1[1]))
                if excess > 0.0:
                    q = max(q, excess * dt * dt / (b * b))
        if q > 0.0:
            P = list(self.ekf._P)
            P[9] += q
            self.ekf._P = tuple(P)
            out["ekf_P33"] = self._out["ekf_P33"] = P[9]
        return out


def slip_free_encoders(x: np.ndarray, y: np.ndarray, phi: np.ndarray, rolling_radius: float,
                       half_axle: float, theta0: tuple[float, float] = (0.0, 0.0)
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(theta_left, theta_right) of wheels that roll without slip on an axle moving
    through the poses (x, y, phi): per step the midpoint's travel along the
    mid-step heading, ds, and the turn dphi give the wheel arcs ds -+ d dphi, turned
    by arc / rolling_radius (not quantised)."""
    dphi = np.diff(np.unwrap(phi))
    mid = phi[:-1] + dphi / 2.0
    ds = np.diff(x) * np.cos(mid) + np.diff(y) * np.sin(mid)
    return tuple(np.concatenate([[t0], t0 + np.cumsum((ds + sign * half_axle * dphi)
                                                      / rolling_radius)])
                 for t0, sign in zip(theta0, (-1.0, 1.0)))  # type: ignore[return-value]


def _make_slip_free(cols: dict[str, np.ndarray], axles: list[int], terrain: str) -> None:
    """Replace the listed axles' recorded encoders by slip_free_encoders on the plant's
    poses, with the terrain's rolling radius (r_w less carpet's deficit, plant/soil.py)."""
    g = DEFAULT.geometry
    r = g.wheel_radius - (CARPET_ROLLING_RADIUS_DEFICIT if terrain == "carpet" else 0.0)
    for j in axles:
        a = f"plant.axle{j}."
        cols[a + "theta_left"], cols[a + "theta_right"] = slip_free_encoders(
            np.asarray(cols[a + "x"]), np.asarray(cols[a + "y"]), np.asarray(cols[a + "phi"]),
            r, g.half_axle_length, (float(cols[a + "theta_left"][0]), float(cols[a + "theta_right"][0])))


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.remainder(a + math.pi, 2 * math.pi) - math.pi


def replay(run: Path, od: bool = False, ekf_covariance: bool = False,
           slip_free: tuple[int, ...] = (), slip_q: bool = False
           ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """(the recorded columns, the replayed poses [row, axle, (x, y, phi)], the
    reported pose covariances [row, axle, 6]); slip_free: the axles whose encoders
    are replaced by slip_free_encoders; slip_q: the candidate _SlipAdaptiveQ."""
    cols = dict(read_timeseries(timeseries_path(run)))
    info = json.loads((run / "run.json").read_text())
    inst = info["scenario"]["instances"]
    n = 0
    while f"S{n + 1}" in inst:
        n += 1
    missing = [c for j in range(1, n + 1) for c in (f"plant.axle{j}.theta_left", f"plant.axle{j}.x")
               if c not in cols]
    if missing:
        raise SystemExit(f"{run}: the run did not record {missing[0]} (and {len(missing) - 1} more); "
                         f"replay a `cfmmr run` folder (a campaign records its summary's signals only)")
    bad = [j for j in slip_free if not 1 <= j <= n]
    if bad:
        raise SystemExit(f"--slip-free: axle {bad[0]} is not one of the run's axles 1..{n}")
    if slip_free:
        _make_slip_free(cols, list(slip_free), inst["plant"]["parameters"].get("terrain", "carpet"))
    cls = _EkfCovarianceKept if ekf_covariance else (_SlipAdaptiveQ if slip_q else NaxleSensorFusion)
    cores = []
    for j in range(1, n + 1):
        p = inst[f"S{j}"]["parameters"]
        kw = {k: p[k] for k in ("x0", "y0", "phi0", "bias_seed") if k in p}
        cores.append(cls(role=p["role"], cooperative=bool(p.get("cooperative", True)) and not od,
                         **kw))
    rows, dt = len(cols["time"]), info["step_size"]
    poses, covs = np.zeros((rows, n, 3)), np.zeros((rows, n, 6))
    outs = [c.outputs() for c in cores]
    for k in range(rows):
        if k > 0:                     # row 0: the start values, before any step
            prev, outs = outs, []
            for j, core in enumerate(cores):
                u = {"theta_left": float(cols[f"plant.axle{j + 1}.theta_left"][k]),
                     "theta_right": float(cols[f"plant.axle{j + 1}.theta_right"][k])}
                for side, seg, nb in (("front", j, j - 1), ("rear", j + 1, j + 1)):
                    if side not in core.sides:
                        continue
                    g = len(core.gauge_positions)
                    u.update({f"{side}_strain{i + 1}": float(cols[f"plant.seg{seg}.strain{i + 1}"][k])
                              for i in range(g)})
                    u.update({f"{side}_{q}": float(prev[nb][e]) for q, e in zip(_NEIGHBOUR, _EKF)})
                outs.append(core.step(dt, u))
        for j, o in enumerate(outs):
            poses[k, j] = (o["x_s"], o["y_s"], o["phi_s"])
            covs[k, j] = [o[f"ekf_P{m}"] for m in _P]
    return cols, poses, covs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--od", action="store_true", help="every axle on its odometry alone")
    ap.add_argument("--ekf-covariance", action="store_true",
                    help="inner axles report their EKF's covariance (before docs/naxle.md 7)")
    ap.add_argument("--slip-free", default="", metavar="J,..",
                    help="these axles' wheels roll without slip (their encoders from the plant's poses)")
    ap.add_argument("--slip-q", action="store_true",
                    help="the candidate: heading process noise from the RPS consistency residual")
    ap.add_argument("--times", default="1,5,8,10,20,60", help="instants to print [s]")
    a = ap.parse_args(argv)
    slip_free = tuple(int(j) for j in a.slip_free.split(",") if j.strip())
    cols, est, cov = replay(a.run, a.od, a.ekf_covariance, slip_free, a.slip_q)
    n = est.shape[1]
    true = np.stack([np.stack([cols[f"plant.axle{j}.{q}"] for q in ("x", "y", "phi")], -1)
                     for j in range(1, n + 1)], 1)
    if not (a.od or a.ekf_covariance or slip_free or a.slip_q):
        rec = np.stack([np.stack([cols[f"S{j}.{q}_s"] for q in ("x", "y", "phi")], -1)
                        for j in range(1, n + 1)], 1)
        print(f"largest |replayed - recorded| estimate: {np.abs(est - rec).max():.3g}")
    dt = float(cols["time"][1] - cols["time"][0])
    for t in (float(s) for s in a.times.split(",")):
        k = min(round(t / dt), len(cols["time"]) - 1)
        pos = np.hypot(*(est[k, :, :2] - true[k, :, :2]).T) * 100
        head = np.degrees(_wrap(est[k, :, 2] - true[k, :, 2]))
        mid_e, mid_t = (est[k, 0, :2] + est[k, -1, :2]) / 2, (true[k, 0, :2] + true[k, -1, :2]) / 2
        print(f"t = {cols['time'][k]:5.1f} s  position error [cm] {np.round(pos, 1)}  heading "
              f"error [deg] {np.round(head, 1)}  E_s {np.hypot(*(mid_e - mid_t)) * 100:.1f} cm  "
              f"heading sigma [deg] {np.round(np.degrees(np.sqrt(cov[k, :, 5])), 2)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
