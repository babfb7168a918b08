"""The options of :func:`sqpglide.minimize`, each declared once with its default, its meaning and
its check (as dymos declares its options): :data:`OPTIONS`.  :func:`resolve` fills in the
defaults, rejects unknown names and checks every given value; ``DEFAULTS`` and the options
table of ``minimize``'s docstring are derived from it."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .hessian import HESSIANS

FD_RULES = ("forward", "central")
CONVEXIFY = ("eigen", "augmented")
HESSIAN_SEEDS = ("fd",)
QP_ROWS = ("all", "working_set")


@dataclass(frozen=True)
class Option:
    """One option: its default, a one-line meaning, and a check that raises ValueError."""
    default: object
    doc: str
    check: Callable | None = None


def _choice(name: str, choices, allow_none: bool = False):
    def check(value):
        if (value is None and allow_none) or value in choices:
            return
        raise ValueError(f"options: {name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return check


def _count(name: str, minimum: int, allow_none: bool = False):
    def check(value):
        if value is None and allow_none:
            return
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
            raise ValueError(f"options: {name} must be an integer of at least {minimum}, got {value!r}")
    return check


def _positive(name: str, allow_none: bool = False):
    def check(value):
        if value is None and allow_none:
            return
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
                or not np.isfinite(value) or value <= 0:
            raise ValueError(f"options: {name} must be a positive number, got {value!r}")
    return check


def _flag(name: str):
    def check(value):
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"options: {name} must be True or False, got {value!r}")
    return check


def _callable(name: str):
    def check(value):
        if value is not None and not callable(value):
            raise ValueError(f"options: {name} must be callable, got {type(value).__name__}")
    return check


def _reseed(value):
    if value is not None and (isinstance(value, bool) or not isinstance(value, (int, np.integer))
                              or value < 1):
        raise ValueError(f"options: hessian_reseed must be a window of at least 1 iteration, got {value!r}")


def _check_convexify(value):
    if value not in CONVEXIFY:
        raise ValueError(f"options: convexify must be 'augmented' or 'eigen', got {value!r}")


def _check_hessian(value):
    if value not in HESSIANS:
        raise ValueError(f"options: unknown hessian {value!r} (choose from {', '.join(HESSIANS)})")


def _check_fd(value):
    if value not in FD_RULES:
        raise ValueError(f"options['fd']: must be 'forward' or 'central', got {value!r}")


OPTIONS: dict[str, Option] = {
    "maxiter": Option(200, "SQP iterations", _count("maxiter", 0)),
    "maxfev": Option(None, "objective evaluations (default: 200 (n + 1) + 1000)",
                     _count("maxfev", 1, allow_none=True)),
    "tol": Option(1e-6, "scaled stationarity", _positive("tol")),
    "feas_tol": Option(1e-6, "absolute constraint violation", _positive("feas_tol")),
    "comp_tol": Option(1e-6, "complementarity", _positive("comp_tol")),
    "disp": Option(False, "print the iteration table"),
    "fd": Option("forward", "finite differences: 'forward' or 'central'", _check_fd),
    "batch": Option(None, "batched evaluator X (k, n) -> (f, c_eq, c_ineq) for finite differences"),
    "armijo": Option(1e-4, "sufficient-decrease constant of the line search", _positive("armijo")),
    "soc": Option(True, "second-order corrections of a rejected full step", _flag("soc")),
    "damping": Option(0.2, "Powell damping threshold of the BFGS updates"),
    "qp_settings": Option(None, "extra backend settings for the QP solves"),
    "qp_fallback": Option(True, "on a failed QP check, retry and try other backends", _flag("qp_fallback")),
    "qp_tol": Option(1e-7, "scaled residual a QP answer must meet", _positive("qp_tol")),
    "qp_rows": Option("all", "inequality rows of each QP: 'all', or 'working_set' (those near their bound, "
                      "and those the answer violates; the answer checked on all rows)",
                      _choice("qp_rows", QP_ROWS)),
    "elastic_penalty": Option(None, "initial weight of the elastic slacks (default: 100 times the larger "
                              "of 1 and the largest gradient component at x0)",
                              _positive("elastic_penalty", allow_none=True)),
    "hessian": Option("bfgs", "the approximation of the Hessian of the Lagrangian: "
                      "'bfgs' (dense), 'block-bfgs'/'block-sr1' (need 'blocks'), "
                      "'partitioned-bfgs'/'partitioned-sr1' (need 'elements'), 'fd' (finite differences)",
                      _check_hessian),
    "blocks": Option(None, "disjoint variable index blocks of a block-diagonal Hessian"),
    "elements": Option(None, "x -> list of hessian.Element (partially separable NLPs)",
                       _callable("elements")),
    "hessian_init": Option(None, "(n, n) matrix, or an earlier result's quasi_newton, to start from"),
    "hessian_seed": Option(None, "'fd': a partitioned approximation takes finite-difference element "
                           "Hessians at its first accepted point instead of the first update",
                           _choice("hessian_seed", HESSIAN_SEEDS, allow_none=True)),
    "hessian_reseed": Option(None, "with hessian_seed 'fd': a window W of accepted iterations; the seed is "
                             "taken again where the SQP crawls (StallMonitor)", _reseed),
    "hessian_switch": Option(None, "with hessian_reseed: at the stall of this number (the ones before it "
                             "re-seed), the approximation gives way to a dense BFGS started from its "
                             "matrix, for the rest of the run",
                             _count("hessian_switch", 1, allow_none=True)),
    "sparse": Option(False, "Jacobians and QP matrices as scipy.sparse CSC (dense-only QP backends get "
                     "them dense); on by itself when a jac is sparse"),
    "convexify": Option("eigen", "an indefinite (SR1, fd) Hessian in the QP: 'eigen' (its eigenvalues "
                        "clipped) or 'augmented' (B + rho A'A along the constraints active in the last QP)",
                        _check_convexify),
}
DEFAULTS = {name: option.default for name, option in OPTIONS.items()}


def resolve(options: dict | None) -> dict:
    """Every option: the given ones checked, the others at their defaults; an unknown name, or a
    value its check refuses, raises a ValueError naming it."""
    given = dict(options or {})
    unknown = set(given) - set(OPTIONS)
    if unknown:
        raise ValueError(f"options: unknown option(s) {sorted(unknown)} (known: {', '.join(OPTIONS)})")
    for name, value in given.items():
        check = OPTIONS[name].check
        if check is not None:
            check(value)
    if given.get("hessian_reseed") is not None and given.get("hessian_seed") != "fd":
        raise ValueError("options: hessian_reseed needs hessian_seed 'fd'")
    if given.get("hessian_switch") is not None and given.get("hessian_reseed") is None:
        raise ValueError("options: hessian_switch needs hessian_reseed")
    return {**DEFAULTS, **given}


def table() -> str:
    """The options as a reST table (for ``minimize``'s docstring and the API reference)."""
    rows = [(f"``{name}``", f"``{option.default!r}``", option.doc) for name, option in OPTIONS.items()]
    widths = [max(len(r[i]) for r in rows + [("option", "default", "meaning")]) for i in range(3)]
    rule = "  ".join("=" * w for w in widths)
    line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip()
    return "\n".join([rule, line(("option", "default", "meaning")), rule, *map(line, rows), rule])
