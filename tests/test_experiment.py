"""The Table I experiment, reduced: 2 images x 2 SA seeds on a 1280 m scene (300 m requirement,
150-450 m band), two worker processes, the deviation plans simulated. Checks the table's
structure, that no SA run beats the exhaustive optimum of its own solution space, and the
written report; the table arithmetic on hand-made records."""

from __future__ import annotations

import csv
import math
from types import SimpleNamespace

import numpy as np
import pytest

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from sim.studies.experiment import (
    DEFAULT_CONDITIONS,
    METHODS,
    OBJECTIVES,
    RUN_COLUMNS,
    Condition,
    ExperimentConfig,
    all_runs,
    run_experiment,
    sa_vs_optimum,
    small_config,
    summarize,
    truth_discs,
    write_outputs,
)


@pytest.fixture(scope="module")
def result():
    # Only the first deviation plan of each image is driven (a 300 m drive takes ~13 s).
    cfg = small_config(sim_objectives=("deviation",), sim_runs=1, real_image_dir=None,
                       workers=2)
    return run_experiment(cfg)


def test_default_experiment_is_the_papers_shape():
    cfg = ExperimentConfig()
    assert len(cfg.conditions) == 15 and cfg.sa_runs == 3  # 45 runs, as in Table I
    assert len({c.name for c in DEFAULT_CONDITIONS}) == 15
    elev = sorted({c.sun_elevation_deg for c in DEFAULT_CONDITIONS})
    assert elev[0] <= 15 and elev[-1] >= 60  # low to high sun
    assert {c.family for c in DEFAULT_CONDITIONS} == {"elevation", "azimuth", "off-nadir",
                                                      "resolution"}
    # Distinct SA seeds for all 45 runs.
    assert len({cfg.sa_seed(i, k) for i in range(15) for k in range(3)}) == 45
    assert cfg.mission.sa.iterations == 100 and cfg.mission.requirement_m == 550.0


def test_bad_config_is_an_input_error():
    with pytest.raises(InputError, match="sim-objectives"):
        ExperimentConfig(sim_objectives=("shortest",))
    with pytest.raises(InputError, match="workers"):
        ExperimentConfig(workers=0)


def test_table_structure(result):
    cfg = result["config"]
    imgs = result["images"]
    assert [i["image"] for i in imgs] == [0, 1]
    planned = [i for i in imgs if not i["error"]]
    assert planned, "no image of the reduced experiment produced a plan"
    runs = all_runs(result)
    for o in OBJECTIVES:
        sa = summarize(runs, "sa", o)
        assert sa["runs"] == len(imgs) * cfg.sa_runs  # an image without a plan still counts
        assert sa["planned"] <= len(planned) * cfg.sa_runs
        for m in ("exhaustive", "field"):
            s = summarize(runs, m, o)
            assert s["runs"] == len(imgs)  # deterministic: once per image
            assert s["planned"] == len(planned)
        for m in METHODS:
            s = summarize(runs, m, o)
            assert s["planned"] > 0
            assert s["min_dev_m"] <= s["avg_dev_m"] <= s["max_dev_m"]
            assert 1 <= s["unique_start_goals"] <= s["planned"]
            assert 1 <= s["unique_paths"] <= s["planned"]
    for r in runs:
        if r["reachable"]:
            assert r["deviation_m"] == pytest.approx(abs(r["length_m"] - 300.0))
            assert r["meets"] == (r["length_m"] >= 300.0)
    # The truth-map arm: one map (both images are 1 m/px), every image's SA seeds on it.
    [tm] = result["truth"]
    assert not tm["error"] and tm["viable_lz"] > 100  # no detection error: most LZs viable
    for o in OBJECTIVES:
        assert summarize(runs, "sa", o, "truth")["runs"] == len(imgs) * cfg.sa_runs
        assert summarize(runs, "exhaustive", o, "truth")["runs"] == 1
    seeds = {(r["arm"], r["sa_seed"]) for r in runs if r["method"] == "sa"}
    assert {s for a, s in seeds if a == "truth"} == {cfg.sa_seed(i, k) for i in range(2)
                                                    for k in range(cfg.sa_runs)}


def test_exhaustive_never_worse_than_sa(result):
    runs = all_runs(result)
    sa = [r for r in runs if r["method"] == "sa" and r["reachable"]]
    assert sa
    for r in sa:
        ex = [e for e in runs if e["method"] == "exhaustive" and e["space"] == r["space"]
              and e["objective"] == r["objective"]]
        assert len(ex) == 1 and ex[0]["reachable"]
        assert ex[0]["energy_m"] <= r["energy_m"] + 1e-9, (ex[0], r)
        assert r["gap_m"] == pytest.approx(r["energy_m"] - ex[0]["energy_m"], abs=1e-9)
    assert {r["arm"] for r in sa} == {"detected", "truth"}
    for o in OBJECTIVES:
        for arm in ("detected", "truth"):
            assert sa_vs_optimum(runs, o, arm)["never_better"]
    # The at-least plans never fall short when the optimum does not.
    for r in sa:
        if r["objective"] == "at-least":
            ex = next(e for e in runs if e["method"] == "exhaustive"
                      and e["space"] == r["space"] and e["objective"] == "at-least")
            # (no filter on the gap: an SA plan that falls short has a gap of about the
            # short penalty, exactly the case this must catch)
            if ex["meets"]:
                assert r["meets"], (r, ex)


def test_sa_traces_and_fig5(result):
    cfg = result["config"]
    img = next(i for i in result["images"] if not i["error"])
    assert len(img["traces"]) == len(OBJECTIVES) * cfg.sa_runs
    for t in img["traces"]:
        best = np.array(t["best"], float)
        assert len(best) == cfg.mission.sa.iterations
        assert np.all(np.diff(best) <= 0)  # best-so-far never rises
        assert best[-1] >= t["optimum"] - 1e-9
    fig = result["images"][cfg.fig_condition]
    for part in ([fig] if not fig["error"] else []) + result["truth"]:
        its = [s["iteration"] for s in part["fig5"]["steps"]]
        assert its == [1, 10, 100]


def test_simulated_runs(result):
    sims = [r for r in all_runs(result) if "sim_verdict" in r]
    sa_dev = [r for r in all_runs(result) if r["method"] == "sa" and r["sa_run"] == 0
              and r["objective"] == "deviation" and r["reachable"] and r["arm"] == "detected"]
    assert len(sims) == len(sa_dev) > 0  # the first deviation SA plan per image, only those
    assert all(r["objective"] == "deviation" and r["sa_run"] == 0 and r["arm"] == "detected"
               for r in sims)
    for r in sims:
        assert r["sim_verdict"] in ("goal_reached", "stuck", "tipped_over", "collision",
                                    "time_limit")
        assert r["sim_planned_m"] == pytest.approx(r["length_m"], rel=1e-6)
        assert r["sim_driven_m"] > 0
        assert r["sim_detour_ratio"] == pytest.approx(r["sim_driven_m"] / r["sim_planned_m"])
        if r["sim_passed"]:
            assert r["sim_reached"] and r["sim_driven_m"] >= 300.0


def test_write_outputs(result, tmp_path):
    paths = write_outputs(result, tmp_path / "out", tmp_path / "docs", "python bench/table1.py")
    md = paths["results_md"].read_text()
    for name in ("fig5_png", "fig6_png", "fig5_truth_png", "fig6_truth_png", "detection_png",
                 "driven_png"):
        assert paths[name].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"figures/{paths[name].name}" in md
    assert "python bench/table1.py" in md and "9.2 m" in md and "33 of 45" in md
    s = summarize(all_runs(result), "sa", "deviation")
    assert f"| average deviation from 300 m | 9.2 m | {s['avg_dev_m']:.1f} m |" in md
    assert f"| runs with a plan | 45 of 45 | {s['planned']} of {s['runs']} |" in md
    with open(paths["runs_csv"], newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0].keys()) == RUN_COLUMNS
    assert len(rows) == len(all_runs(result))
    assert {r["method"] for r in rows} == set(METHODS)
    assert {r["arm"] for r in rows} == {"detected", "truth"}


def _rec(method, length, sg, path, objective="deviation", image=0, energy=None):
    return {"method": method, "objective": objective, "image": image, "reachable": True,
            "length_m": length, "deviation_m": abs(length - 550.0), "meets": length >= 550.0,
            "start_goal": sg, "path_key": path, "plan_time_s": 1.0, "evaluations": 10,
            "energy_m": abs(length - 550.0) if energy is None else energy}


def test_summarize_arithmetic():
    runs = [_rec("sa", 541.8, "a", "p1"), _rec("sa", 560.0, "a", "p2"),
            _rec("sa", 551.2, "b", "p3"), _rec("sa", 545.0, "b", "p3"),
            _rec("exhaustive", 550.5, "c", "p4"),
            {"method": "sa", "objective": "deviation", "reachable": False, "plan_time_s": 2.0,
             "evaluations": 5}]
    s = summarize(runs, "sa", "deviation")
    assert s["runs"] == 5 and s["planned"] == 4
    assert s["avg_dev_m"] == pytest.approx((8.2 + 10.0 + 1.2 + 5.0) / 4)
    assert s["min_dev_m"] == pytest.approx(1.2) and s["max_dev_m"] == pytest.approx(10.0)
    assert s["unique_start_goals"] == 2 and s["unique_paths"] == 3
    assert s["short"] == 2
    assert s["plan_time_s"] == pytest.approx(1.2)
    e = summarize(runs, "exhaustive", "deviation")
    assert e["planned"] == 1 and e["short"] == 0
    empty = summarize(runs, "field", "deviation")
    assert empty["runs"] == 0 and math.isnan(empty["avg_dev_m"])

    gaps = [dict(_rec("sa", 541.8, "a", "p"), gap_m=g) for g in (0.0, 3.5, 0.0)]
    v = sa_vs_optimum(gaps, "deviation")
    assert v["found_optimum"] == 2 and v["max_gap_m"] == pytest.approx(3.5)
    assert v["never_better"]
    assert not sa_vs_optimum([dict(gaps[0], gap_m=-1.0)], "deviation")["never_better"]


def test_truth_discs_follow_the_off_nadir_shift():
    frame = GridFrame((101, 101), 1.0)
    hz = [SimpleNamespace(kind="crater", x_m=0.0, y_m=0.0, diameter_m=4.0),
          SimpleNamespace(kind="pit", x_m=20.0, y_m=0.0, diameter_m=30.0)]
    empty = np.zeros(0, dtype=[("x_m", float), ("y_m", float), ("diameter_m", float)])
    rocks = np.array([(10.0, 10.0, 1.5), (5.0, 5.0, 0.4)], dtype=empty.dtype)
    elev = np.full(frame.shape, 10.0, np.float32)
    scene = SimpleNamespace(frame=frame, hazards=hz, craters=empty, rocks=rocks,
                            elevation_m=elev)
    nadir = Condition("n", "elevation", 30.0)
    px, d, is_hz = truth_discs(scene, nadir)
    assert len(px) == 2 and list(is_hz) == [True, False]  # pit and the 0.4 m rock left out
    np.testing.assert_allclose(px[0], [50.0, 50.0])
    np.testing.assert_allclose(d, [4.0, 1.5])
    # 10 m above the datum, 45 deg off nadir, looking east: shown 10 px further east.
    east = Condition("e", "off-nadir", 30.0, off_nadir_deg=45.0, view_azimuth_deg=90.0)
    px2, _, _ = truth_discs(scene, east)
    np.testing.assert_allclose(px2[0], [60.0, 50.0], atol=1e-9)
