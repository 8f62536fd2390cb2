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
    # exit code 0 exactly when the verdict is a pass
    assert codes["simulate"] == (0 if rep["passed"] else 1)
    assert rep["verdict"] in ("goal_reached", "stuck", "tipped_over", "collision", "time_limit")
    assert rep["planned_length_m"] == pytest.approx(doc["lengths_m"]["polyline"], rel=1e-9)
    assert rep["terrain_source"] == "scene truth elevation"
    # the simulate replay re-made the same plan from its provenance and logged the drive
    assert (sim / "mission.rrd").stat().st_size > (plan / "mission.rrd").stat().st_size


def test_simulate_bad_plan_file(tmp_path, capsys):
    bad = tmp_path / "plan.json"
    bad.write_text("{not json")
    assert cli(["simulate", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not valid JSON" in err[0]
    assert cli(["simulate", str(tmp_path / "missing.json")]) == 2
