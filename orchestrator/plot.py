"""Plots of a CFMMR run folder (matplotlib, Agg backend) into RUN/plots/.

- ``path.png``: the path of R and of the four wheels, the reference path of K
  and the goal, with the robot drawn at chosen times like the reference
  paper's Fig. 6: each axle as a rectangle of length 2 d across its heading
  with its two wheels (2 r_w long), the compliant frame as the cubic Hermite
  curve from C2 to C1 tangent to both axle headings (the pure-bending
  elastica of eq. 11 is close to a circular arc; the Hermite curve with end
  tangents = chord length matches it to plotting accuracy).
- ``errors.png``: the error components of eq. (2) over time, E_k = |p_r - p_d|,
  E_d = |p_sR - p_r|, E_s = |p_R - p_sR| and E = |p_R - p_d|
  (docs/algorithms.md 8; computed by orchestrator.metrics.final_errors per sample,
  the same function that gives summary.json its values at t_f).
- ``torques.png``: the four wheel torques from D1/D2.
- ``bend.png``: the frame bend: K's reference psi (eq. 11) and the plant's
  (phi_1 - phi_2) / 2 (psi_1 = -psi_2 = psi under pure bending).

Each panel needs some recorded signals (names from metrics.DEFAULT_SIGNALS,
the one mapping of roles to columns); a panel whose signals are missing is skipped
with a message, never an exception.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..components.angles import wrap_angles
from ..extras import require
from .metrics import DEFAULT_SIGNALS, final_errors

DEFAULT_TIMES = (4.0, 12.0, 60.0)

#: columns the panels use beyond the metrics' signals (metrics.DEFAULT_SIGNALS)
_EXTRA = {"x_R": "plant.x_R", "y_R": "plant.y_R", "psi": "K.psi",
          "tau": ["D1.tau_left", "D1.tau_right", "D2.tau_left", "D2.tau_right"]}


def signals(overrides: Mapping[str, str] | None = None) -> dict[str, str]:
    """role -> column: the metrics' mapping (one definition, metrics.DEFAULT_SIGNALS) with `overrides`."""
    sig = dict(DEFAULT_SIGNALS)
    sig.update(overrides or {})
    return sig




def _parameters(run_info: dict, instance: str) -> dict:
    """run.json's parameters of `instance` ({} if absent or not an object)."""
    p = ((run_info or {}).get("parameters") or {}).get(instance)
    return p if isinstance(p, dict) else {}


def _geometry(run_info: dict) -> tuple[float, float]:
    """(wheel radius, half axle length): the plant's parameters if set, else the shared set."""
    from ..components.parameters import DEFAULT

    params = _parameters(run_info, "plant")
    r = float(params.get("wheel_radius", DEFAULT.geometry.wheel_radius))
    d = float(params.get("half_axle_length", DEFAULT.geometry.half_axle_length))
    return r, d


def error_components(cols: Mapping[str, np.ndarray], sig: Mapping[str, str],
                     q_d_default: Sequence[float] = (0.0, 0.0, 0.0)) -> dict[str, np.ndarray]:
    """E, E_k, E_d, E_s per sample (docs/algorithms.md 8); raises KeyError naming a missing column."""
    need = ["x_r", "y_r", "x_s1", "y_s1", "phi_s1", "x_s2", "y_s2", "phi_s2", "x_1", "y_1", "phi_1",
            "x_2", "y_2", "phi_2", "phi_r"]
    for role in need:
        if sig[role] not in cols:
            raise KeyError(sig[role])
    n = len(cols["time"])
    qd = [np.asarray(cols[sig[r]]) if sig.get(r) in cols else np.full(n, v)
          for r, v in zip(("x_d", "y_d", "phi_d"), q_d_default)]
    keys = ("E", "E_k", "E_d", "E_s")
    out = {k: np.empty(n) for k in keys}
    g = {r: np.asarray(cols[sig[r]]) for r in need}
    for i in range(n):
        e = final_errors((qd[0][i], qd[1][i], qd[2][i]), (g["x_r"][i], g["y_r"][i], g["phi_r"][i]),
                         (g["x_s1"][i], g["y_s1"][i], g["phi_s1"][i]),
                         (g["x_s2"][i], g["y_s2"][i], g["phi_s2"][i]),
                         (g["x_1"][i], g["y_1"][i], g["phi_1"][i]), (g["x_2"][i], g["y_2"][i], g["phi_2"][i]))
        for k in keys:
            out[k][i] = e[k]
    return out


def _rect(ax, cx, cy, heading, length, width, **kw):
    """A rectangle centred at (cx, cy), `length` along `heading`."""
    from matplotlib.patches import Polygon

    t = np.array([math.cos(heading), math.sin(heading)])
    n = np.array([-t[1], t[0]])
    c = np.array([cx, cy])
    pts = [c + s1 * length / 2 * t + s2 * width / 2 * n for s1, s2 in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
    ax.add_patch(Polygon(pts, closed=True, **kw))


def draw_robot(ax, q1: Sequence[float], q2: Sequence[float], wheel_radius: float, half_axle: float,
               color: str = "k", label: str | None = None) -> None:
    """Two axles with wheels and the frame between their midpoints (Fig. 6 style)."""
    for x, y, phi in (q1, q2):
        # the axle: a bar of length 2 d across the heading
        _rect(ax, x, y, phi + math.pi / 2, 2 * half_axle, 0.25 * wheel_radius, fill=False, ec=color, lw=1.0)
        for side in (1.0, -1.0):
            wx, wy = x - side * half_axle * math.sin(phi), y + side * half_axle * math.cos(phi)
            _rect(ax, wx, wy, phi, 2 * wheel_radius, 0.4 * wheel_radius, fc=color, ec=color, alpha=0.6)
    (x1, y1, f1), (x2, y2, f2) = q1, q2
    chord = math.hypot(x1 - x2, y1 - y2)
    s = np.linspace(0.0, 1.0, 30)
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    fx = h00 * x2 + h10 * chord * math.cos(f2) + h01 * x1 + h11 * chord * math.cos(f1)
    fy = h00 * y2 + h10 * chord * math.sin(f2) + h01 * y1 + h11 * chord * math.sin(f1)
    ax.plot(fx, fy, color=color, lw=2.0, label=label)


#: colours of the robot outlines at the chosen instants, in order
_INSTANT_COLORS = ("tab:purple", "tab:brown", "tab:cyan", "tab:olive", "tab:pink", "tab:gray")


def _plot_path(cols: Mapping[str, np.ndarray], sig: Mapping[str, str], r_w: float, d: float,
               q_d: Sequence[float], times: Sequence[float], out_path: Path) -> tuple[bool, list[str]]:
    """The path panel (Fig. 6 style) into out_path; (written?, messages).

    The robot is drawn at each instant in its own colour, named in the legend (no
    label on the wheels); below the path, one small panel per instant shows that
    instant alone at one common scale, so that no instant hides another even where
    the robot stands still (t = 12 s and 60 s of a regulation task)."""
    require("plot", "plotting (orchestrator/plot.py)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    skipped: list[str] = []
    t = cols["time"]
    axle = [sig[r] for r in ("x_1", "y_1", "phi_1", "x_2", "y_2", "phi_2")]
    miss = [n for n in axle if n not in cols]
    if miss:
        return False, [f"{out_path.name} skipped: missing {', '.join(miss)}"]
    x1, y1, f1, x2, y2, f2 = (cols[n] for n in axle)
    instants = []
    for when in times:
        if when < t[0] - 1e-9 or when > t[-1] + 1e-9:
            skipped.append(f"{out_path.name}: no outline at t = {when:g} s (run covers {t[0]:g}..{t[-1]:g} s)")
            continue
        instants.append(int(np.argmin(np.abs(t - when))))
    n = max(len(instants), 1)
    fig = plt.figure(figsize=(9, 8.5 if instants else 6.5))
    grid = fig.add_gridspec(2 if instants else 1, n, height_ratios=[3.2, 1.3] if instants else [1])
    ax = fig.add_subplot(grid[0, :])
    xr = cols.get(_EXTRA["x_R"], (x1 + x2) / 2)
    yr = cols.get(_EXTRA["y_R"], (y1 + y2) / 2)

    def paths(a, lw: float = 1.0) -> None:
        a.plot(xr, yr, "b-", lw=1.5 * lw)
        if sig["x_r"] in cols and sig["y_r"] in cols:
            a.plot(cols[sig["x_r"]], cols[sig["y_r"]], "g--", lw=lw)
        # wheel paths: colour = axle, line style = side (left = +d along the axle normal)
        for side, style in ((1.0, ":"), (-1.0, "-.")):
            for x, y, f, c in ((x1, y1, f1, "tab:red"), (x2, y2, f2, "tab:orange")):
                a.plot(x - side * d * np.sin(f), y + side * d * np.cos(f), style, color=c, lw=0.7 * lw)
        a.plot(q_d[0], q_d[1], "k*", ms=12 * lw)

    paths(ax)
    handles = [Line2D([], [], color="b", lw=1.5, label="R (plant)"),
               Line2D([], [], color="g", ls="--", label="R reference (K)"),
               Line2D([], [], color="tab:red", label="wheel paths, axle 1"),
               Line2D([], [], color="tab:orange", label="wheel paths, axle 2"),
               Line2D([], [], color="k", ls=":", lw=0.9, label="left wheel"),
               Line2D([], [], color="k", ls="-.", lw=0.9, label="right wheel"),
               Line2D([], [], color="k", marker="*", ls="", ms=10, label="goal D")]
    for j, k in enumerate(instants):
        c = _INSTANT_COLORS[j % len(_INSTANT_COLORS)]
        draw_robot(ax, (x1[k], y1[k], f1[k]), (x2[k], y2[k], f2[k]), r_w, d, color=c)
        handles.append(Line2D([], [], color=c, lw=2.0, label=f"robot at t = {t[k]:g} s"))
    if instants:
        handles.append(Line2D([], [], color="k", lw=2.0, label="robot: frame (thick), axles, wheels"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_title("Path of R and of the wheels" + (f"; robot at t = {', '.join(f'{t[k]:g}' for k in instants)} s"
                                                  if instants else ""))
    ax.grid(True, alpha=0.3)
    ax.legend(handles=handles, fontsize=7.5, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    # one panel per instant, each centred on the robot, all at the same scale
    half = 1.6 * max(d, math.hypot(x1[0] - x2[0], y1[0] - y2[0]) / 2 + r_w)
    for j, k in enumerate(instants):
        c = _INSTANT_COLORS[j % len(_INSTANT_COLORS)]
        sub = fig.add_subplot(grid[1, j])
        paths(sub, lw=0.7)
        draw_robot(sub, (x1[k], y1[k], f1[k]), (x2[k], y2[k], f2[k]), r_w, d, color=c)
        cx, cy = (x1[k] + x2[k]) / 2, (y1[k] + y2[k]) / 2
        sub.set_xlim(cx - half, cx + half)
        sub.set_ylim(cy - half, cy + half)
        sub.set_aspect("equal")
        sub.set_title(f"t = {t[k]:g} s", fontsize=9, color=c)
        sub.tick_params(labelsize=7)
        sub.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_path, dpi=120, bbox_inches="tight")   # the legend sits outside the axes
    plt.close(fig)
    return True, skipped


def _summary_value(run_dir: Path, key: str) -> float | None:
    """A number of the run's summary.json (None if absent or unreadable)."""
    try:
        v = json.loads((run_dir / "summary.json").read_text()).get(key)
    except (OSError, ValueError, AttributeError):
        return None
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


def _load_run(run_dir: Path):
    """(columns, run.json) of a run folder; ValueError naming the file if either is not
    what a run writes (docs/run-folder.md)."""
    from .recorder import read_timeseries, timeseries_path

    path = timeseries_path(run_dir)   # FileNotFoundError naming the folder if it is not a run
    try:
        cols = read_timeseries(path)
    except ValueError as e:
        raise ValueError(e if str(path) in str(e) else f"{path}: {e}") from None
    info: dict = {}
    json_path = run_dir / "run.json"
    if json_path.is_file():
        try:
            info = json.loads(json_path.read_text())
        except ValueError as e:
            raise ValueError(f"{json_path}: not JSON: {e}") from None
        if not isinstance(info, dict):
            raise ValueError(f"{json_path}: expected an object, got {type(info).__name__}")
        for key in ("parameters", "scenario"):
            if not isinstance(info.get(key) or {}, dict):
                raise ValueError(f"{json_path}: {key!r} must be an object, got {type(info[key]).__name__}")
    return cols, info


def fig6_panels(run_dir: Path | str, out_path: Path | str, times: Sequence[float] = DEFAULT_TIMES,
                signal_map: Mapping[str, str] | None = None) -> Path | None:
    """The paper's Fig. 6 panel (path with the robot at `times`) of one run into `out_path`;
    None (with nothing written) if the run lacks the axle poses."""
    run_dir, out_path = Path(run_dir), Path(out_path)
    cols, info = _load_run(run_dir)
    if cols["time"].size == 0:
        return None
    sig = signals(signal_map or ((info.get("scenario") or {}).get("metrics") or {}).get("signals"))
    r_w, d = _geometry(info)
    kparams = _parameters(info, "K")
    q_d = tuple(float(kparams.get(k, 0.0)) for k in ("x_d", "y_d", "phi_d"))
    out_path.parent.mkdir(parents=True, exist_ok=True)
    ok, _ = _plot_path(cols, sig, r_w, d, q_d, times, out_path)
    return out_path if ok else None


def plot_run(run_dir: Path | str, times: Sequence[float] = DEFAULT_TIMES,
             signal_map: Mapping[str, str] | None = None) -> tuple[list[Path], list[str]]:
    """Write the PNGs of `run_dir` into run_dir/plots; return (written files, skip messages)."""
    require("plot", "plotting (orchestrator/plot.py)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    cols, info = _load_run(run_dir)
    sig = signals(signal_map or ((info.get("scenario") or {}).get("metrics") or {}).get("signals"))
    out_dir = run_dir / "plots"
    out_dir.mkdir(exist_ok=True)
    written: list[Path] = []
    skipped: list[str] = []
    t = cols["time"]
    if t.size == 0:
        return [], ["no samples recorded: nothing to plot"]
    r_w, d = _geometry(info)
    kparams = _parameters(info, "K")
    q_d_default = tuple(float(kparams.get(k, 0.0)) for k in ("x_d", "y_d", "phi_d"))

    def missing(names: Sequence[str]) -> list[str]:
        return [n for n in names if n not in cols]

    # -- path -----------------------------------------------------------------------------
    ok, msgs = _plot_path(cols, sig, r_w, d, q_d_default, times, out_dir / "path.png")
    skipped += msgs
    if ok:
        written.append(out_dir / "path.png")

    # -- error components -------------------------------------------------------------------
    try:
        e = error_components(cols, sig, q_d_default)
    except KeyError as exc:
        skipped.append(f"errors.png skipped: missing {exc.args[0]}")
    else:
        fig, ax = plt.subplots(figsize=(7, 4))
        for k, style in (("E", "k-"), ("E_k", "g--"), ("E_d", "b-."), ("E_s", "r:")):
            ax.plot(t, e[k], style, label=k)
        ax.set_xlabel("time [s]")
        # symlog: logarithmic above 1 cm, linear below, where a mm-level plateau (E_k) would
        # otherwise look like a decade of error; the linear band is shaded and labelled
        lin = 0.01
        ax.set_yscale("symlog", linthresh=lin)
        ax.axhspan(0.0, lin, color="0.85", alpha=0.5, lw=0, zorder=0)
        ax.text(0.995, lin * 0.5, "linear scale below 1 cm", transform=ax.get_yaxis_transform(), ha="right",
                va="center", fontsize=7.5, color="0.35")
        ax.set_ylabel("error [m] (log above 0.01 m)")   # the unit of summary.json and the console
        ax.set_title("Error components (eq. 2): E_k kinematic, E_d dynamic, E_s sensing")
        ax.grid(True, alpha=0.3)
        ax.legend()
        fig.tight_layout()
        written.append(out_dir / "errors.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)

    # -- torques ------------------------------------------------------------------------------
    taus = [n for n in _EXTRA["tau"] if n in cols]
    if not taus:
        skipped.append(f"torques.png skipped: missing {', '.join(_EXTRA['tau'])}")
    else:
        fig, ax = plt.subplots(figsize=(7, 4))
        for n in taus:
            ax.plot(t, cols[n], lw=0.8, label=n)
        # the start (the controllers meeting the initial error, often at the torque limit) would
        # set the y range and flatten the run: scale to the run after it and mark what is cut
        h = float(t[1] - t[0]) if t.size > 1 else 0.0
        start = t[0] + max(0.1, 10 * h)
        after = t >= start
        if after.sum() > 1:
            vals = np.concatenate([np.asarray(cols[n])[after] for n in taus])
            vals = vals[np.isfinite(vals)]
            lo, hi = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 0.0)
            pad = 0.1 * max(hi - lo, 1e-3)
            lo, hi = lo - pad, hi + pad
            early = np.concatenate([np.asarray(cols[n])[~after] for n in taus])
            early = early[np.isfinite(early)]
            if early.size and (early.min() < lo or early.max() > hi):
                ax.set_ylim(lo, hi)
                peak = float(np.max(np.abs(early)))
                ax.axvspan(t[0], start, color="0.85", alpha=0.6, lw=0, zorder=0)
                ax.annotate(f"start clipped: up to {peak:.2f} N m before t = {start:g} s (shaded)", (start, hi),
                            xytext=(40, -14), textcoords="offset points", fontsize=7.5, color="0.3",
                            arrowprops={"arrowstyle": "->", "color": "0.4", "lw": 0.8})
        ax.set_xlabel("time [s]")
        ax.set_ylabel("wheel torque [N m]")
        ax.set_title("Wheel torques")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
        fig.tight_layout()
        written.append(out_dir / "torques.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)
        if len(taus) < 4:
            skipped.append(f"torques.png: missing {', '.join(n for n in _EXTRA['tau'] if n not in cols)}")

    # -- frame bend -------------------------------------------------------------------------
    have_ref = _EXTRA["psi"] in cols
    have_true = not missing([sig["phi_1"], sig["phi_2"]])
    if not (have_ref or have_true):
        skipped.append(f"bend.png skipped: missing {_EXTRA['psi']} and {sig['phi_1']}/{sig['phi_2']}")
    else:
        fig, ax = plt.subplots(figsize=(7, 4.4))
        if have_ref:
            ax.plot(t, cols[_EXTRA["psi"]], "g--", label="psi reference (K, eq. 11)")
        if have_true:
            bend = wrap_angles(cols[sig["phi_1"]] - cols[sig["phi_2"]]) / 2
            ax.plot(t, bend, "b-", label="(phi_1 - phi_2) / 2 (plant)")
        if have_ref and have_true:
            # the final bend error, with the dynamic tier's heading error of summary.json beside it
            ref_f, true_f = float(cols[_EXTRA["psi"]][-1]), float(bend[-1])
            ax.annotate("", (t[-1], ref_f), xytext=(t[-1], true_f),
                        arrowprops={"arrowstyle": "<->", "color": "0.3", "lw": 1.0})
            text = (f"final bend error psi_K - psi_plant = {ref_f - true_f:.3f} rad "
                    f"({math.degrees(ref_f - true_f):.1f} deg) at t = {t[-1]:g} s")
            e_d_phi = _summary_value(run_dir, "e_d_phi")
            if e_d_phi is not None:
                text += (f"\nheading error of the dynamic tier e_d^phi = {e_d_phi:.3f} rad "
                         f"({math.degrees(e_d_phi):.1f} deg), summary.json")
            text += "\nTable I and what it shows: docs/results.md"
            ax.text(0.98, 0.80, text, transform=ax.transAxes, ha="right", va="top", fontsize=7.5,
                    bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.9})
        ax.set_xlabel("time [s]")
        ax.set_ylabel("frame bend [rad]")   # as K.psi in timeseries.csv
        ax.set_title("Frame bend")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        written.append(out_dir / "bend.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)
    return written, skipped
