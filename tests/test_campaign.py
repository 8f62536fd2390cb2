"""Monte Carlo campaign engine: a real Dask cluster with a worker killed mid-campaign, resume
after an interruption, failed and timed-out tasks, the table's deduplication, the grid and
its keys, and the summary's statistics.

The real tasks run on small built-in scenes (512 m, a 50 m requirement, LZ band 60-110 m):
a task takes 1-3 s. No assertion depends on which verdict a scene gives, only on the
engine's bookkeeping being consistent with what the tasks returned."""

from __future__ import annotations

import argparse
import json
import os
import signal
import threading
import time
from collections import Counter

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy.stats import binomtest

from planner.core.errors import InputError
from sim.studies import campaign as cp
from sim.studies.campaign import (
    CampaignGrid,
    EngineOptions,
    ResultsTable,
    TaskOptions,
    TaskTimeout,
    WallGuard,
    expand_grid,
    run_campaign,
    run_task,
    summarize,
    task_key,
    wilson_interval,
)

# A 50 m traverse (a drive of a few seconds): these tests check the engine, not the drive.
SMALL = {"extent_m": 512.0, "mission": {"requirement_m": 50.0,
                                        "band": {"inner_m": 60.0, "outer_m": 110.0,
                                                 "candidates": 2000}}}
TIMING_COLS = ("wall_s", "started_unix_s", "finished_unix_s", "plan_cached", "pid", "worker")


def small_grid(**kw) -> CampaignGrid:
    base = {**SMALL, "hidden_rocks": (1,), "scene_seeds": (3,), "draw_seeds": (0,)}
    base.update(kw)
    return CampaignGrid(**base)


def no_plan_task() -> dict:
    """A task whose LZ band lies wholly outside the 512 m image: the planner raises."""
    mission = {**SMALL["mission"], "band": {"inner_m": 400.0, "outer_m": 500.0,
                                            "candidates": 500}}
    return expand_grid(small_grid(mission=mission))[0]


def error_task() -> dict:
    """A task whose scene cannot be built (the pit does not fit a 100 m site): an error in the
    task, not a bad grid (it bypasses the grid's validation, as a worker-side failure would)."""
    p = dict(expand_grid(small_grid())[0])
    p["extent_m"] = 100.0
    return p


def quiet(**kw) -> EngineOptions:
    return EngineOptions(**{"progress": False, "timeout_s": 120.0, "replay_sample": 0.0, **kw})


def table_rows(out) -> list[dict]:
    return pq.read_table(out / "results.parquet").to_pylist()


def check_summary_matches(rows: list[dict], summary: dict) -> None:
    causes = Counter(r["cause"] for r in rows)
    n = len(rows)
    passed = causes.get("pass", 0)
    assert summary["rows"] == n and summary["missing"] == 0
    assert summary["causes"] == {c: causes.get(c, 0) for c in cp.CAUSES}
    assert summary["passed"] == passed == sum(r["passed"] for r in rows)
    assert summary["pass_rate"] == pytest.approx(passed / n)
    assert summary["pass_rate_ci95"] == pytest.approx(list(wilson_interval(passed, n)))
    drove = [r for r in rows if r.get("report.verdict") is not None]
    assert summary["simulated"] == len(drove)
    if drove:
        ratios = [r["report.odometer_m"] / r["report.planned_length_m"] for r in drove]
        assert summary["detour_ratio"]["median"] == pytest.approx(float(np.median(ratios)))
        assert summary["replans"]["total"] == sum(r["report.replan_count"] for r in drove)


# ---- (1) a real Dask cluster, one worker killed mid-campaign --------------------------------
@pytest.mark.slow
def test_dask_campaign_survives_a_killed_worker(tmp_path):
    import distributed  # a test dependency: missing, the test fails
    tasks = [*expand_grid(small_grid(scene_seeds=(1, 2, 3), draw_seeds=(0, 1))), no_plan_task()]
    keys = [task_key(p) for p in tasks]
    assert len(set(keys)) == 7
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, host="127.0.0.1")
    client = distributed.Client(cluster, set_as_default=False)
    killed: dict = {}
    try:
        client.wait_for_workers(2, timeout=60)
        pids = client.run(os.getpid)

        def kill_one(row: dict) -> None:
            if killed:
                return
            busy = {w: ks for w, ks in client.processing().items() if ks}
            if not busy:
                return
            addr = sorted(busy)[0]
            killed.update(addr=addr, pid=pids[addr], keys=[str(k) for k in busy[addr]])
            os.kill(pids[addr], signal.SIGKILL)  # as the OOM killer or a crash would

        run = run_campaign(tasks, tmp_path, quiet(scheduler=cluster.scheduler_address),
                           on_row=kill_one, log=lambda m: None)
        after = set(client.run(os.getpid).values())
    finally:
        client.close()
        cluster.close()

    assert killed, "no worker was busy when the first row came in"
    assert killed["pid"] not in after  # the worker really died (its nanny started another)
    # Every task has exactly one row: none lost, none written twice (the writer's own record
    # of what it appended, before any deduplication).
    assert sorted(run.ran_keys) == sorted(keys) and run.lost == 0 and run.complete
    rows = table_rows(tmp_path)
    assert sorted(r["key"] for r in rows) == sorted(keys)
    assert not list((tmp_path / "parts").glob("*.parquet"))  # consolidated
    # The task that was running on the killed worker was finished by another process.
    lost_keys = [k.split("-")[2] for k in killed["keys"]]
    by_key = {r["key"]: r for r in rows}
    for k in lost_keys:
        assert by_key[k]["pid"] != killed["pid"] and by_key[k]["cause"] != "error"
    assert {r["worker"] for r in rows} - {""} and all(r["worker"].startswith("tcp://")
                                                      for r in rows)
    assert by_key[task_key(tasks[-1])]["cause"] == "no_plan"
    summary = json.loads((tmp_path / "summary.json").read_text())
    check_summary_matches(rows, summary)
    assert summary == run.summary | {"wall_s": summary["wall_s"]}


def hang_or_stub(params: dict, options: TaskOptions) -> dict:
    """Task function for the backstop test: draw seed 99 hangs in a call no guard can
    interrupt (as a compiled kernel stuck in a loop would); others return a minimal row."""
    if params["draw_seed"] == 99:
        time.sleep(3600)
    now = time.time()
    return {"row": {"key": task_key(params), "cause": "pass", "passed": True,
                    "started_unix_s": now, "finished_unix_s": now, "pid": os.getpid()}}


# The hung task sleeps an hour, so any backstop far below that shows it cannot block the
# campaign; 20 s leaves a restarted worker (which imports this module to unpickle the task
# function: 3-4 s on a loaded 2-core machine) room to answer the other tasks in time.
HUNG_BACKSTOP_S = 20.0


@pytest.mark.slow
def test_a_hung_task_cannot_block_the_campaign(tmp_path):
    """One worker, one thread: the hung task holds the only slot until the client-side
    backstop records it as a timeout and restarts the worker; the other tasks then run."""
    import distributed  # a test dependency: missing, the test fails
    tasks = expand_grid(small_grid(draw_seeds=(99, 0, 1)), validate=False)
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                       dashboard_address=None, host="127.0.0.1")
    try:
        run = run_campaign(tasks, tmp_path, quiet(scheduler=cluster.scheduler_address,
                                                  backstop_s=HUNG_BACKSTOP_S),
                           task_fn=hang_or_stub, log=lambda m: None)
    finally:
        cluster.close()
    rows = {r["key"]: r for r in table_rows(tmp_path)}
    hung, a, b = (rows[task_key(p)] for p in tasks)
    assert run.complete and len(rows) == 3
    assert hung["cause"] == "timeout" and "backstop" in hung["error_message"]
    assert a["cause"] == b["cause"] == "pass"


def test_free_workers_get_the_draws_of_their_own_plan():
    """The Dask engine's queue: a worker is given the next draw of the plan it made last, so
    two workers alternating over 3 plans x 3 draws make 4 plans, not one per task."""
    from sim.studies.campaign.engine import _Queue
    from sim.studies.campaign.task import plan_key

    tasks = expand_grid(small_grid(scene_seeds=(1, 2, 3), draw_seeds=(0, 1, 2)))
    q = _Queue([(task_key(p), p) for p in tasks])
    made, last, order = set(), {}, []
    for turn in range(len(tasks)):
        w = "AB"[turn % 2]
        key, params = q.pop_for(w, "AB")
        order.append(key)
        pk = plan_key(params)
        if last.get(w) != pk:
            made.add((w, pk))
        last[w] = pk
    assert not q and sorted(order) == sorted(task_key(p) for p in tasks)
    assert len(made) == 4 and len({pk for _, pk in made}) == 3
    # A retry goes first of its plan; a worker gone from the cluster holds no plan.
    q = _Queue([(task_key(p), p) for p in tasks[:2]])
    first = q.pop_for("A", "AB")
    q.push_front(first)
    assert q.pop_for("B", "B") == first


@pytest.mark.slow
def test_dask_workers_share_a_plan_across_its_draws(tmp_path):
    """Two workers, two plans of two draws: each plan is made once, on one worker, and its
    second draw is served by that worker's plan cache."""
    import distributed  # a test dependency: missing, the test fails
    tasks = expand_grid(small_grid(scene_seeds=(1, 2), draw_seeds=(0, 1)))
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, host="127.0.0.1")
    try:
        distributed.Client(cluster, set_as_default=False).wait_for_workers(2, timeout=60)
        run = run_campaign(tasks, tmp_path, quiet(scheduler=cluster.scheduler_address),
                           log=lambda m: None)
    finally:
        cluster.close()
    rows = table_rows(tmp_path)
    assert run.complete and len(rows) == 4
    assert sum(r["plan_cached"] for r in rows) == 2
    for seed in (1, 2):
        mine = [r for r in rows if r["scene_seed"] == seed]
        assert len({r["worker"] for r in mine}) == 1, mine


# ---- (2) resume --------------------------------------------------------------------------
def test_interrupted_campaign_resumes_without_rerunning(tmp_path):
    tasks = [*expand_grid(small_grid(scene_seeds=(2,), draw_seeds=(0, 1, 2))), no_plan_task()]
    keys = {task_key(p) for p in tasks}

    def stop(row: dict) -> None:
        raise KeyboardInterrupt  # as a Ctrl-C right after the first row was recorded

    with pytest.raises(KeyboardInterrupt):
        run_campaign(tasks, tmp_path, quiet(engine="serial"), on_row=stop, log=lambda m: None)
    first = {r["key"]: r for r in table_rows(tmp_path)}
    assert len(first) == 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["rows"] == 1 and summary["missing"] == 3

    second = run_campaign(tasks, tmp_path, quiet(engine="serial", max_tasks=1),
                          log=lambda m: None)
    assert second.skipped == 1 and second.ran == 1 and not second.complete
    assert not set(second.ran_keys) & set(first)

    third = run_campaign(tasks, tmp_path, quiet(engine="serial"), log=lambda m: None)
    assert third.skipped == 2 and third.ran == 2 and third.complete
    ran = list(first) + second.ran_keys + third.ran_keys
    assert sorted(ran) == sorted(keys)  # each task ran exactly once over the three runs
    rows = table_rows(tmp_path)
    assert sorted(r["key"] for r in rows) == sorted(keys)
    # The first run's row is the one kept, untouched (same run id and finish time).
    (k0, r0), = first.items()
    kept = next(r for r in rows if r["key"] == k0)
    assert kept["run_id"] == r0["run_id"] and kept["finished_unix_s"] == r0["finished_unix_s"]
    assert len({r["run_id"] for r in rows}) == 3
    check_summary_matches(rows, third.summary)

    # A fourth run has nothing to do.
    fourth = run_campaign(tasks, tmp_path, quiet(engine="serial"), log=lambda m: None)
    assert fourth.ran == 0 and fourth.skipped == 4 and fourth.complete


def test_task_is_a_pure_function_of_its_params():
    """Same params, same figures: fresh, and again from the process's plan cache."""
    p = expand_grid(small_grid(scene_seeds=(3,)))[0]  # a route long enough for hidden rocks
    cp.clear_plan_cache()
    a = run_task(p, TaskOptions(timeout_s=0, replay_sample=0))["row"]
    b = run_task(p, TaskOptions(timeout_s=0, replay_sample=0))["row"]
    assert not a["plan_cached"] and b["plan_cached"]
    same = {k for k in a if not k.startswith("time.") and k not in TIMING_COLS
            and "wall" not in k and "real_time_factor" not in k}
    assert a["report.verdict"] is not None
    assert {k: a[k] for k in same} == {k: b.get(k) for k in same}
    # The draw seed is what seeds the drive's hidden rocks.
    assert a["report.seed"] == p["draw_seed"] and a["report.hidden.placed"] == 1


# ---- (3) failures do not stop the campaign -------------------------------------------------
def test_failed_tasks_record_their_error_and_the_campaign_goes_on(tmp_path):
    good = expand_grid(small_grid(scene_seeds=(2,)))[0]
    tasks = [error_task(), no_plan_task(), good]
    run = run_campaign(tasks, tmp_path, quiet(engine="serial"), log=lambda m: None)
    assert run.complete and run.ran == 3
    rows = {r["key"]: r for r in table_rows(tmp_path)}
    err, nop, ok = (rows[task_key(p)] for p in tasks)
    assert err["cause"] == "error" and err["stage"] == "scene"
    assert err["error_type"] == "InputError" and "pit" in err["error_message"]
    assert nop["cause"] == "no_plan" and nop["stage"] == "plan"
    assert "outside the image" in nop["error_message"]
    assert err["report.verdict"] is None and not err["passed"]
    assert ok["stage"] == "done" and ok["report.verdict"] is not None and not ok["error_type"]
    # The cause from the drive's raw figures (not from cause_of, the code under test): a pass
    # is the goal, the requirement and no contact; a reached goal that is no pass is short.
    met = ok["report.odometer_m"] >= ok["report.requirement_m"]
    clean = ok["report.collision_count"] == 0
    want = ("pass" if ok["report.verdict"] == "goal_reached" and met and clean else
            "short" if ok["report.verdict"] == "goal_reached" else ok["report.verdict"])
    assert ok["cause"] == want and ok["passed"] == (want == "pass")
    # Replays: every failed drive has one (none sampled among passes at 0); no plan, none.
    for r in (err, nop, ok):
        has = bool(r.get("replay"))
        assert has == (r["cause"] != "pass" and r["stage"] == "done")
        if has:
            assert (tmp_path / r["replay"]).stat().st_size > 10_000
    assert run.summary["causes"]["error"] == 1 and run.summary["causes"]["no_plan"] == 1
    assert any("pit" in m for m in run.summary["errors"])


def test_a_task_over_its_time_is_recorded_as_timeout(tmp_path):
    """A limit that expires during the drive (scene 3's drive takes a few seconds): the task
    stops, keeps its partial report, and the next task runs."""
    slow = expand_grid(small_grid(scene_seeds=(3,)))[0]
    cp.clear_plan_cache()
    # Two untimed drives: the first fills the plan cache and pays any JIT compile (a cold
    # numba cache); the limit is a quarter of the quicker one, so neither warm-up nor a loaded
    # machine during the measurement can put it past the whole drive.
    runs = [run_task(slow, TaskOptions(timeout_s=0, replay_sample=0))["row"] for _ in range(2)]
    warm = runs[1]
    limit = min(r["time.sim_s"] for r in runs) / 4
    tasks = [slow, no_plan_task()]
    run = run_campaign(tasks, tmp_path, quiet(engine="serial", timeout_s=limit),
                       log=lambda m: None)
    rows = {r["key"]: r for r in table_rows(tmp_path)}
    t = rows[task_key(slow)]
    assert t["cause"] == "timeout" and t["verdict"] == "timeout" and t["stage"] == "sim"
    assert t["error_type"] == "TaskTimeout" and not t["passed"]
    assert t["report.verdict"] == "interrupted"  # the drive stopped and still reported
    assert t["report.odometer_m"] < warm["report.odometer_m"]
    assert rows[task_key(tasks[1])]["cause"] == "no_plan"  # the campaign went on
    assert run.summary["causes"]["timeout"] == 1


def test_wall_guard_interrupts_a_loop_and_never_fires_late():
    t0 = time.perf_counter()
    with pytest.raises(TaskTimeout):
        with WallGuard(0.2):
            while time.perf_counter() - t0 < 30:
                pass
    # A body that finishes in time: no exception, not then nor after the deadline passes.
    with WallGuard(0.1) as g:
        x = sum(range(1000))
    time.sleep(0.3)
    assert x == 499500 and not g.fired
    # Guards are per thread: one in another thread does not touch this one.
    hit = []

    def other() -> None:
        try:
            with WallGuard(0.1):
                time.sleep(0.05)
                while True:
                    pass
        except TaskTimeout:
            hit.append(True)

    th = threading.Thread(target=other)
    th.start()
    th.join(10)
    assert hit == [True]


# ---- the table -----------------------------------------------------------------------------
def test_table_dedupes_by_key_and_consolidates(tmp_path):
    t = ResultsTable(tmp_path)
    a = {"key": "a", "cause": "pass", "finished_unix_s": 2.0, "x": 1.0}
    a_late = {"key": "a", "cause": "stuck", "finished_unix_s": 3.0, "x": None}
    b = {"key": "b", "cause": "error", "finished_unix_s": 1.0, "error_type": "ValueError"}
    t.append([a], "r1")
    t.append([b, a_late], "r2")
    assert t.done_keys() == {"a", "b"}
    rows = t.rows()
    assert [r["key"] for r in rows] == ["b", "a"] and rows[1]["cause"] == "pass"
    path = t.consolidate()
    assert path == tmp_path / "results.parquet"
    assert not list((tmp_path / "parts").glob("*.parquet"))
    assert [r["key"] for r in pq.read_table(path).to_pylist()] == ["b", "a"]
    t.append([{"key": "c", "cause": "pass", "finished_unix_s": 4.0}], "r3")
    assert t.done_keys() == {"a", "b", "c"} and len(t.rows()) == 3


# ---- the grid ------------------------------------------------------------------------------
def test_grid_expansion_and_keys():
    g = small_grid(scene_seeds=(1, 2), sun_elevations_deg=(20, 40.0), rock_k=(0.02, 0.04),
                   draw_seeds=(0, 1, 2))
    tasks = expand_grid(g)
    assert len(tasks) == g.size == 24
    assert len({task_key(p) for p in tasks}) == 24
    # Draws innermost (neighbours share a plan); ints and floats of equal value hash alike.
    assert [p["draw_seed"] for p in tasks[:3]] == [0, 1, 2]
    assert task_key({**tasks[0], "sun_elevation_deg": 20}) == task_key(tasks[0])
    assert task_key({**tasks[0], "rock_k": 0.0200001}) != task_key(tasks[0])
    m = {**tasks[0]["mission"], "requirement_m": 50}
    assert task_key({**tasks[0], "mission": m}) == task_key(tasks[0])
    assert task_key(dict(reversed(list(tasks[0].items())))) == task_key(tasks[0])
    assert len(expand_grid(small_grid(scene_seeds=(1, 1)))) == 1
    for bad in ({"optimizers": ("magic",)}, {"sun_elevations_deg": (-5.0,)},
                {"extent_m": 100.0}, {"sim": {"no_such": 1}}, {"draw_seeds": (-1,)},
                {"mission": {**SMALL["mission"], "optimizer": "sa"}}):
        with pytest.raises(InputError):
            expand_grid(small_grid(**bad))


def test_spec_file_and_options(tmp_path):
    from sim.cli import campaign as cmd

    spec = tmp_path / "c.toml"
    spec.write_text('[grid]\nscene_seeds = [0, 1]\nsun_elevations_deg = [20, 40]\n'
                    'rock_k = [0.02, 0.04]\ndraws = 3\n[scene]\nextent_m = 768\n'
                    '[mission]\nrequirement_m = 150.0\n[mission.band]\ninner_m = 60.0\n'
                    'outer_m = 200.0\n[sim]\ntime_factor = 2.5\n[run]\ntimeout_s = 300\n')
    parser = argparse.ArgumentParser()
    cmd.register(parser.add_subparsers())
    args = parser.parse_args(["campaign", "--spec", str(spec), "--rock-k", "0.03",
                              "--workers", "0", "--max-tasks", "5"])
    grid, opts = cmd.build(args)
    assert grid.rock_k == (0.03,) and grid.draw_seeds == (0, 1, 2) and grid.extent_m == 768.0
    assert grid.mission["band"]["outer_m"] == 200.0 and grid.sim == {"time_factor": 2.5}
    assert opts.timeout_s == 300 and opts.workers == 0 and opts.max_tasks == 5
    tasks = expand_grid(grid)
    assert len(tasks) == 12 and tasks[0]["sim"] == {"time_factor": 2.5}
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid]\nscene_sedes = [0]\n")
    with pytest.raises(InputError, match="scene_sedes"):
        cmd.build(parser.parse_args(["campaign", "--spec", str(bad)]))


# ---- (4) the summary's statistics ----------------------------------------------------------
def test_wilson_interval_against_scipy():
    for k, n in ((0, 10), (5, 10), (10, 10), (1, 3), (37, 120), (999, 1000)):
        ref = binomtest(k, n).proportion_ci(0.95, method="wilson")
        lo, hi = wilson_interval(k, n)
        assert lo == pytest.approx(ref.low, abs=1e-12) and hi == pytest.approx(ref.high,
                                                                               abs=1e-12)
    assert wilson_interval(0, 0) is None
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.236593, abs=1e-6) and hi == pytest.approx(0.763407, abs=1e-6)


def test_summary_of_a_hand_made_table():
    def row(key, cause, k=0.02, odo=None, plan=None, replans=None, wall=1.0):
        r = {"key": key, "cause": cause, "rock_k": k, "wall_s": wall,
             "started_unix_s": 100.0, "finished_unix_s": 100.0 + wall,
             "error_type": "", "error_message": ""}
        if odo is not None:
            r.update({"report.verdict": "x", "report.odometer_m": odo,
                      "detour_ratio": odo / plan, "replans": replans})
        return r

    rows = [row("a", "pass", odo=600, plan=550, replans=2),
            row("b", "pass", odo=660, plan=550, replans=4),
            row("c", "collision", odo=100, plan=550, replans=0, k=0.04),
            row("d", "short", odo=540, plan=540, replans=1, k=0.04),
            row("e", "no_plan", k=0.04), row("f", "error", k=0.04, wall=5.0),
            row("z", "pass")]  # not in this grid
    rows[4].update(error_type="InputError", error_message="no viable landing zone")
    s = summarize(rows, keys=["a", "b", "c", "d", "e", "f", "g"], wall_s=10.0)
    assert s["tasks"] == 7 and s["rows"] == 6 and s["missing"] == 1
    assert s["passed"] == 2 and s["failures"] == 4 and s["pass_rate"] == pytest.approx(1 / 3)
    assert s["pass_rate_ci95"] == pytest.approx(list(wilson_interval(2, 6)))
    assert s["causes"] == {"pass": 2, "collision": 1, "stuck": 0, "tipped_over": 0,
                           "unsafe_tilt": 0, "time_limit": 0, "short": 1, "no_plan": 1, "error": 1,
                           "timeout": 0}
    sim = s["pass_rate_simulated"]
    assert sim["n"] == 4 and sim["passed"] == 2 and sim["rate"] == 0.5
    d = s["detour_ratio"]
    ratios = [600 / 550, 660 / 550, 100 / 550, 1.0]
    assert d["n"] == 4 and d["median"] == pytest.approx(np.median(ratios))
    assert d["max"] == pytest.approx(1.2) and d["p90"] == pytest.approx(np.percentile(ratios, 90))
    assert s["replans"]["total"] == 7 and s["replans"]["mean"] == pytest.approx(7 / 4)
    assert s["wall_s"]["task_sum"] == pytest.approx(10.0) and s["wall_s"]["span"] == 5.0
    by_k = s["by_axis"]["rock_k"]
    assert by_k["0.02"]["passed"] == 2 and by_k["0.02"]["n"] == 2
    assert by_k["0.04"]["passed"] == 0 and by_k["0.04"]["n"] == 4
    assert s["errors"] == {"InputError: no viable landing zone": 1, ": ": 1}
    # Six tasks held a core for 10 s in all: 2160 runs per core-hour.
    assert s["throughput"]["runs_per_core_hour"] == pytest.approx(3600 * 6 / 10.0)
    text = cp.format_summary(s)
    assert "33.3 %" in text and "collision 1" in text and "1 missing" in text
    assert "2160 runs per core-hour" in text


def test_command_runs_and_resumes(tmp_path, capsys):
    """``rover-mission campaign`` end to end on fast tasks (the band lies off the image, so
    each task ends at the planner): exit 0 when complete, paths printed, bad input rejected."""
    from sim.cli import campaign as cmd

    parser = argparse.ArgumentParser()
    cmd.register(parser.add_subparsers())
    argv = ["campaign", "--scene-seeds", "1,2", "--extent-m", "512", "--requirement-m", "100",
            "--band", "400,500", "--candidates", "200", "--workers", "0", "--no-progress",
            "--out", str(tmp_path)]
    args = parser.parse_args([*argv, "--max-tasks", "1"])
    assert args.func(args) == 1  # stopped early: incomplete
    args = parser.parse_args(argv)
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "1 already done" in out and "no_plan 2" in out and str(tmp_path / "summary.json") in out
    assert json.loads((tmp_path / "summary.json").read_text())["causes"]["no_plan"] == 2
    with pytest.raises(InputError, match="band"):
        args = parser.parse_args([*argv, "--band", "5"])
        args.func(args)
