"""The command line's contract (README, issue 11): exit code 0 for a pass, 1 for a failed
verdict, 2 for bad input with a one-line error naming the input, 130 for Ctrl-C (the drive
still reports); a rejected input creates no output folder; the suite leaves none behind."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading

import pytest
from cli_run import command, make_small_scene, small_run_args

from sim.cli import main as cli


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    root = tmp_path_factory.mktemp("contract")
    return root, *make_small_scene(root)


@pytest.fixture(scope="module")
def ctrl_c(small):
    """``rover-mission run`` sent SIGINT once the drive has started."""
    root, scene, cfg = small
    out = root / "interrupted"
    p = subprocess.Popen([*command(), *small_run_args(scene, cfg, out)], cwd=root,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env={**os.environ, "PYTHONUNBUFFERED": "1"})
    lines: list[str] = []
    for line in p.stdout:
        lines.append(line)
        if "odometer" in line and "to goal" in line:  # the first progress line of the drive
            p.send_signal(signal.SIGINT)
            break
    timer = threading.Timer(600, p.kill)
    timer.start()
    rest, err = p.communicate()
    timer.cancel()
    return p.returncode, "".join(lines) + rest, err, out


def test_ctrl_c_during_the_drive_still_writes_its_report(ctrl_c):
    _code, _out, err, out = ctrl_c
    rep = json.loads((out / "report.json").read_text())
    assert rep["verdict"] == "interrupted" and not rep["passed"], err[-2000:]
    assert "Ctrl-C" in rep["reason"] or "interrupt" in rep["reason"].lower()


def test_ctrl_c_exits_130(ctrl_c):
    assert ctrl_c[0] == 130


BAD = [
    (["plan", "missing.png", "--mpp", "1"], "missing.png: no such file"),
    (["run", "missing.png", "--mpp", "1"], "missing.png: no such file"),
    (["hazards", "missing.png", "--mpp", "1"], "missing.png: no such file"),
    (["simulate", "missing.json"], "missing.json: no such file"),
]


@pytest.mark.parametrize(("argv", "message"), BAD, ids=[a[0] for a, _ in BAD])
def test_bad_input_is_one_line_naming_it_and_leaves_no_folder(argv, message, tmp_path,
                                                              monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"rover-mission {argv[0]}: error: ")
    assert message in err[0]
    assert not (tmp_path / "logs").exists()


def test_a_rejected_option_creates_no_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli(["run", "--hidden-rocks", "-1"]) == 2
    assert "--hidden-rocks" in capsys.readouterr().err
    assert not (tmp_path / "logs").exists()
