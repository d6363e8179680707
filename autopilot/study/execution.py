"""Running a study's trials: here, on a process pool over the cores, or on a Dask cluster; resumable.

Every backend runs the same function (:func:`autopilot.study.trials.run_chunk`)
on the same trials, each seeded from its own spec (not from its worker), so
the results are identical wherever they ran (apart from the wall-time
fields).  Work is handed out in small chunks of trials so that the progress
bar and the resume store advance steadily and one slow chunk does not keep
a core idle at the end.

* ``Backend("pool", workers=N)``: ``N`` worker processes forked from this one
  (after warming every compiled kernel, so the workers start at once); with
  ``N == 1`` the trials run in this process.
* ``Backend("dask", address=...)``: a running Dask scheduler
  (``tcp://host:port``), or ``"local"`` for a :class:`distributed.LocalCluster`
  of ``workers`` single-threaded worker processes, started and stopped here.
  Remote workers need this package installed (same version) and, for speed,
  ``OPENBLAS_NUM_THREADS=1`` (the Dask nanny sets it by default).

Interrupting (Ctrl-C) stops handing out work, keeps what finished (the
chunks in flight on a pool are waited for, up to :data:`DRAIN_TIMEOUT_S`:
the workers ignore SIGINT, so their trials are never cut) and raises
:class:`KeyboardInterrupt` to the caller.  A trial flown in this process
while a signal came is discarded (:mod:`autopilot.study.interrupts`), and a
signal never cuts a store append.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field

from sim.params import Vehicle

from . import interrupts
from .progress import TrialProgress
from .store import TrialStore
from .trials import Trial, run_chunk

#: Seconds an interrupted pool run waits for the chunks in flight before it abandons them.
DRAIN_TIMEOUT_S = 30.0
#: Seconds to wait for a Dask scheduler to answer.
DASK_CONNECT_TIMEOUT_S = 20.0
MAX_CHUNK = 8


class BackendError(RuntimeError):
    """The backend cannot run (e.g. no Dask scheduler at the address)."""


@dataclass(frozen=True)
class Backend:
    """Where trials run.

    Attributes
    ----------
    kind : {"pool", "dask"}
    workers : int
        Pool: worker processes (1 = this process).  Dask ``local``: worker processes.  Ignored for a
        remote Dask scheduler.
    address : str or None
        Dask: a scheduler address or ``"local"``.
    """

    kind: str = "pool"
    workers: int = 1
    address: str | None = None

    def __post_init__(self):
        if self.kind not in ("pool", "dask"):
            raise ValueError(f"kind: must be 'pool' or 'dask', got {self.kind!r}")
        if not (isinstance(self.workers, int) and self.workers >= 1):
            raise ValueError(f"workers: must be an integer >= 1, got {self.workers!r}")
        if self.kind == "dask" and not self.address:
            raise ValueError("address: a Dask backend needs a scheduler address or 'local'")

    def describe(self) -> str:
        if self.kind == "pool":
            return "this process" if self.workers == 1 else f"process pool, {self.workers} workers"
        if self.address == "local":
            return f"Dask LocalCluster, {self.workers} single-threaded workers"
        return f"Dask cluster at {self.address}"


@dataclass
class RunStats:
    """What a run did."""

    total: int
    reused: int
    computed: int = 0
    wall_s: float = 0.0
    errors: int = 0
    skipped_lines: int = 0
    backend: str = ""
    slots: int = 1
    load_average: dict = field(default_factory=dict)

    @property
    def trials_per_s(self) -> float | None:
        return self.computed / self.wall_s if self.computed and self.wall_s > 0 else None

    def add(self, later: RunStats) -> None:
        """Fold in the stats of a later stage of the same study."""
        self.total += later.total
        self.reused += later.reused
        self.computed += later.computed
        self.wall_s += later.wall_s
        self.errors += later.errors
        self.slots = max(self.slots, later.slots)
        self.load_average["end"] = later.load_average.get("end")


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def chunked(trials: list[Trial], slots: int) -> list[list[Trial]]:
    """Chunks of at most :data:`MAX_CHUNK` trials, about 16 per slot, in plan order."""
    if not trials:
        return []
    size = max(1, min(MAX_CHUNK, math.ceil(len(trials) / (16 * max(1, slots)))))
    return [trials[i : i + size] for i in range(0, len(trials), size)]


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it keeps what finished
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler: terminate() must end a worker


def _mp_context():
    # fork: the workers inherit the warmed kernels and start at once; the parent has no threads yet
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() and sys.platform != "darwin" else "spawn"
    return multiprocessing.get_context(method)


def _noop() -> None:
    return None


def _start_pool(workers: int) -> ProcessPoolExecutor | None:
    """The worker processes, all started now (before any thread of this process, e.g. the progress bar's)."""
    if workers == 1:
        return None
    executor = ProcessPoolExecutor(max_workers=workers, mp_context=_mp_context(), initializer=_ignore_sigint)
    executor.submit(_noop).result()  # with fork, the first submit starts every worker
    return executor


def _run_pool(todo, vehicle, executor: ProcessPoolExecutor | None, workers: int, on_rows) -> int:
    if executor is None:
        for trial in todo:  # one by one: each trial is stored as soon as it finished
            on_rows(run_chunk(vehicle, [trial]))
        return 1
    chunks = chunked(todo, workers)
    pending = set()
    try:
        pending = {executor.submit(run_chunk, vehicle, c) for c in chunks}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                on_rows(fut.result())
    except KeyboardInterrupt:
        for fut in pending:
            fut.cancel()
        running = [f for f in pending if not f.cancelled()]
        try:
            finished, _ = wait(running, timeout=DRAIN_TIMEOUT_S)  # keep the chunks already in flight
            for fut in finished:
                if fut.exception() is None:
                    on_rows(fut.result())
        except KeyboardInterrupt:  # a second Ctrl-C: do not wait
            pass
        _terminate(executor)
        raise
    except BaseException:
        _terminate(executor)
        raise
    executor.shutdown(wait=True)
    return workers


def _terminate(executor: ProcessPoolExecutor) -> None:
    processes = list((getattr(executor, "_processes", None) or {}).values())  # no public way to stop running work
    executor.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        if p.is_alive():
            p.terminate()
    for p in processes:
        p.join(timeout=5.0)


def _run_dask(todo, vehicle, backend: Backend, on_rows) -> int:
    import logging

    import dask
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    try:
        if backend.address == "local":
            # Without their statistical profiler (a stack sample of the running task every 10 ms), the workers
            # fly a trial as fast as the pool's (measured: 25 % slower with it, for these pure-Python tasks).
            # A cluster of the user's keeps its own settings: DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False.
            with dask.config.set({"distributed.worker.profile.enabled": False}):
                cluster = LocalCluster(n_workers=backend.workers, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.CRITICAL)  # fmt: skip
            client = Client(cluster, set_as_default=False)
        else:
            client = Client(backend.address, timeout=DASK_CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError) as err:
        if cluster is not None:
            cluster.close()
        raise BackendError(f"--dask: cannot reach a Dask scheduler at {backend.address!r}: {err}") from None
    futures = []
    try:
        if not client.nthreads():
            client.wait_for_workers(1, timeout=DASK_CONNECT_TIMEOUT_S)
        slots = sum(client.nthreads().values())
        chunks = chunked(todo, slots)
        vehicle_future = client.scatter(vehicle, broadcast=True, hash=False)
        futures = [client.submit(run_chunk, vehicle_future, c, pure=False) for c in chunks]
        for fut in as_completed(futures, loop=client.loop):
            on_rows(fut.result())
    except KeyboardInterrupt:
        client.cancel(futures)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return slots


def warm_up(vehicle: Vehicle, plan: list[Trial]) -> None:
    """Compile (or load from the on-disk cache) every kernel the plan's flights use, in this process."""
    from dataclasses import replace

    from autopilot.sitl.headless import fly

    seen = set()
    for t in plan:
        c = t.case
        key = (c.controller, c.estimator, c.position_sensor, c.care_solver)
        if key in seen:
            continue
        seen.add(key)
        fly(replace(c, duration_s=4.0 / c.control_rate_hz, tosses=(), toss_rate_per_s=0.0), vehicle)


def run_plan(plan: list[Trial], vehicle: Vehicle, backend: Backend, store_dir, *, progress: bool = False,
             description: str = "trials", on_start: Callable | None = None) -> tuple[dict[str, dict], RunStats]:  # fmt: skip
    """Run every trial of ``plan`` not already in the store of ``store_dir``; all results by trial id.

    Parameters
    ----------
    plan : list of Trial
    vehicle : Vehicle
    backend : Backend
    store_dir : path
        Holds ``trials.jsonl`` (:class:`~autopilot.study.store.TrialStore`).
    progress : bool
        Show a progress bar on stderr.
    description : str
        The progress bar's label.
    on_start : callable, optional
        Called with the :class:`RunStats` (total, reused) before the first trial runs.

    Returns
    -------
    results : dict
        ``{trial_id: result}`` for every trial of the plan that finished (now or before).
    stats : RunStats

    Raises
    ------
    KeyboardInterrupt
        After keeping every finished trial.
    BackendError, autopilot.study.store.StoreBusyError
    """
    by_id = {t.trial_id: t for t in plan}
    with TrialStore(store_dir) as store:
        done = store.load()
        results = {tid: done[tid] for tid in by_id if tid in done}
        todo = [t for tid, t in by_id.items() if tid not in done]
        stats = RunStats(total=len(by_id), reused=len(results), skipped_lines=store.skipped_lines,
                         backend=backend.describe())  # fmt: skip
        stats.load_average["start"] = _load()
        if on_start is not None:
            on_start(stats)
        executor = None
        if todo and backend.kind == "pool":
            warm_up(vehicle, todo)
            executor = _start_pool(backend.workers)
        slots = 0
        wall0 = time.perf_counter()
        with TrialProgress(len(by_id), len(results), description, enabled=progress) as bar:

            def on_rows(rows):
                with interrupts.deferred():  # a Ctrl-C here waits until the rows are stored
                    store.append(by_id, rows)
                    results.update(rows)
                    stats.computed += len(rows)
                    stats.errors += sum(1 for _, r in rows if "error" in r)
                    bar.advance(len(rows))

            try:
                if not todo:
                    pass
                elif backend.kind == "pool":
                    slots = _run_pool(todo, vehicle, executor, backend.workers, on_rows)
                else:
                    slots = _run_dask(todo, vehicle, backend, on_rows)
            except BaseException:
                if executor is not None:
                    _terminate(executor)
                raise
            finally:
                stats.wall_s = time.perf_counter() - wall0
                stats.slots = slots
                stats.load_average["end"] = _load()
    stats.errors = sum(1 for r in results.values() if "error" in r)
    return results, stats


def run_stages(next_stage: Callable, plan: list[Trial], vehicle: Vehicle, backend: Backend, store_dir, *,
               progress: bool = False, description: str = "trials",
               on_start: Callable | None = None) -> tuple[dict[str, dict], RunStats]:  # fmt: skip
    """:func:`run_plan` stage by stage: ``next_stage(plan, results)`` picks the next trials from what is known.

    A study whose later trials depend on earlier results (``quad-study cost``
    stops raising a controller's rate once it misses real time) runs this way;
    resuming works as for :func:`run_plan`.  Returns when ``next_stage`` returns
    no trial.
    """
    results: dict[str, dict] = {}
    stats = None
    while todo := [t for t in next_stage(plan, results) if t.trial_id not in results]:
        res, st = run_plan(todo, vehicle, backend, store_dir, progress=progress, description=description,
                           on_start=on_start if stats is None else None)  # fmt: skip
        if not set(res) >= {t.trial_id for t in todo}:  # pragma: no cover - run_plan returns them all or raises
            raise RuntimeError("a stage ended with trials missing")
        results.update(res)
        if stats is None:
            stats = st
        else:
            stats.add(st)
    if stats is None:
        stats = RunStats(total=0, reused=0, backend=backend.describe())
    stats.errors = sum(1 for r in results.values() if "error" in r)
    return results, stats


def _load() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover
        return None
