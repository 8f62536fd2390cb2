"""The field-level checks of a plan.json being read: each accessor returns one field of the
document (a value, a number in range, points on the grid, a file beside plan.json, a mask PNG,
an array of the .npz) checked, or raises one ``InputError`` line naming plan.json and the field.
The sections (``planner.plan_io.sections``) are read with them."""

from __future__ import annotations

import math
import zipfile
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from planner.core.errors import InputError
from planner.core.frames import GridFrame

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"


def _whole_png(path: Path) -> bool:
    """Signature and final IEND chunk present: what OpenCV can decode without libpng
    printing its own error line on stderr (a truncated or foreign file is refused first)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
            fh.seek(max(0, path.stat().st_size - 12))
            tail = fh.read(12)
    except OSError:
        return False
    return head == _PNG_SIGNATURE and tail == _PNG_END


def is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


class FieldReader:
    """One plan.json being read: each accessor checks what it returns. ``frame`` is the grid
    the points and rasters are checked against (set by the header section)."""

    frame: GridFrame

    def __init__(self, path: Path, doc: Any) -> None:
        self.path = path
        self.folder = path.parent
        if not isinstance(doc, dict):
            raise self.fail("document", "expected a JSON object")
        self.doc = doc

    def fail(self, field: str, what: str) -> InputError:
        return InputError(f"{self.path}: {field}: {what}")

    def get(self, dotted: str, kind: type | tuple[type, ...] = object) -> Any:
        node: Any = self.doc
        for key in dotted.split("."):
            if not isinstance(node, dict) or key not in node:
                raise self.fail(dotted, "missing")
            node = node[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if not isinstance(node, kinds) or (isinstance(node, bool) and bool not in kinds):
            names = " or ".join(k.__name__ for k in kinds)
            raise self.fail(dotted, f"expected {names}, got {node!r}"[:200])
        return node

    def number(self, dotted: str, lo: float = -math.inf, hi: float = math.inf, *,
               integer: bool = False, value: Any = None) -> float:
        v = self.get(dotted) if value is None else value
        ok = isinstance(v, int) if integer else is_number(v)
        if not ok or isinstance(v, bool) or not math.isfinite(v) or not lo <= v <= hi:
            kind = "an integer" if integer else "a finite number"
            raise self.fail(dotted, f"expected {kind} in [{lo:g}, {hi:g}], got {v!r}")
        return int(v) if integer else float(v)

    def points(self, dotted: str, min_len: int, cells: bool = False,
               single: bool = False) -> np.ndarray:
        """``(K, 2)`` pixel ``(col, row)`` inside the frame as ``(row, col)`` (int cells when
        ``cells``; ``single``: one ``[col, row]``)."""
        raw = self.get(dotted, list)
        if single:
            raw = [raw]
        try:
            a = np.array(raw, dtype=np.float64)
        except (TypeError, ValueError):
            raise self.fail(dotted, "expected a list of [col, row] pairs") from None
        if a.ndim != 2 or a.shape[1] != 2 or len(a) < min_len:
            raise self.fail(dotted, f"expected ({min_len}+, 2) [col, row] pairs, got shape "
                            f"{a.shape}")
        if not np.isfinite(a).all():
            raise self.fail(dotted, "holds a non-finite coordinate")
        if not self.frame.contains_px(a).all():
            raise self.fail(dotted, f"a point lies outside the {self.frame.cols} x "
                            f"{self.frame.rows} grid")
        rc = a[:, ::-1]
        if cells:
            if not np.all(rc == np.rint(rc)):
                raise self.fail(dotted, "expected whole-pixel cells")
            return rc.astype(np.int64)
        return rc

    def file(self, dotted: str) -> Path:
        name = self.get(dotted, str)
        if name in ("", ".", "..") or Path(name).name != name or "/" in name or "\\" in name:
            raise self.fail(dotted, f"{name!r} is not a plain file name beside plan.json")
        f = self.folder / name
        if f.resolve().parent != self.folder.resolve():
            raise self.fail(dotted, f"{name!r} leaves the plan's folder")
        if not f.is_file():
            raise self.fail(dotted, f"{f} is missing")
        return f

    def raster(self, name: str) -> np.ndarray:
        field = f"rasters.{name}.file"
        f = self.file(field)
        m = (cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
             if f.suffix.lower() == ".png" and _whole_png(f) else None)
        if m is None or m.dtype != np.uint8 or m.ndim != 2:
            raise self.fail(field, f"{f.name} is not an 8-bit single-channel PNG")
        if m.shape != self.frame.shape:
            raise self.fail(field, f"{f.name} is {m.shape[1]} x {m.shape[0]}, the frame "
                            f"{self.frame.cols} x {self.frame.rows}")
        if not np.isin(m, (0, 255)).all():
            raise self.fail(field, f"{f.name} holds values other than 0 and 255")
        return m == 255


    def arrays(self) -> dict[str, np.ndarray]:
        f = self.file("arrays.file")
        try:
            with np.load(f, allow_pickle=False) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
            raise self.fail("arrays.file", f"{f.name} is not a readable .npz "
                            f"({type(exc).__name__})") from None

    def array(self, arrays: dict[str, np.ndarray], key: str, shape: tuple,
              kind: str) -> np.ndarray:
        """``arrays[key]`` of ``shape`` (-1 = any) and dtype kind (``"f"``, ``"b"``, ...)."""
        field = f"arrays.file[{key}]"
        if key not in arrays:
            raise self.fail(field, "missing")
        a = arrays[key]
        if (a.ndim != len(shape) or any(s not in (-1, n) for s, n in zip(shape, a.shape,
                                                                         strict=True))
                or a.dtype.kind not in kind):
            raise self.fail(field, f"expected shape {shape} of kind {kind}, got "
                            f"{a.shape} {a.dtype}")
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            raise self.fail(field, "holds non-finite values")
        return a
