"""Where a sweep runs: a local Dask cluster of worker processes (one per core by default,
started and stopped here), or an existing cluster at a scheduler's address.

Workers run one task at a time (one thread each): a run is Python-bound, so a second
thread in the same process would only wait for the first. On a cluster, start each machine's
workers the same way: ``dask worker tcp://HOST:8786 --nworkers auto --nthreads 1``.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import signal
import threading
from collections.abc import Callable, Iterator

from hil.loop.interrupts import deferred_interrupts
from sweep.errors import SweepError

#: How long to wait for the scheduler to answer, and for its first worker [s].
CONNECT_TIMEOUT_S = 20.0
WORKER_TIMEOUT_S = 60.0


def _has_bokeh() -> bool:
    return importlib.util.find_spec("bokeh") is not None


def _dashboard(client: object) -> str | None:
    """The dashboard's address, when the scheduler serves one (its HTTP server runs without
    bokeh too, but then has no dashboard)."""
    try:
        if "dashboard" not in client.scheduler_info().get("services", {}):
            return None
        served = client.run_on_scheduler(_has_bokeh)
    except Exception:  # a scheduler that will not say: no address to print
        return None
    return client.dashboard_link if served else None


def _local(workers: int | None) -> tuple[object, bool]:
    """A local cluster of ``workers`` processes, and whether Ctrl-C came while it started."""
    from distributed import LocalCluster  # heavy; loaded only when a sweep runs

    n = workers or os.cpu_count() or 1
    dashboard = {"dashboard_address": ":0"} if _has_bokeh() else {
        "scheduler_kwargs": {"dashboard": False}}
    with _workers_ignore_ctrl_c() as held:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               silence_logs=logging.ERROR, **dashboard)
    return cluster, held["interrupted"]


@contextlib.contextmanager
def _workers_ignore_ctrl_c() -> Iterator[dict]:
    """Ignore SIGINT while the worker processes start, so they inherit that: Ctrl-C on the
    terminal reaches the whole process group, and the client alone should act on it (it
    cancels the runs and stops the workers). The client's own threads block it meanwhile
    (a blocked signal is never discarded as ignored, Linux's rule), so a Ctrl-C then is
    held, not lost: taken from the pending signals, it is ``held["interrupted"]``, for the
    caller to act on once the cluster is in hand (and can be closed)."""
    held = {"interrupted": False}
    if threading.current_thread() is not threading.main_thread():
        yield held
        return
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield held
    finally:
        if signal.SIGINT in signal.sigpending():
            signal.sigwait({signal.SIGINT})
            held["interrupted"] = True
        signal.signal(signal.SIGINT, previous)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def check_workers(workers: int | None) -> None:
    """SweepError unless ``workers`` is None (one per core) or at least 1."""
    if workers is not None and workers < 1:
        raise SweepError(f"--workers must be >= 1 (got {workers})")


@contextlib.contextmanager
def open_client(workers: int | None, scheduler: str | None,
                say: Callable[[str], None]) -> Iterator[object]:
    """A Dask client on a local cluster of ``workers`` processes (default: one per core), or
    on the cluster at ``scheduler`` (``tcp://HOST:PORT``); closed at the end."""
    from distributed import Client  # heavy; loaded only when a sweep runs

    check_workers(workers)
    cluster = client = None
    try:
        interrupted = False
        try:
            if scheduler:
                client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
            else:
                cluster, interrupted = _local(workers)
                client = Client(cluster)
        except (OSError, TimeoutError, ValueError) as exc:  # ValueError: not an address
            where = scheduler or "the local cluster"
            raise SweepError(f"cannot reach the Dask scheduler at {where} ({exc}); is "
                             "`dask scheduler` running there?") from exc
        if interrupted:
            raise KeyboardInterrupt
        _wait_for_workers(client, scheduler, say)
        dashboard = _dashboard(client)
        if dashboard:
            say(f"Dask dashboard: {dashboard}")
        yield client
    finally:
        with deferred_interrupts():  # the workers stopped whatever came; then Ctrl-C
            _close(client, cluster)


def _close(client: object | None, cluster: object | None) -> None:
    """Close the client, and the local cluster with its workers' logs quiet (a run still
    going is cut short: that is what stopping means, not an error)."""
    logger = logging.getLogger("distributed")
    level = logger.level
    if cluster is not None:
        if client is not None:
            with contextlib.suppress(Exception):
                client.run(quiet_shutdown)
        quiet_shutdown()
    if client is not None:
        with contextlib.suppress(Exception):
            client.close(timeout=10)
    if cluster is not None:
        with contextlib.suppress(Exception):
            cluster.close(timeout=10)
    logger.setLevel(level)


def quiet_shutdown() -> None:
    """Keep Dask's logs quiet while a local cluster stops under running tasks (a worker's
    heartbeat to the closed scheduler fails)."""
    logging.getLogger("distributed").setLevel(logging.CRITICAL)


def _wait_for_workers(client: object, scheduler: str | None, say: Callable[[str], None]) -> None:
    where = f"the scheduler at {scheduler}" if scheduler else "the local cluster"
    n = len(client.nthreads())
    if n == 0:
        say(f"waiting up to {WORKER_TIMEOUT_S:g} s for a worker to join {where}")
        try:
            client.wait_for_workers(1, timeout=WORKER_TIMEOUT_S)
        except TimeoutError as exc:
            raise SweepError(f"no worker joined {where} in {WORKER_TIMEOUT_S:g} s; start one "
                             "with `dask worker ADDRESS --nthreads 1`") from exc
        n = len(client.nthreads())
    say(f"Dask: {n} worker(s) on {where}")
