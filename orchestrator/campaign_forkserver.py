"""The fork server a "local:N" Dask cluster's worker processes start from.

With Python's default for Dask workers (spawn) each of the N workers is a fresh
interpreter that imports distributed (about 0.8 s here) before it can take a
task, and then what a trial runs on its first trial; the campaign process
imports distributed once more before it can start the scheduler. With
multiprocessing's "forkserver" method a server process imports all of that once
(`PRELOAD`), started by `start` before the campaign process imports distributed
itself, so the two imports run side by side on two cores, and each worker is
then a fork of the server, with every module loaded and nothing to import
(bench/campaign/bench_campaign.py sweep --on dask; bench/RESULTS.md). Forking is
safe here where a fork of the campaign process would not be: the server is a
process of its own, started before the cluster's threads exist, and the method is
one distributed offers itself (its configuration's multiprocessing-method, whose
own preload imports numpy in the server the same way).

Only where the platform offers it (not on Windows): `start` returns the dask
configuration that selects it, or an empty one.
"""
from __future__ import annotations

import multiprocessing
import multiprocessing.forkserver

from .trial import TRIAL_MODULES

#: imported by the server, so by every worker forked from it: distributed's worker
#: and nanny, the task module, and what every trial imports
PRELOAD = ("distributed", "distributed.nanny", "cfmmr.orchestrator.campaign_dask", *TRIAL_MODULES)

METHOD_KEY = "distributed.worker.multiprocessing-method"
#: the scheduler address that means "a LocalCluster of N workers for this campaign"
LOCAL_PREFIX = "local:"


def start() -> dict[str, str]:
    """Start the fork server with `PRELOAD` (once per process; later calls find it
    running) and return the dask config that makes a LocalCluster's nannies start
    their workers from it; {} where forkserver does not exist."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return {}
    multiprocessing.get_context("forkserver").set_forkserver_preload(list(PRELOAD))
    multiprocessing.forkserver.ensure_running()
    return {METHOD_KEY: "forkserver"}
