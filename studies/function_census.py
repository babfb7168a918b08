"""The function-size census of the package: code lines per function, its closures included
(docstrings, comments and blank lines not counted), the longest ones, and those above the limit.

    python studies/function_census.py [--limit 60] [--top 15] [PATH ...]

Exits with status 1 when a function other than a numba kernel (decorated with ``njit`` or
``jit``) is longer than the limit.
"""
from __future__ import annotations

import argparse
import ast
import io
import statistics
import sys
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def code_lines(source: str) -> set[int]:
    """The line numbers that hold code: any token but comments, newlines and docstrings."""
    lines: set[int] = set()
    skip = {tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT,
            tokenize.ENCODING, tokenize.ENDMARKER}
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type not in skip:
            lines.update(range(tok.start[0], tok.end[0] + 1))
    return lines


def docstring_lines(tree: ast.AST) -> set[int]:
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                out.update(range(body[0].lineno, body[0].end_lineno + 1))
    return out


def is_kernel(node) -> bool:
    """A numba kernel: decorated with njit/jit (bare, called or as numba.njit)."""
    for dec in node.decorator_list:
        target = dec.func if isinstance(dec, ast.Call) else dec
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
        if name in ("njit", "jit"):
            return True
    return False


def census(paths) -> list[tuple[int, str, bool]]:
    """(code lines, 'file:line name', is a numba kernel) for every function under paths."""
    rows = []
    for path in paths:
        for file in sorted(Path(path).rglob("*.py")) if Path(path).is_dir() else [Path(path)]:
            source = file.read_text()
            tree = ast.parse(source)
            code = code_lines(source) - docstring_lines(tree)
            for node in ast.walk(tree):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    # a function's closures count as its own lines (a closure is part of its step)
                    n = len(set(range(node.lineno, node.end_lineno + 1)) & code)
                    rel = file.relative_to(ROOT) if file.is_relative_to(ROOT) else file
                    rows.append((n, f"{rel}:{node.lineno} {node.name}", is_kernel(node)))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="*", default=[str(ROOT / "sqpglide")])
    ap.add_argument("--limit", type=int, default=60, help="code lines a function may have")
    ap.add_argument("--top", type=int, default=15, help="how many of the longest to list")
    a = ap.parse_args(argv)
    if a.limit < 1 or a.top < 0:
        ap.error("--limit must be at least 1 and --top at least 0")
    rows = sorted(census(a.paths), reverse=True)
    sizes = [n for n, _, _ in rows]
    print(f"{len(rows)} functions; median {statistics.median(sizes):.0f} code lines, "
          f"longest {sizes[0] if sizes else 0}")
    for n, where, kernel in rows[:a.top]:
        print(f"  {n:4d}  {where}{'  (numba kernel)' if kernel else ''}")
    over = [(n, w) for n, w, kernel in rows if n > a.limit and not kernel]
    print(f"{len(over)} functions over {a.limit} code lines (numba kernels exempt)")
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
