"""The reference paper's Fig. 6 from one run folder: the robot to scale at t = 4, 12
and 60 s, one panel per instant, each with the frame bend (the robot drawn by
orchestrator.plot.draw_robot), the paths of both axles and of R up to that instant,
the goal and the rocks; axes in m, one common extent, and a title naming the test,
the terrain and the trial. Written by `cfmmr campaign table1` (fig6_carpet.png from
test 1, fig6_sand_rock.png from test 7) and by `cfmmr plot RUN` (plots/fig6.png).

The rocks are not recorded in a run: they follow from the plant's terrain, seed and
start pose (plant/terrain.py), so they are regenerated here from run.json's plant
parameters, without stepping any physics.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Sequence

import numpy as np

from ..extras import require

FIG6_TIMES = (4.0, 12.0, 60.0)


def _rocks(plant_params: dict) -> list:
    """The run's rocks (x, y, radius, height), regenerated from its plant parameters."""
    if plant_params.get("terrain") != "sand_rock":
        return []
    from ..components.parameters import DEFAULT
    from ..plant import CfmmrPlant

    kwargs = {k: plant_params[k] for k in ("x0", "y0", "phi0", "seed") if k in plant_params}
    with CfmmrPlant(terrain="sand_rock", contact="pybullet", x0=kwargs.get("x0", DEFAULT.task.x0),
                    y0=kwargs.get("y0", DEFAULT.task.y0), phi0=kwargs.get("phi0", DEFAULT.task.phi0),
                    seed=int(kwargs.get("seed", 0))) as plant:
        return list(plant.rocks)


def default_title(info: dict) -> str:
    """'Table I test N, terrain, trial k' from run.json (the campaign's seed 1000 k + 1)."""
    plant = ((info or {}).get("parameters") or {}).get("plant") or {}
    description = str(((info or {}).get("scenario") or {}).get("description") or "")
    test = re.search(r"test\s*(\d+)", description)
    seed = plant.get("seed")
    trial = f", trial {(int(seed) - 1) // 1000}" if isinstance(seed, int) and seed % 1000 == 1 else (
        f", plant seed {seed}" if seed is not None else "")
    head = f"Table I test {test.group(1)}" if test else (description or "run")
    return f"{head}, {plant.get('terrain', 'carpet')}{trial}"


def write_fig6(run_dir: Path | str, out_path: Path | str, times: Sequence[float] = FIG6_TIMES,
               title: str | None = None) -> Path | None:
    """Fig. 6 of the run in run_dir into out_path; None (nothing written) if the run
    lacks the axle poses or covers none of `times`."""
    require("plot", "Fig. 6 (orchestrator/fig6.py)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from .plot import _geometry, _load_run, _parameters, draw_robot, signals

    run_dir, out_path = Path(run_dir), Path(out_path)
    cols, info = _load_run(run_dir)
    sig = signals(((info.get("scenario") or {}).get("metrics") or {}).get("signals"))
    names = [sig[r] for r in ("x_1", "y_1", "phi_1", "x_2", "y_2", "phi_2")]
    t = cols["time"]
    if t.size == 0 or any(n not in cols for n in names):
        return None
    x1, y1, f1, x2, y2, f2 = (cols[n] for n in names)
    xr, yr = cols.get("plant.x_R", (x1 + x2) / 2), cols.get("plant.y_R", (y1 + y2) / 2)
    instants = [w for w in times if t[0] - 1e-9 <= w <= t[-1] + 1e-9]
    if not instants:
        return None
    r_w, d = _geometry(info)
    kparams = _parameters(info, "K")
    goal = (float(kparams.get("x_d", 0.0)), float(kparams.get("y_d", 0.0)))
    rocks = _rocks(_parameters(info, "plant"))
    margin = 2 * d + 0.1
    xs, ys = np.concatenate([x1, x2, [goal[0]]]), np.concatenate([y1, y2, [goal[1]]])
    extent = (xs.min() - margin, xs.max() + margin, ys.min() - margin, ys.max() + margin)

    fig, axes = plt.subplots(1, len(instants), figsize=(4.6 * len(instants), 4.8), squeeze=False)
    for ax, when in zip(axes[0], instants):
        k = int(np.argmin(np.abs(t - when)))
        for rock in rocks:
            if extent[0] <= rock.x <= extent[1] and extent[2] <= rock.y <= extent[3]:
                ax.add_patch(Circle((rock.x, rock.y), rock.radius, color="0.55", lw=0))
        ax.plot(x1[:k + 1], y1[:k + 1], color="tab:red", lw=1.0, label="C1 (front axle)")
        ax.plot(x2[:k + 1], y2[:k + 1], color="tab:orange", lw=1.0, label="C2 (rear axle)")
        ax.plot(xr[:k + 1], yr[:k + 1], "b-", lw=1.5, label="R")
        ax.plot(*goal, "k*", ms=12, label="goal")
        draw_robot(ax, (x1[k], y1[k], f1[k]), (x2[k], y2[k], f2[k]), r_w, d, color="k", label="frame")
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_aspect("equal")
        ax.set_xlabel("X [m]")
        ax.set_ylabel("Y [m]")
        ax.set_title(f"t = {t[k]:g} s")
        ax.grid(True, alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    if rocks:
        handles.append(Circle((0, 0), 1, color="0.55"))
        labels.append("rocks")
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8)
    fig.suptitle(title or default_title(info))
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return out_path
