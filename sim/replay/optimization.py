"""The replay's optimisation stage, on the ``iteration`` timeline (SA only): each iteration's
candidate start, goal and grid path on the map (``/orbit/sa/**``, green accepted, red
rejected) and the energies as time series (``/optimize/**``: candidate, current, best - the
paper's Figs. 5 and 6), with a text event at each new best."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

from sim.replay.data import finite_or_nan, rc_xy
from sim.replay.style import CYAN, GREEN, GREY, ORANGE, RED, T_ITER, WHITE

if TYPE_CHECKING:
    from planner.mission import Plan


def log_optimization(rec: rr.RecordingStream, plan: Plan) -> int:
    """SA iterations on the ``iteration`` timeline (map paths and energy series); returns the
    number of iterations logged (0 for optimisers without a trace)."""
    opt = plan.optimizer
    trace = list(opt.trace or [])
    req = plan.config.requirement_m
    # Its own entity: static rows shadow an entity's temporal rows, and the SA events below
    # are temporal (on one path, the viewer's event log showed neither).
    rec.log("/events/plan/summary", rr.TextLog(
        f"plan: optimizer {opt.name}, {opt.evaluations} paths evaluated; {plan.summary()}",
        level="INFO"), static=True)
    if not trace:
        return 0
    n = len(trace)
    it = np.array([t["iteration"] for t in trace], dtype=np.int64)
    idx = [rr.TimeColumn(T_ITER, sequence=it)]
    acc = np.array([bool(t["accepted"]) for t in trace])
    colors = np.where(acc[:, None], np.array(GREEN), np.array(RED)).astype(np.uint8)

    paths = list(opt.trace_paths or [])
    if len(paths) == n:
        # An unreachable candidate has no path: a single point at its start keeps one row per
        # iteration.
        strips = [(rc_xy(p) if p is not None and len(p)
                   else rc_xy(np.array(trace[i]["candidate_start_rc"])))
                  for i, p in enumerate(paths)]
        rec.send_columns("/orbit/sa/path", idx,
                         rr.LineStrips2D.columns(strips=strips, colors=colors))
    starts = rc_xy(np.array([t["candidate_start_rc"] for t in trace]))
    goals = rc_xy(np.array([t["candidate_goal_rc"] for t in trace]))
    rec.send_columns("/orbit/sa/start", idx, rr.Points2D.columns(positions=starts, colors=colors))
    rec.send_columns("/orbit/sa/goal", idx, rr.Points2D.columns(positions=goals, colors=colors))

    cand = finite_or_nan([t["candidate_energy"] for t in trace])
    series = {
        "candidate": (cand, GREY),
        "current": (finite_or_nan([t["current_energy"] for t in trace]), ORANGE),
        "best": (finite_or_nan([t["best_energy"] for t in trace]), GREEN),
    }
    for name, (vals, col) in series.items():
        path = f"/optimize/energy/{name}"
        rec.log(path, rr.SeriesLines(colors=[col], names=[name]), static=True)
        rec.send_columns(path, idx, rr.Scalars.columns(scalars=vals))
    # Accepted and rejected moves as two point series over the candidate energy (Fig. 6).
    for name, sel, col in (("accepted", acc, GREEN), ("rejected", ~acc, RED)):
        path = f"/optimize/energy/{name}"
        rec.log(path, rr.SeriesPoints(colors=[col], names=[name]), static=True)
        rec.send_columns(path, [rr.TimeColumn(T_ITER, sequence=it[sel])],
                         rr.Scalars.columns(scalars=cand[sel]))
    length = finite_or_nan([t["candidate_length_m"] for t in trace])
    rec.log("/optimize/length/candidate", rr.SeriesLines(colors=[GREY], names=["candidate"]),
            static=True)
    rec.send_columns("/optimize/length/candidate", idx, rr.Scalars.columns(scalars=length))
    rec.log("/optimize/length/requirement",
            rr.SeriesLines(colors=[WHITE], names=[f"{req:g} m"]), static=True)
    rec.send_columns("/optimize/length/requirement", [rr.TimeColumn(T_ITER, sequence=it)],
                     rr.Scalars.columns(scalars=np.full(n, req)))
    temp = np.array([t["temperature_m"] for t in trace], dtype=np.float64)
    rec.log("/optimize/temperature", rr.SeriesLines(colors=[CYAN], names=["T (m)"]),
            static=True)
    rec.send_columns("/optimize/temperature", idx, rr.Scalars.columns(scalars=temp))

    # Text events: each new best.
    best = np.array([t["best_energy"] for t in trace], dtype=np.float64)
    prev = np.concatenate([[np.inf], best[:-1]])
    for i in np.flatnonzero(best < prev):
        rec.set_time(T_ITER, sequence=int(it[i]))
        t = trace[i]
        rec.log("/events/plan", rr.TextLog(
            f"SA iteration {t['iteration']}: new best, length {t['candidate_length_m']:.1f} m, "
            f"energy {t['best_energy']:.2f} m", level="INFO"))
    rec.reset_time()
    return n
