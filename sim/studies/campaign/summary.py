"""The campaign summary: pass rates with Wilson 95 % intervals, failures by cause, detour
ratios, replans and wall times, and their printable form."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from sim.studies.campaign.grid import AXES
from sim.studies.campaign.task import CAUSES, FAIL_CAUSES

SUMMARY_SCHEMA = "rover-mission/campaign-summary"
Z95 = 1.959963984540054  # two-sided 95 % normal quantile


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float] | None:
    """Wilson score interval of a binomial proportion ``k / n`` (None when ``n == 0``)."""
    if n <= 0:
        return None
    p = k / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _stats(values: Iterable[Any]) -> dict[str, Any]:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "mean": float(v.mean()), "median": float(np.median(v)),
            "p10": float(np.percentile(v, 10)), "p90": float(np.percentile(v, 90)),
            "min": float(v.min()), "max": float(v.max())}


def _rate(k: int, n: int) -> dict[str, Any]:
    ci = wilson_interval(k, n)
    return {"n": n, "passed": k, "rate": k / n if n else None,
            "ci95": list(ci) if ci else None}


def summarize(rows: Sequence[dict[str, Any]], keys: Iterable[str] | None = None,
              wall_s: float | None = None) -> dict[str, Any]:
    """The campaign summary of ``rows`` (restricted to ``keys``, the current grid, if given;
    ``wall_s``: this invocation's wall time). Pass rates with Wilson 95 % intervals over all
    tasks and over the tasks that drove (had a report)."""
    want = None if keys is None else set(keys)
    sel = [r for r in rows if want is None or r["key"] in want]
    n = len(sel)
    causes = Counter(r["cause"] for r in sel)
    passed = causes.get("pass", 0)
    drove = [r for r in sel if r.get("report.verdict") is not None]
    drove_pass = sum(1 for r in drove if r["cause"] == "pass")
    errors = Counter(f"{r.get('error_type') or ''}: {r.get('error_message') or ''}"
                     for r in sel if r["cause"] in ("error", "timeout", "no_plan"))
    by_axis: dict[str, Any] = {}
    for ax in AXES:
        values = sorted({r.get(ax) for r in sel if r.get(ax) is not None}, key=str)
        if len(values) > 1:
            by_axis[ax] = {str(v): _rate(sum(1 for r in sel if r.get(ax) == v
                                             and r["cause"] == "pass"),
                                         sum(1 for r in sel if r.get(ax) == v))
                           for v in values}
    starts = [r["started_unix_s"] for r in sel if r.get("started_unix_s") is not None]
    ends = [r["finished_unix_s"] for r in sel if r.get("finished_unix_s") is not None]
    task_walls = [r.get("wall_s") for r in sel]
    out: dict[str, Any] = {
        "schema": SUMMARY_SCHEMA, "schema_version": 1,
        "tasks": len(want) if want is not None else n, "rows": n,
        "missing": (len(want - {r["key"] for r in sel}) if want is not None else 0),
        "passed": passed, "pass_rate": passed / n if n else None,
        "pass_rate_ci95": list(wilson_interval(passed, n) or []) or None,
        "ci_method": "Wilson score interval, 95 %",
        "simulated": len(drove), "pass_rate_simulated": _rate(drove_pass, len(drove)),
        "causes": {c: int(causes.get(c, 0)) for c in CAUSES},
        "failures": int(sum(causes.get(c, 0) for c in FAIL_CAUSES)),
        "errors": dict(errors.most_common(10)),
        "detour_ratio": _stats(r.get("detour_ratio") for r in drove),
        "replans": {**_stats(r.get("replans") for r in drove),
                    "total": int(sum(r.get("replans") or 0 for r in drove))},
        "odometer_m": _stats(r.get("report.odometer_m") for r in drove),
        "wall_s": {"this_run": wall_s, "task": _stats(task_walls),
                   "task_sum": float(sum(w for w in task_walls if w is not None)),
                   "span": (max(ends) - min(starts)) if starts and ends else None},
        "throughput": throughput(sel),
        "by_axis": by_axis,
    }
    return out


def throughput(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Runs per core-hour: a task holds one core of its worker (single-threaded workers) for
    its ``time.task_wall_s`` (replay included; ``wall_s`` for rows from before it was
    recorded), so ``3600 n / sum(task wall)``; by CPU time too (``time.task_cpu_s``: what the
    cores did, less distorted when the cores are shared); and the highest worker peak memory
    seen."""
    def col(r: dict[str, Any], key: str, fallback: str | None = None) -> float | None:
        v = r.get(key)
        if v is None and fallback is not None:
            v = r.get(fallback)
        return float(v) if v is not None and math.isfinite(v) else None

    ran = [r for r in rows if r.get("stage") != "engine"]  # the engine's rows ran nothing
    walls = [w for w in (col(r, "time.task_wall_s", "wall_s") for r in ran) if w is not None]
    cpus = [c for c in (col(r, "time.task_cpu_s") for r in ran) if c is not None]
    peaks = [p for p in (col(r, "time.worker_peak_mb") for r in ran) if p is not None]
    return {"runs": len(walls),
            "runs_per_core_hour": 3600.0 * len(walls) / sum(walls) if sum(walls) > 0 else None,
            "runs_per_cpu_hour": 3600.0 * len(cpus) / sum(cpus) if sum(cpus) > 0 else None,
            "task_wall_s": _stats(walls), "task_cpu_s": _stats(cpus),
            "worker_peak_mb": max(peaks) if peaks else None}


def format_summary(s: dict[str, Any]) -> str:
    """The summary as a few printable lines."""
    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100 * v:.1f} %"

    ci = s.get("pass_rate_ci95")
    lines = [f"campaign: {s['rows']} of {s['tasks']} tasks done"
             + (f" ({s['missing']} missing)" if s.get("missing") else ""),
             f"  pass rate {pct(s['pass_rate'])}"
             + (f" (95 % CI {pct(ci[0])} - {pct(ci[1])}, Wilson)" if ci else "")
             + f"; {s['passed']} passed, {s['failures']} failed"]
    sim = s["pass_rate_simulated"]
    if sim["n"]:
        lines.append(f"  of the {sim['n']} that drove: {pct(sim['rate'])} "
                     f"(95 % CI {pct(sim['ci95'][0])} - {pct(sim['ci95'][1])})")
    fails = ", ".join(f"{c} {v}" for c, v in s["causes"].items() if v and c != "pass")
    lines.append(f"  failures by cause: {fails or 'none'}")
    d, r = s["detour_ratio"], s["replans"]
    if d.get("n"):
        lines.append(f"  detour ratio (driven / planned): median {d['median']:.3f}, "
                     f"p90 {d['p90']:.3f}, max {d['max']:.3f}; replans mean {r['mean']:.1f}, "
                     f"max {r['max']:.0f}")
    w = s["wall_s"]
    if w["task"].get("n"):
        lines.append(f"  task wall: median {w['task']['median']:.1f} s, p90 "
                     f"{w['task']['p90']:.1f} s, sum {w['task_sum']:.0f} s"
                     + (f"; this run {w['this_run']:.1f} s" if w.get("this_run") else "")
                     + (f", {w['tasks_per_min_this_run']:.1f} tasks/min"
                        if w.get("tasks_per_min_this_run") else ""))
    tp = s.get("throughput") or {}
    if tp.get("runs_per_core_hour"):
        cpu = tp.get("runs_per_cpu_hour")
        peak = tp.get("worker_peak_mb")
        lines.append(f"  throughput: {tp['runs_per_core_hour']:.0f} runs per core-hour (task "
                     f"wall, median {tp['task_wall_s']['median']:.1f} s)"
                     + (f", {cpu:.0f} per CPU-hour" if cpu else "")
                     + (f"; worker peak {peak:.0f} MB" if peak else ""))
    for msg, c in list(s["errors"].items())[:3]:
        lines.append(f"  x{c} {msg[:140]}")
    return "\n".join(lines)
