"""The package's layers: every import inside sqpglide points to its own layer or one below
(docs/architecture.md draws them), and only the public surface sits at the top level."""
import ast
from pathlib import Path

import sqpglide

PACKAGE = Path(sqpglide.__file__).parent
#: bottom to top
LAYERS = [("errors", "settings", "plots"), ("qp",), ("sqp",), ("ocp",), ("cvp", "collocation"),
          ("problems",), ("sugv",),
          ("guidance",), ("runs",), ("cli", "__init__")]
RANK = {name: i for i, names in enumerate(LAYERS) for name in names}


def _layer(parts):
    return parts[0] if parts else "__init__"


def _imports(path: Path):
    """(imported module as parts under sqpglide, line) for each import of the package in path."""
    rel = path.relative_to(PACKAGE).with_suffix("").parts
    pkg = rel[:-1] if rel[-1] != "__init__" else rel[:-1]
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(pkg[:len(pkg) - (node.level - 1)])
                target = base + (node.module.split(".") if node.module else [])
            elif node.module and node.module.split(".")[0] == "sqpglide":
                target = node.module.split(".")[1:]
            else:
                continue
            yield target, node.lineno


def test_every_import_points_down():
    upward = []
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).with_suffix("").parts
        own = _layer(rel if rel[-1] != "__init__" or len(rel) > 1 else ())
        for target, line in _imports(path):
            if RANK[_layer(target)] > RANK[own]:
                upward.append(f"{path.relative_to(PACKAGE)}:{line} imports {'.'.join(target)}")
    assert not upward, "imports pointing up a layer:\n" + "\n".join(upward)


def test_only_the_public_surface_at_the_top():
    modules = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert modules == ["__init__.py", "cli.py", "errors.py", "settings.py"]
    assert {p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__"} == {
        "collocation", "cvp", "data", "guidance", "ocp", "plots", "problems", "qp", "runs", "sqp", "sugv"}


def test_the_public_surface():
    import sqpglide as sg
    for name in ("minimize", "OCP", "PathConstraint", "BoundaryConstraint", "solve_cvp", "solve_collocation",
                 "simulate", "Status", "InputError", "plot_sqp_history"):
        assert name in sg.__all__ and getattr(sg, name) is not None


def test_no_function_outside_numba_kernels_exceeds_60_code_lines():
    """The census of studies/function_census.py: every function of the package at most 60 code
    lines (docstrings, comments and blank lines not counted), numba kernels exempt."""
    import importlib.util
    path = Path(__file__).resolve().parents[1] / "studies" / "function_census.py"
    spec = importlib.util.spec_from_file_location("function_census", path)
    census = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(census)
    rows = census.census([PACKAGE])
    assert len(rows) > 500
    over = [where for n, where, kernel in rows if n > 60 and not kernel]
    assert not over, over
