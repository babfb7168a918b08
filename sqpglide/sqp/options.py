"""The options of :func:`sqpglide.minimize`: :class:`SQPOptions`, each declared once with its
default, its meaning and its check (:func:`sqpglide.settings.option`).  :func:`resolve` turns an
instance, a dict or None into the options the SQP reads (the defaults filled in, an unknown name
refused); ``DEFAULTS`` and the options table of ``minimize``'s docstring are derived from it."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..settings import Settings, with_table, callable_or_none, count, flag, one_of, option, positive
from .hessian import DAMPING, HESSIANS
from .lbfgs import MEMORY

FD_RULES = ("forward", "central")
CONVEXIFY = ("eigen", "augmented", "inertia")
HESSIAN_SEEDS = ("fd",)
QP_ROWS = ("all", "working_set")


@with_table
@dataclass(frozen=True)
class SQPOptions(Settings):
    """The options of :func:`sqpglide.minimize` (a dict of them is accepted and checked)."""
    LABEL: ClassVar[str] = "options"
    NOUN: ClassVar[str] = "option"
    maxiter: int = option(200, "SQP iterations", check=count(0))
    maxfev: int | None = option(None, "objective evaluations (default: 200 (n + 1) + 1000)",
                                check=count(1, allow_none=True))
    tol: float = option(1e-6, "scaled stationarity", check=positive())
    feas_tol: float = option(1e-6, "absolute constraint violation", check=positive())
    comp_tol: float = option(1e-6, "complementarity", check=positive())
    disp: bool = option(False, "print the iteration table", check=flag())
    fd: str = option("forward", "finite differences: 'forward' or 'central'", check=one_of(FD_RULES))
    batch: object = option(None, "batched evaluator X (k, n) -> (f, c_eq, c_ineq) for finite differences",
                           check=callable_or_none)
    armijo: float = option(1e-4, "sufficient-decrease constant of the line search", check=positive())
    soc: bool = option(True, "second-order corrections of a rejected full step", check=flag())
    damping: float = option(DAMPING, "Powell damping threshold of the BFGS updates", check=positive())
    qp_settings: dict | None = option(None, "extra backend settings for the QP solves")
    qp_fallback: bool = option(True, "on a failed QP check, retry and try other backends", check=flag())
    qp_tol: float = option(1e-7, "scaled residual a QP answer must meet", check=positive())
    qp_rows: str = option("all", "inequality rows of each QP: 'all', or 'working_set' (those near their "
                          "bound, and those the answer violates; the answer checked on all rows)",
                          check=one_of(QP_ROWS))
    elastic_penalty: float | None = option(None, "initial weight of the elastic slacks (default: 100 times "
                                           "the larger of 1 and the largest gradient component at x0)",
                                           check=positive(allow_none=True))
    hessian: str = option("bfgs", "the approximation of the Hessian of the Lagrangian: 'bfgs' (dense), "
                          "'block-bfgs'/'block-sr1' (need 'blocks'), 'partitioned-bfgs'/'partitioned-sr1' "
                          "(need 'elements'), 'fd' (finite differences), 'lbfgs' (limited memory, its QP "
                          "lifted and sparse), 'exact' (needs minimize's hess)", check=one_of(HESSIANS))
    memory: int = option(MEMORY, "with hessian 'lbfgs': the (s, y) pairs kept", check=count(1))
    blocks: object = option(None, "disjoint variable index blocks of a block-diagonal Hessian")
    elements: object = option(None, "x -> list of hessian.Element (partially separable NLPs)",
                              check=callable_or_none)
    hessian_init: object = option(None, "(n, n) matrix, or an earlier result's quasi_newton, to start from")
    hessian_seed: str | None = option(None, "'fd': a partitioned approximation takes finite-difference "
                                      "element Hessians at its first accepted point instead of the first "
                                      "update", check=one_of(HESSIAN_SEEDS, allow_none=True))
    hessian_reseed: int | None = option(None, "with hessian_seed 'fd': a window W of accepted iterations; "
                                        "the seed is taken again where the SQP crawls (StallMonitor)",
                                        check=count(1, allow_none=True))
    hessian_switch: int | None = option(None, "with hessian_reseed: at the stall of this number (the ones "
                                        "before it re-seed), the approximation gives way to a dense BFGS "
                                        "started from its matrix, for the rest of the run",
                                        check=count(1, allow_none=True))
    sparse: bool = option(False, "Jacobians and QP matrices as scipy.sparse CSC (dense-only QP backends "
                          "get them dense); on by itself when a jac is sparse", check=flag())
    convexify: str | None = option(None, "an indefinite (SR1, fd, exact) Hessian in the QP: 'eigen' (its "
                                   "eigenvalues clipped; for exact: shifted by delta I), 'augmented' "
                                   "(B + rho A'A along the constraints active in the last QP) or "
                                   "'inertia' (first the KKT system of the working set, B + delta I with "
                                   "the smallest delta giving it the inertia of a minimum, else "
                                   "'augmented'); None: 'inertia' for the exact Hessian, 'eigen' for the "
                                   "others",
                                   check=one_of(CONVEXIFY, allow_none=True))

    def check(self) -> None:
        if self.hessian_reseed is not None and self.hessian_seed != "fd":
            raise ValueError("options: hessian_reseed needs hessian_seed 'fd'")
        if self.hessian_switch is not None and self.hessian_reseed is None:
            raise ValueError("options: hessian_switch needs hessian_reseed")


DEFAULTS = {name: SQPOptions.default(name) for name in SQPOptions.names()}


def resolve(options) -> dict:
    """Every option as the SQP reads it (a dict): an :class:`SQPOptions`, or a dict of options
    checked and over the defaults; an unknown name, or a value its check refuses, raises a
    ValueError naming it."""
    opts = SQPOptions.of(options)
    out = opts.as_dict()
    if out["convexify"] is None:
        out["convexify"] = "inertia" if out["hessian"] == "exact" else "eigen"
    return out


def with_exact(options) -> dict | SQPOptions:
    """``options`` for a call that gives ``hess``: the exact Hessian unless they name another kind."""
    if isinstance(options, SQPOptions):
        return options
    return {"hessian": "exact", **(options or {})}

