"""The configuration of a reproduction: read once from the arguments, validated, then read by
every runner, the store (as the runs' inputs) and the writers."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

from ..errors import InputError

#: every run name in order; ``guidance`` last
RUN_NAMES = ("max_de", "uniform_N10", "uniform_N15", "uniform_N20", "nonuniform_N10", "nonuniform_N15",
             "nonuniform_N20", "nonuniform_N20_chi400", "collocation", "guidance")
INTERPOLATIONS = ("pchip", "pchip_smooth", "linear", "constant")
NLP_SOLVERS = ("sqpglide", "slsqp")
HESSIANS = ("bfgs", "block-bfgs", "block-sr1", "partitioned-bfgs", "partitioned-sr1", "fd")


#: the collocation run's QP choice besides the qpsolvers backends: its subproblems stated in cvxpy
#: (rebuilt from scipy.sparse constants, Clarabel behind it)
COLLOC_QP_CVXPY = "cvxpy"


@dataclass(frozen=True)
class RunConfig:
    """What to run and with which settings (the ``--`` options of ``sqpglide reproduce``)."""
    names: tuple = RUN_NAMES
    airframe: str = "reference"
    scenario: str = "thesis"
    nlp_solver: str = "sqpglide"
    qp_solver: str = "clarabel"
    maxiter: int = 600
    interp: str = "pchip"
    hessian: str | None = None          # None: the transcription's default
    colloc_intervals: int = 40
    colloc_refinements: int = 1
    colloc_splits: int = 4
    colloc_qp: str = "piqp"             # QP backend of the collocation SCP (qpsolvers), or "cvxpy"
    figures: bool = True
    quiet: bool = False
    jobs: int | None = None             # worker processes; None: one per core, at most one per run
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_args(cls, args) -> "RunConfig":
        """Validate the arguments of ``sqpglide reproduce`` (one-line InputError naming the option)."""
        only = getattr(args, "only", None)
        names = list(RUN_NAMES) if not only else [n.strip() for n in only.split(",") if n.strip()]
        unknown = [n for n in names if n not in RUN_NAMES]
        if unknown or not names:
            raise InputError(f"--only: unknown run name(s) {', '.join(unknown) or '(none given)'} "
                             f"(choose from {', '.join(RUN_NAMES)})")
        cfg = cls(names=tuple(n for n in RUN_NAMES if n in names), airframe=args.airframe,
                  scenario=args.scenario, nlp_solver=args.nlp_solver, qp_solver=args.qp_solver,
                  maxiter=args.maxiter, interp=args.interp, hessian=getattr(args, "hessian", None),
                  colloc_intervals=args.colloc_intervals, colloc_refinements=args.colloc_refinements,
                  colloc_splits=args.colloc_splits, colloc_qp=getattr(args, "colloc_qp", "piqp"),
                  figures=not args.no_figures, quiet=args.quiet, jobs=getattr(args, "jobs", None))
        cfg.validate()
        return cfg

    def validate(self) -> None:
        import qpsolvers
        for opt, v, lo in (("--colloc-intervals", self.colloc_intervals, 1),
                           ("--colloc-splits", self.colloc_splits, 0),
                           ("--colloc-refinements", self.colloc_refinements, 0),
                           ("--maxiter", self.maxiter, 1),
                           ("--jobs", 1 if self.jobs is None else self.jobs, 1)):
            if not isinstance(v, int) or v < lo:
                raise InputError(f"{opt}: must be at least {lo}, got {v}")
        if self.qp_solver not in qpsolvers.available_solvers:
            raise InputError(f"--qp-solver: '{self.qp_solver}' is not available "
                             f"(installed: {', '.join(qpsolvers.available_solvers)})")
        if self.colloc_qp != COLLOC_QP_CVXPY and self.colloc_qp not in qpsolvers.available_solvers:
            raise InputError(f"--colloc-qp: '{self.colloc_qp}' is not available (installed: "
                             f"{', '.join(qpsolvers.available_solvers)}, or {COLLOC_QP_CVXPY})")
        if self.nlp_solver not in NLP_SOLVERS:
            raise InputError(f"--nlp-solver: choose from {', '.join(NLP_SOLVERS)}, got {self.nlp_solver!r}")
        if self.interp not in INTERPOLATIONS:
            raise InputError(f"--interp: choose from {', '.join(INTERPOLATIONS)}, got {self.interp!r}")
        if self.hessian is not None and self.hessian not in HESSIANS:
            raise InputError(f"--hessian: choose from {', '.join(HESSIANS)}, got {self.hessian!r}")

    def solver_inputs(self, name: str) -> dict:
        """The settings that decide the result of run ``name`` (part of its record's inputs)."""
        if name == "max_de":
            return {}
        if name == "guidance":
            return {}
        if name == "collocation":
            return {"colloc_intervals": self.colloc_intervals,
                    "colloc_refinements": self.colloc_refinements, "colloc_splits": self.colloc_splits,
                    "colloc_qp": self.colloc_qp}
        return {"nlp_solver": self.nlp_solver, "qp_solver": self.qp_solver, "maxiter": self.maxiter,
                "interp": self.interp, "hessian": self.hessian}

    def to_dict(self) -> dict:
        return asdict(self)
