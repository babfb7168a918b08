"""The settings of :func:`sqpglide.solve_cvp`: :class:`CVPOptions`, each declared once with its
default, its meaning and its check."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .interpolation import KINDS
from ..ocp.options import DenseCheckOptions
from ..qp.backends import check_qp
from ..settings import with_table, count, flag, one_of, option, positive
from ..sqp.hessian import HESSIAN_NEEDS
from ..sqp.options import SQPOptions

NLP_SOLVERS = ("sqpglide", "slsqp")
#: the Hessian kinds of our SQP that a CVP transcription can supply the structure of (its blocks
#: and elements; the exact Hessian it does not have)
CVP_HESSIANS = tuple(kind for kind, needs in HESSIAN_NEEDS.items() if set(needs) <= {"blocks", "elements"})
SAMPLES = ("dense", "nodes")
SENSITIVITIES = ("fd", "exact")
#: the options of scipy's SLSQP that ``CVPOptions.sqp`` may hold with ``nlp_solver="slsqp"``, and
#: their defaults here: our SQP's iteration limit, and an ftol tighter than scipy's 1e-6
SLSQP_DEFAULTS = {"maxiter": SQPOptions.default("maxiter"), "ftol": 1e-10, "disp": False}
SLSQP_OPTIONS = tuple(SLSQP_DEFAULTS)


def _check_shooting(label, name, value):
    ok = value in ("multiple", "single") or (isinstance(value, int) and not isinstance(value, bool)
                                              and value >= 1)
    if not ok:
        raise ValueError(f"{label}: {name} must be 'multiple', 'single' or a positive integer, got {value!r}")


def _check_names(label, name, value):
    if value is not None and (isinstance(value, str) or not all(isinstance(v, str) for v in value)):
        raise ValueError(f"{label}: {name} must be a sequence of path-constraint names, got {value!r}")


@with_table
@dataclass(frozen=True)
class CVPOptions(DenseCheckOptions):
    """The settings of :func:`sqpglide.solve_cvp` (a dict of them is accepted and checked; a
    problem states its preferred ones in ``OCP.preferred``).  Time spans (``dt_max``,
    ``sample_dt``, ``dense_window``, ``dense_dt``) are seconds of the problem's time; with a free
    final time they are taken on the normalized horizon as fractions of t_f's upper bound."""
    LABEL: ClassVar[str] = "cvp options"
    # linear: the NLP is smooth in the node values (PCHIP's slope limiter makes it piecewise
    # smooth, docs/ocp.md); the SUGV's thesis runs state pchip in their preferred settings
    kind: str = option("linear", "control interpolation between the nodes: 'linear' (smooth in the node "
                       "values), 'pchip' (Eqs. 4.52-4.57, the thesis' choice), 'pchip_smooth', 'constant'",
                       check=one_of(KINDS))
    shooting: object = option("multiple", "'multiple' (a shooting interval per node interval), 'single', "
                              "or an integer k (every k-th node starts one)", check=_check_shooting)
    nlp_solver: str = option("sqpglide", "'sqpglide' (our SQP) or 'slsqp' (scipy, the same NLP)",
                             check=one_of(NLP_SOLVERS))
    qp_solver: str = option("clarabel", "QP backend of our SQP (any of qpsolvers.available_solvers, or "
                            "'cvxpy:SOLVER')", check=check_qp)
    sqp: dict | None = option(None, "options of the NLP solver: SQPOptions fields over the CVP's own "
                              "Hessian defaults (cvp.solve.sqp_options); for slsqp: maxiter, ftol, disp")
    samples: str = option("dense", "where path constraints are imposed: 'dense' (every sample_dt, and "
                          "densely in the first dense_window) or 'nodes' (the CVP nodes only)",
                          check=one_of(SAMPLES))
    dt_max: float | None = option(None, "largest RK4 step (None: T/500, and at least 20 steps per node "
                                  "interval)", check=positive(allow_none=True))
    sample_dt: float | None = option(None, "spacing of the path-constraint samples (None: T/200)",
                                     check=positive(allow_none=True))
    dense_window: float = option(0.0, "the first seconds sampled at every RK4 step",
                                 check=positive(allow_zero=True))
    sample_rounds: int | None = option(None, "rounds of sample refinement at the dense violation peaks "
                                       "(None: 4 with samples='dense', 0 with 'nodes')",
                                       check=count(0, allow_none=True))
    refine: tuple | None = option(None, "the path constraints refined and checked (None: all)",
                                  check=_check_names)
    extra_samples: object = option(None, "times sampled from the start (on the transcription's horizon), "
                                   "or a mapping from path-constraint names to times")
    sensitivities: str = option("fd", "the NLP's first derivatives: 'fd' (forward differences of the batched "
                                "RK4, the thesis' choice) or 'exact' (the derivative of the RK4 recursion, "
                                "ocp.tangents)", check=one_of(SENSITIVITIES))
    graze_stop: bool = option(True, "end the SQP where its iterates approach a touch of the stopping "
                              "manifold (cvp.graze.GrazeWatch)", check=flag())

    def check(self) -> None:
        if self.sqp is not None and not isinstance(self.sqp, (dict, SQPOptions)):
            raise ValueError(f"cvp options: sqp must be SQPOptions or a dict of its fields, got "
                             f"{type(self.sqp).__name__}")
        if self.nlp_solver == "sqpglide":
            sqp = SQPOptions.of(self.sqp, label="cvp options: sqp")
            if sqp.hessian not in CVP_HESSIANS:
                kinds = ", ".join(map(repr, CVP_HESSIANS))
                raise ValueError(f"cvp options: sqp: hessian must be one of {kinds} (a CVP NLP has no exact "
                                 f"Hessian), got {sqp.hessian!r}")
        else:
            unknown = sorted(set(self.sqp_given()) - set(SLSQP_OPTIONS))
            if unknown:
                raise ValueError(f"cvp options: sqp: unknown SLSQP option(s) {unknown} "
                                 f"(known: {', '.join(SLSQP_OPTIONS)})")

    def sqp_given(self) -> dict:
        """The NLP solver's options as given (a dict; an SQPOptions instance as all its fields)."""
        return self.sqp.as_dict() if isinstance(self.sqp, SQPOptions) else dict(self.sqp or {})


def cvp_settings(ocp, N: int, options: CVPOptions | None = None) -> dict:
    """The integration and sampling settings of a CVP transcription of ``ocp`` with N nodes: those
    of ``options`` (on the transcription's horizon), else relative to the horizon T: RK4 steps of
    at most T/500 and at least 20 per node interval, path samples every T/200."""
    opts = CVPOptions() if options is None else options
    T = float(ocp.t_max)
    dt_max = min(T / 500.0, T / (20.0 * max(N - 1, 1))) if opts.dt_max is None else opts.dt_max
    return {"dt_max": float(dt_max),
            "sample_dt": float(opts.sample_dt if opts.sample_dt is not None else T / 200.0),
            "dense_window": float(opts.dense_window)}
