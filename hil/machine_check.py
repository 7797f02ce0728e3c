"""Whether this machine can give the loop what the gateway file's ``[realtime]`` table
asks for, checked before anything is armed: SCHED_FIFO at its priority, the memory lock
that comes with it, the CPUs of ``cpu_affinity`` (available, isolated), the kernel's
real-time throttling against a loop that spins, and whether an idle CPU halts while the
loop sleeps. ``cfmmr hil --check`` prints the report; every ``cfmmr hil`` run prints it.

Warnings only: the run goes on without what the kernel refuses, as hil/rt.py applies
each setting and reports it applied or refused (run.json ``realtime``, with what took
effect in ``realtime.effective``). The check tells a user before the run, from the
process's limits and capabilities (getrlimit(2), capabilities(7)) and the kernel's
files (sched(7), /sys/devices/system/cpu/isolated, the cpuidle driver); see
docs/hardware.md, "Real-time readiness".
"""
from __future__ import annotations

import os
import resource
from dataclasses import dataclass
from pathlib import Path

from ..orchestrator.problems import Problem
from .config import GatewayConfig, source_index

#: capabilities(7) bit numbers
CAP_IPC_LOCK, CAP_SYS_NICE = 14, 23
#: what the loop's process holds locked under SCHED_FIFO (mlockall of the emulated
#: and the rig runs: VmLck 323-363 MiB, bench/RESULTS.md "One run per process"),
#: rounded up: a RLIMIT_MEMLOCK below it makes mlockall fail
LOCKED_BYTES = 512 << 20
#: a loop that busy-waits this close to the kernel's real-time share of the CPU
#: (sched_rt_runtime_us / sched_rt_period_us), before its own compute, is throttled
SPIN_MARGIN = 0.20


@dataclass(frozen=True)
class Machine:
    """What the check reads about this process and kernel (``read``); a test builds one."""

    euid: int
    capabilities: int | None          # CapEff of /proc/self/status; None: unknown
    rtprio_limit: int                 # RLIMIT_RTPRIO, soft; resource.RLIM_INFINITY: unlimited
    memlock_limit: int                # RLIMIT_MEMLOCK [bytes], soft; resource.RLIM_INFINITY: unlimited
    cpus_allowed: frozenset[int]
    isolated: frozenset[int] | None   # None: unknown (no such file)
    rt_runtime_us: int | None         # -1: no throttling; None: unknown
    rt_period_us: int | None
    cpuidle_driver: str | None        # None: unknown

    def has(self, cap: int) -> bool:
        """Whether the process holds capability `cap` (root in a container may not)."""
        if self.capabilities is None:
            return self.euid == 0
        return bool(self.capabilities >> cap & 1)

    @classmethod
    def read(cls, root: Path = Path("/")) -> "Machine":
        def text(rel: str) -> str | None:
            try:
                return (root / rel).read_text().strip()
            except OSError:
                return None

        caps = None
        status = text("proc/self/status") or ""
        for line in status.splitlines():
            if line.startswith("CapEff:"):
                caps = int(line.split()[1], 16)
        isolated = text("sys/devices/system/cpu/isolated")
        runtime, period = text("proc/sys/kernel/sched_rt_runtime_us"), text("proc/sys/kernel/sched_rt_period_us")
        try:
            allowed = frozenset(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            allowed = frozenset(range(os.cpu_count() or 1))
        return cls(euid=os.geteuid(), capabilities=caps,
                   rtprio_limit=resource.getrlimit(resource.RLIMIT_RTPRIO)[0],
                   memlock_limit=resource.getrlimit(resource.RLIMIT_MEMLOCK)[0],
                   cpus_allowed=allowed, isolated=None if isolated is None else parse_cpu_list(isolated),
                   rt_runtime_us=int(runtime) if runtime else None, rt_period_us=int(period) if period else None,
                   cpuidle_driver=text("sys/devices/system/cpu/cpuidle/current_driver"))


def parse_cpu_list(text: str) -> frozenset[int]:
    """The kernel's CPU list format ("0-2,5", "" for none) as a set of CPU numbers."""
    out: set[int] = set()
    for part in text.replace("\n", ",").split(","):
        part = part.strip()
        if not part:
            continue
        lo, _, hi = part.partition("-")
        out.update(range(int(lo), int(hi or lo) + 1))
    return frozenset(out)


def _limit(value: int, unit: int = 1) -> str:
    return "unlimited" if value == resource.RLIM_INFINITY else f"{value // unit}"


def check_machine(cfg: GatewayConfig, machine: Machine | None = None) -> tuple[list[str], list[Problem]]:
    """The report's lines and its warnings (each located at its [realtime] key)."""
    m = machine if machine is not None else Machine.read()
    rt = cfg.realtime
    index = source_index(cfg)
    lines: list[str] = []
    problems: list[Problem] = []

    def warn(key: str, message: str, hint: str) -> None:
        path = ("realtime", key)
        line = index.line_of(path) if index is not None and index.has(path) else None
        problems.append(Problem("warning", message, cfg.source, line, f"realtime.{key}", hint))

    prio = rt.sched_fifo_priority
    if prio:
        who = "root" if m.euid == 0 else None
        fifo = (f"granted ({who or 'CAP_SYS_NICE'})" if m.has(CAP_SYS_NICE) else
                f"granted (RLIMIT_RTPRIO {_limit(m.rtprio_limit)})"
                if m.rtprio_limit == resource.RLIM_INFINITY or m.rtprio_limit >= prio else "refused")
        lock = (f"granted ({who or 'CAP_IPC_LOCK'})" if m.has(CAP_IPC_LOCK) else
                "granted (RLIMIT_MEMLOCK unlimited)" if m.memlock_limit == resource.RLIM_INFINITY else
                f"granted (RLIMIT_MEMLOCK {_limit(m.memlock_limit, 1 << 20)} MiB)"
                if m.memlock_limit >= LOCKED_BYTES else "refused")
        if fifo == "refused":
            warn("sched_fifo_priority", f"SCHED_FIFO {prio} will be refused: this user has RLIMIT_RTPRIO "
                 f"{_limit(m.rtprio_limit)} and no CAP_SYS_NICE, so the loop runs under SCHED_OTHER",
                 f"run as root, give the user an rtprio of at least {prio} (limits.conf), or set 0")
        if lock == "refused":
            warn("sched_fifo_priority", f"mlockall will be refused: RLIMIT_MEMLOCK is {_limit(m.memlock_limit, 1 << 20)} "
                 f"MiB and the loop's process locks about {LOCKED_BYTES >> 20} MiB; its pages can then be paged out "
                 "during the run", "memlock unlimited for the user (limits.conf), or run as root")
        lines.append(f"realtime: SCHED_FIFO {prio}: {fifo}; mlockall: {lock}")
        if m.rt_runtime_us is not None and m.rt_period_us and m.rt_runtime_us >= 0:
            share = m.rt_runtime_us / m.rt_period_us
            spin = rt.spin_us * 1e-6 / cfg.period_s
            if spin >= share - SPIN_MARGIN:
                warn("spin_us", f"spin_us {rt.spin_us:g} busy-waits {spin * 100:.0f} % of each "
                     f"{cfg.period_s * 1e3:g} ms period: with the cycle's own compute the loop reaches the "
                     f"kernel's real-time share of {share * 100:.0f} % of the CPU (sched_rt_runtime_us / "
                     "sched_rt_period_us), and the kernel then stops the SCHED_FIFO loop for the rest of each second",
                     "a spin_us of a few hundred us covers the wake-up")
    cpus = tuple(rt.cpu_affinity)
    if cpus:
        missing = [c for c in cpus if c not in m.cpus_allowed]
        if missing:
            warn("cpu_affinity", f"CPU {', '.join(map(str, missing))} is not available to this process "
                 f"(it may run on {', '.join(map(str, sorted(m.cpus_allowed)))}): the pinning will be refused",
                 "choose CPUs of the process's affinity (taskset -p, the cgroup's cpuset)")
        shared = [c for c in cpus if m.isolated is not None and c not in m.isolated]
        where = ", ".join(map(str, cpus))
        if m.isolated is None:
            lines.append(f"realtime: loop on CPU {where} (whether it is isolated is unknown)")
        elif shared:
            lines.append(f"realtime: loop on CPU {where}, shared with other tasks (not in "
                         "/sys/devices/system/cpu/isolated: isolcpus= or a cpuset reserves a CPU for the loop)")
        else:
            lines.append(f"realtime: loop on CPU {where}, isolated")
    if m.cpuidle_driver is not None:
        halts = m.cpuidle_driver == "none"
        lines.append(f"realtime: cpuidle driver {m.cpuidle_driver!r}"
                     + (": an idle CPU halts while the loop sleeps, so a slow loop's cycle starts cold "
                        "(docs/hardware.md section 7; python bench/hil/bench_wake.py measures it)" if halts else ""))
    return lines, problems


__all__ = ["Machine", "check_machine", "parse_cpu_list", "LOCKED_BYTES", "CAP_IPC_LOCK", "CAP_SYS_NICE"]
