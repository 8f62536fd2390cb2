"""The wheel carries every package of the checkout: pyproject.toml lists its packages by name,
so a new package (a folder with ``__init__.py`` under planner/ or sim/) must be added there or
the installed ``rover-mission`` fails to import it (sim.report and sim.replay were missed once;
the tests, which import the checkout, did not notice)."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_of_the_checkout_is_in_the_wheel():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts)
             for top in ("planner", "sim") for p in (ROOT / top).rglob("__init__.py")
             if "__pycache__" not in p.parts}
    assert found, "no packages found under planner/ and sim/"
    assert found - listed == set(), f"packages missing from pyproject.toml: {found - listed}"
    assert {p for p in listed - found if p != "sim.models"} == set(), "listed but absent"
