"""Issue 11, one test per class of defect, each built from the issue's reproduction: the
wrong world, plan.json trusted, exceptions as tracebacks, a campaign grid in memory, output
folders mixed, and the smaller items (retry, Dask TLS, bench paths, fsync, messages naming
the input). The signal tests are in test_hardening_signals.py, the bad-input corpus in
test_hardening_corpus.py."""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
import time
import tracemalloc

import pytest
from bad_inputs.world import make_world

from planner.core import atomic
from planner.core.errors import InputError
from planner.plan_io import file_sha256, load_plan, read_provenance
from sim import outputs
from sim.cli import build_parser
from sim.cli import main as cli
from sim.studies.campaign import CampaignGrid, EngineOptions, run_campaign, task_key
from sim.studies.campaign.engine import _security
from sim.studies.campaign.grid import iter_tasks, unique_size


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    return make_world(tmp_path_factory.mktemp("world"))


def _one_line(capfd) -> str:
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err and len(lines) == 1, err[-1500:]
    return lines[0]


# 1. provenance -------------------------------------------------------------------------------


def test_a_plan_is_not_driven_on_another_scene(world, tmp_path, capfd):
    """The issue: a plan on the built-in scene (seed 0) driven on a scene of seed 1 passed."""
    code = cli(["simulate", str(world.scene_plan), "--scene", str(world.scene_b),
                "--out", str(tmp_path / "s")])
    line = _one_line(capfd)
    assert code == 2 and "not the world the plan was made on" in line
    assert "seed 2 vs 1" in line, line  # says which differs
    assert not (tmp_path / "s").exists()


def test_a_plan_on_an_image_is_not_driven_on_another_image(world, tmp_path, capfd):
    code = cli(["simulate", str(world.image_plan), "--scene", str(world.scene_b),
                "--out", str(tmp_path / "s")])
    line = _one_line(capfd)
    assert code == 2 and "image differs" in line and str(world.scene_b) in line


def test_provenance_records_what_the_plan_was_made_from(world):
    doc = json.loads((world.image_plan / "plan.json").read_text())
    prov = read_provenance(doc)
    assert prov.kind == "image"
    assert prov.image["sha256"] == file_sha256(world.scene_a / "image.png")
    assert prov.image["bytes"] == (world.scene_a / "image.png").stat().st_size
    scene = read_provenance(json.loads((world.scene_plan / "plan.json").read_text()))
    assert scene.kind == "builtin_scene" and scene.scene_seed == 2
    assert scene.scene_params["extent_m"] == 512.0


def test_the_plans_own_world_is_accepted(world):
    """The check refuses only another world: the plan's own scene folder passes it."""
    from planner.plan_io import check_scene
    from sim.cli.simulate import _check_scene
    from sim.scene import load_scene

    for plan in (world.scene_plan, world.image_plan):
        prov = read_provenance(json.loads((plan / "plan.json").read_text()))
        _check_scene(prov, str(world.scene_a), load_scene(world.scene_a)[0])
    prov = read_provenance(json.loads((world.scene_plan / "plan.json").read_text()))
    with pytest.raises(InputError, match="seed"):
        check_scene(prov, world.scene_b, {**prov.scene_params, "seed": 1}, [])


def test_the_plan_command_records_the_image_hash(world, tmp_path, capfd):
    out = tmp_path / "p"
    assert cli(["plan", str(world.scene_a / "image.png"), "--mpp", "1", "--config",
                str(world.config), "--no-replay", "--out", str(out)]) == 0
    prov = json.loads((out / "plan.json").read_text())["provenance"]
    assert prov["image"]["sha256"] == file_sha256(world.scene_a / "image.png")


# 2. plan.json validation ---------------------------------------------------------------------


def _edited(world, tmp_path, edit) -> object:
    d = tmp_path / "p"
    shutil.copytree(world.image_plan, d)
    doc = json.loads((d / "plan.json").read_text())
    doc = edit(doc) or doc
    (d / "plan.json").write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
    return d


@pytest.mark.parametrize("edit,field", [
    (lambda d: d.__setitem__("schema_version", 2.0), "schema_version"),
    (lambda d: d.__setitem__("schema_version", True), "schema_version"),
    (lambda d: d.__setitem__("schema_version", "one"), "schema_version"),
    (lambda d: d.__setitem__("rover_map", "x"), "rover_map"),
    (lambda d: d["config"].__setitem__("requirement_m", -100), "requirement_m"),
    (lambda d: d["lengths_m"].__setitem__("polyline", 0), "lengths_m.polyline"),
    (lambda d: d["lengths_m"].__setitem__("polyline", -1), "lengths_m.polyline"),
    (lambda d: d["waypoints"]["px"][1].__setitem__(0, float("nan")), "waypoints.px"),
    (lambda d: d.__setitem__("provenance", "builtin_scene"), "provenance"),
    (lambda d: d["provenance"].__setitem__("image", {"path": 3}), "provenance.image"),
    (lambda d: json.dumps(d)[:-1] + ', "x": ' + "[" * 200_000 + "]" * 200_000 + "}",
     "nested too deep"),
])
def test_plan_json_fields_are_checked(world, tmp_path, edit, field):
    d = _edited(world, tmp_path, edit)
    with pytest.raises(InputError) as e:
        load_plan(d)
    assert field in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_a_raster_path_must_stay_in_the_plans_folder(world, tmp_path):
    d = _edited(world, tmp_path, lambda doc: None)
    link = d / "rover_map.png"
    link.unlink()
    link.symlink_to(world.image_plan / "rover_map.png")  # same name, another folder
    with pytest.raises(InputError, match="leaves the plan's folder"):
        load_plan(d)


# 4. no traceback -----------------------------------------------------------------------------


def test_an_unexpected_exception_is_a_bug_report_line(world, tmp_path, monkeypatch, capfd):
    import planner.core.raster as raster

    def broken(*a, **k):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(raster, "load_image", broken)
    code = cli(["hazards", str(world.scene_a / "image.png"), "--mpp", "1",
                "--out", str(tmp_path / "h")])
    line = _one_line(capfd)
    assert code == 1
    assert line == ("rover-mission hazards: internal error: ZeroDivisionError: division by "
                    "zero (please report)")


def test_a_full_disk_is_one_line_naming_the_path(world, tmp_path, monkeypatch, capfd):
    def full(path, *a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(atomic, "atomic_write_json", full)
    out = tmp_path / "h"
    code = cli(["hazards", str(world.scene_a / "image.png"), "--mpp", "1", "--out", str(out)])
    line = _one_line(capfd)
    assert code == 2 and str(out / "hazards.geojson") in line and "No space left" in line


@pytest.mark.slow
def test_after_a_verdict_a_write_error_keeps_the_verdict(world, tmp_path, monkeypatch, capfd):
    """The issue: after a PASS a read-only disk gave a traceback and the verdict was lost."""
    from sim.report import SimReport

    def read_only(self, path):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))

    monkeypatch.setattr(SimReport, "write", read_only)
    out = tmp_path / "s"
    code = cli(["simulate", str(world.image_plan), "--scene", str(world.scene_a),
                "--hidden-rocks", "0", "--no-replay", "--out", str(out)])
    cap = capfd.readouterr()
    assert "verdict " in cap.out  # shown before the failed write
    err = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert len(err) == 1 and "Traceback" not in cap.err
    assert str(out / "report.json") in err[0] and "verdict above stands" in err[0]
    assert code == 1


def test_options_are_checked_before_any_work(world, tmp_path, capfd):
    """A missing --dem was found after 8 s of planning; --seed -1 after 10 s."""
    for argv in (["run", str(world.scene_a / "image.png"), "--mpp", "1", "--dem",
                  str(tmp_path / "nope.tif")], ["plan", "--seed", "-1"],
                 ["hazards", str(world.scene_a / "image.png"), "--sun-azimuth", "nan"]):
        t0 = time.perf_counter()
        assert cli(argv) == 2
        assert time.perf_counter() - t0 < 5.0
        _one_line(capfd)


def test_help_is_still_exit_0(capfd):
    assert cli(["--help"]) == 0
    assert cli(["campaign", "--help"]) == 0
    assert "trusted code" in capfd.readouterr().out


# 5. lazy campaign grid -----------------------------------------------------------------------


def test_a_huge_campaign_dry_run_is_bounded(capfd):
    """The issue: --draws 100000000 --dry-run built the task list to 16.9 GB."""
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        code = cli(["campaign", "--draws", "100000000", "--dry-run"])
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert code == 0 and "100000000 tasks" in capfd.readouterr().out
    assert peak < 50e6, f"peak {peak / 1e6:.0f} MB"
    assert time.perf_counter() - t0 < 30.0


def test_the_grid_is_expanded_lazily_without_duplicates():
    grid = CampaignGrid(scene_seeds=(1, 1, 2), sun_elevations_deg=(20, 20.0),
                        draw_seeds=range(10**8))
    tasks = iter_tasks(grid, validate=False)
    first = [next(tasks) for _ in range(3)]
    assert [t["draw_seed"] for t in first] == [0, 1, 2]
    assert unique_size(grid) == 2 * 10**8
    small = CampaignGrid(scene_seeds=(1, 1, 2), sun_elevations_deg=(20, 20.0),
                         draw_seeds=(0, 1))
    keys = [task_key(t) for t in iter_tasks(small, validate=False)]
    assert len(keys) == len(set(keys)) == unique_size(small) == 4


# 6. output folders ---------------------------------------------------------------------------


def test_a_second_writer_is_refused_naming_the_holder(world, tmp_path):
    """The issue: two runs into one --out mixed one's plan.json with the other's report."""
    d = tmp_path / "o"
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time\n"
                               "from sim.outputs import claim\n"
                               "claim(sys.argv[1], 'rover-mission run')\n"
                               "print('locked', flush=True)\ntime.sleep(600)", str(d)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(InputError, match=f"in use by rover-mission run \\(pid {holder.pid}"):
            outputs.claim(d, "rover-mission plan")
        code = cli(["hazards", str(world.scene_a / "image.png"), "--mpp", "1", "--out", str(d)])
        assert code == 2
    finally:
        holder.kill()
        holder.wait()
    outputs.claim(d, "rover-mission plan")  # its holder is gone: taken over
    outputs.release_all()
    assert not (d / outputs.LOCK_FILE).exists()


def test_a_lock_of_a_killed_process_is_taken_over(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    d = tmp_path / "o"
    d.mkdir()
    (d / outputs.LOCK_FILE).write_text(json.dumps(
        {"pid": dead.pid, "host": os.uname().nodename, "command": "rover-mission run"}))
    outputs.claim(d, "rover-mission run")
    assert json.loads((d / outputs.LOCK_FILE).read_text())["pid"] == os.getpid()
    outputs.release_all()


def test_stale_outputs_are_refused_or_cleared(tmp_path):
    """The issue: a reused folder kept a stale mission.rrd beside a new report."""
    from sim.cli._common import SIM_OUTPUTS

    d = tmp_path / "o"
    d.mkdir()
    (d / "mission.rrd").write_bytes(b"old")
    (d / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match=r"mission\.rrd.*--overwrite"):
        outputs.claim(d, "rover-mission simulate", SIM_OUTPUTS)
    assert not (d / outputs.LOCK_FILE).exists()  # a refusal keeps no lock
    outputs.claim(d, "rover-mission simulate", SIM_OUTPUTS, overwrite=True)
    outputs.release_all()
    assert not (d / "mission.rrd").exists() and (d / "notes.txt").read_text() == "mine"


def test_two_runs_into_one_folder_through_the_cli(world, tmp_path, capfd):
    out = tmp_path / "h"
    argv = ["hazards", str(world.scene_a / "image.png"), "--mpp", "1", "--out", str(out)]
    assert cli(argv) == 0
    capfd.readouterr()
    assert cli(argv) == 2
    assert "holds outputs of an earlier run" in _one_line(capfd)
    assert cli([*argv, "--overwrite"]) == 0
    assert not list(out.glob(".*"))


# 8. smaller ----------------------------------------------------------------------------------


def _flaky(fail_first: int):
    """A task function whose first ``fail_first`` attempts per key error (as a worker that
    died would), then answer."""
    attempts: dict[str, int] = {}

    def run(params, opts):
        key = task_key(params)
        attempts[key] = attempts.get(key, 0) + 1
        now = time.time()
        bad = attempts[key] <= fail_first
        return {"row": {"key": key, "cause": "error" if bad else "pass", "passed": not bad,
                        "error_type": "KilledWorker" if bad else "",
                        "started_unix_s": now, "finished_unix_s": now}}
    return run, attempts


def test_retry_runs_errored_tasks_again(tmp_path):
    tasks = list(iter_tasks(CampaignGrid(draw_seeds=(0, 1, 2)), validate=False))
    quiet = {"engine": "serial", "progress": False}
    fn, attempts = _flaky(1)
    run = run_campaign(tasks, tmp_path / "a", EngineOptions(retry=2, **quiet), task_fn=fn,
                       log=lambda m: None)
    rows = run.summary
    assert set(attempts.values()) == {2}
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "a" / "results.parquet").to_pylist()
    assert [r["cause"] for r in table] == ["pass"] * 3 and {r["attempts"] for r in table} == {2}
    assert rows["missing"] == 0
    # Without --retry the errors are recorded; a resume with --retry runs them again and
    # their answers replace the errors.
    fn, _ = _flaky(1)
    run_campaign(tasks, tmp_path / "b", EngineOptions(**quiet), task_fn=fn, log=lambda m: None)
    assert {r["cause"] for r in pq.read_table(tmp_path / "b" / "results.parquet").to_pylist()
            } == {"error"}
    again = run_campaign(tasks, tmp_path / "b", EngineOptions(retry=1, **quiet), task_fn=fn,
                         log=lambda m: None)
    assert again.ran == 3
    final = pq.read_table(tmp_path / "b" / "results.parquet").to_pylist()
    assert len(final) == 3 and {r["cause"] for r in final} == {"pass"}


def test_dask_tls_options(tmp_path):
    pem = tmp_path / "x.pem"
    pem.write_text("-----BEGIN CERTIFICATE-----\n")
    tls = {"tls_ca_file": str(pem), "tls_cert": str(pem), "tls_key": str(pem)}
    sec = _security(EngineOptions(scheduler="tls://127.0.0.1:8786", **tls))
    assert sec.require_encryption and sec.tls_ca_file == str(pem)
    assert sec.tls_client_cert == str(pem) and sec.tls_client_key == str(pem)
    with pytest.raises(InputError, match="needs --tls-ca-file"):
        EngineOptions(scheduler="tls://127.0.0.1:8786")
    with pytest.raises(InputError, match="need --scheduler"):
        EngineOptions(**tls)
    with pytest.raises(InputError, match="expected an address"):
        EngineOptions(scheduler="not an address")
    with pytest.raises(InputError, match="campaign workers: expected int"):
        EngineOptions(workers="two")


def test_bench_paths_are_relative_to_the_current_folder():
    args = build_parser("bench").parse_args(["bench", "table1"])
    assert args.docs == "docs" and args.out is None  # resolved from the current folder


def test_atomic_writes_fsync(tmp_path, monkeypatch):
    calls: list[int] = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append(fd), real(fd))[1])
    atomic.atomic_write_text(tmp_path / "a.txt", "x")
    assert len(calls) >= 2  # the file before the rename, the folder after it
    assert (tmp_path / "a.txt").read_text() == "x" and not list(tmp_path.glob(".*"))


def test_a_bad_rocks_row_names_the_file(world, tmp_path):
    from sim.scene import load_scene

    d = tmp_path / "s"
    shutil.copytree(world.scene_a, d)
    lines = (d / "rocks.csv").read_text().splitlines()
    lines.insert(3, "1.0,2.0,three")
    (d / "rocks.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"rocks\.csv"):
        load_scene(d)


def test_a_planner_error_names_the_image(tmp_path, capfd):
    """The issue: "3 x 3 pixels" without the file name."""
    import cv2
    import numpy as np

    img = tmp_path / "tiny.png"
    cv2.imwrite(str(img), np.full((3, 3), 100, np.uint8))
    assert cli(["plan", str(img), "--mpp", "1", "--out", str(tmp_path / "p")]) == 2
    assert str(img) in _one_line(capfd)


def _error_once(params, opts):
    """Module-level (a Dask worker imports it): errors on a key's first attempt, answers on
    the next; attempts are counted in files under $HARDENING_ATTEMPTS (workers share it)."""
    from pathlib import Path

    key = task_key(params)
    marks = Path(os.environ["HARDENING_ATTEMPTS"])
    n = len(list(marks.glob(f"{key}-*"))) + 1
    (marks / f"{key}-{n}").touch()
    now = time.time()
    bad = n == 1
    return {"row": {"key": key, "cause": "error" if bad else "pass", "passed": not bad,
                    "error_type": "KilledWorker" if bad else "", "started_unix_s": now,
                    "finished_unix_s": now}}


@pytest.mark.slow
def test_retry_on_a_dask_cluster(tmp_path, monkeypatch):
    """Each attempt is its own Dask task (the same key would hand back the first result)."""
    distributed = pytest.importorskip("distributed")
    import pyarrow.parquet as pq

    marks = tmp_path / "marks"
    marks.mkdir()
    monkeypatch.setenv("HARDENING_ATTEMPTS", str(marks))
    tasks = list(iter_tasks(CampaignGrid(draw_seeds=(0, 1)), validate=False))
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                       dashboard_address=None, host="127.0.0.1")
    try:
        run_campaign(tasks, tmp_path / "c", EngineOptions(
            scheduler=cluster.scheduler_address, retry=1, progress=False),
            task_fn=_error_once, log=lambda m: None)
    finally:
        cluster.close()
    rows = pq.read_table(tmp_path / "c" / "results.parquet").to_pylist()
    assert sorted(r["cause"] for r in rows) == ["pass", "pass"]
    assert {r["attempts"] for r in rows} == {2} and len(list(marks.iterdir())) == 4
