"""Mutation testing one mutant at a time, for modules compiled with numba.

mutmut 3 leaves decorated functions alone (so every ``@njit`` kernel goes
unmutated) and its trampolines could not be compiled by numba anyway. This
runner rewrites the module's source file itself, in a copy of the working
tree: numba's on-disk cache is keyed on the file's modification time, so the
mutated module recompiles and every other module keeps its compiled code.

    python scripts/mutate.py list MODULE [--function NAME ...]
    python scripts/mutate.py run MODULE --results FILE.jsonl -- PYTEST ARGS
        [--function NAME ...] [--exclude-function NAME ...] [--sample N] [--seed S]
        [--id ID ...] [--resume]
    python scripts/mutate.py show MODULE ID
    python scripts/mutate.py report FILE.jsonl [...]

Operators (on the AST, applied as a minimal edit of the source text): binary
and augmented operators swapped (+ -, * /, ** *, & |, << >>), comparisons
flipped (< to <= and >=, == to != ...), ``and``/``or`` swapped, a unary minus or
``not`` dropped, numbers changed (n to n + 1, as mutmut does), True/False
swapped, ``max``/``min`` (and numpy's) swapped, ``abs(x)`` to ``x``, ``floor``
to ``ceil``, two adjacent arguments of a call swapped (in compiled functions
only for the module's scalar helpers: any other swap there is a typing error),
and a statement removed (a store into an array or attribute, a reassignment,
a call, ``continue``). Not mutated: docstrings and other strings, decorators,
annotations, f-strings, and the keywords ``cache``, ``inline``, ``strict``.

The working tree is never modified. The copy lives in ``--work`` (outside the
tree); each mutant is written there, its tests run with ``-x``, and the
original is written back, also at the start of every run, so an interrupted run
leaves only the copy behind. One mutant at a time: the machine is shared.
"""

import argparse
import ast
import dataclasses
import json
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WORK = Path(tempfile.gettempdir()) / "tissuesim-mutate"

BINOPS = {
    ast.Add: ast.Sub,
    ast.Sub: ast.Add,
    ast.Mult: ast.Div,
    ast.Div: ast.Mult,
    ast.Pow: ast.Mult,
    ast.FloorDiv: ast.Div,
    ast.Mod: ast.FloorDiv,
    ast.BitAnd: ast.BitOr,
    ast.BitOr: ast.BitAnd,
    ast.LShift: ast.RShift,
    ast.RShift: ast.LShift,
}
SYMBOL = {
    ast.Add: "+",
    ast.Sub: "-",
    ast.Mult: "*",
    ast.Div: "/",
    ast.Pow: "**",
    ast.FloorDiv: "//",
    ast.Mod: "%",
    ast.BitAnd: "&",
    ast.BitOr: "|",
    ast.LShift: "<<",
    ast.RShift: ">>",
    ast.Lt: "<",
    ast.LtE: "<=",
    ast.Gt: ">",
    ast.GtE: ">=",
    ast.Eq: "==",
    ast.NotEq: "!=",
    ast.Is: "is",
    ast.IsNot: "is not",
    ast.In: "in",
    ast.NotIn: "not in",
    ast.And: "and",
    ast.Or: "or",
}
COMPARES = {
    ast.Lt: (ast.LtE, ast.GtE),
    ast.LtE: (ast.Lt, ast.Gt),
    ast.Gt: (ast.GtE, ast.LtE),
    ast.GtE: (ast.Gt, ast.Lt),
    ast.Eq: (ast.NotEq,),
    ast.NotEq: (ast.Eq,),
    ast.Is: (ast.IsNot,),
    ast.IsNot: (ast.Is,),
    ast.In: (ast.NotIn,),
    ast.NotIn: (ast.In,),
}
CALLS = {
    "max": "min",
    "min": "max",
    "maximum": "minimum",
    "minimum": "maximum",
    "floor": "ceil",
    "ceil": "floor",
    "any": "all",
    "all": "any",
}
SKIP_KEYWORDS = {"cache", "inline", "strict"}
COMMUTATIVE = {"max", "min", "maximum", "minimum", "hypot"}


@dataclasses.dataclass(frozen=True)
class Mutant:
    ident: str  # "L<line>C<col>-<operator>", stable while the source is unchanged
    function: str  # enclosing function ("<module>" at the top level)
    line: int
    before: str
    after: str
    start: int  # character offsets of the replaced text
    end: int


class _Finder(ast.NodeVisitor):
    def __init__(self, source: str):
        self.source = source
        starts, pos = [], 0
        for line in source.splitlines(keepends=True):
            starts.append(pos)
            pos += len(line)
        self._starts = starts
        self._lines = source.splitlines(keepends=True)
        self.mutants: list[Mutant] = []
        self._function = ["<module>"]
        self._compiled = [False]
        self._bound: list[dict[str, int]] = [{}]
        self._helpers = self._scalar_helpers()

    # ------------------------------------------------------------ offsets
    def offset(self, line: int, col: int) -> int:
        text = self._lines[line - 1].encode()[:col].decode()
        return self._starts[line - 1] + len(text)

    def span(self, node) -> tuple[int, int]:
        return (
            self.offset(node.lineno, node.col_offset),
            self.offset(node.end_lineno, node.end_col_offset),
        )

    def text(self, node) -> str:
        a, b = self.span(node)
        return self.source[a:b]

    def add(self, node, kind: str, start: int, end: int, after: str) -> None:
        before = self.source[start:end]
        if before == after:
            return
        ident = f"L{node.lineno}C{node.col_offset}-{kind}"
        self.mutants.append(
            Mutant(ident, self._function[-1], node.lineno, before, after, start, end)
        )

    def operator_between(self, node, left, right, symbol: str, kind: str, new: str) -> None:
        """Replace the operator token between two operands (the gap holds only it)."""
        a, b = self.span(left)[1], self.span(right)[0]
        gap = self.source[a:b]
        i = gap.find(symbol)
        if i < 0 or re.sub(r"[\s()\\]", "", gap) != symbol.replace(" ", ""):
            return  # an unusual layout (a comment in the gap): leave it alone
        start, end = a + i, a + i + len(symbol)
        self.mutants.append(
            Mutant(
                f"L{node.lineno}C{node.col_offset}-{kind}",
                self._function[-1],
                node.lineno,
                symbol,
                new,
                start,
                end,
            )
        )

    # ---------------------------------------------------------- structure
    def _scalar_helpers(self) -> set[str]:
        """Module names bound to ``njit(...)(f)`` (the scalar helpers) and njit functions
        marked ``inline="always"``: calls to them take scalars, so swaps type-check."""
        tree = ast.parse(self.source)
        names = set()
        for node in tree.body:
            if isinstance(node, ast.Assign) and isinstance(node.value, ast.Call):
                inner = node.value.func
                if isinstance(inner, ast.Call) and getattr(inner.func, "id", "") == "njit":
                    names.update(t.id for t in node.targets if isinstance(t, ast.Name))
            if isinstance(node, ast.FunctionDef) and node.name.startswith("_fast_branch"):
                names.add(node.name)
        return names

    def visit_FunctionDef(self, node):
        compiled = any("njit" in ast.unparse(d) for d in node.decorator_list)
        self._function.append(node.name)
        self._compiled.append(compiled or self._compiled[-1])
        bound = {a.arg: 0 for a in node.args.args + node.args.kwonlyargs}
        for sub in ast.walk(node):
            if isinstance(sub, ast.Name) and isinstance(sub.ctx, ast.Store):
                bound.setdefault(sub.id, sub.lineno)
        self._bound.append(bound)
        for stmt in node.body:
            self.visit(stmt)
        self._function.pop()
        self._compiled.pop()
        self._bound.pop()

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_ClassDef(self, node):
        for stmt in node.body:
            self.visit(stmt)

    def visit_AnnAssign(self, node):
        if node.value is not None:
            self.visit(node.value)

    def visit_arguments(self, node):
        for d in node.defaults + [d for d in node.kw_defaults if d is not None]:
            self.visit(d)

    def visit_JoinedStr(self, node):  # messages: not mutated
        return

    def visit_keyword(self, node):
        if node.arg not in SKIP_KEYWORDS:
            self.visit(node.value)

    # --------------------------------------------------------- statements
    def _removable(self, node) -> bool:
        if isinstance(node, ast.AugAssign | ast.Continue):
            return True
        if isinstance(node, ast.Expr):
            return isinstance(node.value, ast.Call)
        if isinstance(node, ast.Assign):
            names = []
            for t in node.targets:
                for sub in ast.walk(t):
                    if isinstance(sub, ast.Name) and isinstance(sub.ctx, ast.Store):
                        names.append(sub.id)
            first = self._bound[-1]
            return all(n in first and first[n] < node.lineno for n in names)
        return False

    def generic_visit(self, node):
        if isinstance(node, ast.stmt) and self._removable(node) and len(self._function) > 1:
            a, b = self.span(node)
            self.add(node, "remove", a, b, "pass")
        super().generic_visit(node)

    def visit_Expr(self, node):
        if isinstance(node.value, ast.Constant):  # a docstring
            return
        self.generic_visit(node)

    def visit_AugAssign(self, node):
        new = BINOPS.get(type(node.op))
        if new is not None:
            sym, nsym = SYMBOL[type(node.op)] + "=", SYMBOL[new] + "="
            a, b = self.span(node.target)[1], self.span(node.value)[0]
            gap = self.source[a:b]
            i = gap.find(sym)
            if i >= 0:
                self.mutants.append(
                    Mutant(
                        f"L{node.lineno}C{node.col_offset}-augop",
                        self._function[-1],
                        node.lineno,
                        sym,
                        nsym,
                        a + i,
                        a + i + len(sym),
                    )
                )
        self.generic_visit(node)

    # -------------------------------------------------------- expressions
    def visit_BinOp(self, node):
        new = BINOPS.get(type(node.op))
        if new is not None:
            self.operator_between(
                node, node.left, node.right, SYMBOL[type(node.op)], "binop", SYMBOL[new]
            )
        self.generic_visit(node)

    def visit_Compare(self, node):
        operands = [node.left, *node.comparators]
        for k, op in enumerate(node.ops):
            for m, new in enumerate(COMPARES.get(type(op), ())):
                self.operator_between(
                    node, operands[k], operands[k + 1], SYMBOL[type(op)], f"cmp{k}.{m}", SYMBOL[new]
                )
        self.generic_visit(node)

    def visit_BoolOp(self, node):
        sym = SYMBOL[type(node.op)]
        new = "or" if sym == "and" else "and"
        for k in range(len(node.values) - 1):
            self.operator_between(node, node.values[k], node.values[k + 1], sym, f"bool{k}", new)
        self.generic_visit(node)

    def visit_UnaryOp(self, node):
        if isinstance(node.op, ast.USub | ast.Not):
            a, b = self.span(node)
            self.add(node, "unary", a, b, f"({self.text(node.operand)})")
        self.generic_visit(node)

    def visit_Constant(self, node):
        v = node.value
        if isinstance(v, bool):
            new = repr(not v)
        elif isinstance(v, int):
            new = repr(v + 1)
        elif isinstance(v, float):
            new = repr(v + 1.0)
        else:
            return
        a, b = self.span(node)
        self.add(node, "const", a, b, new)

    def visit_Call(self, node):
        f = node.func
        name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
        if name in CALLS:
            a, b = self.span(f)
            swapped = self.text(f)[: -len(name)] + CALLS[name]
            self.add(node, "call", a, b, swapped)
        if name == "abs" and len(node.args) == 1:
            a, b = self.span(node)
            self.add(node, "abs", a, b, f"({self.text(node.args[0])})")
        swaps = not self._compiled[-1] or name in self._helpers
        args = [x for x in node.args if not isinstance(x, ast.Starred)]
        if swaps and name not in COMMUTATIVE and len(args) == len(node.args):
            for k in range(min(len(args), 3) - 1):
                x, y = args[k], args[k + 1]
                if self.text(x) == self.text(y):
                    continue
                a, b = self.span(x)[0], self.span(y)[1]
                gap = self.source[self.span(x)[1] : self.span(y)[0]]
                self.add(node, f"swap{k}", a, b, self.text(y) + gap + self.text(x))
        self.visit(node.func)
        for x in node.args:
            self.visit(x)
        for kw in node.keywords:
            self.visit(kw)


def mutants(path: Path) -> list[Mutant]:
    source = path.read_text()
    finder = _Finder(source)
    finder.visit(ast.parse(source))
    out, seen = [], set()
    for m in sorted(finder.mutants, key=lambda m: (m.start, m.ident)):
        ident, k = m.ident, 1
        while ident in seen:  # two mutants of one node and operator: number them
            k += 1
            ident = f"{m.ident}.{k}"
        seen.add(ident)
        out.append(dataclasses.replace(m, ident=ident))
    return out


def apply(source: str, m: Mutant) -> str:
    return source[: m.start] + m.after + source[m.end :]


# ---------------------------------------------------------------- the copy
def _tree_files() -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    )
    return [f for f in out.stdout.splitlines() if (ROOT / f).is_file()]


def sync(work: Path) -> None:
    """Make ``work`` a copy of the working tree, rewriting only the files that differ
    (so that numba's caches of unchanged modules stay valid)."""
    for rel in _tree_files():
        src, dst = ROOT / rel, work / rel
        data = src.read_bytes()
        if dst.is_file() and dst.read_bytes() == data:
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)
        for pyc in (dst.parent / "__pycache__").glob(dst.stem + ".*.pyc"):
            pyc.unlink()


_last_stamp = [0.0]


def write(path: Path, data: bytes) -> None:
    """Write ``path`` with a fresh modification time, a whole second after the last one:
    Python's bytecode cache compares whole seconds, numba's index the exact stamp."""
    path.write_bytes(data)
    stamp = max(float(int(time.time()) + 1), _last_stamp[0] + 1.0)
    _last_stamp[0] = stamp
    os.utime(path, (stamp, stamp))
    for pyc in (path.parent / "__pycache__").glob(path.stem + ".*.pyc"):
        pyc.unlink()


def run_tests(work: Path, pytest_args: list[str], timeout: float) -> tuple[str, float, str]:
    env = dict(os.environ, PYTHONPATH=str(work), OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    cmd = [
        sys.executable,
        "-m",
        "pytest",
        "-x",
        "-q",
        "-p",
        "no:cacheprovider",
        "-o",
        "addopts=",
        "-rf",
        "--no-header",
        *pytest_args,
    ]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(
            cmd, cwd=work, env=env, capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0, ""
    seconds = time.perf_counter() - t0
    out = proc.stdout + proc.stderr
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", out, re.M)
    detail = failed[0] if failed else ""
    if proc.returncode == 0:
        return "survived", seconds, ""
    if proc.returncode < 0:
        return "crashed", seconds, f"signal {-proc.returncode}"
    if "TypingError" in out or "NumbaError" in out:
        detail += " (numba typing error)"
    if proc.returncode in (1, 2):
        return "killed", seconds, detail
    raise SystemExit(f"pytest exited {proc.returncode}:\n{out[-3000:]}")


def select(all_mutants: list[Mutant], args) -> list[Mutant]:
    chosen = all_mutants
    if args.function:
        chosen = [m for m in chosen if m.function in args.function]
    if args.exclude_function:
        chosen = [m for m in chosen if m.function not in args.exclude_function]
    if args.id:
        chosen = [m for m in chosen if m.ident in args.id]
    if args.sample and args.sample < len(chosen):
        picked = random.Random(args.seed).sample(range(len(chosen)), args.sample)
        chosen = [chosen[i] for i in sorted(picked)]
    return chosen


def cmd_run(args) -> int:
    module = Path(args.module)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    sync(work)
    target = work / module
    original = (ROOT / module).read_bytes()
    chosen = select(mutants(ROOT / module), args)
    results = Path(args.results)
    done = set()
    if args.resume and results.exists():
        done = {json.loads(line)["id"] for line in results.read_text().splitlines() if line}
    chosen = [m for m in chosen if m.ident not in done]
    print(f"{module}: {len(chosen)} mutants to run", flush=True)
    if args.timeout:  # the caller ran the unmutated tests already
        timeout = args.timeout
    else:
        status, base, _ = run_tests(work, args.pytest, timeout=3600)
        if status != "survived":
            raise SystemExit(f"the unmutated tests do not pass in {work} ({status})")
        timeout = max(3.0 * base, base + 120.0)
        print(f"baseline {base:.1f} s (compile included); timeout {timeout:.0f} s", flush=True)
    source = original.decode()
    try:
        with results.open("a") as log:
            for k, m in enumerate(chosen, 1):
                write(target, apply(source, m).encode())
                status, seconds, detail = run_tests(work, args.pytest, timeout)
                write(target, original)
                row = {
                    "module": str(module),
                    "id": m.ident,
                    "function": m.function,
                    "line": m.line,
                    "before": m.before,
                    "after": m.after,
                    "status": status,
                    "seconds": round(seconds, 1),
                    "detail": detail,
                }
                log.write(json.dumps(row) + "\n")
                log.flush()
                print(
                    f"[{k}/{len(chosen)}] {status:8s} {seconds:5.1f}s {m.function} {m.ident} "
                    f"{m.before!r} -> {m.after!r} {detail}",
                    flush=True,
                )
    finally:
        write(target, original)
    return 0


def cmd_list(args) -> int:
    chosen = select(mutants(Path(args.module)), args)
    counts: dict[str, int] = {}
    for m in chosen:
        counts[m.function] = counts.get(m.function, 0) + 1
        if not args.count:
            print(f"{m.ident:24s} {m.function:20s} {m.before!r} -> {m.after!r}")
    print(f"{len(chosen)} mutants: " + ", ".join(f"{f} {n}" for f, n in counts.items()))
    return 0


def cmd_show(args) -> int:
    path = Path(args.module)
    source = path.read_text()
    for m in mutants(path):
        if m.ident == args.ident:
            new = apply(source, m).splitlines()
            old = source.splitlines()
            lo = m.line - 1
            print(f"{path}:{m.line} ({m.function})")
            print("- " + old[lo])
            print("+ " + new[lo])
            return 0
    raise SystemExit(f"no mutant {args.ident} in {path}")


def cmd_report(args) -> int:
    rows = [
        json.loads(line) for f in args.results for line in Path(f).read_text().splitlines() if line
    ]
    latest = {(r["module"], r["id"]): r for r in rows}  # a re-run replaces a result
    by_module: dict[str, list] = {}
    for r in latest.values():
        by_module.setdefault(r["module"], []).append(r)
    for module, rs in by_module.items():
        killed = sum(r["status"] != "survived" for r in rs)
        print(
            f"{module}: {len(rs)} mutants, {killed} killed, {len(rs) - killed} survived "
            f"({100 * killed / len(rs):.1f} %)"
        )
        for r in rs:
            if r["status"] == "survived":
                print(f"    {r['id']:22s} {r['function']:22s} {r['before']!r} -> {r['after']!r}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name in ("list", "run"):
        p = sub.add_parser(name)
        p.add_argument("module")
        p.add_argument("--function", action="append", default=[])
        p.add_argument("--exclude-function", action="append", default=[])
        p.add_argument("--id", action="append", default=[])
        p.add_argument("--sample", type=int, default=0)
        p.add_argument("--seed", type=int, default=17)
        if name == "list":
            p.add_argument("--count", action="store_true")
        else:
            p.add_argument("--results", required=True)
            p.add_argument("--work", default=str(WORK))
            p.add_argument("--resume", action="store_true")
            p.add_argument(
                "--timeout",
                type=float,
                default=0.0,
                help="[s] per mutant; skips the unmutated run that sets it",
            )
            p.add_argument("pytest", nargs="+", help="pytest arguments (after --)")
    p = sub.add_parser("show")
    p.add_argument("module")
    p.add_argument("ident")
    p = sub.add_parser("report")
    p.add_argument("results", nargs="+")
    args = parser.parse_args(argv)
    commands = {"list": cmd_list, "run": cmd_run, "show": cmd_show, "report": cmd_report}
    return commands[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
