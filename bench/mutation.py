"""Mutation testing of the modules that decide a user's answer: the objectives, the optimisers,
the C-spaces, the stop rules and the report's pass rule.

A small AST mutation runner (mutmut 3 copies the tree into ``mutants/`` and rewrites every
function into trampolines, which numba-compiled neighbours and the import-linter contracts of
this layout do not survive). Each mutant is one change of one node: an arithmetic operator
swapped (``+``/``-``, ``*``/``/``, ...), a comparison swapped (``<``/``<=``, ``==``/``!=``,
``is``/``is not``, ``in``/``not in``), ``and``/``or`` swapped, a ``not`` dropped, a number
moved (0 -> 1, n -> n + 1), ``True``/``False`` flipped, ``min``/``max`` swapped. Docstrings,
messages and type hints are left alone. The mutant is written into a copy of the checkout
(made once, numba caches and all; the file is restored after each mutant) and the module's
test files run there, in a child forked from this process once it has imported the heavy
third-party modules (the child imports the project afresh), with a per-mutant timeout; a
failing (or timed-out) run kills the mutant.

    python bench/mutation.py                 # every module
    python bench/mutation.py --only sa.py    # modules whose path contains this
    python bench/mutation.py --list          # the mutants, without running them

An equivalent mutant (one no behaviour can tell from the original) is marked on its line with
``# no mutate: <proof>`` (every mutant of the line) or ``# no mutate(<change>): <proof>`` (one
change, spelt as the runner prints it, e.g. ``8 -> 9``); the proof is required. Marked mutants
are not run and not counted; the runner prints how many there are, so the score never rises
silently.

Prints each survivor (file:line, the change), the marked mutants and, as its last line,
``mutation score: K of N killed (P %)``.
"""

from __future__ import annotations

import argparse
import ast
import copy
import os
import re
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# module -> (functions to mutate, None: all; the tests that judge it: files or node ids, the
# ones that exercise it and are quick, so one mutant costs seconds, not the suite)
OPT = "tests/test_optimize.py"
MUT = "tests/test_mutants.py"
MOP = "tests/test_mutants_optimize.py"
TARGETS: dict[str, tuple[tuple[str, ...] | None, tuple[str, ...]]] = {
    "sim/report/verdict.py": (("mission_passed", "verdict_reason"),
                              ("tests/test_sim_report.py", "tests/test_verdicts.py")),
    "sim/stop_rules.py": (None, ("tests/test_stop_rules.py", "tests/test_verdicts.py",
                                 "tests/test_mutants_stop_rules.py")),
    "planner/objective.py": (None, (
        f"{OPT}::test_objectives", f"{MUT}::test_an_objective_without_a_margin_targets_the_"
        "requirement_itself", f"{MUT}::test_field_optimum_equals_brute_force_over_its_own_space",
        f"{MUT}::test_a_short_plans_energy_is_its_shortfall_plus_ten_kilometres",
        f"{OPT}::test_field_le_exhaustive_le_sa")),
    "planner/optimize/sa.py": (None, (
        OPT, f"{MUT}::test_the_annealer_accepts_fewer_uphill_moves_as_it_cools",
        f"{MUT}::test_the_annealers_steps_are_drawn_in_metres",
        f"{MUT}::test_the_annealers_proposals_shrink_with_the_temperature_and_never_stay_put",
        f"{MUT}::test_the_annealers_default_seed_is_zero",
        f"{MUT}::test_the_annealer_on_no_starts_evaluates_nothing",
        f"{MOP}::test_equal_plans_the_annealer_keeps_the_first_it_visited",
        f"{MOP}::test_the_annealers_proposals_are_centred_on_the_current_start",
        f"{MOP}::test_the_annealer_spends_at_most_51_evaluations_looking_for_a_reachable_start",
        f"{MOP}::test_the_annealer_on_a_single_start_returns_it")),
    "planner/optimize/field.py": (None, (
        f"{MUT}::test_field_optimum_equals_brute_force_over_its_own_space",
        f"{MUT}::test_field_optimum_on_cost_layers_equals_brute_force",
        f"{MUT}::test_field_optimum_at_half_a_metre_a_pixel_equals_brute_force",
        f"{MOP}::test_the_bounds_walk_measures_the_path_the_field_extracts",
        f"{MOP}::test_the_field_scores_exactly_the_starts_its_bound_cannot_rule_out",
        f"{MOP}::test_the_field_names_the_rim_goal_its_path_reaches",
        f"{MOP}::test_equal_plans_the_field_keeps_the_first_by_bound_then_by_the_callers_order",
        f"{OPT}::test_field_le_exhaustive_le_sa")),
    "planner/optimize/exhaustive.py": (None, (
        f"{OPT}::test_field_le_exhaustive_le_sa",
        f"{MOP}::test_equal_plans_exhaustive_search_keeps_the_first_start",
        f"{MOP}::test_exhaustive_search_shows_progress_unless_told_not")),
    "planner/cspace.py": (None, (
        "tests/test_cspace.py", "tests/test_cspace_bounds.py",
        f"{MUT}::test_the_plans_rover_cspace_is_the_footprint_plus_margin",
        f"{MUT}::test_rover_map_file_is_the_plans_rover_cspace")),
}

BINOP_SWAP = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult,
              ast.FloorDiv: ast.Div, ast.Mod: ast.FloorDiv, ast.Pow: ast.Mult}
CMP_SWAP = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt,
            ast.Eq: ast.NotEq, ast.NotEq: ast.Eq, ast.Is: ast.IsNot, ast.IsNot: ast.Is,
            ast.In: ast.NotIn, ast.NotIn: ast.In}
BOOL_SWAP = {ast.And: ast.Or, ast.Or: ast.And}
NAME_SWAP = {"min": "max", "max": "min"}
SYMBOL = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.FloorDiv: "//",
          ast.Mod: "%", ast.Pow: "**", ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=",
          ast.Eq: "==", ast.NotEq: "!=", ast.Is: "is", ast.IsNot: "is not", ast.In: "in",
          ast.NotIn: "not in", ast.And: "and", ast.Or: "or"}


@dataclass(frozen=True)
class Mutant:
    path: str  # relative to the checkout
    index: int  # the n-th mutable point of the file, in walk order
    line: int
    change: str


def _skipped(tree: ast.AST) -> set[int]:
    """Nodes never mutated: docstrings, f-strings (messages), annotations, raise statements'
    messages and ``__future__`` imports."""
    skip: set[int] = set()

    def mark(n: ast.AST | None) -> None:
        if n is not None:
            skip.update(id(x) for x in ast.walk(n))

    for n in ast.walk(tree):
        if isinstance(n, ast.Module | ast.FunctionDef | ast.ClassDef) and n.body and \
                isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant):
            mark(n.body[0])
        if isinstance(n, ast.JoinedStr):
            mark(n)
        if isinstance(n, ast.arg):
            mark(n.annotation)
        if isinstance(n, ast.FunctionDef):
            mark(n.returns)
        if isinstance(n, ast.AnnAssign):
            mark(n.annotation)
        if isinstance(n, ast.Raise):
            mark(n.exc)
        if isinstance(n, ast.ImportFrom | ast.Import):
            mark(n)
        if isinstance(n, ast.If) and isinstance(n.test, ast.Name) and \
                n.test.id == "TYPE_CHECKING":
            mark(n)
    return skip


def _in_scope(tree: ast.Module, functions: tuple[str, ...] | None) -> set[int]:
    """Ids of the nodes inside the named top-level functions (every node when None)."""
    if functions is None:
        return {id(n) for n in ast.walk(tree)}
    keep: set[int] = set()
    for n in tree.body:
        if isinstance(n, ast.FunctionDef) and n.name in functions:
            keep.update(id(x) for x in ast.walk(n))
    return keep


def _points(tree: ast.Module, functions: tuple[str, ...] | None) -> Iterator[tuple[ast.AST, str]]:
    """Each mutable node with a description of its change (walk order is deterministic)."""
    skip, scope = _skipped(tree), _in_scope(tree, functions)
    for n in ast.walk(tree):
        if id(n) in skip or id(n) not in scope:
            continue
        if isinstance(n, ast.BinOp | ast.AugAssign) and type(n.op) in BINOP_SWAP:
            yield n, f"{SYMBOL[type(n.op)]} -> {SYMBOL[BINOP_SWAP[type(n.op)]]}"
        elif isinstance(n, ast.Compare):
            for k, op in enumerate(n.ops):
                if type(op) in CMP_SWAP:
                    yield (n, k), f"{SYMBOL[type(op)]} -> {SYMBOL[CMP_SWAP[type(op)]]}"
        elif isinstance(n, ast.BoolOp):
            yield n, f"{SYMBOL[type(n.op)]} -> {SYMBOL[BOOL_SWAP[type(n.op)]]}"
        elif isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.Not):
            yield n, "not x -> x"
        elif isinstance(n, ast.Constant) and type(n.value) in (int, float):
            yield n, f"{n.value!r} -> {_bumped(n.value)!r}"
        elif isinstance(n, ast.Constant) and type(n.value) is bool:
            yield n, f"{n.value} -> {not n.value}"
        elif isinstance(n, ast.Name) and n.id in NAME_SWAP and isinstance(n.ctx, ast.Load):
            yield n, f"{n.id} -> {NAME_SWAP[n.id]}"


def _bumped(v: int | float) -> int | float:
    if v == 0:
        return type(v)(1)
    return v + 1 if isinstance(v, int) else v * 2.0


def _apply(node, tree: ast.Module) -> ast.Module:
    """A copy of ``tree`` with the one change at ``node`` (found again by walk position)."""
    if isinstance(node, tuple):
        target, k = node
    else:
        target, k = node, None
    order = [id(n) for n in ast.walk(tree)]
    pos = order.index(id(target))
    new = copy.deepcopy(tree)
    n = list(ast.walk(new))[pos]
    if k is not None:
        n.ops[k] = CMP_SWAP[type(n.ops[k])]()
    elif isinstance(n, ast.BinOp | ast.AugAssign):
        n.op = BINOP_SWAP[type(n.op)]()
    elif isinstance(n, ast.BoolOp):
        n.op = BOOL_SWAP[type(n.op)]()
    elif isinstance(n, ast.UnaryOp):
        _replace(new, n, n.operand)
    elif isinstance(n, ast.Constant):
        n.value = (not n.value) if type(n.value) is bool else _bumped(n.value)
    elif isinstance(n, ast.Name):
        n.id = NAME_SWAP[n.id]
    return ast.fix_missing_locations(new)


def _replace(tree: ast.AST, old: ast.AST, new: ast.AST) -> None:
    for parent in ast.walk(tree):
        for name, value in ast.iter_fields(parent):
            if value is old:
                setattr(parent, name, new)
                return
            if isinstance(value, list):
                for i, v in enumerate(value):
                    if v is old:
                        value[i] = new
                        return


PRAGMA = re.compile(r"#\s*no mutate(?:\((?P<change>[^)]*)\))?(?P<why>:.*)?$")


def _pragmas(path: str, src: str) -> dict[int, tuple[str | None, str]]:
    """Line -> (the change it marks, None: every change; the proof) of each ``# no mutate``."""
    out: dict[int, tuple[str | None, str]] = {}
    for k, text in enumerate(src.splitlines(), start=1):
        m = PRAGMA.search(text)
        if m is None:
            continue
        why = (m["why"] or ":")[1:].strip()
        if not why:
            raise SystemExit(f"{path}:{k}: '# no mutate' needs its proof after a colon")
        out[k] = (m["change"].strip() if m["change"] else None, why)
    return out


def mutants_of(path: str) -> tuple[list[tuple[Mutant, str]], list[tuple[Mutant, str]]]:
    """Every mutant of one module: those to run, with the mutated source, and those marked
    equivalent by a ``# no mutate`` comment, with its proof."""
    functions, _ = TARGETS[path]
    src = (REPO / path).read_text()
    tree = ast.parse(src)
    marks = _pragmas(path, src)
    run, marked = [], []
    used: set[int] = set()
    for i, (node, change) in enumerate(_points(tree, functions)):
        line = (node[0] if isinstance(node, tuple) else node).lineno
        m = Mutant(path, i, line, change)
        mark = marks.get(line)
        if mark is not None and mark[0] in (None, change):
            marked.append((m, mark[1]))
            used.add(line)
        else:
            run.append((m, ast.unparse(_apply(node, tree))))
    stale = sorted(set(marks) - used)
    if stale:  # a mark that names no mutant would hide the next one written on its line
        raise SystemExit(f"{path}: '# no mutate' on line(s) {stale} matches no mutant")
    return run, marked


def _copy_checkout(dst: Path) -> None:
    # Numba's caches come along (copy2 keeps the source stamps they are keyed on); bytecode
    # does not, and none is written in the copy (a restored file must never meet a stale .pyc).
    shutil.copytree(REPO, dst, symlinks=True, ignore=shutil.ignore_patterns(
        ".venv", ".git", "logs", "mutants", "*.pyc", "*.egg-info", ".pytest_cache", "*.rrd"))


# Third-party modules the tests need, imported once by the runner before it forks a child per
# run: a child re-imports only the project (from the copy, mutant included) and the tests.
PRELOAD = ("numpy", "scipy.ndimage", "scipy.spatial", "scipy.stats", "cv2", "numba", "mujoco",
           "pytest")
PROJECT = ("planner", "sim", "tests", "conftest")


def _preload(root: Path) -> None:
    import importlib

    os.environ.update(PYTHONHASHSEED="0", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    os.chdir(root)
    sys.path.insert(0, str(root))
    sys.dont_write_bytecode = True  # a restored file must never meet a stale .pyc
    for name in PRELOAD:
        importlib.import_module(name)


def _child(tests: tuple[str, ...]) -> None:
    """In the forked child: forget the project's modules, run the tests, exit with pytest's
    code."""
    code = 99
    try:
        os.setpgid(0, 0)
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
        for name in list(sys.modules):
            if name.split(".")[0] in PROJECT or name.startswith("test_"):
                del sys.modules[name]
        import pytest

        # -n 0: this child is already one of the runner's parallel jobs (no xdist workers).
        code = int(pytest.main(["-q", "-x", "-n", "0", "-p", "no:cacheprovider",
                                "-p", "no:randomly", *tests]))
    finally:
        os._exit(code)


def _run_tests(tests: tuple[str, ...], timeout_s: float) -> tuple[bool, float]:
    """True when the tests pass in the copy (a forked child); and the wall time."""
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        _child(tests)
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status) == 0, time.perf_counter() - t0
        if time.perf_counter() - t0 > timeout_s:
            for kill in (lambda: os.killpg(pid, signal.SIGKILL),
                         lambda: os.kill(pid, signal.SIGKILL)):
                try:
                    kill()
                except ProcessLookupError:
                    pass
            os.waitpid(pid, 0)
            return False, time.perf_counter() - t0
        time.sleep(0.02)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", help="mutate only the modules whose path contains this")
    ap.add_argument("--list", action="store_true", help="list the mutants and stop")
    ap.add_argument("--timeout-factor", type=float, default=3.0,
                    help="per-mutant timeout: this times the clean run (at least 60 s)")
    args = ap.parse_args(argv)
    paths = [p for p in TARGETS if args.only is None or args.only in p]
    if not paths:
        print(f"--only {args.only!r}: no module among {', '.join(TARGETS)}", file=sys.stderr)
        return 2
    work, marked = {}, []
    for p in paths:
        work[p], skip = mutants_of(p)
        marked += skip
    if args.list:
        for p in paths:
            for m, _ in work[p]:
                print(f"{m.path}:{m.line}: {m.change}")
        for m, why in marked:
            print(f"{m.path}:{m.line}: {m.change}  [no mutate: {why}]")
        print(f"{sum(len(v) for v in work.values())} mutants, {len(marked)} marked equivalent")
        return 0
    killed = total = 0
    survivors: list[Mutant] = []
    with tempfile.TemporaryDirectory(prefix="mutation-") as tmp:
        root = Path(tmp) / "checkout"
        _copy_checkout(root)
        _preload(root)
        for p in paths:
            tests = TARGETS[p][1]
            target = root / p
            original = target.read_text()
            ok, clean_s = _run_tests(tests, 1800.0)
            if not ok:
                print(f"{p}: its tests fail unmutated ({' '.join(tests)}): fix that first",
                      file=sys.stderr)
                return 1
            limit = max(args.timeout_factor * clean_s, 60.0)
            print(f"{p}: {len(work[p])} mutants, tests {clean_s:.0f} s clean", flush=True)
            try:
                for m, src in work[p]:
                    target.write_text(src)
                    passed, took = _run_tests(tests, limit)
                    dead = not passed
                    total += 1
                    killed += dead
                    if not dead:
                        survivors.append(m)
                        print(f"  SURVIVED {m.path}:{m.line}: {m.change} ({took:.0f} s)",
                              flush=True)
            finally:
                target.write_text(original)
    print(f"survivors: {len(survivors)}")
    for m in survivors:
        print(f"  {m.path}:{m.line}: {m.change}")
    lines = {(m.path, m.line) for m, _ in marked}
    print(f"marked equivalent (# no mutate; not run, not counted): {len(marked)} mutants on "
          f"{len(lines)} lines")
    for m, why in marked:
        print(f"  {m.path}:{m.line}: {m.change}: {why}")
    pct = 100.0 * killed / total if total else 0.0
    print(f"mutation score: {killed} of {total} killed ({pct:.1f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
