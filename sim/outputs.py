"""Output folders: checked before any work, locked for the run, never mixed with stale outputs.

``claim(path, command, writes, overwrite)`` makes the folder (an error naming the path when
it cannot: a file in the way, no permission, a read-only disk), refuses it while another
process holds its lock file (naming the holder), refuses it when it already holds files this
command writes (outputs of an earlier run: a new report beside an old replay would mix two
runs) unless ``overwrite``, which removes them first, and takes the lock. ``release_all``
gives back every lock this process took (the CLI calls it on the way out, whatever happened).
A lock whose holder process is gone (it was killed) is taken over, and so is one this process
holds (a command run again from the same Python process).
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Iterable
from pathlib import Path

from planner.core.errors import InputError

LOCK_FILE = ".rover-mission.lock"
_held: list[Path] = []


def check_out_path(path: Path, option: str = "--out") -> None:
    """``InputError`` when ``path`` cannot be a folder: it or one of its parents is a file."""
    for p in (path, *path.parents):
        if p.exists():
            if not p.is_dir():
                what = "exists and is not a folder" if p == path else f"{p} is a file"
                raise InputError(f"{option} {path}: {what}")
            return


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True


def _holder(lock: Path) -> tuple[str, bool]:
    """(description of the lock's holder, whether it is certainly gone)."""
    try:
        info = json.loads(lock.read_text(encoding="utf-8"))
        pid, host = int(info["pid"]), str(info["host"])
    except (OSError, ValueError, KeyError, TypeError):
        # Being written this instant, or garbage: treat as held (a rerun decides).
        return "another process", False
    here = host == socket.gethostname()
    # Gone, or this very process (a command run twice in one process, e.g. from Python):
    # either way no other writer holds the folder.
    gone = here and (pid == os.getpid() or not _alive(pid))
    return f"{info.get('command', 'rover-mission')} (pid {pid} on {host})", gone


def _lock(folder: Path, command: str) -> Path:
    lock = folder / LOCK_FILE
    body = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "command": command,
                       "started_unix_s": time.time()})
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            who, gone = _holder(lock)
            if not gone:
                raise InputError(f"--out {folder}: in use by {who}; wait for it to finish or "
                                 f"choose another --out (lock file {lock})") from None
            lock.unlink(missing_ok=True)  # its holder was killed (or is us): take it over
            if lock in _held:
                _held.remove(lock)
            continue
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(body)
        _held.append(lock)
        return lock
    raise InputError(f"--out {folder}: could not take the lock file {lock}")


def claim(path: str | Path, command: str, writes: Iterable[str] = (),
          overwrite: bool = False) -> Path:
    """The output folder ``path``, made and locked for ``command`` (see the module doc).
    ``writes``: the file and folder names the command writes there."""
    folder = Path(path)
    check_out_path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {folder}: cannot make the folder ({exc.strerror or exc})"
                         ) from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"--out {folder}: not writable")
    _lock(folder, command)
    stale = sorted(n for n in writes if (folder / n).exists())
    if stale and not overwrite:
        release(folder)
        shown = ", ".join(stale[:4]) + (", ..." if len(stale) > 4 else "")
        raise InputError(f"--out {folder}: holds outputs of an earlier run ({shown}); give "
                         f"--overwrite to replace them, or another --out")
    for n in stale:
        p = folder / n
        if p.is_dir() and not p.is_symlink():
            import shutil

            shutil.rmtree(p)
        else:
            p.unlink()
    return folder


def release(folder: str | Path) -> None:
    """Give back this process's lock on ``folder``."""
    lock = Path(folder) / LOCK_FILE
    if lock in _held:
        _held.remove(lock)
        lock.unlink(missing_ok=True)


def release_all() -> None:
    """Give back every lock this process holds."""
    while _held:
        _held.pop().unlink(missing_ok=True)
