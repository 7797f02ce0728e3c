"""The reference paper's Fig. 6 from one run folder: the robot to scale at t = 4, 12
and 60 s, one panel per instant, each with the frame bend (the robot drawn by
orchestrator.plot.draw_robot), the paths of both axles and of R up to that instant,
the goal and the rocks; axes in m, one common extent, and a title naming the test,
the terrain and the trial. Written by `cfmmr campaign table1` (fig6_carpet.png from
test 1, fig6_sand_rock.png from test 7, by CampaignFig6 while the other trials run)
and by `cfmmr plot RUN` (plots/fig6.png).

The rocks are not recorded in a run: they follow from the plant's terrain, seed and
start pose (plant/terrain.py), so they are regenerated here from run.json's plant
parameters, without stepping any physics.
"""
from __future__ import annotations

import concurrent.futures as cf
import re
from pathlib import Path
from typing import Mapping, Sequence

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
    # The object-oriented API on the Agg canvas, not pyplot: no global figure
    # manager (so a campaign can draw this in a thread beside its workers) and no
    # pyplot import (about half a second of a campaign's serial tail).
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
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

    width = 4.6 * len(instants)
    fig = Figure(figsize=(width, 4.8))
    FigureCanvasAgg(fig)
    # Fixed margins in inches (tick labels, axis labels, the legend row and the
    # title), not tight_layout: the panels share one extent, so one layout fits all,
    # and tight_layout's text measuring costs as much as drawing the figure.
    fig.subplots_adjust(left=0.75 / width, right=1 - 0.15 / width, bottom=0.95 / 4.8,
                        top=1 - 0.55 / 4.8, wspace=0.75 * len(instants) / width)
    axes = fig.subplots(1, len(instants), squeeze=False)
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
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=110)
    return out_path


# Table I's Fig. 6: (the test's trial group, the file's terrain label).
CAMPAIGN_FIG6 = (("test1", "carpet"), ("test7", "sand_rock"))


class CampaignFig6:
    """A Table I campaign's Fig. 6 files, each drawn from the first trial of its test
    (in trial order) that finished ok, in one background thread as soon as that
    trial is known, so that the drawing overlaps the trials still running instead
    of following the campaign.

    `on_result` takes each result as the campaign records it (its run folder
    complete); `close(results)` draws what the results delivered before this process
    started (a resumed campaign) decide, waits for every drawing and raises the first
    drawing's error; `close()` (a campaign cut short) only lets the drawing under way
    finish.
    """

    def __init__(self, out: Path | str, keys: Sequence[str], groups: Mapping[str, str],
                 figures: Sequence[tuple[str, str]] = CAMPAIGN_FIG6):
        self.out = Path(out)
        self._order = {g: [k for k in keys if groups[k] == g] for g, _ in figures}
        self._labels = dict(figures)
        self._done: dict[str, Mapping] = {}
        self._drawn: set[str] = set()
        self._jobs: list[cf.Future] = []
        self._pool = cf.ThreadPoolExecutor(max_workers=1, thread_name_prefix="fig6")

    def _choice(self, group: str) -> Mapping | None:
        """The first ok trial of the group once every trial before it is done."""
        for key in self._order[group]:
            res = self._done.get(key)
            if res is None:
                return None
            if res["status"] == "ok":
                return res
        return None

    def _draw(self, group: str) -> None:
        run = None if group in self._drawn else self._choice(group)
        if run is None:
            return
        self._drawn.add(group)
        test = group.removeprefix("test")
        label = self._labels[group]
        self._jobs.append(self._pool.submit(
            write_fig6, Path(run["out_dir"]), self.out / f"fig6_{label}.png",
            title=f"Table I test {test}, {label}, trial {run['seed']}"))

    def on_result(self, res: Mapping) -> None:
        if res.get("group") in self._order:
            self._done[res["key"]] = res
            self._draw(res["group"])

    def close(self, results: Sequence[Mapping] | None = None) -> None:
        if results is None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            return
        try:
            for res in results:
                self._done.setdefault(res["key"], res)
            for group in self._order:
                self._draw(group)
            for job in self._jobs:
                job.result()
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)
