"""Normalization of scipy-style inputs into one NLP with counted evaluations.

    min f(x)  s.t.  c_E(x) = 0,  c_I(x) >= 0,  lb <= x <= ub

Constraints follow ``scipy.optimize.minimize``: dicts ``{"type": "eq"|"ineq",
"fun": ..., "jac": ..., "args": ...}`` (vector-valued allowed, ``ineq`` means
``fun(x) >= 0``); bounds as a sequence of ``(lo, hi)`` with ``None`` or a
``scipy.optimize.Bounds``.  ``jac=True`` means ``fun`` returns ``(f, grad)``.

Finite differences (when no Jacobian is given): forward differences with step
h_i = sqrt(eps) * max(1, |x_i|), taken backwards where the forward point would
leave the bounds (scipy's ``2-point`` rule); ``fd="central"`` uses
h_i = eps^(1/3) * max(1, |x_i|).  With a batched evaluator
``batch(X) -> (f, c_eq, c_ineq)`` for X of shape (k, n), all perturbed points
of one Jacobian are evaluated in a single call.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse as sp
from scipy.optimize import Bounds

from .options import resolve

EPS = np.finfo(float).eps


def _bounds_arrays(bounds, n: int) -> tuple[np.ndarray, np.ndarray]:
    lb, ub = np.full(n, -np.inf), np.full(n, np.inf)
    if bounds is None:
        return lb, ub
    if isinstance(bounds, Bounds):
        try:
            lb = np.broadcast_to(np.asarray(bounds.lb, dtype=float), (n,)).copy()
            ub = np.broadcast_to(np.asarray(bounds.ub, dtype=float), (n,)).copy()
        except ValueError:
            raise ValueError(f"bounds: Bounds of shapes {np.shape(bounds.lb)} and {np.shape(bounds.ub)} "
                             f"for {n} variables") from None
    else:
        try:
            pairs = list(bounds)
        except TypeError:
            raise ValueError(
                "bounds: expected a sequence of (lo, hi) pairs or scipy.optimize.Bounds"
            ) from None
        if len(pairs) != n:
            raise ValueError(f"bounds: got {len(pairs)} pairs for {n} variables")
        for i, pair in enumerate(pairs):
            try:
                lo, hi = pair
            except (TypeError, ValueError):
                raise ValueError(f"bounds[{i}]: expected a (lo, hi) pair, got {pair!r}") from None
            lb[i] = -np.inf if lo is None else float(lo)
            ub[i] = np.inf if hi is None else float(hi)
    if np.any(np.isnan(lb)) or np.any(np.isnan(ub)):
        raise ValueError("bounds: NaN is not a bound (use None or +-inf)")
    bad = np.flatnonzero(lb > ub)
    if bad.size:
        raise ValueError(f"bounds[{bad[0]}]: lower bound {lb[bad[0]]} above upper bound {ub[bad[0]]}")
    return lb, ub


@dataclass
class _Con:
    kind: str
    fun: Callable
    jac: Callable | None
    args: tuple
    m: int = 0


def _constraints(constraints) -> list[_Con]:
    if constraints is None:
        return []
    if isinstance(constraints, dict):
        constraints = [constraints]
    out = []
    for i, c in enumerate(constraints):
        if not isinstance(c, dict):
            raise ValueError(f"constraints[{i}]: expected a dict with 'type' and 'fun'")
        unknown = set(c) - {"type", "fun", "jac", "args"}
        if unknown:
            raise ValueError(f"constraints[{i}]: unknown key(s) {sorted(unknown)}")
        kind = c.get("type")
        if kind not in ("eq", "ineq"):
            raise ValueError(f"constraints[{i}]: unknown constraint type {kind!r} (use 'eq' or 'ineq')")
        if not callable(c.get("fun")):
            raise ValueError(f"constraints[{i}]: 'fun' must be callable")
        jac = c.get("jac")
        if jac is not None and not callable(jac):
            raise ValueError(f"constraints[{i}]: 'jac' must be callable or absent")
        args = c.get("args", ())
        out.append(_Con(kind, c["fun"], jac, tuple(args) if isinstance(args, (list, tuple)) else (args,)))
    return out


@dataclass
class NLP:
    """The normalized problem with evaluation counters."""
    fun: Callable
    grad_fun: Callable | None
    fun_returns_grad: bool
    args: tuple
    cons: list
    lb: np.ndarray
    ub: np.ndarray
    n: int
    fd: str = "forward"
    batch: Callable | None = None
    sparse: bool = False          # constraint Jacobians as scipy.sparse CSC matrices
    #: the Lagrangian's Hessian hess(x, l_eq, l_ineq, *args) (minimize's ``hess``), or None
    hess_fun: Callable | None = None
    nfev: int = 0
    njev: int = 0
    ncev: int = 0
    #: evaluations at which fun or a constraint was not finite (the line search steps back from
    #: them; a run that ends without success says how many there were)
    nonfinite: int = 0
    _last: dict = field(default_factory=dict)

    @property
    def m_eq(self) -> int:
        return sum(c.m for c in self.cons if c.kind == "eq")

    @property
    def m_ineq(self) -> int:
        return sum(c.m for c in self.cons if c.kind == "ineq")

    # -- values ---------------------------------------------------------
    def f(self, x) -> float:
        self.nfev += 1
        if self.fun_returns_grad:
            val, g = self.fun(x, *self.args)
            self._last = {"x": x.copy(), "g": np.asarray(g, dtype=float).ravel()}
        else:
            val = self.fun(x, *self.args)
        val = np.asarray(val, dtype=float)
        if val.size != 1:
            raise ValueError(f"fun: must return a scalar, got shape {val.shape}")
        out = float(val.ravel()[0])
        self.nonfinite += not np.isfinite(out)
        return out

    def _cvals(self, x, kind) -> np.ndarray:
        parts = []
        for c in self.cons:
            if c.kind == kind:
                v = np.atleast_1d(np.asarray(c.fun(x, *c.args), dtype=float)).ravel()
                self.nonfinite += not np.all(np.isfinite(v))
                parts.append(v)
        self.ncev += 1
        return np.concatenate(parts) if parts else np.zeros(0)

    def c_eq(self, x) -> np.ndarray:
        return self._cvals(x, "eq")

    def c_ineq(self, x) -> np.ndarray:
        return self._cvals(x, "ineq")

    # -- derivatives ----------------------------------------------------
    def _steps(self, x) -> np.ndarray:
        rel = EPS ** 0.5 if self.fd == "forward" else EPS ** (1 / 3)
        h = rel * np.maximum(1.0, np.abs(x))
        if self.fd == "forward":
            flip = (x + h > self.ub) & (x - h >= self.lb)
            h = np.where(flip, -h, h)
        return h

    def _points(self, x, h):
        if self.fd == "forward":
            return x + np.diag(h), None
        return x + np.diag(h), x - np.diag(h)

    def derivatives(self, x, f0=None, ceq0=None, cin0=None):
        """Gradient of f and Jacobians of c_E, c_I at x (analytic where given)."""
        self.njev += 1
        need_fd_f = self.grad_fun is None and not self.fun_returns_grad
        need_fd_c = any(c.jac is None for c in self.cons)
        g = Je = Ji = None
        if self.batch is not None and (need_fd_f or need_fd_c):
            g, Je, Ji = self._batched_differences(x, f0, ceq0, cin0)
        g = self._gradient(x, f0, g)
        return g, self._jacobian("eq", x, Je), self._jacobian("ineq", x, Ji)

    def _batched_differences(self, x, f0, ceq0, cin0):
        """(grad f, J_eq, J_ineq) by finite differences, every perturbed point in one call of
        the batched evaluator."""
        n = self.n
        h = self._steps(x)
        Xp, Xm = self._points(x, h)
        X = Xp if Xm is None else np.vstack([Xp, Xm])
        F, CE, CI = self.batch(X)
        F = np.asarray(F, dtype=float)
        CE = np.asarray(CE, dtype=float).reshape(X.shape[0], -1)
        CI = np.asarray(CI, dtype=float).reshape(X.shape[0], -1)
        self.nfev += X.shape[0]
        if Xm is not None:
            return ((F[:n] - F[n:]) / (2 * h), ((CE[:n] - CE[n:]) / (2 * h[:, None])).T,
                    ((CI[:n] - CI[n:]) / (2 * h[:, None])).T)
        f0 = self.f(x) if f0 is None else f0
        ceq0 = self.c_eq(x) if ceq0 is None else ceq0
        cin0 = self.c_ineq(x) if cin0 is None else cin0
        return (F - f0) / h, ((CE - ceq0) / h[:, None]).T, ((CI - cin0) / h[:, None]).T

    def _gradient(self, x, f0, batched):
        """The objective gradient: from fun itself, from jac, from the batch, or by differences."""
        n = self.n
        if self.fun_returns_grad:
            if self._last.get("x") is None or not np.array_equal(self._last["x"], x):
                self.f(x)
            g = self._last["g"].copy()
        elif self.grad_fun is not None:
            g = np.asarray(self.grad_fun(x, *self.args), dtype=float).ravel()
        elif batched is not None:
            g = batched
        else:
            v0 = np.array([f0 if f0 is not None else self.f(x)])
            g = self._fd(lambda z: np.array([self.f(z)]), x, v0)[0]
        if g.shape != (n,):
            raise ValueError(f"jac: must return shape ({n},), got {g.shape}")
        return g

    def _constraint_block(self, c, x, batched, row):
        """One constraint's Jacobian: its jac (dense or sparse), the batch's rows, or differences."""
        n = self.n
        if c.jac is not None:
            J = c.jac(x, *c.args)
            if sp.issparse(J):
                J = sp.csr_matrix(J, dtype=float)
            else:
                J = np.atleast_2d(np.asarray(J, dtype=float))
                if J.shape != (c.m, n) and J.size == c.m * n:
                    J = J.reshape(c.m, n)
            if J.shape != (c.m, n):
                raise ValueError(f"constraint jac: must return shape ({c.m}, {n}), got {J.shape}")
            return J
        if batched is not None:
            return batched[row:row + c.m]
        fun = lambda z, c=c: np.atleast_1d(np.asarray(c.fun(z, *c.args), dtype=float)).ravel()
        return self._fd(fun, x, fun(x))

    def _jacobian(self, kind: str, x, batched):
        """The stacked Jacobian of the constraints of ``kind`` (sparse when asked or given so)."""
        blocks, row = [], 0
        for c in self.cons:
            if c.kind != kind:
                continue
            blocks.append(self._constraint_block(c, x, batched, row))
            row += c.m
        if self.sparse or any(sp.issparse(J) for J in blocks):
            return (sp.vstack([sp.csr_matrix(J) for J in blocks], format="csc") if blocks
                    else sp.csc_matrix((0, self.n)))
        return np.vstack(blocks) if blocks else np.zeros((0, self.n))

    def _fd(self, func, x, v0) -> np.ndarray:
        h = self._steps(x)
        J = np.empty((v0.size, self.n))
        for i in range(self.n):
            e = np.zeros(self.n)
            e[i] = h[i]
            if self.fd == "forward":
                J[:, i] = (func(x + e) - v0) / h[i]
            else:
                J[:, i] = (func(x + e) - func(x - e)) / (2 * h[i])
        return J


def at_x0(name: str, fun, x0, *args):
    """``fun(x0, *args)``; an exception there is a ValueError naming the function (the user's
    function failed on its first call, before any solving)."""
    try:
        return fun(x0, *args)
    except Exception as exc:       # any error of the user's function, named
        raise ValueError(f"{name}: raised {type(exc).__name__} at x0: {exc}") from exc


def checked_hess(hess, x0, nlp: NLP) -> Callable:
    """``hess`` bound to the NLP's extra arguments, after one evaluation at x0 with zero
    multipliers that must give a finite (n, n) matrix (dense or scipy.sparse); else a one-line
    ValueError naming ``hess``."""
    if not callable(hess):
        raise ValueError(f"hess: expected a callable hess(x, l_eq, l_ineq), got {type(hess).__name__}")
    args = nlp.args

    def bound(x, l_eq, l_ineq):
        return hess(x, l_eq, l_ineq, *args)
    H = at_x0("hess", bound, np.clip(x0, nlp.lb, nlp.ub), np.zeros(nlp.m_eq), np.zeros(nlp.m_ineq))
    H = H.toarray() if sp.issparse(H) else np.asarray(H, dtype=float)
    if H.shape != (nlp.n, nlp.n) or not np.all(np.isfinite(H)):
        raise ValueError(f"hess: expected a finite ({nlp.n}, {nlp.n}) matrix at x0, got shape {H.shape}")
    return bound


def build_nlp(fun, x0, jac=None, bounds=None, constraints=(), args=(), options=None, hess=None):
    """Validate scipy-style inputs; return (nlp, x0 projected into the bounds)."""
    if not callable(fun):
        raise ValueError("fun: must be callable")
    try:
        x0 = np.atleast_1d(np.asarray(x0, dtype=float))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"x0: not an array of numbers ({exc})") from None
    if x0.ndim != 1:
        raise ValueError(f"x0: must be one-dimensional, got shape {x0.shape}")
    if not np.all(np.isfinite(x0)):
        raise ValueError("x0: contains non-finite values")
    n = x0.size
    lb, ub = _bounds_arrays(bounds, n)
    options = resolve(options)          # every option present, checked
    fd = options["fd"]
    grad_fun, returns_grad = None, False
    if jac is True:
        returns_grad = True
    elif callable(jac):
        grad_fun = jac
    elif jac not in (None, False, "2-point", "3-point", "cs"):
        raise ValueError(f"jac: expected a callable, True, or None, got {jac!r}")
    if jac == "3-point":
        fd = "central"
    batch = options["batch"]
    nlp = NLP(fun=fun, grad_fun=grad_fun, fun_returns_grad=returns_grad,
              args=tuple(args) if isinstance(args, (list, tuple)) else (args,),
              cons=_constraints(constraints), lb=lb, ub=ub, n=n, fd=fd, batch=batch,
              sparse=bool(options["sparse"]))
    x0 = np.clip(x0, lb, ub)
    for i, c in enumerate(nlp.cons):
        v = np.atleast_1d(np.asarray(at_x0(f"constraints[{i}]['fun']", c.fun, x0, *c.args), dtype=float))
        if v.ndim != 1:
            raise ValueError(f"constraints[{i}]: 'fun' must return a scalar or 1-D array")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"constraints[{i}]: non-finite value at x0")
        c.m = v.size
    if hess is not None:
        nlp.hess_fun = checked_hess(hess, x0, nlp)
    return nlp, x0
