"""The bad-input corpus (``tests/bad_inputs``): every command on every bad input it takes
exits 2 with exactly one line on stderr, never a traceback, and creates no folder under
logs/ (each case runs in an empty current folder).

The cases run in this process through ``sim.cli.main`` (the console script's entry point);
stderr is captured at the file-descriptor level, so a C library's own line (libpng) counts."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest
from bad_inputs.corpus import build
from bad_inputs.world import make_world, world_paths

from sim.cli import main as cli

# Case names and command lines are fixed at collection; the files are written once per
# session under the same root.
ROOT = Path(tempfile.gettempdir()) / f"rover-mission-corpus-{os.getuid()}-{os.getpid()}"
CASES = build(world_paths(ROOT / "world"), ROOT / "corpus", write=False)


@pytest.fixture(scope="module")
def corpus():
    shutil.rmtree(ROOT, ignore_errors=True)
    world = make_world(ROOT / "world")
    cases = build(world, ROOT / "corpus")
    assert [c.name for c in cases] == [c.name for c in CASES]
    yield {c.name: c for c in cases}
    shutil.rmtree(ROOT, ignore_errors=True)


def _param(case):
    marks = [pytest.mark.xfail(strict=True, reason=case.xfail)] if case.xfail else []
    return pytest.param(case.name, id=case.name, marks=marks)


@pytest.mark.slow
@pytest.mark.parametrize("name", [_param(c) for c in CASES])
def test_bad_input_is_one_line_and_exit_2(name, corpus, tmp_path, monkeypatch, capfd):
    case = corpus[name]
    out = ROOT / "corpus" / "out"
    shutil.rmtree(out, ignore_errors=True)
    monkeypatch.chdir(tmp_path)  # where logs/ would appear
    code = cli(list(case.argv))
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err, err[-2000:]
    assert code == 2, f"exit {code}: {err[-600:]}"
    assert len(lines) == 1, f"{len(lines)} lines on stderr:\n{err[-1500:]}"
    assert lines[0].startswith("rover-mission") and "error" in lines[0], lines[0]
    assert not (tmp_path / "logs").exists(), "a folder was made under logs/ for bad input"
    assert not out.exists() or not any(p.is_file() for p in out.rglob("*")), \
        "outputs written for bad input"


def test_the_corpus_is_large_and_covers_every_command():
    commands = {c.argv[0] for c in CASES}
    assert commands >= {"run", "scene", "hazards", "plan", "simulate", "campaign", "bench"}
    assert len(CASES) >= 150
