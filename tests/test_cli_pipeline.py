"""The commands chained as a user would: scene -> plan -> simulate, outputs and exit codes."""

from __future__ import annotations

import json

import pytest

from sim.cli import main as cli


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    root = tmp_path_factory.mktemp("chain")
    scene, plan, sim = root / "scene", root / "plan", root / "sim"
    cfg = root / "small.toml"
    # The band reaches 200 m: from 180 m a straight route to the ~62 m rim is ~116 m, short
    # of the 120 m asked (longer plans came only from detours round false hazards).
    cfg.write_text("requirement_m = 120.0\nlength_margin_m = 5.0\n"
                   "[band]\ninner_m = 80.0\nouter_m = 200.0\ncandidates = 2000\n")
    codes = {
        "scene": cli(["scene", "--seed", "2", "--extent", "640", "--sun-elevation", "40",
                      "--out", str(scene)]),
        "plan": cli(["plan", str(scene / "image.png"), "--mpp", "1.0", "--config", str(cfg),
                     "--sun-elevation", "40", "--out", str(plan)]),
    }
    codes["simulate"] = cli(["simulate", str(plan / "plan.json"), "--scene", str(scene),
                             "--hidden-rocks", "1", "--out", str(sim)])
    return codes, scene, plan, sim


def test_scene_plan_simulate_chain(chain, capsys):
    codes, scene, plan, sim = chain
    assert codes["scene"] == 0 and codes["plan"] == 0
    for f in ("image.png", "elevation.tif", "truth.json", "preview.png"):
        assert (scene / f).is_file()
    doc = json.loads((plan / "plan.json").read_text())
    assert doc["lengths_m"]["polyline"] >= 120.0
    assert (plan / "mission.rrd").stat().st_size > 0
    rep = json.loads((sim / "report.json").read_text())
    # The pass from the report's raw figures (not its own "passed"), and the exit code from it.
    passed = (rep["verdict"] == "goal_reached" and rep["odometer_m"] >= rep["requirement_m"]
              and rep["collision_count"] == 0)
    assert rep["passed"] == passed and codes["simulate"] == (0 if passed else 1)
    assert rep["planned_length_m"] == pytest.approx(doc["lengths_m"]["polyline"], rel=1e-9)
    assert rep["terrain_source"] == "scene truth elevation"
    # the simulate replay re-made the same plan from its provenance and logged the drive
    assert (sim / "mission.rrd").stat().st_size > (plan / "mission.rrd").stat().st_size


def test_the_small_mission_is_driven_to_the_goal(chain):
    """A 128 m plan on a gentle 640 m scene with one hidden rock: the rover completes it."""
    codes, _scene, _plan, sim = chain
    rep = json.loads((sim / "report.json").read_text())
    assert rep["verdict"] == "goal_reached" and codes["simulate"] == 0, rep["reason"]


def test_simulate_bad_plan_file(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a default output folder would land here, not in the checkout
    bad = tmp_path / "plan.json"
    bad.write_text("{not json")
    assert cli(["simulate", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not valid JSON" in err[0]
    assert cli(["simulate", str(tmp_path / "missing.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.json: no such file" in err[0]
    assert not (tmp_path / "logs").exists()


def test_bench_table1_small(tmp_path, real_dir):
    """``rover-mission bench table1`` end to end on its smallest option set: the results
    files and the docs it regenerates, written where it was told (never the repo's docs/)."""
    out, docs = tmp_path / "out", tmp_path / "docs"
    code = cli(["bench", "table1", "--small", "--images", "1", "--sa-runs", "1", "--no-sim",
                "--workers", "1", "--out", str(out), "--docs", str(docs)])
    assert code == 0
    for f in ("images.csv", "runs.csv", "summary.json"):
        assert (out / f).stat().st_size > 0
    md = (docs / "results.md").read_text()
    assert "Table I" in md and (docs / "figures" / "fig5_sa_paths_truth.png").is_file()
    t = json.loads((out / "summary.json").read_text())["table1"]["detected"]["deviation"]
    assert t["sa"]["runs"] == 1 and t["exhaustive"]["runs"] == 1
    # the exhaustive optimum of the deviation is never beaten by SA on the same map
    assert t["exhaustive"]["min_dev_m"] <= t["sa"]["min_dev_m"] + 1e-9
