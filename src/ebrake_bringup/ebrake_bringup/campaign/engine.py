"""Running a campaign's landings on Dask distributed and writing their rows as they finish.

By default an embedded ``LocalCluster``: one worker process per core, one thread each, BLAS and
OpenMP at one thread (torch too, set by the landing task). With a scheduler address the same
tasks go to an existing cluster, whose workers must import this repository's packages (the same
checkout on every machine, ``PYTHONPATH`` as :func:`worker_pythonpath` gives).

A Dask task is one landing, keyed ``<runner>-<landing key>``. A worker that dies takes its running
landings with it; the scheduler runs them again on another worker (up to
``distributed.scheduler.allowed-failures`` times, then the landing is a failed row). Rows are
written in batches by the client (:class:`~ebrake_bringup.campaign.store.ResultStore`), so a killed
campaign loses at most the landings in flight and those finished in the last ``flush_s``.
"""

from __future__ import annotations

import os
import resource
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ebrake_bringup.campaign.landing import RUNNERS, base_row, run_landing
from ebrake_bringup.campaign.spec import Campaign, Landing
from ebrake_bringup.campaign.store import ResultStore

ROOT = Path(__file__).resolve().parents[4]
SOURCE_PACKAGES = ("ebrake_common", "ebrake_sim", "ebrake_estimator", "ebrake_controller", "ebrake_bringup")
ONE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Thread-pool variables set to 1 for the workers: the worker processes are the parallelism."""
LOCAL_WORKER_TTL = "30 minutes"
"""Heartbeat silence after which the scheduler restarts a LocalCluster worker: long, because a live worker on a
heavily loaded machine can miss Dask's default (docs/campaign.md); a dead worker is seen at once through its closed
connection."""
PREFLIGHT_TIMEOUT_S = 600.0
"""Wall bound on the first task (a worker's start and imports, minutes on a heavily loaded machine), s."""


def worker_pythonpath() -> str:
    """PYTHONPATH a worker needs: the source packages of this checkout, then the caller's."""
    paths = [str(ROOT / "src" / p) for p in SOURCE_PACKAGES]
    rest = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p not in paths]
    return os.pathsep.join(paths + rest)


def _preflight() -> dict[str, Any]:
    """Runs on a worker: what it imports, and its thread settings."""
    import ebrake_bringup.campaign.landing as task

    return {"module": task.__file__, "pid": os.getpid(), **{k: os.environ.get(k) for k in ONE_THREAD}}


def _peak_rss() -> int:
    """Peak resident memory of this (worker) process, bytes."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def start_client(scheduler: str | None, workers: int, dashboard: str | None = ":8787"):
    """A Dask client on an embedded LocalCluster (``scheduler`` None) or on the cluster at ``scheduler``.

    Parameters
    ----------
    scheduler : str or None
        Scheduler address (``tcp://host:8786``); None starts a LocalCluster.
    workers : int
        Worker processes of the LocalCluster, >= 1 (one thread each).
    dashboard : str
        Dashboard address of the LocalCluster (``:0`` for any free port; None: no dashboard server).

    Returns
    -------
    (Client, LocalCluster or None)

    Raises
    ------
    RuntimeError
        Workers that cannot import the campaign's task module (the message says how to start them).
    """
    import dask
    from distributed import Client, LocalCluster

    cluster = None
    if scheduler is None:
        dask.config.set({"distributed.scheduler.worker-ttl": LOCAL_WORKER_TTL})
        os.environ["PYTHONPATH"] = worker_pythonpath()
        for name in ONE_THREAD:
            os.environ[name] = "1"
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=dashboard)
        client = Client(cluster)
    else:
        client = Client(scheduler, timeout="10s")
    try:
        # On every worker: its imports (torch among them) are done before the first landing is timed.
        client.wait_for_workers(1, timeout=PREFLIGHT_TIMEOUT_S)
        client.run(_preflight, wait=True, on_error="raise")
    except Exception as exc:
        client.close()
        if cluster is not None:
            cluster.close()
        raise RuntimeError(f"the Dask workers cannot run campaign landings ({type(exc).__name__}: {exc}); start "
                           f"them from this checkout with PYTHONPATH={worker_pythonpath()}") from None  # fmt: skip
    return client, cluster


@dataclass
class RunStats:
    """What one run of the engine did.

    Attributes
    ----------
    submitted : int
        Landings sent to the cluster (those without a row yet).
    skipped : int
        Landings that already had a row.
    wall_s : float
        Wall time from the first submission to the last row written, s.
    task_wall_s, task_cpu_s : float
        Sum over the landings of their own wall and CPU time inside the task, s.
    failed : int
        Rows with status ``failed``.
    lost : int
        Landings Dask gave up on (their worker died too often): failed rows too.
    interrupted : bool
        Ctrl-C / SIGTERM stopped the run early.
    worker_peak_rss : dict
        Worker address -> peak resident memory, bytes.
    """

    submitted: int = 0
    skipped: int = 0
    wall_s: float = 0.0
    task_wall_s: float = 0.0
    task_cpu_s: float = 0.0
    failed: int = 0
    lost: int = 0
    interrupted: bool = False
    worker_peak_rss: dict[str, int] = field(default_factory=dict)


def pending(campaign: Campaign, store: ResultStore, retry_failed: bool = False) -> list[tuple[Landing, str]]:
    """(landing, runner) pairs of the campaign without a row in ``store``, in spec order (graph ones first)."""
    done = store.finished(include_failed=not retry_failed)
    todo = [(x, "graph") for x in campaign.landings if x.graph and (x.key, "graph") not in done]
    todo += [(x, "in_process") for x in campaign.landings if (x.key, "in_process") not in done]
    return todo


def run_pending(
    client,
    campaign: Campaign,
    store: ResultStore,
    todo: Sequence[tuple[Landing, str]],
    context: dict[str, Any],
    progress: bool = True,
    flush_s: float = 1.0,
    flush_rows: int = 200,
    on_row: Callable[[dict], None] | None = None,
) -> RunStats:
    """Run ``todo`` on the client's cluster; every row goes to ``store``.

    Parameters
    ----------
    client : distributed.Client
        The cluster.
    campaign : Campaign
        Its parameter names give the row's columns.
    store : ResultStore
        Where rows go (the caller holds its lock).
    todo : sequence of (Landing, runner)
        What to run (:func:`pending`).
    context : dict
        ``model``, ``model_sha256``, ``code_commit`` for the rows.
    progress : bool
        A tqdm bar with rate and ETA on stderr.
    flush_s, flush_rows : float, int
        A batch of rows is written after this many seconds or rows, whichever first.
    on_row : callable, optional
        Called with each row as it arrives (after a failed or lost landing too).
    """
    from distributed import as_completed
    from tqdm import tqdm

    unknown = sorted({runner for _, runner in todo} - set(RUNNERS))
    if unknown:
        raise ValueError(f"todo: runners must be in {RUNNERS}, got {unknown}")
    stats = RunStats(submitted=len(todo))
    start = time.perf_counter()
    keys = [f"{runner}-{landing.key}" for landing, runner in todo]
    futures = client.map(run_landing, [x for x, _ in todo], [r for _, r in todo], key=keys,
                         parameter_names=campaign.parameter_names, context=context,
                         out_dir=str(store.folder))  # fmt: skip
    what = {f.key: item for f, item in zip(futures, todo, strict=True)}
    batch: list[dict] = []
    last_flush = time.monotonic()
    bar = tqdm(total=len(todo), unit="landing", disable=not progress, dynamic_ncols=True, smoothing=0.05)
    try:
        for future in as_completed(futures):
            try:
                row = future.result()
            except Exception as exc:  # a landing Dask gave up on (KilledWorker): a failed row, the campaign goes on
                landing, runner = what[future.key]
                row = base_row(landing, runner, campaign.parameter_names, context)
                row["error"] = f"{type(exc).__name__}: {exc}"[:2000]
                row["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
                stats.lost += 1
            future.release()
            stats.failed += row["status"] != "ok"
            stats.task_wall_s += row["wall_s"] if row["wall_s"] == row["wall_s"] else 0.0
            stats.task_cpu_s += row["cpu_s"] if row["cpu_s"] == row["cpu_s"] else 0.0
            batch.append(row)
            if on_row is not None:
                on_row(row)
            bar.update(1)
            if len(batch) >= flush_rows or time.monotonic() - last_flush >= flush_s:
                store.write_part(batch)
                batch, last_flush = [], time.monotonic()
    except KeyboardInterrupt:
        stats.interrupted = True
        client.cancel([f for f in futures if not f.done()])
    finally:
        bar.close()
        store.write_part(batch)
        stats.wall_s = time.perf_counter() - start
    if not stats.interrupted:
        try:
            stats.worker_peak_rss = client.run(_peak_rss)
        except Exception:
            stats.worker_peak_rss = {}
    return stats
