"""The real-time readiness check (hil/machine_check.py): what the kernel will grant a
gateway file's [realtime] table, from the process's limits and capabilities and the
kernel's files, as warnings located at the [realtime] keys; and its place in
`cfmmr hil --check`."""
from __future__ import annotations

import os
import resource
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from cfmmr import hil
from cfmmr.hil.config import load_gateway_config
from cfmmr.hil.machine_check import CAP_IPC_LOCK, CAP_SYS_NICE, LOCKED_BYTES, Machine, check_machine, parse_cpu_list

INF = resource.RLIM_INFINITY
EXAMPLE = "builtin:hil/odrive_virtual"

#: a user without privileges: no capabilities, the distributions' default limits
USER = Machine(euid=1000, capabilities=0, rtprio_limit=0, memlock_limit=8 << 20, cpus_allowed=frozenset({0, 1}),
               isolated=frozenset(), rt_runtime_us=950_000, rt_period_us=1_000_000, cpuidle_driver="intel_idle")


def _gateway(tmp_path, realtime: str):
    """The example gateway file with these [realtime] keys in place of its own."""
    text = (Path(hil.__file__).parent / "examples" / "odrive_virtual.toml").read_text()
    lines = text.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("[realtime]"))
    keys = {ln.split("=")[0].strip() for ln in realtime.strip().splitlines()}
    j = i + 1
    while j < len(lines) and not lines[j].startswith("["):
        if lines[j].split("=")[0].strip() in keys:
            lines.pop(j)
            continue
        j += 1
    lines[i + 1:i + 1] = realtime.strip().splitlines()
    path = tmp_path / "gw.toml"
    path.write_text("\n".join(lines) + "\n")
    return load_gateway_config(str(path)), path


def _warnings(problems):
    return [(p.key, p.line) for p in problems]


def test_cpu_lists_parse_as_the_kernel_writes_them():
    assert parse_cpu_list("") == frozenset()
    assert parse_cpu_list("1") == {1}
    assert parse_cpu_list("0-2,5\n") == {0, 1, 2, 5}
    assert parse_cpu_list("2-3,7-8") == {2, 3, 7, 8}


def test_an_unprivileged_user_is_told_that_fifo_and_the_lock_will_be_refused(tmp_path):
    cfg, path = _gateway(tmp_path, "sched_fifo_priority = 50\ncpu_affinity = [1]")
    lines, problems = check_machine(cfg, USER)
    text = path.read_text().splitlines()
    fifo_line = next(k + 1 for k, ln in enumerate(text) if ln.startswith("sched_fifo_priority"))
    assert _warnings(problems) == [("realtime.sched_fifo_priority", fifo_line)] * 2
    assert "SCHED_FIFO 50 will be refused" in problems[0].message and "RLIMIT_RTPRIO 0" in problems[0].message
    assert "mlockall will be refused" in problems[1].message and "RLIMIT_MEMLOCK is 8 MiB" in problems[1].message
    assert "realtime: SCHED_FIFO 50: refused; mlockall: refused" in lines
    assert any("loop on CPU 1, shared with other tasks" in ln for ln in lines)


@pytest.mark.parametrize("machine, fifo, lock", [
    (replace(USER, rtprio_limit=50, memlock_limit=LOCKED_BYTES), "granted (RLIMIT_RTPRIO 50)",
     f"granted (RLIMIT_MEMLOCK {LOCKED_BYTES >> 20} MiB)"),
    (replace(USER, rtprio_limit=INF, memlock_limit=INF), "granted (RLIMIT_RTPRIO unlimited)",
     "granted (RLIMIT_MEMLOCK unlimited)"),
    (replace(USER, capabilities=1 << CAP_SYS_NICE | 1 << CAP_IPC_LOCK), "granted (CAP_SYS_NICE)",
     "granted (CAP_IPC_LOCK)"),
    (replace(USER, euid=0, capabilities=(1 << 41) - 1), "granted (root)", "granted (root)"),
])
def test_a_limit_or_a_capability_that_allows_them_gives_no_warning(tmp_path, machine, fifo, lock):
    cfg, _ = _gateway(tmp_path, "sched_fifo_priority = 50")
    lines, problems = check_machine(cfg, machine)
    assert problems == []
    assert f"realtime: SCHED_FIFO 50: {fifo}; mlockall: {lock}" in lines


def test_root_without_the_capabilities_in_a_container_is_refused(tmp_path):
    """A container's root may lack CAP_SYS_NICE: the capability decides, not the uid."""
    cfg, _ = _gateway(tmp_path, "sched_fifo_priority = 10")
    _, problems = check_machine(cfg, replace(USER, euid=0, capabilities=0, memlock_limit=INF))
    assert [p.key for p in problems] == ["realtime.sched_fifo_priority"]
    assert "SCHED_FIFO 10 will be refused" in problems[0].message


def test_rtprio_below_the_priority_asked_is_refused(tmp_path):
    cfg, _ = _gateway(tmp_path, "sched_fifo_priority = 80")
    _, problems = check_machine(cfg, replace(USER, rtprio_limit=50, memlock_limit=INF))
    assert "SCHED_FIFO 80 will be refused" in problems[0].message


def test_a_cpu_outside_the_process_affinity_and_an_isolated_cpu(tmp_path):
    cfg, _ = _gateway(tmp_path, "cpu_affinity = [3]")
    lines, problems = check_machine(cfg, USER)
    assert [p.key for p in problems] == ["realtime.cpu_affinity"]
    assert "CPU 3 is not available to this process (it may run on 0, 1)" in problems[0].message
    cfg, _ = _gateway(tmp_path, "cpu_affinity = [1]")
    lines, problems = check_machine(cfg, replace(USER, isolated=parse_cpu_list("1")))
    assert problems == [] and "realtime: loop on CPU 1, isolated" in lines


def test_spinning_into_the_kernels_real_time_share_is_warned_of(tmp_path):
    """spin_us / period against sched_rt_runtime_us / sched_rt_period_us (95 % by default):
    9500 us of a 10 ms period (95 %) and 7600 us (76 %, within 20 points) warn; the example's
    200 us (2 %) does not, nor does any spin without throttling (runtime -1)."""
    root = replace(USER, euid=0, capabilities=(1 << 41) - 1)
    for spin, warned in ((9500, True), (7600, True), (7400, False), (200, False)):
        cfg, _ = _gateway(tmp_path, f"sched_fifo_priority = 50\nspin_us = {spin}")
        _, problems = check_machine(cfg, root)
        assert [p.key for p in problems] == (["realtime.spin_us"] if warned else []), spin
    cfg, _ = _gateway(tmp_path, "sched_fifo_priority = 50\nspin_us = 9500")
    assert check_machine(cfg, replace(root, rt_runtime_us=-1))[1] == []
    # without SCHED_FIFO there is no real-time throttling to run into
    cfg, _ = _gateway(tmp_path, "spin_us = 9500")
    assert check_machine(cfg, root)[1] == []


def test_a_halting_idle_is_named():
    cfg = load_gateway_config(EXAMPLE)
    lines, _ = check_machine(cfg, replace(USER, cpuidle_driver="none"))
    assert any("cpuidle driver 'none': an idle CPU halts" in ln for ln in lines)
    lines, _ = check_machine(cfg, USER)
    assert "realtime: cpuidle driver 'intel_idle'" in lines


def test_read_takes_the_kernel_files_and_this_process_limits(tmp_path):
    """Machine.read on a fake root: the files' values; the uid, limits and affinity
    are this process's own (os, resource)."""
    (tmp_path / "proc/self").mkdir(parents=True)
    (tmp_path / "proc/sys/kernel").mkdir(parents=True)
    (tmp_path / "sys/devices/system/cpu/cpuidle").mkdir(parents=True)
    (tmp_path / "proc/self/status").write_text("Name:\tpython\nCapEff:\t0000000000800000\n")
    (tmp_path / "proc/sys/kernel/sched_rt_runtime_us").write_text("900000\n")
    (tmp_path / "proc/sys/kernel/sched_rt_period_us").write_text("1000000\n")
    (tmp_path / "sys/devices/system/cpu/isolated").write_text("1-2\n")
    (tmp_path / "sys/devices/system/cpu/cpuidle/current_driver").write_text("acpi_idle\n")
    m = Machine.read(tmp_path)
    assert m.capabilities == 1 << CAP_SYS_NICE and m.has(CAP_SYS_NICE) and not m.has(CAP_IPC_LOCK)
    assert (m.rt_runtime_us, m.rt_period_us, m.isolated, m.cpuidle_driver) == (900_000, 1_000_000, {1, 2}, "acpi_idle")
    assert m.euid == os.geteuid() and m.cpus_allowed == frozenset(os.sched_getaffinity(0))
    assert m.rtprio_limit == resource.getrlimit(resource.RLIMIT_RTPRIO)[0]
    empty = Machine.read(tmp_path / "nothing")
    assert (empty.capabilities, empty.isolated, empty.rt_runtime_us, empty.cpuidle_driver) == (None, None, None, None)
    assert empty.has(CAP_SYS_NICE) == (os.geteuid() == 0)


def test_check_prints_the_real_time_report(tmp_path):
    cfg, path = _gateway(tmp_path, "sched_fifo_priority = 50\nspin_us = 9500")
    out = subprocess.run([sys.executable, "-m", "cfmmr", "hil", "builtin:default", "--gateway", str(path), "--check"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "realtime: SCHED_FIFO 50: " in out.stdout
    spin_line = next(k + 1 for k, ln in enumerate(path.read_text().splitlines()) if ln.startswith("spin_us"))
    m = Machine.read()
    if m.rt_runtime_us is not None and m.rt_runtime_us >= 0:
        assert f"{path}:{spin_line}: warning: realtime.spin_us: spin_us 9500 busy-waits 95 %" in out.stdout
        n = sum(": warning: " in ln for ln in out.stdout.splitlines())
        assert f"ok (4 axes, replaces 'plant', {n} warning(s))" in out.stdout
