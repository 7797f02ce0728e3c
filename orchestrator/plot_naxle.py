"""The path figure of an N-axle run (builtin:naxle/posture, docs/naxle.md): the
path of every axle midpoint C_1..C_N and of R, the goal, and the whole chain
drawn at chosen instants, each axle with its wheels and each segment as the
Hermite curve of orchestrator/plot.py's draw_robot between its two axles.

``cfmmr plot RUN`` writes it as plots/chain.png when the run recorded a third
axle (plant.axle3.x); ``python -m cfmmr.orchestrator.plot_naxle RUN OUT.png``
writes it anywhere.
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .plot import _INSTANT_COLORS, _geometry, _load_run, _parameters, draw_robot

DEFAULT_TIMES = (4.0, 12.0, 60.0)


def axle_count(cols: Mapping[str, np.ndarray]) -> int:
    """The number of axles whose pose the plant recorded (plant.axle<j>.x/y/phi)."""
    n = 0
    while all(f"plant.axle{n + 1}.{q}" in cols for q in ("x", "y", "phi")):
        n += 1
    return n


def plot_chain(run_dir: Path | str, out_path: Path | str, times: Sequence[float] = DEFAULT_TIMES,
               title: str | None = None) -> Path | None:
    """The figure into ``out_path``; None (nothing written) when fewer than two axle
    poses or no sample were recorded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols, info = _load_run(Path(run_dir))
    t = np.asarray(cols["time"], float)
    n = axle_count(cols)
    if n < 2 or t.size == 0:
        return None
    r_w, d = _geometry(info)
    q = [tuple(np.asarray(cols[f"plant.axle{j}.{c}"], float) for c in ("x", "y", "phi")) for j in range(1, n + 1)]
    fig, ax = plt.subplots(figsize=(7, 6))
    cmap = plt.get_cmap("viridis")
    for j, (x, y, _) in enumerate(q, start=1):
        ax.plot(x, y, color=cmap((j - 1) / max(n - 1, 1)), lw=1.0, label=f"C{j}")
    if "plant.x_R" in cols and "plant.y_R" in cols:
        ax.plot(cols["plant.x_R"], cols["plant.y_R"], "k--", lw=1.5, label="R")
    kparams = _parameters(info, "K")
    ax.plot([float(kparams.get("x_d", 0.0))], [float(kparams.get("y_d", 0.0))], "r*", ms=12, label="goal")
    for i, when in enumerate(times):
        k = min(int(np.searchsorted(t, when - 1e-9)), t.size - 1)
        color = _INSTANT_COLORS[i % len(_INSTANT_COLORS)]
        poses = [(x[k], y[k], phi[k]) for x, y, phi in q]
        for s in range(n - 1):          # segment s + 1 joins axle s + 1 (front) and axle s + 2
            draw_robot(ax, poses[s], poses[s + 1], r_w, d, color=color,
                       label=f"t = {t[k]:g} s" if s == 0 else None)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(title or f"{n}-axle CFMMR: paths of C1..C{n} and R")
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out_path, dpi=120)
    plt.close(fig)
    return out_path


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 2:
        print("usage: python -m cfmmr.orchestrator.plot_naxle RUN_FOLDER OUT.png", file=sys.stderr)
        return 2
    try:
        written = plot_chain(args[0], args[1])
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if written is None:
        print(f"error: {args[0]} recorded no axle poses (plant.axle<j>.x/y/phi)", file=sys.stderr)
        return 2
    print(written)
    return 0


if __name__ == "__main__":
    sys.exit(main())
