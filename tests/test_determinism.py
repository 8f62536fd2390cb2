"""``rover-mission run`` (the README's main command) as a user runs it, in separate processes:
two runs of one small mission with different ``PYTHONHASHSEED`` write the same plan.json and
report.json (up to wall-clock timings), and the exit code is the verdict's."""

from __future__ import annotations

import json
import os
import subprocess

import pytest
from cli_run import command, make_small_scene, small_run_args, without_timings


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("determinism")
    scene, cfg = make_small_scene(root)
    procs = {}
    for seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        procs[seed] = subprocess.Popen([*command(), *small_run_args(scene, cfg, root / seed)],
                                       cwd=root, env=env, stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True)
    done = {s: (p.wait(timeout=1200), p.stdout.read(), p.stderr.read())
            for s, p in procs.items()}
    for p in procs.values():
        p.stdout.close()
        p.stderr.close()
    return root, done


def test_run_writes_the_plan_product_and_report(two_runs):
    root, done = two_runs
    _code, out, err = done["1"]
    for f in ("plan.json", "rover_map.png", "report.json", "track.npz"):
        assert (root / "1" / f).is_file(), (f, err[-2000:])
    assert not (root / "1" / "mission.rrd").exists()  # --no-replay
    assert not (root / "1" / "plan_overlay.png").exists()  # only with --overlay
    assert "verdict" in out and not (root / "logs").exists()


def test_run_exit_code_is_the_verdicts(two_runs):
    root, done = two_runs
    rep = json.loads((root / "1" / "report.json").read_text())
    passed = (rep["verdict"] == "goal_reached" and rep["odometer_m"] >= rep["requirement_m"]
              and rep["collision_count"] == 0)
    assert done["1"][0] == (0 if passed else 1)
    # this small mission is one the rover completes: the drive must pass
    assert rep["verdict"] == "goal_reached" and passed, rep["reason"]


@pytest.mark.parametrize("name", ["plan.json", "report.json"])
def test_two_processes_with_different_hash_seeds_agree(two_runs, name):
    root, done = two_runs
    assert done["1"][0] == done["2"][0]
    a = json.loads((root / "1" / name).read_text())
    b = json.loads((root / "2" / name).read_text())
    a, b = without_timings(a), without_timings(b)
    # the run folders differ by name only
    assert json.dumps(a, sort_keys=True).replace(str(root / "1"), "OUT") == \
        json.dumps(b, sort_keys=True).replace(str(root / "2"), "OUT")
