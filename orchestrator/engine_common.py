"""What both engines share (ours in orchestrator.runner, libcosim in
orchestrator.engines.libcosim): the run's result (`RunResult`), the default
results folder, the columns a run records (and which of them are integers), and the
progress line. The HIL run (hil/run.py) records through the same helpers.
"""
from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

from .fmi3.types import INTEGER_TYPES
from .progress import Progress
from .runfolder import _metrics_module, metrics_kind

if TYPE_CHECKING:
    from .scenario import Scenario


@dataclass
class RunResult:
    status: str  # "ok" | "failed" | "interrupted"
    out_dir: Path
    message: str | None
    summary: dict | None
    wall_time: float
    #: "SIGINT" / "SIGTERM" when a signal stopped the run
    interrupted_by: str | None = None
    #: {"instance", "time", "message"} when an FMU ended the simulation (status ok)
    terminated_by: dict | None = None



def default_out_dir(scenario_name: str, root: Path | None = None) -> Path:
    root = Path("runs") if root is None else Path(root)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in scenario_name) or "run"
    base = root / f"{safe}-{stamp}"
    out, k = base, 2
    while out.exists():
        out = Path(f"{base}-{k}")
        k += 1
    return out


def recorded_columns(scenario: "Scenario", available: Callable[[str], bool]) -> tuple[list[str], list[str]]:
    """(columns to record, notes): the outputs selection (or every connected
    output) plus the metrics' required signals that exist."""
    notes: list[str] = []
    if scenario.outputs is not None:
        cols = list(dict.fromkeys(scenario.outputs))
    else:
        by_inst: dict[str, list[str]] = {n: [] for n in scenario.instances}
        for c in scenario.connections:
            full = f"{c.src}.{c.src_var}"
            if full not in by_inst[c.src]:
                by_inst[c.src].append(full)
        cols = [c for n in scenario.instances for c in by_inst[n]]
    if metrics_kind(scenario) == "cfmmr":
        metrics = _metrics_module()
        if metrics is None:
            notes.append("orchestrator.metrics is not available: summary.json not written")
        else:
            req = metrics.REQUIRED_SIGNALS(scenario.metrics.get("signals"))
            for name in req:
                if name in cols:
                    continue
                if available(name):
                    cols.append(name)
                else:
                    notes.append(f"metrics signal {name} does not exist in this system")
    return cols, notes


def integer_columns(slaves: Mapping[str, Any], columns: Sequence[str]) -> list[str]:
    """The recorded "inst.var" columns whose variables hold integers: FMI 2.0 Integer,
    the FMI 3.0 widths Int8 .. UInt64, Boolean and Enumeration (written as integers)."""
    out = []
    for c in columns:
        inst, _, var = c.partition(".")
        if slaves[inst].variables[var].type in INTEGER_TYPES:
            out.append(c)
    return out


class RunProgress:
    """`progress.Progress` of a run: fraction of the ticks, simulated time, real-time factor.

    The first call (the stepping has begun) also prints one line saying that a
    signal stops the run cleanly; then the bar (terminal) or a line per 10 % and
    the last one at close(tick). Used by both engines."""

    def __init__(self, total_ticks: int, time_of: Callable[[int], float], stop_time: float, quiet: bool):
        self.bar = Progress(total_ticks, "run", quiet=quiet)
        self.time_of = time_of
        self.stop = stop_time
        self.total = total_ticks
        self.announced = quiet

    def _detail(self, tick: int) -> Callable[[], str]:
        def text() -> str:
            el = self.bar.elapsed()
            t = self.time_of(tick)
            return f"t = {t:.3f} / {self.stop:g} s  {(t - self.time_of(0)) / el if el > 0 else 0:.2f}x real time"
        return text

    def __call__(self, tick: int) -> None:
        if not self.announced:
            self.announced = True
            self.bar.stream.write(f"run: stepping ({self.total} steps to t = {self.stop:g} s); Ctrl-C or "
                                  "SIGTERM stops at the next step and keeps the results\n")
            self.bar.stream.flush()
        self.bar.update(tick, self._detail(tick))

    def close(self, tick: int | None = None) -> None:
        """`tick`: the last tick done (its line: 100 % when the run completed)."""
        self.bar.close(tick, self._detail(tick) if tick is not None else "")
