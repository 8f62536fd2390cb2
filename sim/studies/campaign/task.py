"""One campaign task: a pure function of its parameter dict (``run_task``), run through
``sim.studies.run_once`` under a wall-clock guard, with a one-entry plan cache per process."""

from __future__ import annotations

import ctypes
import json
import math
import os
import socket
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.config import config_from_dict
from planner.core.errors import InputError
from sim.interrupts import StopRequested
from sim.studies.campaign.grid import _canon, _scene_params, task_key
from sim.studies.run_once import (
    BuiltinScene,
    RunResult,
    RunSpec,
    SimOptions,
    replay_bytes,
    run_once,
)

CAUSES = ("pass", "collision", "stuck", "tipped_over", "unsafe_tilt", "time_limit", "short",
          "no_plan", "error", "timeout")
FAIL_CAUSES = CAUSES[1:]
SIM_VERDICT_CAUSES = ("collision", "stuck", "tipped_over", "unsafe_tilt", "time_limit")


@dataclass(frozen=True)
class TaskOptions:
    """How a task runs (not part of its key). ``timeout_s``: wall-clock limit of one task (0:
    none); ``replay_sample``: fraction of passed runs that get an ``.rrd`` too (chosen by key
    hash; failed runs always get one); ``cache_plans``: keep the last scene and plan of this
    process for the next task with the same scene and plan parameters (the draws);
    ``scene_cache``: the scene cache's folder on the worker (``sim.scene.cache``: None for
    its default, ``"off"``): a worker reads each scene and image from there or builds and
    stores it, so a scene is built once per machine, never sent to a worker."""

    timeout_s: float = 900.0
    replay_sample: float = 0.1
    cache_plans: bool = True
    scene_cache: str | None = None


class TaskTimeout(StopRequested):
    """Raised asynchronously in a task's thread when it is over its wall-clock limit. A
    ``StopRequested`` so that ``Mission.run`` stops cleanly and still reports."""


class WallGuard:
    """Context manager: after ``timeout_s`` seconds raise ``TaskTimeout`` in the thread that
    entered it (``PyThreadState_SetAsyncExc``: delivered between Python bytecodes, so the sim
    loop, which returns to Python every control step, stops within milliseconds; a long
    compiled call is only interrupted when it returns). Works in Dask worker threads, where
    signals cannot be used. ``fired`` tells whether it went off."""

    def __init__(self, timeout_s: float | None) -> None:
        self.timeout_s = timeout_s
        self.fired = False
        self._lock = threading.Lock()
        self._done = False
        self._tid = 0
        self._timer: threading.Timer | None = None

    def __enter__(self) -> WallGuard:
        self._tid = threading.get_ident()
        if self.timeout_s and self.timeout_s > 0:
            self._timer = threading.Timer(self.timeout_s, self._fire)
            self._timer.daemon = True
            self._timer.start()
        return self

    def _fire(self) -> None:
        with self._lock:
            if self._done:
                return
            self.fired = True
            ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._tid),
                                                       ctypes.py_object(TaskTimeout))

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> bool:
        with self._lock:
            self._done = True  # from here on _fire does nothing
            fired = self.fired
        if self._timer is not None:
            self._timer.cancel()
        if fired:
            # An injected exception not yet raised (the body finished first) must not escape
            # later into the caller's code: clear it and raise it here, deterministically.
            ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._tid), None)
            if exc_type is None:
                raise TaskTimeout(f"over the {self.timeout_s:g} s task limit")
        return False


# One entry: plan key -> (scene, image, plan), or the InputError the planner raised. Draws of
# one plan differ only in the hidden rocks; rebuilding the scene and plan for each would cost
# ~12 s of a ~47 s default-scene task.
_PLAN_CACHE: dict[str, Any] = {}


def clear_plan_cache() -> None:
    """Forget this process's cached scene and plan (the next task builds its own)."""
    _PLAN_CACHE.clear()


def plan_key(params: dict[str, Any]) -> str:
    """The key of a task's plan: its parameters but the hidden-rock draw (the draws of one
    plan share it, through this process's plan cache)."""
    sub = {k: v for k, v in params.items() if k not in ("hidden_rocks", "draw_seed", "sim")}
    return task_key(sub)


def replay_picked(key: str, fraction: float) -> bool:
    """Deterministic sample of passed runs for replays: the key's hash below ``fraction``."""
    if fraction <= 0:
        return False
    return int(key[:8], 16) / 16 ** 8 < fraction


def _flatten(prefix: str, obj: Any, out: dict[str, Any]) -> None:
    """Nested dicts to dotted columns; lists to JSON text (one scalar per cell)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    elif isinstance(obj, list | tuple):
        out[prefix] = json.dumps(obj, separators=(",", ":"))
    elif isinstance(obj, np.generic):
        out[prefix] = obj.item()
    elif isinstance(obj, float) and not math.isfinite(obj):
        out[prefix] = None
    else:
        out[prefix] = obj


def flatten_params(params: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    _flatten("", params, out)
    # Override dicts may be empty; keep their canonical text so every row has the columns.
    out["mission"] = json.dumps(_canon(params.get("mission", {})), sort_keys=True)
    out["sim"] = json.dumps(_canon(params.get("sim", {})), sort_keys=True)
    return out


def report_columns(report_dict: dict[str, Any]) -> dict[str, Any]:
    """A ``SimReport.to_dict()`` as flat ``report.*`` columns (schema tags and the prose
    definitions dropped; lists as JSON text)."""
    d = {k: v for k, v in report_dict.items() if k not in ("schema", "schema_version")}
    hidden = dict(d.get("hidden") or {})
    hidden.pop("definitions", None)
    d["hidden"] = hidden
    out: dict[str, Any] = {}
    _flatten("report", d, out)
    return out


def cause_of(verdict: str, passed: bool) -> str:
    """The failure cause of a finished drive (see the module doc)."""
    if passed:
        return "pass"
    if verdict in SIM_VERDICT_CAUSES:
        return verdict
    if verdict == "goal_reached":
        return "short"
    if verdict == "timeout":
        return "timeout"
    return "error"


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "serial"


def task_spec(params: dict[str, Any], scene_cache: str | None = None) -> RunSpec:
    """The one run a task's parameters describe: the built-in scene under the task's sun, its
    plan (the optimizer axis over the mission overrides) and the drive with the task's
    hidden-rock draw; ``scene_cache`` as in ``TaskOptions``."""
    scene = _scene_params(params["scene_seed"], params["extent_m"], params["mpp"],
                          params["rock_k"])
    return RunSpec(
        source=BuiltinScene(scene, sun_elevation_deg=params["sun_elevation_deg"],
                            sun_azimuth_deg=params["sun_azimuth_deg"]),
        mission=config_from_dict({**params["mission"], "optimizer": params["optimizer"]}),
        seed=params["planner_seed"],
        sim=SimOptions(params["hidden_rocks"], params["draw_seed"], params["sim"]),
        scene_cache=scene_cache)


def _run(params: dict[str, Any], opts: TaskOptions, res: RunResult) -> None:
    """The task's run into ``res`` (so a timeout or an error keeps what was done), through
    the plan cache."""
    pkey = plan_key(params)
    cached = _PLAN_CACHE.get(pkey) if opts.cache_plans else None
    if isinstance(cached, InputError):
        res.stage = "plan"
        raise InputError(str(cached))  # the same plan failed the same way before
    if cached is not None:
        res.scene, res.image, res.plan = cached
    else:
        _PLAN_CACHE.clear()  # free the previous scene before building the next

    def keep(stage: str, r: RunResult) -> None:
        if stage == "plan" and cached is None and opts.cache_plans:
            _PLAN_CACHE[pkey] = (r.scene, r.image, r.plan)

    try:
        run_once(task_spec(params, opts.scene_cache), res, on_stage=keep)
    except InputError as exc:
        if res.stage == "plan" and opts.cache_plans:
            _PLAN_CACHE[pkey] = exc
        raise


def run_task(params: dict[str, Any], options: TaskOptions | None = None) -> dict[str, Any]:
    """One plan-and-simulate run: a pure function of ``params`` (seeded throughout).

    Never raises for a failed run: returns ``{"row": {...}, "replay": bytes | None}``, the row
    holding every parameter, the cause, the plan's figures and the flattened run report (or
    the error's type and message). A drive stopped by anything but this task's guard (Ctrl-C
    in the serial engine) raises ``KeyboardInterrupt``, so the campaign stops without
    recording a half-run task."""
    opts = options or TaskOptions()
    key = task_key(params)
    row: dict[str, Any] = {"key": key, **flatten_params(params)}
    res = RunResult()
    cached = bool(opts.cache_plans and plan_key(params) in _PLAN_CACHE)  # a plan or its error
    started = time.time()
    w0, c0 = time.perf_counter(), time.process_time()
    guard = WallGuard(opts.timeout_s)
    cause, err_type, err_msg = "", "", ""
    try:
        with guard:
            _run(params, opts, res)
    except TaskTimeout:
        cause = "timeout"
        if res.report is not None and res.report.verdict == "interrupted":
            res.stage = "sim"  # the drive caught the stop request and reported
        err_type, err_msg = "TaskTimeout", (f"over the {opts.timeout_s:g} s task limit in "
                                            f"stage {res.stage}")
    except InputError as exc:
        cause = "no_plan" if res.stage == "plan" else "error"
        err_type, err_msg = "InputError", str(exc)
    except Exception as exc:  # a failed task is a result, never the campaign's end
        cause = "error"
        err_type, err_msg = type(exc).__name__, str(exc).splitlines()[0] if str(exc) else ""
    report = res.report
    if report is not None and report.verdict == "interrupted" and not guard.fired:
        raise KeyboardInterrupt  # stopped from outside (Ctrl-C): stop the campaign
    verdict = "timeout" if cause == "timeout" else (report.verdict if report else "")
    if not cause:
        cause = cause_of(verdict, bool(report.passed)) if report else "error"
    row.update({"cause": cause, "verdict": verdict,
                "passed": bool(report is not None and report.passed and cause == "pass"),
                "stage": res.stage, "error_type": err_type, "error_message": err_msg,
                "worker": _worker_name(), "host": socket.gethostname(), "pid": os.getpid(),
                "started_unix_s": started, "plan_cached": cached})
    for k in ("scene_s", "render_s", "plan_s", "setup_s", "sim_s"):
        row[f"time.{k}"] = res.timings_s.get(k)
    plan = res.plan
    if plan is not None:
        wp = plan.waypoints_m
        row.update({"plan.length_m": float(plan.length_m), "plan.waypoints": len(wp),
                    "plan.lz_x_m": float(wp[0, 0]), "plan.lz_y_m": float(wp[0, 1]),
                    "plan.goal_x_m": float(wp[-1, 0]), "plan.goal_y_m": float(wp[-1, 1]),
                    "plan.requirement_m": float(plan.config.requirement_m)})
    if report is not None:
        row.update(report_columns(report.to_dict()))
        planned = report.planned_length_m
        row["detour_ratio"] = report.odometer_m / planned if planned > 0 else None
        row["replans"] = len(report.replans)
    row["wall_s"] = time.perf_counter() - w0

    replay: bytes | None = None
    want = cause != "pass" or replay_picked(key, opts.replay_sample)
    if want and plan is not None:
        t0 = time.perf_counter()
        try:
            replay = replay_bytes(res)
        except Exception as exc:  # a replay is a by-product; its failure must not lose the row
            row["replay_error"] = f"{type(exc).__name__}: {exc}"
        row["time.replay_s"] = time.perf_counter() - t0
    # What the task cost its worker, replay included: a task holds one core of its worker
    # for task_wall_s (runs per core-hour) and its process peaked at worker_peak_mb so far
    # (measured, so "time." columns like the stage times: they vary run to run).
    row["time.task_wall_s"] = time.perf_counter() - w0
    row["time.task_cpu_s"] = time.process_time() - c0
    row["time.worker_peak_mb"] = _peak_rss_mb()
    row["finished_unix_s"] = time.time()
    return {"row": row, "replay": replay}


def _peak_rss_mb() -> float | None:
    """This process's peak resident set size [MB] (None where the OS does not say)."""
    try:
        import resource
    except ImportError:  # not on Windows
        return None
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def failure_row(params: dict[str, Any], cause: str, err_type: str, err_msg: str,
                started_unix_s: float | None = None) -> dict[str, Any]:
    """A row for a task that gave no answer of its own (its worker died for good, or the
    client-side backstop timed it out)."""
    now = time.time()
    row = {"key": task_key(params), **flatten_params(params), "cause": cause,
           "verdict": "timeout" if cause == "timeout" else "", "passed": False,
           "stage": "engine", "error_type": err_type, "error_message": err_msg,
           "worker": "", "host": "", "pid": None, "plan_cached": False,
           "started_unix_s": started_unix_s if started_unix_s is not None else now,
           "finished_unix_s": now}
    row["wall_s"] = now - row["started_unix_s"]
    return row
