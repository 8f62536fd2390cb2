"""Only the ``sim.replay`` package imports rerun: import-linter's contract 3 in pyproject.toml
lets every module of the package import it, and breaks on any other module of the project that
does (the import is caught in a copy of the tree, with the checker the suite runs)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _lint_with(tmp_path: Path, modules: dict[str, str]) -> subprocess.CompletedProcess:
    """``lint-imports`` on a copy of planner/, sim/ and pyproject.toml with ``modules``
    (path relative to the copy -> source) added."""
    src = tmp_path / "repo"
    for pkg in ("planner", "sim"):
        shutil.copytree(REPO / pkg, src / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", src / "pyproject.toml")
    for rel, text in modules.items():
        (src / rel).write_text(text, encoding="utf-8")
    exe = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")
    return subprocess.run([exe, "--no-cache"], cwd=src, capture_output=True, text=True,
                          timeout=300, env={"PYTHONPATH": str(src), "PATH": ""})


def test_a_rerun_import_outside_the_replay_package_breaks_the_contract(tmp_path: Path) -> None:
    proc = _lint_with(tmp_path, {"sim/report/leak.py": "import rerun\n",
                                 "sim/replay/extra.py": "import rerun.blueprint\n"})
    assert proc.returncode != 0
    assert "only the sim.replay package imports rerun BROKEN" in proc.stdout
    assert "sim.report.leak -> rerun" in proc.stdout
    # a new module of the package itself may import it
    assert "sim.replay.extra -> rerun" not in proc.stdout


def test_the_replay_package_imports_rerun_only_when_recording() -> None:
    """Importing ``sim.replay`` (the arrays, the views, the recording id) loads no rerun; the
    recording names load it on first use."""
    code = ("import sys\nimport sim.replay as r\nimport sim.replay_data\n"
            "assert 'rerun' not in sys.modules, 'eager'\n"
            "assert callable(r.record_mission) and 'rerun' in sys.modules\n"
            "from sim.replay import log_simulation\n"
            "assert log_simulation.__module__ == 'sim.replay.drive'\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
