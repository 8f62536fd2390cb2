"""The campaign's results table: Parquet part files, streamed and consolidated."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from planner.core.atomic import atomic_path


class ResultsTable:
    """The campaign's rows: ``<out>/parts/part-*.parquet`` (one per flush, written atomically)
    and ``<out>/results.parquet`` (consolidated, deduplicated by key, first finish kept)."""

    def __init__(self, out_dir: str | Path) -> None:
        self.dir = Path(out_dir)
        self.parts_dir = self.dir / "parts"
        self.path = self.dir / "results.parquet"
        self._seq = 0

    def _files(self) -> list[Path]:
        files = sorted(self.parts_dir.glob("part-*.parquet")) if self.parts_dir.is_dir() else []
        return ([self.path] if self.path.is_file() else []) + files

    def done_keys(self) -> set[str]:
        """Keys with a row (reads only the key column)."""
        keys: set[str] = set()
        for f in self._files():
            keys.update(pq.read_table(f, columns=["key"])["key"].to_pylist())
        return keys

    def append(self, rows: Sequence[dict[str, Any]], run_id: str) -> Path | None:
        """Write ``rows`` as one new part file (atomically); returns its path."""
        if not rows:
            return None
        self._seq += 1
        path = self.parts_dir / f"part-{run_id}-{self._seq:06d}.parquet"
        table = pa.Table.from_pylist([{**r, "run_id": run_id} for r in rows])
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp)
        return path

    def read(self) -> pa.Table:
        """All rows, one per key (the earliest finished answer; a timeout or error only when
        the key has nothing else), in finish order."""
        files = self._files()
        if not files:
            return pa.table({"key": pa.array([], pa.string())})
        table = pa.concat_tables([pq.read_table(f) for f in files],
                                 promote_options="permissive")
        finished = np.asarray(table["finished_unix_s"].to_numpy(zero_copy_only=False),
                              dtype=np.float64)
        # A retried task (--retry) keeps its answer over an earlier timeout or error.
        failed = (np.isin(np.asarray(table["cause"].to_pylist(), dtype=object),
                          ["timeout", "error"]) if "cause" in table.column_names
                  else np.zeros(len(finished), bool))
        keys = table["key"].to_pylist()
        first: dict[str, int] = {}
        for i in np.lexsort((finished, failed)):
            first.setdefault(keys[i], int(i))
        chosen = np.array(sorted(first.values(), key=lambda i: (finished[i], i)), np.int64)
        return table.take(pa.array(chosen, pa.int64()))

    def rows(self) -> list[dict[str, Any]]:
        return self.read().to_pylist()

    def consolidate(self) -> Path | None:
        """Write ``results.parquet`` from everything, then remove the part files it holds (a
        crash between the two leaves duplicates that ``read`` drops)."""
        parts = [f for f in self._files() if f != self.path]
        if not parts:
            return self.path if self.path.is_file() else None
        table = self.read()
        with atomic_path(self.path) as tmp:
            pq.write_table(table, tmp)
        for f in parts:
            f.unlink(missing_ok=True)
        return self.path
