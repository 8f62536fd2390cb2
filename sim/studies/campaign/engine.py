"""Campaign engines: a serial loop in this process, or Dask (a local cluster of
single-threaded worker processes, or an existing cluster); ``run_campaign`` runs what is not
yet in the table, consolidates it and writes the summary."""

from __future__ import annotations

import math
import os
import queue
import time
import uuid
from collections import Counter, deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planner.core.atomic import atomic_write_bytes, atomic_write_json
from planner.core.errors import InputError
from planner.core.progress import Progress
from sim.studies.campaign.grid import task_key
from sim.studies.campaign.options import (  # re-exported: the engine's public names
    CONNECT_TIMEOUT_S,
    EngineOptions,
    _security,
    check_reachable,
)
from sim.studies.campaign.summary import summarize
from sim.studies.campaign.table import ResultsTable
from sim.studies.campaign.task import TaskOptions, failure_row, plan_key, run_task

__all__ = ["CONNECT_TIMEOUT_S", "CampaignRun", "EngineOptions", "check_reachable", "run_campaign"]


@dataclass
class CampaignRun:
    """What one invocation did. ``complete``: every task of the grid has a row."""

    out_dir: Path
    run_id: str
    tasks: int
    skipped: int
    ran: int
    lost: int
    wall_s: float
    complete: bool
    summary: dict[str, Any]
    paths: dict[str, Path]
    ran_keys: list[str] = field(default_factory=list)


RETRY_CAUSES = ("timeout", "error")  # what --retry runs again (a verdict is an answer)


class _Writer:
    """Rows into part files (every ``flush_every``), replays beside the table, counters.
    ``add`` returns False when the row is held back for a retry (``retry`` more attempts
    per key; the row of the last attempt is written, with its ``attempts``)."""

    def __init__(self, table: ResultsTable, run_id: str, flush_every: int,
                 on_row: Callable[[dict[str, Any]], None] | None, bar: Progress,
                 retry: int = 0) -> None:
        self.table, self.run_id, self.flush_every = table, run_id, flush_every
        self.on_row, self.bar = on_row, bar
        self.retry = retry
        self.attempts: Counter[str] = Counter()
        self.buffer: list[dict[str, Any]] = []
        self.keys: list[str] = []
        self.causes: Counter[str] = Counter()
        self.replays = table.dir / "replays"

    def add(self, result: dict[str, Any]) -> bool:
        row = dict(result["row"])
        self.attempts[row["key"]] += 1
        if row.get("cause") in RETRY_CAUSES and self.attempts[row["key"]] <= self.retry:
            return False
        row["attempts"] = self.attempts[row["key"]]
        if result.get("replay"):
            path = atomic_write_bytes(self.replays / f"{row['key']}.rrd", result["replay"])
            row["replay"] = str(path.relative_to(self.table.dir))
        self.buffer.append(row)
        self.keys.append(row["key"])
        self.causes[row["cause"]] += 1
        if len(self.buffer) >= self.flush_every:
            self.flush()
        self.bar.update()
        if self.on_row is not None:
            self.on_row(row)
        return True

    def flush(self) -> None:
        if self.buffer:
            self.table.append(self.buffer, self.run_id)
            self.buffer = []


def _run_serial(todo: list[tuple[str, dict[str, Any]]], topts: TaskOptions, writer: _Writer,
                task_fn: Callable[..., dict[str, Any]]) -> int:
    from sim.interrupts import received

    for _key, params in todo:
        while True:
            result = task_fn(params, topts)
            if received() is not None:
                # A stop signal came during the task (it may have reported it as an error):
                # record nothing for it, a resume runs it again.
                raise KeyboardInterrupt
            if writer.add(result):
                break  # else held back for a retry: run it again
    return 0


class _Queue:
    """The tasks still to submit, grouped by plan (``plan_key``) in grid order, and which
    plan each worker made last: a free worker is given a draw of its own plan when one is
    left (its plan cache then serves it), else the first plan no other worker holds, else
    any. Without it, two workers taking a plan's draws in turn would each make every plan."""

    def __init__(self, todo: list[tuple[str, dict[str, Any]]]) -> None:
        self.plans: dict[str, deque[tuple[str, dict[str, Any]]]] = {}
        for item in todo:
            self.plans.setdefault(plan_key(item[1]), deque()).append(item)
        self.owner: dict[str, str] = {}  # worker address -> plan key given last

    def __bool__(self) -> bool:
        return bool(self.plans)

    def push_front(self, item: tuple[str, dict[str, Any]]) -> None:
        """A task to run again (a retry): first of its plan."""
        pk = plan_key(item[1])
        self.plans[pk] = self.plans.pop(pk, deque())
        self.plans[pk].appendleft(item)

    def pop_for(self, worker: str, live: Iterable[str]) -> tuple[str, dict[str, Any]]:
        pk = self.owner.get(worker)
        if pk not in self.plans:
            held = {self.owner.get(w) for w in live if w != worker}
            pk = next((k for k in self.plans if k not in held), next(iter(self.plans)))
        q = self.plans[pk]
        item = q.popleft()
        if not q:
            del self.plans[pk]
        self.owner[worker] = pk
        return item


def _run_dask(todo: list[tuple[str, dict[str, Any]]], topts: TaskOptions, writer: _Writer,
              opts: EngineOptions, run_id: str, task_fn: Callable[..., dict[str, Any]],
              log: Callable[[str], None]) -> int:
    """Submit with at most one task per worker thread in flight (so an interrupt leaves
    little running), each to a free worker, the draws of one plan to the worker that made it
    (``_Queue``; loosely: a task whose worker died runs on another); rows are written here as
    futures finish. The backstop counts from when the scheduler first shows a task processing
    on a worker, not from its submission: a task waiting for a worker that is (re)starting is
    not running late. Returns the number of tasks lost (cancelled by the cluster: no row; a
    rerun picks them up)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError("the Dask engine needs dask[distributed] (pip install "
                         "'rover-mission[campaign]'); or use --engine serial") from None
    cluster = None
    if opts.scheduler:
        check_reachable(opts.scheduler, CONNECT_TIMEOUT_S)
        try:
            client = Client(opts.scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False,
                            security=_security(opts))
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler {opts.scheduler}: cannot connect "
                             f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
                             ) from None
        log(f"cluster: {opts.scheduler}")
    else:
        cluster = LocalCluster(n_workers=max(opts.workers, 1), threads_per_worker=1,
                               processes=True, dashboard_address=None)
        client = Client(cluster, set_as_default=False)
        log(f"cluster: local, {max(opts.workers, 1)} worker processes, scheduler "
            f"{cluster.scheduler_address}")
    backstop = opts.backstop_s if opts.backstop_s is not None else (
        2.0 * opts.timeout_s + 60.0 if opts.timeout_s > 0 else math.inf)
    done_q: queue.Queue[Any] = queue.Queue()
    # future -> (key, params, wall-clock submit time, monotonic start on a worker or None,
    # the worker it was given to)
    inflight: dict[Any, tuple[str, dict[str, Any], float, float | None, str]] = {}
    pending = _Queue(todo)
    lost = 0
    try:
        client.wait_for_workers(1, timeout=300)
        while pending or inflight:
            threads = client.nthreads()
            busy = Counter(v[4] for v in inflight.values())
            free = [w for w in sorted(threads) for _ in range(threads[w] - busy[w])]
            cap = max(1, sum(threads.values()))
            while pending and len(inflight) < cap:
                worker = free.pop(0) if free else next(iter(sorted(threads)), "")
                key, params = pending.pop_for(worker, threads)
                # One Dask key per attempt: a retry under the first key would get the first
                # attempt's result back.
                attempt = writer.attempts[key]
                fut = client.submit(task_fn, params, topts,
                                    key=f"rover-task-{key}-{run_id}-{attempt}", pure=False,
                                    retries=0, workers=[worker] if worker else None,
                                    allow_other_workers=True)
                inflight[fut] = (key, params, time.time(), None, worker)
                fut.add_done_callback(done_q.put)
            try:
                finished = [done_q.get(timeout=1.0)]
            except queue.Empty:
                finished = []
            while True:
                try:
                    finished.append(done_q.get_nowait())
                except queue.Empty:
                    break
            for fut in finished:
                if fut not in inflight:
                    continue
                key, params, t_wall, _, _ = inflight.pop(fut)
                if fut.status == "finished":
                    if not writer.add(fut.result()):
                        pending.push_front((key, params))  # held back: retry it
                elif fut.status == "error":
                    # The task function never raises for a run's failure: this is a worker
                    # that died on every attempt (KilledWorker) or a transport failure. The
                    # task is deterministic, so record it rather than loop on it.
                    exc = fut.exception()
                    if not writer.add({"row": failure_row(
                            params, "error", type(exc).__name__,
                            str(exc).splitlines()[0] if str(exc) else "", t_wall)}):
                        pending.push_front((key, params))
                else:
                    lost += 1
            now = time.monotonic()
            if math.isfinite(backstop) and any(v[3] is None for v in inflight.values()):
                running = {k for ks in client.processing().values() for k in ks}
                for fut, (key, params, t_wall, t_run, w) in list(inflight.items()):
                    if t_run is None and fut.key in running:
                        inflight[fut] = (key, params, t_wall, now, w)
            for fut, (key, params, t_wall, t_run, _) in list(inflight.items()):
                if t_run is not None and now - t_run > backstop:
                    inflight.pop(fut)
                    # A thread stuck in compiled code cannot be stopped, and it keeps its
                    # worker's only slot: restart that worker process (its nanny does).
                    stuck = [w for w, ks in client.processing().items() if fut.key in ks]
                    fut.cancel()
                    if stuck:
                        try:
                            client.restart_workers(stuck, raise_for_error=False)
                        except Exception as exc:  # the row below matters more than this
                            log(f"could not restart worker {stuck}: {exc}")
                    if not writer.add({"row": failure_row(
                            params, "timeout", "TaskTimeout",
                            f"no answer from the worker within the {backstop:g} s backstop",
                            t_wall)}):
                        pending.push_front((key, params))
    finally:
        for fut in inflight:
            fut.cancel()
        client.close()
        if cluster is not None:
            cluster.close()
    return lost


def _failed_keys(table: ResultsTable) -> set[str]:
    """Keys whose every row is a timeout or an error (what a resume with ``retry`` reruns)."""
    import pyarrow.parquet as pq

    ok: set[str] = set()
    failed: set[str] = set()
    for f in table._files():
        t = pq.read_table(f, columns=["key", "cause"])
        for k, c in zip(t["key"].to_pylist(), t["cause"].to_pylist(), strict=True):
            (failed if c in RETRY_CAUSES else ok).add(k)
    return failed - ok


def run_campaign(tasks: Iterable[dict[str, Any]], out_dir: str | Path,
                 options: EngineOptions | None = None, *,
                 on_row: Callable[[dict[str, Any]], None] | None = None,
                 task_fn: Callable[..., dict[str, Any]] = run_task,
                 log: Callable[[str], None] | None = None) -> CampaignRun:
    """Run the tasks not yet in ``out_dir``'s table (with ``options.retry``, also those whose
    rows are only timeouts or errors); consolidate; write ``summary.json``.

    ``on_row(row)`` is called after each row is recorded (an exception from it stops the
    campaign after the row is safely written). ``KeyboardInterrupt`` consolidates what
    finished and propagates."""
    opts = options or EngineOptions()
    say = log or (lambda msg: print(msg, flush=True))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = ResultsTable(out)
    unique: dict[str, dict[str, Any]] = {}
    for p in tasks:
        unique.setdefault(task_key(p), p)
    done = table.done_keys()
    if opts.retry:
        done -= _failed_keys(table)
    todo = [(k, p) for k, p in unique.items() if k not in done]
    skipped = len(unique) - len(todo)
    if opts.max_tasks is not None:
        todo = todo[:opts.max_tasks]
    # time for readability, a random suffix so two runs started in one second never share part
    # file names (uuid4: not derived from the seed, it names a run, not a result)
    stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime())
    run_id = f"{stamp}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    serial = opts.engine == "serial" or (opts.workers == 0 and not opts.scheduler)
    say(f"campaign: {len(unique)} tasks, {skipped} already done, {len(todo)} to run "
        f"({'serial' if serial else 'dask'}), results in {out}")
    topts = TaskOptions(opts.timeout_s, opts.replay_sample, opts.cache_plans, opts.scene_cache)
    bar = Progress(len(todo), "campaign", enabled=opts.progress)
    writer = _Writer(table, run_id, opts.flush_every, on_row, bar, opts.retry)
    t0 = time.perf_counter()
    lost = 0
    try:
        if todo:
            if serial:
                lost = _run_serial(todo, topts, writer, task_fn)
            else:
                lost = _run_dask(todo, topts, writer, opts, run_id, task_fn, say)
    finally:
        writer.flush()
        bar.close()
        wall = time.perf_counter() - t0
        results = table.consolidate()
        summary = summarize(table.rows(), keys=unique.keys(), wall_s=wall)
        ran = len(writer.keys)
        summary["wall_s"]["tasks_per_min_this_run"] = 60.0 * ran / wall if ran and wall else None
        summary["engine"] = {"engine": "serial" if serial else "dask",
                             "workers": opts.workers, "scheduler": opts.scheduler,
                             "timeout_s": opts.timeout_s, "replay_sample": opts.replay_sample,
                             "run_id": run_id, "ran": ran, "skipped": skipped, "lost": lost}
        spath = atomic_write_json(out / "summary.json", summary)
    paths = {"summary": spath}
    if results is not None:
        paths["results"] = results
    if (out / "replays").is_dir():
        paths["replays"] = out / "replays"
    return CampaignRun(out, run_id, len(unique), skipped, ran, lost, wall,
                       summary["missing"] == 0, summary, paths, list(writer.keys))

