"""The campaign engine's options (``EngineOptions``, validated on construction: one
``InputError`` line naming the setting) and the Dask scheduler's address, TLS and reachability
checks: what the command line checks before any work starts."""

from __future__ import annotations

import math
import os
import re
import socket
from dataclasses import dataclass
from typing import Any

from planner.core.errors import InputError


@dataclass(frozen=True)
class EngineOptions:
    """``engine``: ``"dask"`` or ``"serial"``; ``workers``: local worker processes (Dask, no
    ``scheduler``); ``scheduler``: address of an existing cluster; ``max_tasks``: run at most
    this many new tasks, then stop (resume later); ``flush_every``: rows per part file;
    ``backstop_s``: client-side limit per task beyond the in-task guard (default 2 x timeout
    + 60 s), for a task stuck in compiled code; ``retry``: run a task whose row says it
    timed out or errored up to this many more times (in this run, and on a resume);
    ``tls_*``: Dask TLS (``distributed.security.Security``) for ``scheduler``: the CA file,
    this client's certificate and key (PEM paths).

    A Dask scheduler and its workers are trusted code: results come back as pickles, and
    unpickling runs whatever the sender chose. Connect only to a cluster you control."""

    engine: str = "dask"
    workers: int = 2
    scheduler: str | None = None
    timeout_s: float = 900.0
    replay_sample: float = 0.1
    max_tasks: int | None = None
    flush_every: int = 1
    progress: bool = True
    cache_plans: bool = True
    backstop_s: float | None = None
    scene_cache: str | None = None  # on the workers (sim.scene.cache; None: their default)
    retry: int = 0
    tls_ca_file: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None

    def __post_init__(self) -> None:
        _types(self)
        if self.engine not in ("dask", "serial"):
            raise InputError(f"--engine: expected dask or serial, got {self.engine!r}")
        if self.workers < 0:
            raise InputError(f"--workers: expected >= 0, got {self.workers}")
        if not self.timeout_s >= 0:
            raise InputError(f"--timeout-s: expected >= 0 seconds (0 = none), "
                             f"got {self.timeout_s}")
        if not 0 <= self.replay_sample <= 1:
            raise InputError(f"--replay-sample: expected a fraction in [0, 1], "
                             f"got {self.replay_sample}")
        if self.max_tasks is not None and self.max_tasks < 0:
            raise InputError(f"--max-tasks: expected >= 0, got {self.max_tasks}")
        if self.flush_every < 1:
            raise InputError(f"--flush-every: expected >= 1, got {self.flush_every}")
        if self.retry < 0 or self.retry > 100:
            raise InputError(f"--retry: expected 0..100, got {self.retry}")
        if self.scheduler is not None:
            check_scheduler_address(self.scheduler)
        tls = (self.tls_ca_file, self.tls_cert, self.tls_key)
        if any(v is not None for v in tls):
            if not all(v is not None for v in tls):
                raise InputError("--tls-ca-file, --tls-cert and --tls-key go together")
            if self.scheduler is None:
                raise InputError("--tls-ca-file/--tls-cert/--tls-key need --scheduler "
                                 "tls://HOST:PORT")
            for opt, v in (("--tls-ca-file", self.tls_ca_file), ("--tls-cert", self.tls_cert),
                           ("--tls-key", self.tls_key)):
                if not os.path.isfile(str(v)):
                    raise InputError(f"{opt} {v}: no such file")
        if self.scheduler is not None and self.scheduler.startswith("tls://") \
                and self.tls_ca_file is None:
            raise InputError(f"--scheduler {self.scheduler}: a tls:// scheduler needs "
                             f"--tls-ca-file, --tls-cert and --tls-key")


_OPTION_TYPES = {"engine": (str,), "workers": (int,), "scheduler": (str, type(None)),
                 "timeout_s": (int, float), "replay_sample": (int, float),
                 "max_tasks": (int, type(None)), "flush_every": (int,), "progress": (bool,),
                 "cache_plans": (bool,), "backstop_s": (int, float, type(None)),
                 "retry": (int,), "tls_ca_file": (str, type(None)),
                 "tls_cert": (str, type(None)), "tls_key": (str, type(None))}


def _types(o: EngineOptions) -> None:
    """A wrong type (``workers = "two"`` in a spec) as an ``InputError`` naming the setting."""
    for name, kinds in _OPTION_TYPES.items():
        v = getattr(o, name)
        if not isinstance(v, kinds) or (isinstance(v, bool) and bool not in kinds):
            want = " or ".join("none" if k is type(None) else k.__name__ for k in kinds)
            raise InputError(f"campaign {name}: expected {want}, got {v!r}"[:200])
        if isinstance(v, float) and not math.isfinite(v) and name != "backstop_s":
            raise InputError(f"campaign {name}: expected a finite number, got {v!r}")


_ADDRESS = re.compile(r"(tcp|tls)://(\[[0-9a-fA-F:]+\]|[A-Za-z0-9._-]+):(\d{1,5})")
CONNECT_TIMEOUT_S = 10.0


def check_scheduler_address(address: str) -> None:
    """``InputError`` unless ``address`` reads ``tcp://HOST:PORT`` or ``tls://HOST:PORT``."""
    m = _ADDRESS.fullmatch(address.strip())
    if m is None or not 0 < int(m.group(3)) < 65536:
        raise InputError(f"--scheduler {address!r}: expected an address like "
                         f"tcp://HOST:8786 or tls://HOST:8786"[:200])


def _security(opts: EngineOptions) -> Any:
    """Dask TLS settings from the options, or None."""
    if opts.tls_ca_file is None:
        return None
    from distributed.security import Security

    return Security(tls_ca_file=opts.tls_ca_file, tls_client_cert=opts.tls_cert,
                    tls_client_key=opts.tls_key, require_encryption=True)


def check_reachable(address: str, timeout_s: float) -> None:
    """Fail fast (one line) when nothing listens at the scheduler's host and port."""
    m = _ADDRESS.fullmatch(address.strip())
    assert m is not None
    host, port = m.group(2).strip("[]"), int(m.group(3))
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        raise InputError(f"--scheduler {address}: cannot connect ({exc.strerror or exc})"
                         ) from None
