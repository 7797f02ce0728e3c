"""Campaign trials as tasks on a Dask distributed cluster.

- The FMUs are built once by the client and shipped to the workers by a worker
  plugin (`ShipFmus`): the scheduler keeps their bytes and runs the plugin on
  every worker, also on one that joins or restarts later (Dask's documented
  behaviour of registered worker plugins); it writes them once
  into the worker machine's temp folder, ``cfmmr-fmus/<sha256 of the bundle>/``,
  where every trial of that worker finds them. Trials never build FMUs.
- Results: with ``results="client"`` (no shared filesystem needed) a worker runs
  the trial in a local temp folder and returns its files with the result; the
  client writes them into the campaign folder. With ``results="shared"`` the
  workers write into the campaign folder themselves, which they must see at the
  same path (NFS, a cluster's shared home). ``"auto"`` (default) is "shared" on a
  "local:N" cluster, whose workers are processes of this machine, and "client"
  on any other scheduler (`resolve_results`).
- Worker loss: a worker that dies mid-trial (killed, out of memory, its machine
  lost) makes the scheduler rerun its trial on another worker; the scheduler's
  ``distributed.scheduler.allowed-failures`` bounds how often ("local:N" sets
  1: one rerun; tests/orchestrator/test_campaign_dask.py). A trial counts once: only the client records results,
  one per trial key, and a worker's files are renamed into place whole.
- Each trial announces its start on the ``cfmmr-trial-started`` event topic
  (key, worker, pid); `run_dask`'s on_started receives them.

A scheduler address "local:N" starts a `distributed.LocalCluster` of N worker
processes on loopback for the campaign (docs/campaigns.md).
"""
from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import shutil
import socket
import tempfile
import uuid
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping

from distributed.diagnostics.plugin import WorkerPlugin

from .trial import Recording, Trial, TrialResult, place, run_trial

STARTED_TOPIC = "cfmmr-trial-started"
LOCAL_PREFIX = "local:"
RESULTS = ("auto", "client", "shared")
PLUGIN_NAME = "cfmmr-ship-fmus"
#: preload (script text) of a local cluster's workers: they share the terminal's
#: process group, so Ctrl-C reaches them too; they leave it to the campaign
#: process, which cancels their tasks and closes the cluster (one line, no
#: traceback from each worker)
LOCAL_WORKER_SETUP = """
import logging, signal
def dask_setup(worker):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # distributed.worker and its siblings may carry their own level (dask's logging
    # config), which the parent's would not override: the heartbeat that fails while
    # the interrupted cluster closes logs a warning with a traceback otherwise
    for name in ["distributed", *logging.root.manager.loggerDict]:
        if name == "distributed" or name.startswith("distributed."):
            logging.getLogger(name).setLevel(logging.ERROR)
"""


#: dask's nanny sets glibc's malloc trim threshold of its worker to 65536 B before it
#: starts it (distributed.nanny.pre-spawn-environ). That fixes the threshold (glibc then
#: stops adapting it and its mmap threshold to the program) and returns every freed
#: block at the heap's top above 64 KiB to the kernel, so a trial's Parquet write,
#: zstd's buffers and the recorder's arrays are mapped and zero-filled again in every
#: trial (bench/RESULTS.md). None unsets it (dask's documented way): glibc keeps its
#: own dynamic thresholds, as in the process pool's workers; dask's other pre-spawn
#: variables stay.
NO_MALLOC_TRIM = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}
#: the worker's event-loop timers, each of which takes the GIL from the trial's thread
#: whenever it fires: the 20 ms tick only measures how late the loop runs (for a
#: warning above 3 s), the 100 ms memory monitor pauses, spills or ends a worker near
#: its memory limit (a trial holds tens of MB), the 500 ms system monitor samples
#: psutil for the dashboard. At dask's defaults a worker thread running pure Python
#: loses 2.3 % of its time to them, at these 0.5 % (a process: 0.01 %;
#: bench/campaign/bench_campaign.py gil, bench/RESULTS.md).
WORKER_TIMERS = {"distributed.admin.tick.interval": "1s", "distributed.worker.memory.monitor-interval": "1s",
                 "distributed.admin.system-monitor.interval": "2s"}
#: the dask config of a "local:N" cluster: one rerun of a lost worker's trial, no
#: statistical profiler in the workers (it samples every thread's stack every 10 ms,
#: taking the GIL from the trial it would only describe; bench/campaign/bench_campaign.py),
#: the workers' environment without the malloc trim threshold (NO_MALLOC_TRIM) and
#: slower timers (WORKER_TIMERS); docs/campaigns.md gives the same settings for a
#: cluster started by hand
BASE_CONFIG = {"distributed.scheduler.allowed-failures": 1, "distributed.worker.profile.enabled": False}
LOCAL_CONFIG = {**BASE_CONFIG, **NO_MALLOC_TRIM, **WORKER_TIMERS}


def fmu_cache_dir(digest: str) -> Path:
    """Where a worker machine keeps the shipped FMUs of one bundle."""
    return Path(tempfile.gettempdir()) / "cfmmr-fmus" / digest


def bundle_of(folder: Path) -> tuple[dict[str, bytes], str]:
    """({name.fmu: bytes}, sha256 over names and contents) of a folder's FMUs."""
    files = {p.name: p.read_bytes() for p in sorted(Path(folder).glob("*.fmu"))}
    h = hashlib.sha256()
    for name, data in files.items():
        h.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return files, h.hexdigest()


def materialize(files: Mapping[str, bytes], digest: str) -> Path:
    """Write a bundle into fmu_cache_dir(digest) once (atomically: a second
    process finds it complete or writes its own copy and drops it)."""
    root = fmu_cache_dir(digest)
    if (root / ".complete").is_file():
        return root
    tmp = root.with_name(f"{digest}.tmp-{uuid.uuid4().hex[:8]}")
    tmp.mkdir(parents=True)
    for name, data in files.items():
        (tmp / name).write_bytes(data)
    (tmp / ".complete").write_text("")
    try:
        os.replace(tmp, root)
    except OSError:   # another worker process of this machine was first
        shutil.rmtree(tmp, ignore_errors=True)
    return root


class ShipFmus(WorkerPlugin):
    """Worker plugin: the bundle's FMUs into the worker machine's cache at setup."""

    def __init__(self, files: Mapping[str, bytes], digest: str):
        self.files, self.digest = dict(files), digest

    def setup(self, worker=None) -> None:
        materialize(self.files, self.digest)

    def teardown(self, worker=None) -> None:
        pass


def dask_trial(trial: Trial, out_root: str, digest: str | None, recording: Recording,
               results: str) -> dict:
    """The task: one trial on a worker (see the module docstring)."""
    fmu_dir = None
    if digest is not None:
        fmu_dir = fmu_cache_dir(digest)
        if not (fmu_dir / ".complete").is_file():
            raise RuntimeError(f"the shipped FMUs are not on this worker ({fmu_dir})")
    _announce(trial.key)
    if results == "shared":
        return run_trial(trial, out_root, str(fmu_dir) if fmu_dir else None, recording)
    local = tempfile.mkdtemp(prefix="cfmmr-trial-")
    try:
        res = run_trial(trial, local, str(fmu_dir) if fmu_dir else None, recording)
        folder = Path(local) / trial.key
        res["files"] = {p.relative_to(folder).as_posix(): p.read_bytes()
                        for p in sorted(folder.rglob("*")) if p.is_file()}
        return res
    finally:
        shutil.rmtree(local, ignore_errors=True)


def _announce(key: str) -> None:
    from distributed import get_worker

    try:
        worker = get_worker()
    except ValueError:   # not on a worker (called directly)
        return
    worker.log_event(STARTED_TOPIC, {"key": key, "worker": worker.address,
                                     "host": socket.gethostname(), "pid": os.getpid()})


def resolve_results(results: str, address: str) -> str:
    """"client" or "shared" for a results choice of RESULTS and a scheduler
    address: "auto" is "shared" on a local cluster (the same filesystem, nothing to
    ship), "client" elsewhere."""
    if results not in RESULTS:
        raise ValueError(f"dask results must be one of {', '.join(RESULTS)}, got {results!r}")
    if results == "auto":
        return "shared" if address.startswith(LOCAL_PREFIX) else "client"
    return results


@contextlib.contextmanager
def connect(address: str) -> Iterator[Any]:
    """A Client of the scheduler at `address`, or of a LocalCluster for "local:N"."""
    import dask
    from distributed import Client, LocalCluster

    if address.startswith(LOCAL_PREFIX):
        try:
            n = int(address[len(LOCAL_PREFIX):])
        except ValueError:
            raise ValueError(f"--dask local:N needs a number of workers, got {address!r}") from None
        if n < 1:
            raise ValueError(f"--dask local:N needs N >= 1, got {address!r}")
        quiet = logging.getLogger("distributed")
        level = quiet.level
        quiet.setLevel(logging.ERROR)   # the campaign's progress line is the console output
        try:
            with dask.config.set(LOCAL_CONFIG):
                with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=":0", preload=[LOCAL_WORKER_SETUP]) as cluster, \
                        Client(cluster) as client:
                    yield client
        finally:
            quiet.setLevel(level)
        return
    with Client(address) as client:
        yield client


def run_dask(trials: list[Trial], out_root: str, fmu_dir: str | None, address: str,
             record: Callable[[dict], None], *, recording: Recording = Recording(),
             results: str = "auto", on_started: Callable[[dict], None] | None = None) -> None:
    """Run `trials` on the cluster; `record` each result as it arrives."""
    from distributed import as_completed

    results = resolve_results(results, address)
    with connect(address) as client:
        digest = None
        if fmu_dir:
            files, digest = bundle_of(Path(fmu_dir))
            client.register_plugin(ShipFmus(files, digest), name=f"{PLUGIN_NAME}-{digest[:12]}")
        if on_started is not None:
            client.subscribe_topic(STARTED_TOPIC, lambda event: on_started(event[1]))
        futures = {}
        for t in trials:
            fut = client.submit(dask_trial, t, out_root, digest, recording, results,
                                key=f"cfmmr-{t.key}-{uuid.uuid4().hex[:8]}", pure=False, retries=0)
            futures[fut] = t
        try:
            for fut in as_completed(list(futures)):
                t = futures[fut]
                try:
                    res = fut.result()
                except Exception as exc:  # the worker was lost too often (KilledWorker), etc.
                    res = TrialResult(t.key, t.group, t.seed, "failed",
                                      f"dask: {type(exc).__name__}: {exc}", None, 0.0,
                                      str(Path(out_root) / t.key), list(t.overrides)).to_json()
                else:
                    files = res.pop("files", None)
                    if files is not None:
                        _unpack(files, Path(out_root), t.key)
                    res["out_dir"] = str(Path(out_root) / t.key)
                record(res)
                fut.release()
        except BaseException:
            client.cancel(list(futures), force=True)
            raise


def _unpack(files: Mapping[str, bytes], out_root: Path, key: str) -> None:
    from .trial import STAGING

    staging = out_root / STAGING / f"{key}-{uuid.uuid4().hex[:12]}"
    for rel, data in files.items():
        path = staging / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    staging.mkdir(parents=True, exist_ok=True)
    place(staging, out_root / key)
